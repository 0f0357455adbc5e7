"""The neighbour-list builders (rheosim.neighbours) against a plain reference of their documented
output, bit for bit: ``start``, ``nbr[:start[n]]`` (the order of the pairs in each row included), the
returned count, and with ``nbr`` too small the clamped ``start``, the first pairs and nothing written
past the end. Random states: Lees-Edwards at random offsets, walls, polydisperse, dense and dilute,
cells too small for the stencil, spatially sorted and not; the threaded builders at 1 and 2 threads.
"""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numba import njit

from rheosim.neighbours import build_pairs, build_pairs_half, build_pairs_half_par, build_pairs_par
from rheosim.spatial_sort import spatial_order


@njit(cache=True)
def _reference(pos, diam, Lx, Ly, offset, periodic_y, extra, half, start, nbr):
    """The documented lists, written plainly: cells >= d_max + extra wide (at most ~2 per disk); full
    stencil: rows below to above, cells left to right, j > i decreasing within a cell; half stencil:
    own cell (j > i), right cell, the 3 cells of the row above, j increasing within a cell; all pairs
    (j increasing) when the cells are too few. The row above/below across y = +-Ly/2 is read at
    x -+ offset."""
    n = pos.shape[0]
    cap = nbr.size
    dmax = diam.max()
    w = max(dmax + extra, math.sqrt(Lx * Ly / (2.0 * n)))
    ncx = int(Lx // w)
    ymin, height = -0.5 * Ly, Ly
    if not periodic_y:
        ymin = pos[:, 1].min()
        height = pos[:, 1].max() - ymin + 1e-9
    ncy = max(1, int(height // w))
    small = ncx < 3 or (periodic_y and ncy < 3)
    cx = np.empty(n, dtype=np.int64)
    cy = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx[i] = int(math.floor((pos[i, 0] / Lx + 0.5) * ncx)) % max(ncx, 1)
        cy[i] = min(max(int((pos[i, 1] - ymin) / height * ncy), 0), ncy - 1)
    count = 0
    for i in range(n):
        start[i] = min(count, cap)
        cand = []  # (cell x, cell y) in the stencil's order
        if small:
            cand.append((-1, -1))
        elif half:
            cand.append((cx[i], cy[i]))
            cand.append(((cx[i] + 1) % ncx, cy[i]))
            if cy[i] + 1 < ncy or periodic_y:
                xs = pos[i, 0] - offset if cy[i] + 1 == ncy else pos[i, 0]
                c0 = int(math.floor((xs / Lx + 0.5) * ncx)) % ncx
                for d in (-1, 0, 1):
                    cand.append(((c0 + d) % ncx, (cy[i] + 1) % ncy))
        else:
            for dy in (-1, 0, 1):
                r = cy[i] + dy
                if (r < 0 or r >= ncy) and not periodic_y:
                    continue
                xs = pos[i, 0] + offset if r < 0 else (pos[i, 0] - offset if r >= ncy else pos[i, 0])
                c0 = int(math.floor((xs / Lx + 0.5) * ncx)) % ncx
                for d in (-1, 0, 1):
                    cand.append(((c0 + d) % ncx, r % ncy))
        for k in range(len(cand)):
            ccx, ccy = cand[k]
            for jj in range(n):
                j = jj if (half or small) else n - 1 - jj
                if not small and (cx[j] != ccx or cy[j] != ccy):
                    continue
                if (small or not half or k == 0) and j <= i:
                    continue
                dx = pos[i, 0] - pos[j, 0]
                dy = pos[i, 1] - pos[j, 1]
                if periodic_y:
                    if dy > 0.5 * Ly:
                        dy -= Ly
                        dx -= offset
                    elif dy < -0.5 * Ly:
                        dy += Ly
                        dx += offset
                if small or dx > 0.5 * Lx or dx < -0.5 * Lx:
                    dx -= Lx * math.floor(dx / Lx + 0.5)
                rc = 0.5 * (diam[i] + diam[j]) + extra
                if dx * dx + dy * dy < rc * rc:
                    if count < cap:
                        nbr[count] = j
                    count += 1
    start[n] = min(count, cap)
    return count


def _states(seed, count, n_range=(40, 700)):
    """Random test states: (pos, diam, Lx, Ly, offset, periodic_y, extra)."""
    rng = np.random.default_rng(seed)
    for trial in range(count):
        n = int(rng.integers(*n_range))
        Lx, Ly = rng.uniform(4.0, 1.2 * math.sqrt(n), 2)
        periodic = trial % 3 != 0
        pos = np.column_stack([rng.uniform(-Lx / 2, Lx / 2, n), rng.uniform(-0.5 * Ly, 0.5 * Ly, n)])
        diam = rng.uniform(0.5, 1.5, n) if trial % 4 else np.ones(n)
        off = rng.uniform(-Lx, Lx) if periodic else 0.0
        extra = float(rng.choice([0.0, 0.3, 0.7]))
        if trial % 2:  # spatially sorted, as in the sorted loops
            perm = spatial_order(pos, n, Lx, Ly, periodic, diam.max() + extra, False)
            pos, diam = pos[perm].copy(), diam[perm].copy()
        yield pos, diam, Lx, Ly, off, periodic, extra


def _build(f, state, cap, *ref_half):
    pos = state[0]
    n = pos.shape[0]
    start = np.full(n + 1, -7, dtype=np.int64)
    buf = np.full(cap + 8, -5, dtype=np.int64)  # the builder gets buf[:cap]: the rest must stay -5
    count = f(*state, *ref_half, start, buf[:cap])
    assert (buf[cap:] == -5).all(), "written past the end of nbr"
    return count, start, buf[:min(count, cap)]


def _same(a, b):
    assert a[0] == b[0]
    assert np.array_equal(a[1], b[1])
    assert np.array_equal(a[2], b[2])


@pytest.mark.parametrize("half", [False, True])
def test_builders_match_reference(half):
    """build_pairs / build_pairs_half against the reference on 30 random states, with nbr ample,
    exact, and too small (half the pairs, one short, empty)."""
    f = build_pairs_half if half else build_pairs
    for state in _states(1 + half, 30):
        n = state[0].shape[0]
        want = _build(_reference, state, 60 * n, half)
        assert want[0] > 0
        _same(_build(f, state, 60 * n), want)
        for cap in (want[0], want[0] - 1, want[0] // 2, 0):
            _same(_build(f, state, cap), _build(_reference, state, cap, half))


@pytest.mark.parametrize("threads", [1, 2])
def test_threaded_builders_match_serial(threads):
    """build_pairs_half_par / build_pairs_par give the serial builders' output bit for bit at 1 and 2
    threads, over several blocks of disks (n > 2048) and with nbr too small."""
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs NUMBA_NUM_THREADS >= 2")
    was = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        for state in list(_states(7, 6, (2500, 7000))) + list(_states(8, 6)):
            for serial, par in ((build_pairs_half, build_pairs_half_par), (build_pairs, build_pairs_par)):
                want = _build(serial, state, 40 * state[0].shape[0])
                assert want[0] > state[0].shape[0] // 4
                for cap in (40 * state[0].shape[0], want[0], want[0] - 1, want[0] // 3, 0):
                    _same(_build(par, state, cap), _build(serial, state, cap))
    finally:
        numba.set_num_threads(was)
