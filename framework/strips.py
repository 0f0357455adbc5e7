"""The strips of the multithreaded loop's force pass (``run.loop = "parallel"``).

The disks are grouped into horizontal strips at least one list radius high, by their height at
the neighbour-list build (``ref_y``). A listed pair was closer than the list radius at the build,
so its two disks lie in the same strip or in adjacent ones (across y = +-Ly/2 too, when y is
periodic: the number of strips is then a multiple of 3). Strips are coloured ``s mod 3``: two
strips of one colour are at least three apart and touch disjoint sets of disks, so each can sum
its pairs' forces into the disks' totals (Newton's third law, the serial loop's fused pass) on its
own thread, without atomics, one colour after the other. Every disk's force is then summed in an
order set by the list alone (colour, strip, row, list order): the same for any number of threads,
and, since ``ref_y`` persists, for any chunking.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def strip_grid(ref_y, Ly, periodic_y, height_min):
    """(number of strips, y of the first strip's bottom, strip height) for list radius ``height_min`` [d]."""
    n = ref_y.shape[0]
    if periodic_y:
        y0 = -0.5 * Ly
        span = Ly
        ns = int(Ly // height_min)
        ns = ns - ns % 3 if ns >= 3 else 1  # a multiple of 3: the colours alternate across the wrap too
    else:
        y0 = math.inf
        y1 = -math.inf
        for i in range(n):
            y0 = min(y0, ref_y[i])
            y1 = max(y1, ref_y[i])
        span = y1 - y0 + 1e-9
        ns = max(1, int(span // height_min))
    return ns, y0, span / ns


@njit(cache=True)
def build_strips(ref_y, start, nbr, Ly, periodic_y, height_min):
    """(ns, sbase, spair, rmin): the strips of the list built at heights ``ref_y``.

    ``spair[sbase[s]:sbase[s + 1]]`` are the listed pairs of strip s's disks, in list order (its
    disks in ascending index, each one's row in order); ``rmin`` room for each strip's smallest
    r/d_ij. If a
    listed pair were found in strips further apart (it cannot be, by the list radius), the pass
    falls back to one strip: the same sums, serially."""
    n = ref_y.shape[0]
    ns, y0, h = strip_grid(ref_y, Ly, periodic_y, height_min)
    strip = np.empty(n, dtype=np.int64)
    for i in range(n):
        s = int(math.floor((ref_y[i] - y0) / h))
        strip[i] = min(max(s, 0), ns - 1)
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
    return ns, sbase, spair, np.empty(ns)
