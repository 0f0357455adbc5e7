"""The neighbour-list builds of :mod:`rheosim.geometry.neighbours` on Numba's threads (the parallel loop's,
``run.loop = "parallel"``): the same ``start``, ``nbr[:start[n]]`` and return value bit for bit,
for any number of threads.

The disks go in blocks of _BLOCK (a fixed size, so that the output never depends on the number of
threads): (1) each block's bound on its candidates, (2) each block's rows into its own range of a
scratch array (prange over blocks), (3) a prefix sum over the rows, (4) each block's pairs copied
to their place in ``nbr``; (1), (3) and (4) serial. No atomics. Step (2) calls one compiled block
function (:func:`_block_rows`) for both stencils, so the parallel region itself stays small to
compile.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from rheosim.geometry.neighbours import (_bin_cells, _brute_pairs, _cell_grid, _cell_x_fast, _full_rows, _half_ranges, _half_rows,
                         _row_ranges)

_BLOCK = 2048


@njit(cache=True, error_model="numpy")
def _bounds(half, n, pos, Lx, offset, periodic_y, ncx, ncy, cell, cellx, cstart, slot):
    """bound[b + 1] - bound[b]: the candidates of block b (the slots its disks' stencils cover)."""
    nb = (n + _BLOCK - 1) // _BLOCK
    bound = np.zeros(nb + 1, dtype=np.int64)
    nc = ncx * ncy
    for i in range(n):
        if half:
            a0, b0, a1, b1, a2, b2, a3, b3 = _half_ranges(i, pos[i, 0], Lx, offset, periodic_y, ncx, ncy, cell, cellx,
                                                          cstart, slot)
            tot = (b0 - a0) + (b1 - a1) + (b2 - a2) + (b3 - a3)
        else:
            tot = 0
            cx = cellx[i]
            for dcy in range(-1, 2):
                row = cell[i] - cx + dcy * ncx
                cxs = cx
                if row < 0:
                    if not periodic_y:
                        continue
                    row += nc
                    cxs = _cell_x_fast(pos[i, 0] + offset, Lx, ncx)
                elif row >= nc:
                    if not periodic_y:
                        continue
                    row -= nc
                    cxs = _cell_x_fast(pos[i, 0] - offset, Lx, ncx)
                a0, b0, a1, b1 = _row_ranges(cstart, row, cxs, ncx)
                tot += (b0 - a0) + (b1 - a1)
        bound[i // _BLOCK + 1] += tot
    for b in range(nb):
        bound[b + 1] += bound[b]
    return bound


@njit(cache=True)
def _place_blocks(n, bound, rowc, tmp, start, nbr):
    """Steps (3) and (4): ``start`` from the row lengths ``rowc``, the block rows of ``tmp``
    (block b's from ``bound[b]``) copied to ``nbr`` up to its size; the number of pairs."""
    cap = nbr.size
    nb = bound.size - 1
    first = np.empty(nb + 1, dtype=np.int64)
    count = 0
    for b in range(nb):
        first[b] = count
        for i in range(b * _BLOCK, min(n, (b + 1) * _BLOCK)):
            start[i] = min(count, cap)
            count += rowc[i]
    first[nb] = count
    start[n] = min(count, cap)
    for b in range(nb):  # serial: a copy of ~3 words a disk, and one parallel region less to compile
        k0 = first[b]
        src = bound[b]
        for t in range(min(first[b + 1], cap) - k0):
            nbr[k0 + t] = tmp[src + t]
    return count


@njit(cache=True, error_model="numpy")
def _block_rows(half, lo, hi, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy,
                sd, slot, tmp, cap, count, rowc):
    """One block of step (2) (a function of its own: the parallel region stays small to compile)."""
    if half:
        return _half_rows(lo, hi, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx,
                          sy, sd, slot, tmp, cap, count, rowc, np.bool_(False))
    return _full_rows(lo, hi, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy,
                      sd, tmp, cap, count, rowc, np.bool_(False))


@njit(cache=True, parallel=True, error_model="numpy")
def _rows_par(half, n, bound, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy,
              sd, slot, tmp, rowc):
    """Step (2) for either stencil (one parallel region to compile for both builders)."""
    for b in prange(bound.size - 1):
        lo = b * _BLOCK
        _block_rows(half, lo, min(n, lo + _BLOCK), pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx,
                    cstart, sj, sx, sy, sd, slot, tmp, bound[b + 1], bound[b], rowc)


@njit(cache=True, error_model="numpy")
def _build_par(half, pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    n = pos.shape[0]
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, periodic_y, extra)
    if ncx < 3 or (periodic_y and ncy < 3):
        return _brute_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)
    cell, cellx, cstart, sj, sx, sy, sd, slot = _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, not half, not half)
    bound = _bounds(half, n, pos, Lx, offset, periodic_y, ncx, ncy, cell, cellx, cstart, slot)
    tmp = np.empty(bound[-1], dtype=np.int64)
    rowc = np.empty(n, dtype=np.int64)
    _rows_par(half, n, bound, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy,
              sd, slot, tmp, rowc)
    # each block's pairs within its candidates' bound (step 1 walks the stencils of step 2: were they
    # ever to differ, the copy would mix blocks silently)
    for b in range(bound.size - 1):
        if rowc[b * _BLOCK:min(n, (b + 1) * _BLOCK)].sum() > bound[b + 1] - bound[b]:
            raise RuntimeError("neighbours_par: a block's rows exceed its candidate bound (builder bug)")
    return _place_blocks(n, bound, rowc, tmp, start, nbr)


@njit(cache=True, error_model="numpy")
def build_pairs_half_par(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    """:func:`build_pairs_half` on Numba's threads (prange over fixed blocks of disks): the same
    ``start``, ``nbr[:start[n]]`` and return value bit for bit, for any number of threads."""
    return _build_par(np.bool_(True), pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)


@njit(cache=True, error_model="numpy")
def build_pairs_par(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    """:func:`build_pairs` on Numba's threads, as :func:`build_pairs_half_par`: the same output bit
    for bit, for any number of threads."""
    return _build_par(np.bool_(False), pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)
