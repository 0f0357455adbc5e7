"""Stochastic Heun (predictor-corrector, the trapezoidal drift with additive noise).

    r*      = r_n + dt u(r_n) + dW_n                       u(r) = gamma_dot y e_x + F(r)/zeta
    r_{n+1} = r_n + (dt/2) [u(r_n) + u(r*)] + dW_n         dW_n = sqrt(2 kT dt/zeta) xi_n

The same noise dW_n enters both stages. The composer evaluates the pair forces at r* (time
t + dt: the Lees-Edwards offset of the end of the step) with the step's neighbour list, whose
rebuild criterion covers the predicted displacement too. Observers sample r_n and F(r_n).
"""
from __future__ import annotations

from typing import Literal

from rheosim.core.components import Integrator
from rheosim.core.registry import register


@register
class Heun(Integrator):
    """Predictor-corrector: weak order 2 for additive noise (deterministic order 2); 2 force evaluations per step."""

    kind: Literal["heun"] = "heun"
    weak_order = 2
    order = ("weak 2 (additive noise, smooth forces), strong 1, deterministic 2; 2 force evaluations "
             "and 1 noise batch per step")
    force_evaluations = 2
    displacement = """
ddx = dt * (gdot * y + fx * iz)
ddy = dt * (fy * iz)
{noise}
"""
    corrector = """
ddx = 0.5 * dt * ((gdot * y + fx * iz) + (gdot * (y + py) + fx2 * iz))
ddy = 0.5 * dt * (fy * iz + fy2 * iz)
{noise}
"""
