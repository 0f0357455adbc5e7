"""Spatial order of the disks (``run.sort``): the permutation that stores disks close in space
close in memory, and the in-place permutation of the loop's per-disk arrays.

The loop calls these at neighbour-list rebuilds (see :mod:`rheosim.compose.sort`). The order is a
pure function of the positions and of the current storage order (a stable counting sort by a
cell key), so a run stays reproducible and independent of its chunking; sorting a sorted order
again changes nothing. Mobile disks stay in ``[0, n_mobile)`` and wall disks in ``[n_mobile, n)``:
each range is sorted on its own.

Keys, on a grid of square cells at least ``width`` [d] wide (the list radius, so the grid is
about that of the list's own cells): ``cell`` numbers the cells row by row (y, then x), the order
in which the list build visits them; ``hilbert`` along a Hilbert curve over the grid. Measured
(docs/performance.md): row order is the more local of the two for the list's 3 x 3 stencil
(mean |i - j| of listed pairs 1340 against 1830 at 10^6 disks) and the faster.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from rheosim.core.capabilities import refusal

MODES = ("cell", "hilbert")
# run.sort = "auto" sorts from this many disks on (docs/performance.md: below it the whole state
# stays in the caches and the sort gains nothing measurable)
SORT_AUTO_MIN_N = 20_000


def sort_mode(run, n: int, adaptive: bool, parallel: bool = False, keep_order: dict[str, str] | None = None) -> str:
    """run.sort resolved for a scene of ``n`` disks: "none", "cell" or "hilbert" ("auto": "cell"
    from SORT_AUTO_MIN_N disks on, and always in the parallel loop, whose force strips are then
    runs of consecutive disks, see rheosim.geometry.strips). ``keep_order``: the scene's features that the
    sort refuses besides an adaptive integrator (pair_state, foreign_images: rheosim.core.capabilities),
    each with the component that brings it; 'auto' leaves such scenes unsorted."""
    keep_order = keep_order or {}
    if run.sort == "auto":
        return "cell" if (n >= SORT_AUTO_MIN_N or parallel) and not adaptive and not keep_order else "none"
    if run.sort != "none" and (adaptive or keep_order):
        from rheosim.scene.specs import SpecError

        found = {"adaptive": "an adaptive integrator"} if adaptive else keep_order
        why = refusal("sort", found)
        need = ("a fixed-step integrator" if adaptive else "the disks in a fixed order"
                if {"pair_state", "collisions", "bonds"} & set(found) else "images the cell lists follow")
        raise SpecError(f"run.sort = {run.sort!r} needs {need}: {why}")
    return run.sort


@njit(cache=True)
def _hilbert_index(side, x, y):
    """Position of cell (x, y) along the Hilbert curve filling a side x side grid (side a power of 2)."""
    d = 0
    s = side // 2
    while s > 0:
        rx = 1 if (x & s) > 0 else 0
        ry = 1 if (y & s) > 0 else 0
        d += s * s * ((3 * rx) ^ ry)
        if ry == 0:  # rotate the quadrant
            if rx == 1:
                x = side - 1 - x
                y = side - 1 - y
            x, y = y, x
        s //= 2
    return d


@njit(cache=True)
def sort_rows(y, lo, hi, Ly, periodic_y, width):
    """(ymin, height, rows): the sort's rows of cells, at least ``width`` [d] high, over the periodic
    cell or the band of heights ``y[lo:hi]`` (the parallel loop's strips are made of these rows)."""
    ymin = -0.5 * Ly
    height = Ly
    if not periodic_y and hi > lo:
        ymin = y[lo]
        ymax = y[lo]
        for i in range(lo, hi):
            ymin = min(ymin, y[i])
            ymax = max(ymax, y[i])
        height = ymax - ymin + 1e-9
    return ymin, height, max(1, int(height // width))


@njit(cache=True, inline="always")
def row_of(y, ymin, height, rows):
    """The sort's row of height ``y``, clamped to the rows."""
    cy = int((y - ymin) / height * rows)
    return min(max(cy, 0), rows - 1)


@njit(cache=True)
def _keys(pos, lo, hi, Lx, Ly, periodic_y, width, hilbert, key):
    """Cell key of each disk in [lo, hi); returns the number of distinct keys possible."""
    ncx = max(1, int(Lx // width))
    ymin, height, ncy = sort_rows(pos[:, 1], lo, hi, Ly, periodic_y, width)
    side = 1
    while side < max(ncx, ncy):
        side *= 2
    for i in range(lo, hi):
        cx = int(math.floor((pos[i, 0] / Lx + 0.5) * ncx))
        cx = min(max(cx, 0), ncx - 1)
        cy = row_of(pos[i, 1], ymin, height, ncy)
        key[i] = _hilbert_index(side, cx, cy) if hilbert else cy * ncx + cx
    return side * side if hilbert else ncx * ncy


@njit(cache=True)
def _counting_sort(key, nkeys, lo, hi, perm):
    """perm[lo:hi] = the indices lo..hi-1 in increasing key, stable."""
    count = np.zeros(nkeys + 1, dtype=np.int64)
    for i in range(lo, hi):
        count[key[i] + 1] += 1
    for c in range(nkeys):
        count[c + 1] += count[c]
    for i in range(lo, hi):
        c = key[i]
        perm[lo + count[c]] = i
        count[c] += 1


@njit(cache=True)
def spatial_order(pos, n_mobile, Lx, Ly, periodic_y, width, hilbert):
    """The permutation ``perm`` (new index k holds old disk perm[k]) that sorts the mobile disks and,
    apart, the wall disks by cell key; ``width`` the cell width [d], ``hilbert`` the key."""
    n = pos.shape[0]
    perm = np.empty(n, dtype=np.int64)
    key = np.empty(n, dtype=np.int64)
    for lo, hi in ((0, n_mobile), (n_mobile, n)):
        if hi > lo:
            nkeys = _keys(pos, lo, hi, Lx, Ly, periodic_y, width, hilbert, key)
            _counting_sort(key, nkeys, lo, hi, perm)
    return perm


@njit(cache=True)
def permute_rows(a, perm):
    """a[k] <- a[perm[k]] for every row k of ``a`` (1-D or 2-D; rows beyond perm's mobile part
    must map into themselves, as spatial_order's do)."""
    old = a.copy()
    for k in range(a.shape[0]):
        a[k] = old[perm[k]]


@njit(cache=True)
def permute_pairs(a, perm):
    """a[k, :2] <- a[perm[k], :2] for every row k of an (m, 2) array."""
    old = a.copy()
    for k in range(a.shape[0]):
        p = perm[k]
        a[k, 0] = old[p, 0]
        a[k, 1] = old[p, 1]


def locality(start: np.ndarray, nbr: np.ndarray) -> float:
    """Mean |i - j| over the listed pairs of a half pair list (CSR): how far apart in memory the
    disks of a pair are (about N/3 for a random order, a few rows of cells for a sorted one)."""
    owner = np.repeat(np.arange(start.size - 1), np.diff(start))
    return float(np.abs(nbr[: start[-1]] - owner).mean()) if start[-1] else 0.0
