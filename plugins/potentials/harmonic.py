"""Harmonic contact U = k_n (d_ij - r)^2 / 2 for r < d_ij: the rigid-limit contact of SPEC 1."""
from __future__ import annotations

from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import Context, Potential
from rheosim.core.registry import register


@njit
def harmonic_force(r, dij, p):
    """Repulsive magnitude k_n (d_ij - r) when overlapping, else 0. p = (k_n,)."""
    overlap = dij - r
    if overlap > 0.0:
        return p[0] * overlap
    return 0.0


@register
class Harmonic(Potential):
    """Harmonic repulsion between overlapping disks (frictionless, normal only)."""

    kind: Literal["harmonic"] = "harmonic"
    stiffness_field = "kn"
    kn: float = Field(
        1.0e4, gt=0, le=1e12,
        description="contact stiffness k_n [E/d^2]; rigid limit: k_n >~ 1e4 P d",
    )
    kernel = harmonic_force
    contact_only = True

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        return (float(self.kn),)

    def reach(self, ctx: Context) -> float:
        return 0.0

    def stiffness(self, ctx: Context) -> float | None:
        return float(self.kn)
