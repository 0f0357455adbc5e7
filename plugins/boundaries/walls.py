"""Rough walls: glued disks of the same size law at y = +-Ly/2 moving at +-V, periodic in x.

The fluid's affine flow is gamma_dot y with gamma_dot = 2V/Ly; the bulk shear rate is measured
from the velocity profile. The stress is averaged in a central band |y| < band_fraction Ly / 2.
"""
from __future__ import annotations

import math
from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import WalledBoundary
from rheosim.core.loop_interface import Stop, set_status
from rheosim.core.loop_pieces import record_displacement_x
from rheosim.core.registry import register


@njit
def wall_minimum_image(dx, dy, Lx, Ly, offset):
    """Minimum image in x only."""
    # |dx| < 3 Lx/2 for wrapped positions (and |offset| <= Lx/2): one conditional shift suffices
    if dx > 0.5 * Lx:
        dx -= Lx
    elif dx < -0.5 * Lx:
        dx += Lx
    return dx, dy


@njit
def wall_wrap(x, y, Lx, Ly, offset):
    """Wrap x into [-Lx/2, Lx/2); y is bounded by the walls."""
    if x >= 0.5 * Lx or x < -0.5 * Lx:
        x -= Lx * math.floor(x / Lx + 0.5)
        if x >= 0.5 * Lx:
            x -= Lx
    return x, y


@njit
def band_weight(yi, yj, band_half):
    """Fraction of the segment [yj, yi] inside |y| < band_half (Irving-Kirkwood slab average)."""
    lo = min(yi, yj)
    hi = max(yi, yj)
    if hi - lo <= 1e-300:
        return 1.0 if abs(yi) < band_half else 0.0
    inside = min(hi, band_half) - max(lo, -band_half)
    if inside <= 0.0:
        return 0.0
    return inside / (hi - lo)


# a mobile disk beyond ``escape`` (set by the wall motion) stops the run (status 4)
ESCAPE_CHECK = f"""
for i in range(n_mobile):
    if abs(pos[i, 1]) > escape:
        {set_status(Stop.ESCAPE)}
        break
if status != 0:
    break
"""


@register
class Walls(WalledBoundary):
    """Two rough walls; the wall speed V = gamma_dot Ly/2 follows from the imposed shear rate."""

    kind: Literal["walls"] = "walls"
    band_fraction: float = Field(
        0.5, gt=0, le=1.0, description="width of the central stress band as a fraction of Ly [-]"
    )
    periodic_y = False
    moves_image = False
    minimum_image = wall_minimum_image
    wrap = wall_wrap
    stress_weight = band_weight
    # after the mobile disks: the wall disks slide at +-V, and a mobile disk beyond a wall stops the run
    wall_motion = """
for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    """ + record_displacement_x() + """
    d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
    if d2 > maxd2:
        maxd2 = d2
    x, y = {wrap}(pos[i, 0] + ddx, pos[i, 1], Lx, Ly, off)
    pos[i, 0] = x
escape = 0.5 * Ly + wall_layer
""" + ESCAPE_CHECK

    def band_half_width(self, Ly: float) -> float:
        return 0.5 * self.band_fraction * Ly
