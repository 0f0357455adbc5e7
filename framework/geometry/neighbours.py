"""Half Verlet pair list built from a cell list, correct under Lees-Edwards shifts and walls.

The list holds each pair i < j once (CSR: ``start[i]:start[i+1]`` index ``nbr``) when
r_ij < d_ij + reach + skin (:func:`build_pairs_half`, for spatially sorted disks: each pair once,
under either of its disks). It stays valid while no unlisted pair can come within range:
with delta_i the displacement of disk i relative to the affine motion of its position at
build time and g the shear strain since build, any pair separation is F(g) R + delta_i - delta_j,
so the list is rebuilt once 2 max|delta| + r_list (1 - sigma_min(g)) reaches the skin
(sigma_min: smallest singular value of the shear deformation F(g)). Cost is linear in N.
:func:`rheosim.geometry.neighbours_par.build_pairs_half_par` and ``build_pairs_par`` are the same builds on
Numba's threads, with the same output bit for bit. Measured costs: docs/performance.md ("The list build").
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def sigma_min(g):
    """Smallest singular value of the simple-shear deformation [[1, g], [0, 1]]."""
    g = abs(g)
    return math.sqrt(1.0 + 0.25 * g * g) - 0.5 * g


@njit(cache=True, inline="always", error_model="numpy")  # inlined into the scans, which are inlined too
def general_minimum_image(dx, dy, Lx, Ly, offset, periodic_y):
    """Minimum image of r_i - r_j for a cell periodic in x and (optionally) periodic in y with the image
    above shifted by ``offset`` along x: the cell lists' image rule (every builder here tests its
    candidates with it). The x shift is skipped where |dx| <= Lx/2 already (most candidates): there it
    could only move a pair that is Lx/2 apart, far beyond any list's range."""
    if periodic_y:
        if dy > 0.5 * Ly:
            dy -= Ly
            dx -= offset
        elif dy < -0.5 * Ly:
            dy += Ly
            dx += offset
    if dx > 0.5 * Lx or dx < -0.5 * Lx:
        dx -= Lx * math.floor(dx / Lx + 0.5)
    return dx, dy


@njit(cache=True)
def _cell_x(x, Lx, ncx):
    c = int(math.floor((x / Lx + 0.5) * ncx)) % ncx
    return c


@njit(cache=True, inline="always")
def _cell_x_fast(x, Lx, ncx):
    """_cell_x without its floor and integer modulo where the disk lies in the cell (v in [0, ncx))."""
    v = (x / Lx + 0.5) * ncx
    k = int(v)
    if v >= 0.0 and k < ncx:
        return k
    return int(math.floor(v)) % ncx


