"""The explicit midpoint rule: r* = r + (dt/2) u(r), then r + dt u(r*) (deterministic order 2).
The noise increment of the step is added to both stages, so with noise it is a first-order scheme."""
from __future__ import annotations

from typing import Literal

from rheosim.components import Integrator
from rheosim.registry import register


@register
class Midpoint(Integrator):
    kind: Literal["toy_midpoint"] = "toy_midpoint"
    force_evaluations = 2
    weak_order = 1
    order = "deterministic 2 (weak 1 with noise); 2 force evaluations per step"
    displacement = """
ddx = 0.5 * dt * (gdot * y + fx * iz)
ddy = 0.5 * dt * (fy * iz)
{noise}
"""
    corrector = """
ddx = dt * (gdot * (y + py) + fx2 * iz)
ddy = dt * (fy2 * iz)
{noise}
"""
