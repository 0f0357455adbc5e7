"""The reach check (``run.check_reach``): a potential's declared ``reach`` bounds the gap
h = r - d_ij at which its force is non-zero. The loop lists pairs only out to the largest reach
plus the skin, and skips the kernels beyond it, so an underestimated reach silently changes the
dynamics. This check evaluates each potential's kernel on every pair with a gap between its
reach and ``margin`` beyond, and names the potential if any force there is non-zero."""
from __future__ import annotations

import math

import numpy as np

from rheosim.geometry.pair_lists import build_list


def reach_violation(state, boundary, potentials, params, reaches, margin: float = 1.0, max_disks: int | None = None):
    """(potential index, i, j, gap, force) of the first pair beyond a potential's reach with a
    non-zero force, or None. ``params``/``reaches``: per potential, as the loop uses them;
    ``max_disks``: check only the pairs of the first that many disks (a sample: a reach too
    short shows on most pairs in the gap range)."""
    pos, diam = state.positions, state.diameters
    n = diam.shape[0]
    radius = max(reaches) + margin
    start = np.zeros(n + 1, dtype=np.int64)
    nbr = np.zeros(64 * n + 64, dtype=np.int64)
    while True:
        count = build_list(boundary, pos, diam, state.Lx, state.Ly, state.offset, radius, start, nbr)
        if count <= nbr.size:
            break
        nbr = np.zeros(count + 64, dtype=np.int64)
    image = type(boundary).minimum_image  # a Numba kernel, callable from Python (not bound)
    for i in range(n if max_disks is None else min(n, max_disks)):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy = image(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], state.Lx, state.Ly, state.offset)
            r = math.hypot(dx, dy)
            dij = 0.5 * (diam[i] + diam[j])
            gap = r - dij
            for q, (pot, p, reach) in enumerate(zip(potentials, params, reaches)):
                if getattr(pot, "bonded", False):  # acts between bond partners, at any distance
                    continue
                if reach * (1 + 1e-9) + 1e-12 < gap <= reach + margin:
                    f = type(pot).kernel(r, dij, p)
                    if f != 0.0:
                        return q, int(i), int(j), float(gap), float(f)
    return None
