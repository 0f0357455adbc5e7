"""Rough walls under an imposed normal stress: the granular pressure-controlled cell (SPEC 1).

The walls are the glued disks of ``walls``, moving at +-V along x; in y each wall is a rigid
body with drag zeta_w, pushed inwards by the imposed stress P (force P Lx per wall) and outwards
by the disks. The walls move symmetrically, so that the mid-plane y = 0 stays the centre of
the affine flow gamma_dot y: the gap Ly obeys, explicitly at the start of each step,

    dLy/dt = (F_top + F_bottom - 2 P Lx) / zeta_w,

F_top, F_bottom the outward forces of the disks on each wall. The shear rate gamma_dot is kept
(V = gamma_dot Ly / 2 follows the gap), so J = eta_f gamma_dot / P is set before the run and
phi is an output, sampled by the ``wall_gap`` observer. Stationary mechanics: athermal, the
pressure in the central band, S_yy, averages to P. With Brownian noise the walls also carry the
osmotic pressure of the disks (the contact theorem), which the particle virial leaves out: then
S_yy + n kT averages to P (n the number density between the walls).

The wall moves by an explicit Euler step from the forces at the start of the step, whatever the
integrator (a two-stage integrator's predictor keeps the walls where they are): the wall's
coupling is first order in dt.

How fast phi settles: a load off by dP moves the gap by about 2 Lx dP/zeta_w per unit time
(the wall drag), but the disks must follow through the fluid, whose drag on a dilating
packing raises S_yy at the mid-plane above P by about n zeta (dLy/dt) Ly/8 (n the number
density). That poroelastic relaxation takes a strain of order J zeta n Ly dLy / 8: a fraction
of a strain for J <= 0.01 at N = 100, some ten strains at J = 0.1.
"""
from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field

from rheosim.core.components import Context, ImposedStressWalls
from rheosim.core.loop_interface import Stop, box_loads, box_stores, set_status
from rheosim.core.loop_pieces import record_displacement
from rheosim.core.source_text import indent
from rheosim.core.registry import register

from rheosim.plugins.boundaries.walls import ESCAPE_CHECK, Walls


@register
class PressureWalls(Walls, ImposedStressWalls):
    """Rough walls free to move in y under an imposed normal stress P; phi becomes an output."""

    kind: Literal["pressure_walls"] = "pressure_walls"
    wall_drag: float | None = Field(
        None, gt=0,
        description="drag zeta_w of each wall in y [force time/length]; default max(0.2 zeta Lx/d, 2 dt k Lx) "
        "(light, so that the load follows the disks within a small strain; k the contact stiffness); refused "
        "below dt k Lx, where the explicit wall step against ~Lx/d stiff contacts nears its stability limit")
    provides: ClassVar[dict[str, str]] = {
        "gap0": "the gap Ly at the start of the step [d]",
        "wall_load": "F_top + F_bottom, the disks' outward force on the walls at the start of the step [E/d]"}
    # the gap moves by dt (F_top + F_bottom - 2 P Lx)/zeta_w from the forces at the start of the
    # step, each wall by half of it (P and zeta_w: the box's p_wall and zeta_wall, see Simulation)
    chunk_init = box_loads("p_wall", "zeta_wall") + """
band_frac = band_half / Ly
wall_load = 0.0
gap0 = Ly
"""
    wall_motion = """
wall_load = 0.0
for i in range(n_mobile, n):
    wall_load += wall_sign[i] * force[i, 1]
gap0 = Ly
dgap = dt * (wall_load - 2.0 * p_wall * Lx) / zeta_wall
if not (abs(dgap) < max_step):
    """ + set_status(Stop.BLOW_UP) + """
    break
for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    ddy = 0.5 * wall_sign[i] * dgap
""" + indent(record_displacement(), 1) + """
    d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
    if d2 > maxd2:
        maxd2 = d2
    x, y = {wrap}(pos[i, 0] + ddx, pos[i, 1] + ddy, Lx, Ly, off)
    pos[i, 0] = x
    pos[i, 1] = y
escape = 0.5 * (Ly + dgap) + wall_layer
""" + ESCAPE_CHECK
    # the gap, the band, its area and V change after the step's samples (taken at the start of
    # the step, with the start's band and area)
    after_step = """
Ly += dgap
band_half = band_frac * Ly
inv_area = 1.0 / (Lx * 2.0 * band_half)
V = 0.5 * gdot * Ly
"""
    chunk_end = "\n" + box_stores("Ly", "band_half", "V") + "\n"

    def wall_drag_value(self, ctx: Context, k: float | None) -> float:
        """zeta_w [force time/length]: the field, or max(0.2 zeta Lx/d, 2 dt k Lx) (k: the stiffest
        potential's stiffness, None for one unbounded at contact)."""
        if self.wall_drag is not None:
            return float(self.wall_drag)
        return max(0.2 * ctx.zeta * ctx.Lx, 2.0 * ctx.dt * k * ctx.Lx if k else 0.0)
