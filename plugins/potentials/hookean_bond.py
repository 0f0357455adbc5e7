"""Hookean dumbbells: a zero-rest-length spring U = k r^2 / 2 between the mobile disks 2k and
2k + 1, and no other interaction (Potential.bonded).

The exact reference of the viscosity (issue 22, item 1). Each bead has the drag zeta; the
connector Q = r_i - r_j relaxes with the time lambda = zeta / (4 k), and the polymer stress
is the spring virial tau = n k <Q_x Q_y> (n dumbbells per area). Its linear Smoluchowski
equation gives, in steady shear and at any rate, tau = eta_p gamma_dot with eta_p = n kT lambda
= n kT zeta / (4 k), N1 = 2 n kT lambda^2 gamma_dot^2, and at rest the relaxation modulus
G(t) = n kT exp(-t / lambda) (Bird et al., Dynamics of Polymeric Liquids, vol. 2, ch. 13), in
two dimensions as in three. zeta is the bead's drag (system.drag: 'uniform' gives every bead
the same; with 'per_size' the beads differ and lambda is not zeta/(4 k)).

The bonds start 0.5 d long (rheosim.geometry.start_state). Give integrator.dt explicitly, at most
lambda/100: Euler-Maruyama biases <Q^2> (so G_inf) by k dt/zeta = dt/(4 lambda), and the default
dt = 0.05 zeta/k = lambda/5 would bias it by 5 %. Two partners at the same point (r = 0) give a
NaN force, which stops the run.
"""
from __future__ import annotations

from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import Context, Potential
from rheosim.core.registry import register


@njit
def hookean_force(r, dij, p):
    """Repulsive magnitude -k r (attractive at every r). p = (k,)."""
    return -p[0] * r


@register
class HookeanBond(Potential):
    """A zero-rest-length spring of stiffness k between the bond partners (disks 2k and 2k + 1)."""

    kind: Literal["hookean_bond"] = "hookean_bond"
    bonded = True
    k: float = Field(..., gt=0, le=1e8, description="spring stiffness k [E/d^2]; relaxation time zeta/(4 k); "
                                                   "give integrator.dt <= zeta/(400 k)")
    kernel = hookean_force

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        return (float(self.k),)

    def reach(self, ctx: Context) -> float:
        return 0.0  # no pair force: the bonds are not in the pair lists

    def stiffness(self, ctx: Context) -> float | None:
        return float(self.k)
