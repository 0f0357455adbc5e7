"""The gap between the walls and the mobile disks' area fraction, for walls that move in y."""
from __future__ import annotations

from typing import Literal

from rheosim.components import Context, Observer
from rheosim.registry import register


@register
class WallGap(Observer):
    """Samples, at the start of the step, the wall gap Ly [d] (between the wall planes) and the
    outward force of the disks on the walls per unit length, (F_top + F_bottom) / (2 Lx) [E/d^2]
    (the imposed P on average at steady state)."""

    kind: Literal["wall_gap"] = "wall_gap"
    units = {"Ly": "d", "wall_load": "E/d^2"}
    particle_code = ""
    finish_code = """
{buf}[{row}, 0] = gap0
{buf}[{row}, 1] = wall_load / (2.0 * Lx)
"""

    def values(self, ctx: Context) -> list[str]:
        return ["Ly", "wall_load"]
