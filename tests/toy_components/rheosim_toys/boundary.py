"""A plain periodic box (no shear, no moving image): minimum image and wrapping in x and y."""
from __future__ import annotations

import math
from typing import Literal

from numba import njit

from rheosim.components import Boundary
from rheosim.registry import register


@njit
def periodic_image(dx, dy, Lx, Ly, offset):
    dx -= Lx * math.floor(dx / Lx + 0.5)
    dy -= Ly * math.floor(dy / Ly + 0.5)
    return dx, dy


@njit
def periodic_wrap(x, y, Lx, Ly, offset):
    return x - Lx * math.floor(x / Lx + 0.5), y - Ly * math.floor(y / Ly + 0.5)


@register
class Periodic(Boundary):
    """Periodic in x and y; for unsheared scenes (the affine flow would break the periodicity)."""

    kind: Literal["toy_periodic"] = "toy_periodic"
    periodic_y = True
    moves_image = False
    minimum_image = periodic_image
    wrap = periodic_wrap
