"""The neighbour-list builders (rheosim.geometry.neighbours) against a plain reference of their documented
output, bit for bit: ``start``, ``nbr[:start[n]]`` (the order of the pairs in each row included), the
returned count, and with ``nbr`` too small the clamped ``start``, the first pairs and nothing written
past the end. Random states: Lees-Edwards at random offsets, walls, polydisperse, dense and dilute,
disks just outside the cell, cells too small for the stencil, spatially sorted and not; the
threaded builders at 1 and 2 threads.
"""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from rheosim.geometry.neighbours import build_pairs, build_pairs_half
from rheosim.geometry.neighbours_par import build_pairs_half_par, build_pairs_par
from rheosim.geometry.spatial_sort import spatial_order


def _reference(pos, diam, Lx, Ly, offset, periodic_y, extra, half):
    """(count, start, nbr) of the documented list, by testing all pairs (numpy, O(N^2)) and ordering
    them as the builders document: cells >= d_max + extra wide (at most ~2 per disk); full stencil:
    rows below to above, cells left to right, j > i decreasing within a cell; half stencil: own cell
    (j > i), right cell, the 3 cells of the row above, j increasing within a cell; all pairs (j
    increasing) when the cells are too few. The row below/above across y = -+Ly/2 is read at
    x +- offset. Also asserts that every pair in range is listed once (all disks in the cell)."""
    n = diam.size
    w = max(diam.max() + extra, math.sqrt(Lx * Ly / (2.0 * n)))
    ncx = int(Lx // w)
    ymin, height = -0.5 * Ly, Ly
    if not periodic_y:
        ymin = pos[:, 1].min()
        height = pos[:, 1].max() - ymin + 1e-9
    ncy = max(1, int(height // w))
    small = ncx < 3 or (periodic_y and ncy < 3)
    x, y = pos[:, 0], pos[:, 1]
    dx = x[:, None] - x[None, :]
    dy = y[:, None] - y[None, :]
    if periodic_y:
        up, down = dy > 0.5 * Ly, dy < -0.5 * Ly
        dx = np.where(up, dx - offset, np.where(down, dx + offset, dx))
        dy = np.where(up, dy - Ly, np.where(down, dy + Ly, dy))
    shift = np.ones_like(dx, bool) if small else (dx > 0.5 * Lx) | (dx < -0.5 * Lx)
    dx = np.where(shift, dx - Lx * np.floor(dx / Lx + 0.5), dx)
    rc = 0.5 * (diam[:, None] + diam[None, :]) + extra
    hit = dx * dx + dy * dy < rc * rc
    idx = np.arange(n)
    upper = idx[None, :] > idx[:, None]
    if small:
        key = np.where(hit & upper, 0, -1)
    else:
        col = lambda xs: np.floor((xs / Lx + 0.5) * ncx).astype(np.int64) % ncx
        cx = col(x)
        cy = np.clip(((y - ymin) / height * ncy).astype(np.int64), 0, ncy - 1)
        key = np.full((n, n), -1)
        rows = [(0, 0), (1, 0), (2, 1)] if half else [(3 * (d + 1), d) for d in (-1, 0, 1)]
        for k0, dr in rows:  # (first key of the row's cells, row offset)
            r = cy + dr
            xs = np.where(r >= ncy, x - offset, np.where(r < 0, x + offset, x))
            ok = ((r >= 0) & (r < ncy)) | periodic_y
            same_row = cy[None, :] == (r % ncy)[:, None]
            if half and k0 < 2:  # own cell (k = 0), right cell (k = 1)
                c = (cx + k0) % ncx
                key = np.where(same_row & (cx[None, :] == c[:, None]) & (upper | (k0 == 1)), k0, key)
                continue
            c0 = col(xs)
            for d in (-1, 0, 1):
                sel = ok[:, None] & same_row & (cx[None, :] == ((c0 + d) % ncx)[:, None])
                key = np.where(sel & (upper | half), k0 + d + 1, key)
        key = np.where(hit, key, -1)
    start = np.zeros(n + 1, np.int64)
    rows_out = []
    for i in range(n):
        js = np.nonzero(key[i] >= 0)[0]
        js = js[np.lexsort((js if (half or small) else -js, key[i, js]))]
        rows_out.append(js)
        start[i + 1] = start[i] + js.size
    nbr = np.concatenate(rows_out)
    inside = (np.abs(x) <= 0.5 * Lx).all() and (not periodic_y or (np.abs(y) <= 0.5 * Ly).all())
    if inside:  # (disks outside the cell can fall out of each other's stencil: the loop wraps them first)
        assert nbr.size == int((hit & upper).sum()), "a pair in range missed or listed twice"
    return int(nbr.size), start, nbr


def _capped(ref, cap):
    """The reference as a builder leaves it with ``nbr`` of size ``cap``."""
    count, start, nbr = ref
    return count, np.minimum(start, cap), nbr[:min(count, cap)]


def _states(seed, count, n_range=(40, 700), sized=False):
    """Random test states: (pos, diam, Lx, Ly, offset, periodic_y, extra); ``sized``: the cell sized
    for n disks at about 0.9 per unit area (so that n stays as drawn)."""
    rng = np.random.default_rng(seed)
    for trial in range(count):
        n = int(rng.integers(*n_range))
        Lx, Ly = rng.uniform(4.0, 1.2 * math.sqrt(n), 2)
        if sized:
            aspect = rng.uniform(0.7, 1.4)
            Lx, Ly = math.sqrt(n / 0.9 * aspect), math.sqrt(n / 0.9 / aspect)
        n = max(8, min(n, int(1.1 * Lx * Ly)))  # at most about a dense packing's density
        periodic = trial % 3 != 0
        pos = np.column_stack([rng.uniform(-Lx / 2, Lx / 2, n), rng.uniform(-0.5 * Ly, 0.5 * Ly, n)])
        diam = rng.uniform(0.5, 1.5, n) if trial % 4 else np.ones(n)
        off = rng.uniform(-Lx, Lx) if periodic else 0.0
        if trial % 5 == 4:  # a few disks just outside the cell (not wrapped back)
            out = rng.random(n) < 0.05
            k = int(out.sum())
            pos[out] = rng.uniform(0.5, 0.52, (k, 2)) * np.array([Lx, Ly]) * rng.choice([-1, 1], (k, 2))
        extra = float(rng.choice([0.0, 0.3, 0.7]))
        if trial % 2:  # spatially sorted, as in the sorted loops
            perm = spatial_order(pos, n, Lx, Ly, periodic, diam.max() + extra, False)
            pos, diam = pos[perm].copy(), diam[perm].copy()
        yield pos, diam, Lx, Ly, off, periodic, extra


def _build(f, state, cap):
    pos = state[0]
    n = pos.shape[0]
    start = np.full(n + 1, -7, dtype=np.int64)
    buf = np.full(cap + 8, -5, dtype=np.int64)  # the builder gets buf[:cap]: the rest must stay -5
    count = f(*state, start, buf[:cap])
    assert (buf[cap:] == -5).all(), "written past the end of nbr"
    return count, start, buf[:min(count, cap)]


def _same(a, b):
    assert a[0] == b[0]
    assert np.array_equal(a[1], b[1])
    assert np.array_equal(a[2], b[2])


@pytest.mark.parametrize("half", [False, True])
def test_builders_match_reference(half):
    """build_pairs / build_pairs_half against the reference on 16 random states, with nbr ample,
    exact, and too small (half the pairs, one short, empty)."""
    f = build_pairs_half if half else build_pairs
    for state in _states(1 + half, 16):
        n = state[1].size
        want = _reference(*state, half)
        assert want[0] > n / 4
        _same(_build(f, state, want[0] + 10), want)
        for cap in (want[0], want[0] - 1, want[0] // 2, 0):
            _same(_build(f, state, cap), _capped(want, cap))


@pytest.mark.parametrize("threads", [1, 2])
def test_threaded_builders_match_serial(threads):
    """build_pairs_half_par / build_pairs_par give the serial builders' output bit for bit at 1 and 2
    threads, over several blocks of disks (n > 2 x 2048: Lees-Edwards and walls, sorted and not,
    polydisperse and not) and with nbr too small."""
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs NUMBA_NUM_THREADS >= 2")
    was = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        big = list(_states(7, 4, (4200, 7000), sized=True))
        from rheosim.geometry.neighbours_par import _BLOCK

        assert all(s[0].shape[0] > 2 * _BLOCK for s in big)  # three or four blocks, every kind of state
        assert {(s[5], bool(s[4])) for s in big} >= {(True, True), (False, False)}
        for state in big + list(_states(8, 5)):
            for serial, par in ((build_pairs_half, build_pairs_half_par), (build_pairs, build_pairs_par)):
                want = _build(serial, state, 40 * state[0].shape[0])
                assert want[0] > state[0].shape[0] // 4
                for cap in (40 * state[0].shape[0], want[0], want[0] - 1, want[0] // 3, 0):
                    _same(_build(par, state, cap), _build(serial, state, cap))
    finally:
        numba.set_num_threads(was)
