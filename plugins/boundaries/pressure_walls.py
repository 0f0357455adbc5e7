"""Rough walls under an imposed normal stress: the granular pressure-controlled cell (SPEC 1).

The walls are the glued disks of ``walls``, moving at +-V along x; in y each wall is a rigid
body with drag zeta_w, pushed inwards by the imposed stress P (force P Lx per wall) and outwards
by the disks. The walls move symmetrically, so that the mid-plane y = 0 stays the centre of
the affine flow gamma_dot y: the gap Ly obeys, explicitly at the start of each step,

    dLy/dt = (F_top + F_bottom - 2 P Lx) / zeta_w,

F_top, F_bottom the outward forces of the disks on each wall. The shear rate gamma_dot is kept
(V = gamma_dot Ly / 2 follows the gap), so J = eta_f gamma_dot / P is set before the run and
phi is an output, sampled by the ``wall_gap`` observer. Stationary mechanics: the pressure in
the central band, S_yy, averages to P.
"""
from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from rheosim.components import Context
from rheosim.registry import register

from .walls import Walls


@register
class PressureWalls(Walls):
    """Rough walls free to move in y under an imposed normal stress P; phi becomes an output."""

    kind: Literal["pressure_walls"] = "pressure_walls"
    pressure: float = Field(..., gt=0, description="imposed normal stress P on each wall [E/d^2]")
    wall_drag: float | None = Field(
        None, gt=0,
        description="drag zeta_w of each wall in y [force time/length]; default: the wall's disk count "
        "times the drag zeta of one disk (a wall of glued disks)")
    moves_walls_y: ClassVar[bool] = True

    def wall_drag_value(self, ctx: Context, n_wall: int) -> float:
        """zeta_w for a wall of ``n_wall`` disks (each wall holds about half of them)."""
        return float(self.wall_drag) if self.wall_drag is not None else max(1, n_wall // 2) * ctx.zeta
