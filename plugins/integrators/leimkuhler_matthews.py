"""Leimkuhler-Matthews (the overdamped limit of BAOAB): the noise of two consecutive steps, averaged.

    r_{n+1} = r_n + dt (gamma_dot y_n e_x + F(r_n)/zeta) + (1/2) sqrt(2 kT dt/zeta) (xi_n + xi_{n+1})

(B. Leimkuhler and C. Matthews, Appl. Math. Res. Express 2013, 34; B. Leimkuhler, C. Matthews
and G. Stoltz, IMA J. Numer. Anal. 36, 13 (2016)). xi_{n+1} is drawn from the counter-based
generator at (seed, step + 1, disk), so no noise is stored between steps and a run does not
depend on its chunking. Without noise it is Euler's method, bitwise.
"""
from __future__ import annotations

from typing import Literal

from rheosim.core.components import Integrator
from rheosim.core.registry import register


@register
class LeimkuhlerMatthews(Integrator):
    """Non-Markovian noise average: exact stationary variance for harmonic forces; 1 force evaluation per step."""

    kind: Literal["leimkuhler_matthews"] = "leimkuhler_matthews"
    order = ("weak 1 (trajectories, shear), 2 for equilibrium configurational averages (exact for harmonic "
             "forces), strong 1/2; 1 force evaluation and 1 noise batch per step")
    noise_steps = 2
    displacement = """
ddx = dt * (gdot * y + fx * iz)
ddy = dt * (fy * iz)
{noise}
"""
    noise_update = """
ddx += 0.5 * (nx0 + nx1)
ddy += 0.5 * (ny0 + ny1)
"""
