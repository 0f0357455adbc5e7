"""Lees-Edwards boundary: periodic in x and y, the image above displaced by +offset in x.

offset = strain * Ly wrapped into [-Lx/2, Lx/2), so the minimum image is right at any strain.
"""
from __future__ import annotations

import math
from typing import Literal

from numba import njit

from rheosim.core.components import Boundary
from rheosim.core.registry import register


@njit
def le_minimum_image(dx, dy, Lx, Ly, offset):
    """Minimum image of r_i - r_j in a Lees-Edwards cell."""
    if dy > 0.5 * Ly:
        dy -= Ly
        dx -= offset
    elif dy < -0.5 * Ly:
        dy += Ly
        dx += offset
    # |dx| < 3 Lx/2 for wrapped positions (and |offset| <= Lx/2): one conditional shift suffices
    if dx > 0.5 * Lx:
        dx -= Lx
    elif dx < -0.5 * Lx:
        dx += Lx
    return dx, dy


@njit
def le_wrap(x, y, Lx, Ly, offset):
    """Bring a position back into [-Lx/2, Lx/2) x [-Ly/2, Ly/2); crossing y shifts x by the offset."""
    if y >= 0.5 * Ly:
        y -= Ly
        x -= offset
    elif y < -0.5 * Ly:
        y += Ly
        x += offset
    if x >= 0.5 * Lx or x < -0.5 * Lx:
        x -= Lx * math.floor(x / Lx + 0.5)
        if x >= 0.5 * Lx:
            x -= Lx
    return x, y


@register
class LeesEdwards(Boundary):
    """Bulk shear without walls; the stress is averaged over the whole cell."""

    kind: Literal["lees_edwards"] = "lees_edwards"
    periodic_y = True
    moves_image = True
    minimum_image = le_minimum_image
    wrap = le_wrap
    # the offset of t + dt, at which a step's new positions are wrapped, and the box's advance
    image_next = """
off_next = off + gdot * dt * Ly
if off_next >= 0.5 * Lx:
    off_next -= Lx
elif off_next < -0.5 * Lx:
    off_next += Lx
"""
    box_advance = """
off += gdot * dt * Ly
if off >= 0.5 * Lx:
    off -= Lx
elif off < -0.5 * Lx:
    off += Lx
"""
