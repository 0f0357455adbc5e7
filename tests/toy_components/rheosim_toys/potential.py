"""WCA: the repulsive Lennard-Jones core with sigma = d_ij, cut and shifted at 2^(1/6) sigma."""
from __future__ import annotations

from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.components import Context, Potential
from rheosim.registry import register

CUT = 2.0 ** (1.0 / 6.0)


@njit
def wca_force(r, dij, p):
    """Repulsive magnitude 24 eps (2 (s/r)^12 - (s/r)^6)/r for r < 2^(1/6) s, s = d_ij; p = (eps,)."""
    if r < CUT * dij:
        s6 = (dij / r) ** 6
        return 24.0 * p[0] * (2.0 * s6 * s6 - s6) / r
    return 0.0


@register
class WCA(Potential):
    """Weeks-Chandler-Andersen repulsion [E]; its range grows with d_ij, so its reach needs d_max."""

    kind: Literal["toy_wca"] = "toy_wca"
    eps: float = Field(1.0, gt=0, description="energy scale [E]")
    kernel = wca_force

    def parameters(self, ctx: Context):
        return (float(self.eps),)

    def reach(self, ctx: Context) -> float:
        return (CUT - 1.0) * ctx.d_max

    def stiffness(self, ctx: Context) -> float:
        return 57.0 * 24.0 * float(self.eps) / ctx.d_min ** 2  # |df/dr| at r = 0.95 d_min, a 5 % overlap


@register
class ShortWCA(WCA):
    """The same force with a reach that is wrongly taken as zero (for the reach check)."""

    kind: Literal["toy_wca_short"] = "toy_wca_short"

    def reach(self, ctx: Context) -> float:
        return 0.0
