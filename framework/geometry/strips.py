"""The strips of the multithreaded loop's force pass (``run.loop = "parallel"``).

The disks are grouped into horizontal strips by their height at the neighbour-list build
(``ref_y``): rows of the spatial sort's cells (``rheosim.geometry.spatial_sort``: rows at least one list
radius high), consecutive rows to a strip. A listed pair was closer than the list radius at the
build, so its two disks lie in the same strip or in adjacent ones (across y = +-Ly/2 too, when y
is periodic: the number of strips is then a multiple of 3, or 1). Strips are coloured ``s mod 3``: two
strips of one colour are at least three apart and touch disjoint sets of disks, so each can sum
its pairs' forces into the disks' totals (Newton's third law, the serial loop's fused pass) on its
own thread, without atomics, one colour after the other. Every disk's force is then summed in an
order set by the list alone (colour, strip, row, list order): the same for any number of threads,
and, since ``ref_y`` persists, for any chunking. In a sorted loop the sort's rows are the strips'
rows, so a strip's disks are consecutive and its pairs one range of the list.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from rheosim.geometry.spatial_sort import row_of, sort_rows


@njit(cache=True)
def strip_rows(ref_y, n_mobile, Ly, periodic_y, height_min):
    """(rows, ymin, height, strips): the spatial sort's rows of cells (``sort_rows``: at least
    ``height_min`` [d] high, over the periodic cell or the mobile disks' band) and how many strips
    they make."""
    ymin, height, rows = sort_rows(ref_y, 0, n_mobile, Ly, periodic_y, height_min)
    ns = rows
    if periodic_y:  # a multiple of 3: the colours alternate across the wrap too
        ns = rows - rows % 3 if rows >= 3 else 1
    return rows, ymin, height, ns


@njit(cache=True)
def build_strips(ref_y, n_mobile, start, nbr, Ly, periodic_y, height_min):
    """(ns, sbase, spair, kfirst, rmin): the strips of the list built at heights ``ref_y``.

    ``spair[sbase[s]:sbase[s + 1]]`` are the listed pairs of strip s's disks, in list order (its
    disks in ascending index, each one's row in order); ``kfirst[s]`` the first of them when they
    are one range of the list (consecutive disks), else -1; ``rmin`` room for each strip's smallest
    r/d_ij. If a listed pair were found in strips further apart (it cannot be, by the list radius),
    the pass falls back to one strip: the same sums, serially."""
    n = ref_y.shape[0]
    rows, ymin, height, ns = strip_rows(ref_y, n_mobile, Ly, periodic_y, height_min)
    strip = np.empty(n, dtype=np.int64)
    for i in range(n):
        strip[i] = row_of(ref_y[i], ymin, height, rows) * ns // rows
    apart = False
    if ns > 1:
        for i in range(n):
            for k in range(start[i], start[i + 1]):
                d = abs(strip[i] - strip[nbr[k]])
                apart |= d > 1 and not (periodic_y and d == ns - 1)
    if apart:
        ns = 1
        strip[:] = 0
    sbase = np.zeros(ns + 1, dtype=np.int64)
    for i in range(n):
        sbase[strip[i] + 1] += start[i + 1] - start[i]
    for s in range(ns):
        sbase[s + 1] += sbase[s]
    fill = sbase[:ns].copy()
    spair = np.empty(sbase[ns], dtype=np.int64)
    for i in range(n):
        s = strip[i]
        for k in range(start[i], start[i + 1]):
            spair[fill[s]] = k
            fill[s] += 1
    kfirst = np.full(ns, -1, dtype=np.int64)
    for s in range(ns):
        a, b = sbase[s], sbase[s + 1]
        if b > a and spair[b - 1] - spair[a] == b - 1 - a:  # ascending, so one range
            kfirst[s] = spair[a]
        elif b == a:
            kfirst[s] = 0
    return ns, sbase, spair, kfirst, np.empty(ns)
