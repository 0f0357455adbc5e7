"""Half Verlet pair list built from a cell list, correct under Lees-Edwards shifts and walls.

The list holds each pair i < j once (CSR: ``start[i]:start[i+1]`` index ``nbr``) when
r_ij < d_ij + reach + skin (:func:`build_pairs_half`, for spatially sorted disks: each pair once,
under either of its disks). It stays valid while no unlisted pair can come within range:
with delta_i the displacement of disk i relative to the affine motion of its position at
build time and g the shear strain since build, any pair separation is F(g) R + delta_i - delta_j,
so the list is rebuilt once 2 max|delta| + r_list (1 - sigma_min(g)) reaches the skin
(sigma_min: smallest singular value of the shear deformation F(g)). Cost is linear in N.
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


@njit(cache=True)
def general_minimum_image(dx, dy, Lx, Ly, offset, periodic_y):
    """Minimum image of r_i - r_j for a cell periodic in x and (optionally) sheared-periodic in y."""
    if periodic_y:
        if dy > 0.5 * Ly:
            dy -= Ly
            dx -= offset
        elif dy < -0.5 * Ly:
            dy += Ly
            dx += offset
    dx -= Lx * math.floor(dx / Lx + 0.5)
    return dx, dy


@njit(cache=True)
def _cell_x(x, Lx, ncx):
    c = int(math.floor((x / Lx + 0.5) * ncx)) % ncx
    return c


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
def _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, descending):
    """Counting sort of the disks into cells: (cell of each disk, cell offsets, and per slot the
    disk's index, x, y and diameter), the indices decreasing within a cell if ``descending``."""
    n = pos.shape[0]
    nc = ncx * ncy
    cstart = np.zeros(nc + 1, dtype=np.int64)
    cell = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx = _cell_x(pos[i, 0], Lx, ncx)
        cy = int((pos[i, 1] - ymin) / height * ncy)
        cy = min(max(cy, 0), ncy - 1)
        c = cy * ncx + cx
        cell[i] = c
        cstart[c + 1] += 1
    for c in range(nc):
        cstart[c + 1] += cstart[c]
    fill = cstart[:nc].copy()
    sj = np.empty(n, dtype=np.int64)
    sx = np.empty(n)
    sy = np.empty(n)
    sd = np.empty(n)
    first, stop, step = (n - 1, -1, -1) if descending else (0, n, 1)
    for i in range(first, stop, step):
        c = cell[i]
        m = fill[c]
        fill[c] = m + 1
        sj[m] = i
        sx[m] = pos[i, 0]
        sy[m] = pos[i, 1]
        sd[m] = diam[i]
    return cell, cstart, sj, sx, sy, sd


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
    cap = nbr.size
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, periodic_y, extra)
    count = 0
    if ncx < 3 or (periodic_y and ncy < 3):
        # small cell: brute force over all pairs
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
    # counting sort into cells, decreasing index within a cell
    cell, cstart, sj, sx, sy, sd = _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, True)
    hLx = 0.5 * Lx
    hLy = 0.5 * Ly
    for i in range(n):
        start[i] = min(count, cap)
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        cy = cell[i] // ncx
        for dcy in range(-1, 2):
            cy2 = cy + dcy
            xs = xi
            if cy2 < 0:
                if not periodic_y:
                    continue
                cy2 += ncy
                xs = xi + offset
            elif cy2 >= ncy:
                if not periodic_y:
                    continue
                cy2 -= ncy
                xs = xi - offset
            cxs = _cell_x(xs, Lx, ncx)
            row = cy2 * ncx
            # cells cxs - 1, cxs, cxs + 1 (mod ncx), in that order: one or two contiguous ranges
            for part in range(2):
                if cxs == 0:
                    if part == 0:
                        a = cstart[row + ncx - 1]
                        b = cstart[row + ncx]
                    else:
                        a = cstart[row]
                        b = cstart[row + 2]
                elif cxs == ncx - 1:
                    if part == 0:
                        a = cstart[row + ncx - 2]
                        b = cstart[row + ncx]
                    else:
                        a = cstart[row]
                        b = cstart[row + 1]
                else:
                    if part == 1:
                        break
                    a = cstart[row + cxs - 1]
                    b = cstart[row + cxs + 2]
                for m in range(a, b):
                    mu = np.uint64(m)  # unsigned index: no negative-index wraparound code
                    j = sj[mu]
                    # general_minimum_image, same arithmetic; the x shift is skipped when
                    # |dx| <= Lx/2, where it could only move a pair that is > 1.5 rc apart
                    dx = xi - sx[mu]
                    dy = yi - sy[mu]
                    if periodic_y:
                        if dy > hLy:
                            dy -= Ly
                            dx -= offset
                        elif dy < -hLy:
                            dy += Ly
                            dx += offset
                    if dx > hLx or dx < -hLx:
                        dx -= Lx * math.floor(dx / Lx + 0.5)
                    rcut = 0.5 * (di + sd[mu]) + extra
                    ok = (j > i) & (dx * dx + dy * dy < rcut * rcut)
                    # store unconditionally, advance only on a hit (branch-free compaction)
                    if count < cap:
                        nbr[np.uint64(count)] = j
                    count += np.int64(ok)
    start[n] = min(count, cap)
    return count


