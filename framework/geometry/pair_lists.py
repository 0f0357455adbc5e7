"""The neighbour list as the boundary's images define it.

A boundary with ``cell_images`` (rheosim.core.components.Boundary) has its pairs found by the cell lists
of :mod:`rheosim.geometry.neighbours` (and their threaded and GPU forms), whose stencil takes the image
shift from the boundary: ``image_shift(Lx, Ly, offset)`` replaces the offset the builders are
given. Any other boundary has them found by :data:`ALL_PAIRS_SOURCE`, every pair tested with the
boundary's own ``minimum_image``: the same text is compiled into a loop module (which imports that
kernel as ``bnd_minimum_image``) and, here, for the list a state is evaluated with outside the loop
(the first forces, the reach check).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from rheosim.geometry.neighbours import build_pairs

ALL_PAIRS_SOURCE = '''
@njit(cache=CACHE, error_model="numpy")
def build_pairs_all(pos, diam, Lx, Ly, off, periodic_y, extra, start, nbr):
    """The half list (j > i, ascending) of the pairs with r_ij < d_ij + extra under the boundary's
    minimum image, every pair tested; the count (past nbr.size nothing is written, as build_pairs)."""
    n = pos.shape[0]
    cap = nbr.size
    count = 0
    for i in range(n):
        start[i] = min(count, cap)
        for j in range(i + 1, n):
            dx, dy = bnd_minimum_image(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], Lx, Ly, off)
            rcut = 0.5 * (diam[i] + diam[j]) + extra
            if dx * dx + dy * dy < rcut * rcut:
                if count < cap:
                    nbr[count] = j
                count += 1
    start[n] = min(count, cap)
    return count
'''

_ALL_PAIRS: dict[type, object] = {}


def _all_pairs(boundary_class):
    if boundary_class not in _ALL_PAIRS:
        ns = {"njit": njit, "math": math, "np": np, "CACHE": False, "bnd_minimum_image": boundary_class.minimum_image}
        exec(compile(ALL_PAIRS_SOURCE, f"<rheosim all-pairs list of {boundary_class.__name__}>", "exec"), ns)
        _ALL_PAIRS[boundary_class] = ns["build_pairs_all"]
    return _ALL_PAIRS[boundary_class]


def build_list(boundary, pos, diam, Lx: float, Ly: float, offset: float, extra: float, start, nbr) -> int:
    """The half list of a state under ``boundary``'s images (the loop's own builder's pairs): into
    ``start``/``nbr`` as build_pairs; the count, which exceeds nbr.size when nbr must grow."""
    cls = type(boundary)
    if cls.cell_images:
        return build_pairs(pos, diam, Lx, Ly, cls.image_shift(Lx, Ly, offset), cls.periodic_y, extra, start, nbr)
    return _all_pairs(cls)(pos, diam, Lx, Ly, offset, cls.periodic_y, extra, start, nbr)


def check_cell_images(boundary, Lx: float, Ly: float, offset: float, trials: int = 256, seed: int = 0) -> str | None:
    """Why ``boundary``'s minimum image disagrees with the cell lists' reading of its images (None
    when it agrees): on random separations within the cell, the cell-list image (x periodic, the
    image across y shifted by image_shift) against the boundary's own ``minimum_image``."""
    from rheosim.geometry.neighbours import general_minimum_image

    cls = type(boundary)
    if not cls.cell_images:
        return None
    shift = cls.image_shift(Lx, Ly, offset)
    rng = np.random.default_rng(seed)
    for dx, dy in zip(rng.uniform(-Lx, Lx, trials), rng.uniform(-0.99 * Ly, 0.99 * Ly, trials)):
        want = general_minimum_image(dx, dy, Lx, Ly, shift, cls.periodic_y)
        got = cls.minimum_image(dx, dy, Lx, Ly, offset)
        if math.hypot(*want) > 0.45 * min(Lx, Ly):  # far pairs: the image is never used to list them
            continue
        if abs(math.hypot(*got) - math.hypot(*want)) > 1e-9 * max(Lx, Ly):
            return (f"boundary {boundary.kind!r}: its minimum_image gives |r| = {math.hypot(*got):.6g} for "
                    f"(dx, dy) = ({dx:.6g}, {dy:.6g}) where its declared images (x periodic, the image across y "
                    f"shifted by image_shift = {shift:.6g}) give {math.hypot(*want):.6g}; set cell_images = False "
                    "or make image_shift describe its images")
    return None
