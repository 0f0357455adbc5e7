"""Two third-party toy boundaries whose images differ from Lees-Edwards (the plugin source, written
out and imported by the tests that use them), disks placed without overlap under their images, and
the O(N^2) reference pair list under a minimum image: shared by tests/test_boundary_images.py and
the threaded builders' check in tests/test_parallel.py (so that those builders compile once)."""
from __future__ import annotations

import math

import numpy as np

from rheosim.core.state import State

TOYS = '''
import math
from typing import Literal

from numba import njit

from rheosim.core.components import Boundary
from rheosim.core.registry import register

TILT = 0.3    # the image above sits TILT Lx further along x
SHIFT = 0.25  # the image to the right sits SHIFT Ly further along y


@njit
def tilted_shift(Lx, Ly, offset):
    s = offset + TILT * Lx
    return s - Lx * math.floor(s / Lx + 0.5)


@njit
def tilted_minimum_image(dx, dy, Lx, Ly, offset):
    s = tilted_shift(Lx, Ly, offset)
    if dy > 0.5 * Ly:
        dy -= Ly
        dx -= s
    elif dy < -0.5 * Ly:
        dy += Ly
        dx += s
    dx -= Lx * math.floor(dx / Lx + 0.5)
    return dx, dy


@njit
def tilted_wrap(x, y, Lx, Ly, offset):
    s = tilted_shift(Lx, Ly, offset)
    if y >= 0.5 * Ly:
        y -= Ly
        x -= s
    elif y < -0.5 * Ly:
        y += Ly
        x += s
    x -= Lx * math.floor(x / Lx + 0.5)
    if x >= 0.5 * Lx:
        x -= Lx
    return x, y


@njit
def yshift_minimum_image(dx, dy, Lx, Ly, offset):
    s = SHIFT * Ly
    if dx > 0.5 * Lx:
        dx -= Lx
        dy -= s
    elif dx < -0.5 * Lx:
        dx += Lx
        dy += s
    dy -= Ly * math.floor(dy / Ly + 0.5)
    return dx, dy


@njit
def yshift_wrap(x, y, Lx, Ly, offset):
    s = SHIFT * Ly
    if x >= 0.5 * Lx:
        x -= Lx
        y -= s
    elif x < -0.5 * Lx:
        x += Lx
        y += s
    y -= Ly * math.floor(y / Ly + 0.5)
    if y >= 0.5 * Ly:
        y -= Ly
    return x, y


@register
class TiltedCell(Boundary):
    """A static oblique periodic cell (HOOMD's xy tilt of 0.3)."""

    kind: Literal["toy_tilted"] = "toy_tilted"
    periodic_y = True
    moves_image = False
    minimum_image = tilted_minimum_image
    wrap = tilted_wrap
    image_shift = tilted_shift


@register
class YShiftedCell(Boundary):
    """A periodic cell whose image to the right is shifted along y: not the cell lists' form."""

    kind: Literal["toy_yshift"] = "toy_yshift"
    periodic_y = True
    moves_image = False
    cell_images = False
    minimum_image = yshift_minimum_image
    wrap = yshift_wrap


@register
class MisdeclaredCell(Boundary):
    """The y-shifted images, wrongly declared as the cell lists' form."""

    kind: Literal["toy_misdeclared"] = "toy_misdeclared"
    periodic_y = True
    moves_image = False
    minimum_image = yshift_minimum_image
    wrap = yshift_wrap
'''
KINDS = [("boundary", "toy_tilted"), ("boundary", "toy_yshift"), ("boundary", "toy_misdeclared")]
N, L, SKIN = 150, 22.0, 0.3  # phi = 0.35


def toy_state(mod, kind: str, seed: int = 4) -> State:
    """N disks (diameters 1-1.4) placed one by one without overlap under the toy's own images."""
    image = {"toy_tilted": mod.tilted_minimum_image, "toy_yshift": mod.yshift_minimum_image}[kind]
    rng = np.random.default_rng(seed)
    diam = rng.uniform(1.0, 1.4, N)
    pos = np.zeros((N, 2))
    k = 0
    while k < N:
        p = rng.uniform(-L / 2, L / 2, 2)
        if all(math.hypot(*image(p[0] - pos[j, 0], p[1] - pos[j, 1], L, L, 0.0)) > 0.5 * (diam[k] + diam[j])
               for j in range(k)):
            pos[k] = p
            k += 1
    return State(positions=pos, diameters=diam, Lx=L, Ly=L, wall=None, strain=0.0, offset=0.0)


def reference(image, st: State, extra: float) -> set:
    """Every pair i < j with r_ij < d_ij + extra under ``image``, all pairs tested."""
    out = set()
    for i in range(N):
        for j in range(i + 1, N):
            dx, dy = image(st.positions[i, 0] - st.positions[j, 0], st.positions[i, 1] - st.positions[j, 1],
                           st.Lx, st.Ly, st.offset)
            if math.hypot(dx, dy) < 0.5 * (st.diameters[i] + st.diameters[j]) + extra:
                out.add((i, j))
    return out
