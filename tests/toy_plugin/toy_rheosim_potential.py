"""A third-party potential as a plugin author writes one: spec, kernel, registration."""
from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.components import Potential
from rheosim.registry import register


@njit
def cubic_force(r, dij, p):
    """Repulsion k (d_ij - r)^2 for r < d_ij (Hertz-like, softer than harmonic at contact)."""
    overlap = dij - r
    return p[0] * overlap * overlap if overlap > 0.0 else 0.0


@register
class Cubic(Potential):
    """Toy cubic-energy contact U = k (d_ij - r)^3 / 3."""

    kind: Literal["toy_cubic"] = "toy_cubic"
    k: float = Field(1.0e5, gt=0, description="prefactor [energy/d^3]")
    kernel = cubic_force

    def parameters(self, ctx):
        return (float(self.k),)

    def reach(self, ctx):
        return 0.0

    def stiffness(self, ctx):
        return float(self.k) * 0.1  # at an overlap of 5 % of d
