"""Euler-Maruyama (the paper's scheme): r += dt (gamma_dot y e_x + F/zeta) + sqrt(2 kT dt/zeta) N(0,1)."""
from __future__ import annotations

from typing import Literal

from rheosim.core.components import Integrator
from rheosim.core.registry import register


@register
class EulerMaruyama(Integrator):
    """Strong order 1/2, weak order 1; one force evaluation and one noise draw per step."""

    kind: Literal["euler_maruyama"] = "euler_maruyama"
    order = "weak 1, strong 1/2; 1 force evaluation per step"
    displacement = """
ddx = dt * (gdot * y + fx * iz)
ddy = dt * (fy * iz)
{noise}
"""