@njit(cache=True)
def _cell_grid(pos, diam, Lx, Ly, periodic_y, extra):
    """(ncx, ncy, ymin, height) of the list's cells: at least d_max + extra wide, and no more
    cells than about 2 per disk (dilute cells stay O(N)); across y the whole periodic cell, or
    the band the disks occupy."""
    n = pos.shape[0]
    dmax = 0.0
    for i in range(n):
        if diam[i] > dmax:
            dmax = diam[i]
    rc = dmax + extra
    wmin = max(rc, math.sqrt(Lx * Ly / (2.0 * n)))
    ncx = int(Lx // wmin)
    ymin = pos[0, 1]
    ymax = pos[0, 1]
    for i in range(n):
        ymin = min(ymin, pos[i, 1])
        ymax = max(ymax, pos[i, 1])
    if periodic_y:
        ymin = -0.5 * Ly
        height = Ly
    else:
        height = ymax - ymin + 1e-9
    ncy = max(1, int(height // wmin))
    return ncx, ncy, ymin, height


@njit(cache=True)
def _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, descending, copy):
    """Counting sort of the disks into cells, the indices decreasing within a cell if ``descending``:
    (cell of each disk and its column, cell offsets, per slot the disk's index, and if ``copy`` its
    x, y and diameter (else empty), per disk its slot). Index arrays are int32: each array of a
    build is fresh memory, whose first touch (page faults) costs as much as the list itself."""
    n = pos.shape[0]
    nc = ncx * ncy
    cstart = np.zeros(nc + 1, dtype=np.int64)
    cell = np.empty(n, dtype=np.int32)
    cellx = np.empty(n, dtype=np.int32)
    for i in range(n):
        cx = _cell_x_fast(pos[i, 0], Lx, ncx)
        cy = int((pos[i, 1] - ymin) / height * ncy)
        cy = min(max(cy, 0), ncy - 1)
        c = cy * ncx + cx
        cell[i] = c
        cellx[i] = cx
        cstart[c + 1] += 1
    for c in range(nc):
        cstart[c + 1] += cstart[c]
    fill = cstart[:nc].copy()
    sj = np.empty(n, dtype=np.int32)
    slot = np.empty(n, dtype=np.int32)
    nx = n if copy else 0
    sx = np.empty(nx)
    sy = np.empty(nx)
    sd = np.empty(nx)
    first, stop, step = (n - 1, -1, -1) if descending else (0, n, 1)
    for i in range(first, stop, step):
        c = cell[i]
        m = fill[c]
        fill[c] = m + 1
        sj[m] = i
        slot[i] = m
        if copy:
            sx[m] = pos[i, 0]
            sy[m] = pos[i, 1]
            sd[m] = diam[i]
    return cell, cellx, cstart, sj, sx, sy, sd, slot


@njit(cache=True, inline="always")
def _row_ranges(cstart, row, cxs, ncx):
    """Slot ranges [a0, b0), [a1, b1) of the cells cxs - 1, cxs, cxs + 1 (mod ncx) of a row of cells
    starting at cell ``row``, in that order ([a1, b1) empty unless the three wrap around in x)."""
    if cxs == 0:
        return cstart[row + ncx - 1], cstart[row + ncx], cstart[row], cstart[row + 2]
    if cxs == ncx - 1:
        return cstart[row + ncx - 2], cstart[row + ncx], cstart[row], cstart[row + 1]
    return cstart[row + cxs - 1], cstart[row + cxs + 2], 0, 0


@njit(cache=True, inline="always", error_model="numpy")
def _scan(a, b, i_min, xi, yi, di, sj, sx, sy, sd, Lx, Ly, offset, periodic_y, extra, out, cap, count):
    """Append to ``out`` (from ``count``, never at or past ``cap``) the disks j > i_min of slots
    [a, b) with r_ij < d_ij + extra under :func:`general_minimum_image`; return the new count. Each
    candidate is stored unconditionally and the count advanced only on a hit (no data-dependent branch)."""
    for m in range(a, b):
        mu = np.uint64(m)  # unsigned index: no negative-index wraparound code
        j = sj[mu]
        dx, dy = general_minimum_image(xi - sx[mu], yi - sy[mu], Lx, Ly, offset, periodic_y)
        rcut = 0.5 * (di + sd[mu]) + extra
        ok = (j > i_min) & (dx * dx + dy * dy < rcut * rcut)
        if count < cap:
            out[np.uint64(count)] = j
        count += np.int64(ok)
    return count


@njit(cache=True, inline="always", error_model="numpy")
def _scan_gather(a, b, xi, yi, di, sj, pos, diam, Lx, Ly, offset, periodic_y, extra, out, cap, count):
    """:func:`_scan` (all j) reading the candidates' coordinates from ``pos`` and ``diam`` through
    ``sj``: on spatially sorted disks these reads are near-sequential, and no copies are made."""
    for m in range(a, b):
        j = sj[np.uint64(m)]
        ju = np.uint64(j)
        dx, dy = general_minimum_image(xi - pos[ju, 0], yi - pos[ju, 1], Lx, Ly, offset, periodic_y)
        rcut = 0.5 * (di + diam[ju]) + extra
        ok = dx * dx + dy * dy < rcut * rcut
        if count < cap:
            out[np.uint64(count)] = j
        count += np.int64(ok)
    return count


@njit(cache=True, error_model="numpy")
def _brute_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    """The half list by testing all pairs (cells too small for a 3 x 3 stencil); j ascending."""
    n = pos.shape[0]
    cap = nbr.size
    count = 0
    for i in range(n):
        start[i] = min(count, cap)
        for j in range(i + 1, n):
            dx, dy = general_minimum_image(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1],
                                           Lx, Ly, offset, periodic_y)
            rcut = 0.5 * (diam[i] + diam[j]) + extra
            if dx * dx + dy * dy < rcut * rcut:
                if count < cap:
                    nbr[count] = j
                count += 1
    start[n] = min(count, cap)
    return count


@njit(cache=True, inline="always", error_model="numpy")
def _full_row(i, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy, sd,
              out, cap, count):
    """Disk i's row of :func:`build_pairs` appended to ``out`` from ``count``; the new count."""
    xi = pos[i, 0]
    yi = pos[i, 1]
    di = diam[i]
    cx = cellx[i]
    row0 = cell[i] - cx
    nc = ncx * ncy
    for dcy in range(-1, 2):
        row = row0 + dcy * ncx
        cxs = cx
        if row < 0:
            if not periodic_y:
                continue
            row += nc
            cxs = _cell_x_fast(xi + offset, Lx, ncx)
        elif row >= nc:
            if not periodic_y:
                continue
            row -= nc
            cxs = _cell_x_fast(xi - offset, Lx, ncx)
        a0, b0, a1, b1 = _row_ranges(cstart, row, cxs, ncx)
        count = _scan(a0, b0, i, xi, yi, di, sj, sx, sy, sd, Lx, Ly, offset, periodic_y, extra, out, cap, count)
        count = _scan(a1, b1, i, xi, yi, di, sj, sx, sy, sd, Lx, Ly, offset, periodic_y, extra, out, cap, count)
    return count


@njit(cache=True, inline="always", error_model="numpy")
def _half_ranges(i, xi, Lx, offset, periodic_y, ncx, ncy, cell, cellx, cstart, slot):
    """Slot ranges of disk i's half stencil, in the list's order: its own cell past i and the cell to
    its right ([a0, b0), [a1, b1)), then the cells cxs - 1, cxs, cxs + 1 of the row above
    ([a2, b2), [a3, b3)); empty ranges where cells wrap in x or there is no row above."""
    c = cell[i]
    cx = cellx[i]
    row = c - cx
    a0 = slot[i] + 1
    if cx < ncx - 1:
        b0 = cstart[c + 2]
        a1 = 0
        b1 = 0
    else:
        b0 = cstart[c + 1]
        a1 = cstart[row]
        b1 = cstart[row + 1]
    row += ncx
    cxs = cx
    if row >= ncx * ncy:
        if not periodic_y:
            return a0, b0, a1, b1, 0, 0, 0, 0
        row -= ncx * ncy
        cxs = _cell_x_fast(xi - offset, Lx, ncx)
    a2, b2, a3, b3 = _row_ranges(cstart, row, cxs, ncx)
    return a0, b0, a1, b1, a2, b2, a3, b3


@njit(cache=True, inline="always", error_model="numpy")
def _half_row(i, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy, sd, slot,
              out, cap, count):
    """Disk i's row of :func:`build_pairs_half` appended to ``out`` from ``count``; the new count."""
    xi = pos[i, 0]
    yi = pos[i, 1]
    di = diam[i]
    a0, b0, a1, b1, a2, b2, a3, b3 = _half_ranges(i, xi, Lx, offset, periodic_y, ncx, ncy, cell, cellx, cstart, slot)
    count = _scan_gather(a0, b0, xi, yi, di, sj, pos, diam, Lx, Ly, offset, periodic_y, extra, out, cap, count)
    count = _scan_gather(a1, b1, xi, yi, di, sj, pos, diam, Lx, Ly, offset, periodic_y, extra, out, cap, count)
    count = _scan_gather(a2, b2, xi, yi, di, sj, pos, diam, Lx, Ly, offset, periodic_y, extra, out, cap, count)
    count = _scan_gather(a3, b3, xi, yi, di, sj, pos, diam, Lx, Ly, offset, periodic_y, extra, out, cap, count)
    return count


@njit(cache=True, inline="always", error_model="numpy")
def _full_rows(lo, hi, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy, sd,
               out, cap, count, rows, as_start):
    """Rows of disks lo..hi-1 of :func:`build_pairs` appended to ``out`` from ``count``; per disk
    ``rows[i]`` = where its row starts (clamped to ``cap``) if ``as_start``, else its length."""
    for i in range(lo, hi):
        c0 = count
        if as_start:
            rows[i] = min(count, cap)
        count = _full_row(i, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy,
                          sd, out, cap, count)
        if not as_start:
            rows[i] = count - c0
    return count


@njit(cache=True, inline="always", error_model="numpy")
def _half_rows(lo, hi, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy, sd,
               slot, out, cap, count, rows, as_start):
    """Rows of disks lo..hi-1 of :func:`build_pairs_half`, as :func:`_full_rows`."""
    for i in range(lo, hi):
        c0 = count
        if as_start:
            rows[i] = min(count, cap)
        count = _half_row(i, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj, sx, sy,
                          sd, slot, out, cap, count)
        if not as_start:
            rows[i] = count - c0
    return count


@njit(cache=True, error_model="numpy")
def build_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    """Fill the half pair list for r < d_ij + extra; return the number of pairs found.

    If that number exceeds ``nbr.size`` nothing past the end is written and the caller
    must grow ``nbr`` and build again (the list is then incomplete, never silently used).
    Entries past ``start[n]`` are unspecified.

    Order: pairs are grouped by i; for each i the candidates come from the 3 x 3 cells around
    it (rows below to above, cells left to right), in decreasing j within a cell. The
    disks are counting-sorted by cell (coordinates copied, so a candidate loop reads
    contiguous memory) and each candidate is tested without a data-dependent branch.
    """
    n = pos.shape[0]
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, periodic_y, extra)
    if ncx < 3 or (periodic_y and ncy < 3):
        return _brute_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)
    cap = nbr.size
    # np.bool_ / np.int64: non-literal arguments, so that each kernel compiles once for all callers
    yes = np.bool_(True)
    cell, cellx, cstart, sj, sx, sy, sd, _slot = _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, yes, yes)
    count = _full_rows(np.int64(0), n, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj,
                       sx, sy, sd, nbr, cap, np.int64(0), start, yes)
    start[n] = min(count, cap)
    return count