@njit(cache=True)
def pair_owners(start, n, owner):
    """owner[k] = i for every listed pair k of disk i (the CSR row of each entry)."""
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            owner[k] = i


@njit(cache=True)
def pair_transpose(start, nbr, n, npairs, tstart, tlist):
    """tlist[tstart[j]:tstart[j + 1]]: the listed pairs k whose partner is j, in ascending k
    (the parallel loop gathers each disk's forces through it)."""
    for j in range(n + 1):
        tstart[j] = 0
    for k in range(npairs):
        tstart[nbr[k] + 1] += 1
    for j in range(n):
        tstart[j + 1] += tstart[j]
    fill = tstart[:n].copy()
    for k in range(npairs):
        j = nbr[k]
        tlist[fill[j]] = k
        fill[j] += 1


@njit(cache=True, error_model="numpy")
def build_pairs_half(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
    """The half pair list of :func:`build_pairs` (the same pairs, each once), built from half the
    stencil: for disk i its own cell (j > i), the cell to its right and the three cells of the row
    above (shifted by the Lees-Edwards offset across y = Ly/2); each pair of neighbouring cells is
    then visited from one side only, so about 15 candidates per disk are tested instead of 27.

    Used by the spatially sorted loops (run.sort), whose disks are stored in the row order of the
    same cells: the listed j then need not exceed i, and the order of the pairs (hence the rounding
    of the force sums) differs from build_pairs', which the unsorted loops keep bit for bit.
    Returns the number of pairs; past ``nbr.size`` nothing is written (as build_pairs).
    """
    n = pos.shape[0]
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, periodic_y, extra)
    if ncx < 3 or (periodic_y and ncy < 3):
        return build_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)
    cap = nbr.size
    cell, cstart, sj, sx, sy, sd = _bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, False)  # increasing index
    hLx = 0.5 * Lx
    hLy = 0.5 * Ly
    count = 0
    for i in range(n):
        start[i] = min(count, cap)
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        c = cell[i]
        cy = c // ncx
        cx = c - cy * ncx
        # ranges of the stencil's cells: own cell past i, the right-hand cell, the row above (3 cells)
        for part in range(5):
            if part == 0:
                a = cstart[c]
                b = cstart[c + 1]
            elif part == 1:
                c2 = cy * ncx + (cx + 1) % ncx
                a = cstart[c2]
                b = cstart[c2 + 1]
            else:
                cy2 = cy + 1
                xs = xi
                if cy2 >= ncy:
                    if not periodic_y:
                        break
                    cy2 -= ncy
                    xs = xi - offset
                c2 = cy2 * ncx + (_cell_x(xs, Lx, ncx) + part - 3) % ncx
                a = cstart[c2]
                b = cstart[c2 + 1]
            for m in range(a, b):
                mu = np.uint64(m)
                j = sj[mu]
                dx = xi - sx[mu]
                dy = yi - sy[mu]
                if periodic_y:
                    if dy > hLy:
                        dy -= Ly
                        dx -= offset
                    elif dy < -hLy:
                        dy += Ly
                        dx += offset
                if dx > hLx or dx < -hLx:
                    dx -= Lx * math.floor(dx / Lx + 0.5)
                rcut = 0.5 * (di + sd[mu]) + extra
                ok = ((part != 0) | (j > i)) & (dx * dx + dy * dy < rcut * rcut)
                if count < cap:
                    nbr[np.uint64(count)] = j
                count += np.int64(ok)
    start[n] = min(count, cap)
    return count
