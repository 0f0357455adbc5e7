"""Brownian hard disks by overlap removal (Heyes & Melrose, J. Non-Newt. Fluid Mech. 46, 1 (1993);
the stress as in Foss & Brady, J. Rheol. 44, 629 (2000)).

Each step: the free Euler-Maruyama move r += dt (gamma_dot y e_x + F/zeta) + sqrt(2 kT dt/zeta) N(0,1),
then the framework's collision step parts every overlapping pair along its line of centres, the
overlap ov = d_ij - r shared by the mobilities (each disk moves against its drag):
si = ov zeta_j/(zeta_i + zeta_j), sj = ov zeta_i/(zeta_i + zeta_j) (a wall disk does not move),
in Gauss-Seidel sweeps until no pair overlaps by more than ``tolerance`` d_ij. The separation is
the impulse of the contact: the force F = ov/((1/zeta_i + 1/zeta_j) dt) enters the stress.

Its dt bias: the contacts of one step are resolved at the end of the step, not when they
happen, so the contact value and with it the collisional pressure converge as dt^(1/2); the
validation measures it at several dt and extrapolates (docs/validation.md, hard disks).
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from rheosim.core.components import Integrator
from rheosim.core.registry import register


@register
class HeyesMelrose(Integrator):
    """Euler-Maruyama moves of hard disks, overlaps removed after each step by the collision step."""

    kind: Literal["heyes_melrose"] = "heyes_melrose"
    order = "weak 1/2 in the contact stress (dt^1/2); 1 pass of the list per step plus the collision sweeps"
    collisions = True
    displacement = """
ddx = dt * (gdot * y + fx * iz)
ddy = dt * (fy * iz)
{noise}
"""
    resolve_code = """
share = ov / (izi + izj)
si = share * izi
sj = share * izj
"""
    dt: float = Field(..., gt=0, description="time step [time] (a hard core has no stiffness to set it)")
    tolerance: float = Field(1e-6, gt=0, le=1e-3,
                             description="largest overlap (d_ij - r)/d_ij a step may leave [-] (1e-6: far below "
                                         "a step's diffusion length; phi = 0.78: P as at 1e-9 to 1e-5, 1.7x fewer sweeps)")
    max_sweeps: int = Field(100_000, ge=1, le=10_000_000,
                            description="most collision sweeps in a step; more stops the run [-] (the first step "
                                        "from the soft packing took up to 8363 at phi = 0.82)")
