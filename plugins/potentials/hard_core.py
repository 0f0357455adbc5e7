"""The hard core: no force at any distance. Disks keep out of each other only through a
hard-core integrator's collision step (``Integrator.collisions``, e.g. ``heyes_melrose``)."""
from __future__ import annotations

from typing import Literal

from numba import njit

from rheosim.core.components import Context, Potential
from rheosim.core.registry import register


@njit
def no_force(r, dij, p):
    """The force of the hard core outside contact: zero (the contact is the collision step's)."""
    return 0.0


@register
class HardCore(Potential):
    """Hard disks of diameter d_ij = (d_i + d_j)/2: U = 0 for r >= d_ij, infinite below, kept by
    the collision step of the integrator; it has no stiffness (so integrator.dt is given)."""

    kind: Literal["hard_core"] = "hard_core"
    kernel = no_force
    needs_collisions = True

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        return (0.0,)

    def reach(self, ctx: Context) -> float:
        return 0.0

    def stiffness(self, ctx: Context) -> float | None:
        return None