@njit(cache=True)
def pair_owners(start, n, owner):
    """owner[k] = i for every listed pair k of disk i (the CSR row of each entry)."""
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            owner[k] = i


@njit(cache=True, error_model="numpy")
def build_pairs_half(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    """The half pair list of :func:`build_pairs` (the same pairs, each once), built from half the
    stencil: for disk i its own cell (j > i), the cell to its right and the three cells of the row
    above (shifted by the Lees-Edwards offset across y = Ly/2); each pair of neighbouring cells is
    then visited from one side only, so about 13.5 candidates per disk are tested instead of 27.

    Used by the spatially sorted loops (run.sort), whose disks are stored in the row order of the
    same cells: the listed j then need not exceed i, and the order of the pairs (hence the rounding
    of the force sums) differs from build_pairs', which the unsorted loops keep bit for bit.
    Order within a row: own cell (j increasing), right cell, row above left to right, j increasing
    within a cell. Returns the number of pairs; past ``nbr.size`` nothing is written (as build_pairs).
    The candidates' coordinates are read from ``pos`` through the cell order (near-sequential on
    sorted disks), not copied.
    """
    n = pos.shape[0]
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, periodic_y, extra)
    if ncx < 3 or (periodic_y and ncy < 3):
        return _brute_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)
    cap = nbr.size
    no = np.bool_(False)
    cell, cellx, cstart, sj, sx, sy, sd, slot = _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, no, no)
    count = _half_rows(np.int64(0), n, pos, diam, Lx, Ly, offset, periodic_y, extra, ncx, ncy, cell, cellx, cstart, sj,
                       sx, sy, sd, slot, nbr, cap, np.int64(0), start, np.bool_(True))
    start[n] = min(count, cap)
    return count
