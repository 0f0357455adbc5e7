"""FIRE relaxation of the soft overlap energy E = sum_pairs (d_ij - r_ij)^2 / 2 (unit stiffness
and mass) with a cell list, for building packings (periodic in x, periodic in y or between wall
planes). Units: lengths in d."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# FIRE 2.0 constants (Guenole et al., Comput. Mater. Sci. 175, 109584 (2020)), unit mass and stiffness.
_DT0 = 0.1
_DT_MAX = 1.0
_DT_MIN = 0.002
_N_DELAY = 20
_F_INC = 1.1
_F_DEC = 0.5
_ALPHA0 = 0.25
_F_ALPHA = 0.99
# Steps allowed per relaxation stage (about 70 s at n = 10^4; unjammed stages needed at most
# ~2 x 10^4 in our runs), and the force level, relative to the largest overlap, below which a
# state with overlaps left is a jammed minimum.
MAX_STEPS = 50_000
_JAM_FORCE = 1e-6
# Wall rows: largest edge-to-edge gap between neighbouring wall disks, as a fraction of dmin.


@njit(cache=True)
def _build_cells(pos, n_all, Lx, ylo, height, cell, periodic_y, cell_of, start, order):
    """Counting-sort the disks into a grid of cells at least ``cell`` wide; return (ncx, ncy).

    A periodic direction with fewer than 3 cells gets a single cell (its neighbour offsets
    would otherwise repeat cells). ``start`` must hold at least ncx*ncy + 1 entries.
    """
    ncx = int(Lx // cell)
    if ncx < 3:
        ncx = 1
    ncy = int(height // cell)
    if ncy < 1 or (periodic_y and ncy < 3):
        ncy = 1
    nc = ncx * ncy
    for c in range(nc + 1):
        start[c] = 0
    for i in range(n_all):
        cx = int(math.floor((pos[i, 0] / Lx + 0.5) * ncx))
        cx = min(max(cx, 0), ncx - 1)
        cy = int(math.floor((pos[i, 1] - ylo) / height * ncy))
        cy = min(max(cy, 0), ncy - 1)
        c = cx + ncx * cy
        cell_of[i] = c
        start[c + 1] += 1
    for c in range(nc):
        start[c + 1] += start[c]
    fill = start[:nc].copy()
    for i in range(n_all):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return ncx, ncy


@njit(cache=True)
def _pair(i, j, pos, diam, n_mob, Lx, Ly, periodic_y, f, worst):
    """Add the harmonic overlap force of pair (i, j) to f; return the updated largest overlap."""
    if i >= n_mob and j >= n_mob:  # wall disks are glued to each other
        return worst
    dx = pos[i, 0] - pos[j, 0]
    dx -= Lx * math.floor(dx / Lx + 0.5)
    dy = pos[i, 1] - pos[j, 1]
    if periodic_y:
        dy -= Ly * math.floor(dy / Ly + 0.5)
    dij = 0.5 * (diam[i] + diam[j])
    r2 = dx * dx + dy * dy
    if r2 >= dij * dij:
        return worst
    r = math.sqrt(r2)
    ov = dij - r
    if r > 0.0:
        fx = ov * dx / r
        fy = ov * dy / r
    else:  # coincident centres: push apart along x, deterministically
        fx = ov
        fy = 0.0
    f[i, 0] += fx
    f[i, 1] += fy
    f[j, 0] -= fx
    f[j, 1] -= fy
    return max(worst, ov / dij)


@njit(cache=True)
def _forces(pos, diam, n_mob, Lx, Ly, periodic_y, plane, ncx, ncy, start, order, f):
    """Harmonic overlap forces (f, all disks); return the largest relative overlap.

    Each pair is visited once (a cell, then its 4 forward neighbours). Pairs with at least one
    mobile disk interact; forces on wall disks (indices >= n_mob) are computed and ignored.
    Minimum image in x, and in y when periodic. With walls, mobile centres beyond |y| = plane
    also feel a harmonic restoring force (a safeguard that the final state never engages).
    """
    f[:, :] = 0.0
    worst = 0.0
    for cy in range(ncy):
        for cx in range(ncx):
            c = cx + ncx * cy
            a0 = start[c]
            a1 = start[c + 1]
            for a in range(a0, a1):
                i = order[a]
                for b in range(a + 1, a1):
                    worst = _pair(i, order[b], pos, diam, n_mob, Lx, Ly, periodic_y, f, worst)
            for k in range(4):
                ox = (1, -1, 0, 1)[k]
                oy = (0, 1, 1, 1)[k]
                if ox != 0 and ncx == 1:
                    continue
                ny = cy + oy
                if ny >= ncy:
                    if not periodic_y or ncy == 1:
                        continue
                    ny -= ncy
                c2 = (cx + ox) % ncx + ncx * ny
                for a in range(a0, a1):
                    i = order[a]
                    for b in range(start[c2], start[c2 + 1]):
                        worst = _pair(i, order[b], pos, diam, n_mob, Lx, Ly, periodic_y, f, worst)
    if not periodic_y:
        for i in range(n_mob):
            yi = pos[i, 1]
            if yi > plane:
                f[i, 1] -= yi - plane
            elif yi < -plane:
                f[i, 1] -= yi + plane
    return worst


@njit(cache=True)
def _wrap(pos, n_mob, Lx, Ly, periodic_y):
    """Wrap mobile centres into [-Lx/2, Lx/2) (and [-Ly/2, Ly/2) when periodic in y)."""
    for i in range(n_mob):
        x = pos[i, 0]
        if x < -0.5 * Lx or x >= 0.5 * Lx:
            x -= Lx * math.floor(x / Lx + 0.5)
            if x >= 0.5 * Lx:
                x -= Lx
            pos[i, 0] = x
        if periodic_y:
            y = pos[i, 1]
            if y < -0.5 * Ly or y >= 0.5 * Ly:
                y -= Ly * math.floor(y / Ly + 0.5)
                if y >= 0.5 * Ly:
                    y -= Ly
                pos[i, 1] = y


@njit(cache=True)
def relax(pos, diam, n_mob, Lx, Ly, periodic_y, ylo, height, plane, tol, max_steps):
    """FIRE 2.0 minimisation of the harmonic overlap energy, moving mobile disks only.

    Stops once the largest relative overlap is below ``tol``. Returns (steps, largest relative
    overlap, jammed): jammed means the forces vanished while overlaps remained (a jammed
    minimum), or max_steps ran out.
    """
    n_all = pos.shape[0]
    cell = 0.0
    for i in range(n_all):
        cell = max(cell, diam[i])
    cell_of = np.empty(n_all, np.int64)
    order = np.empty(n_all, np.int64)
    ncx_max = max(1, int(Lx // cell))
    ncy_max = max(1, int(height // cell))
    start = np.empty(ncx_max * ncy_max + 1, np.int64)
    f = np.zeros((n_all, 2))
    v = np.zeros((n_mob, 2))

    ncx, ncy = _build_cells(pos, n_all, Lx, ylo, height, cell, periodic_y, cell_of, start, order)
    worst = _forces(pos, diam, n_mob, Lx, Ly, periodic_y, plane, ncx, ncy, start, order, f)
    dt = _DT0
    alpha = _ALPHA0
    n_pos = 0
    step = 0
    while worst >= tol:
        if step >= max_steps:
            return step, worst, True
        p = 0.0
        fnorm2 = 0.0
        fmax2 = 0.0
        for i in range(n_mob):
            p += f[i, 0] * v[i, 0] + f[i, 1] * v[i, 1]
            fi2 = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1]
            fnorm2 += fi2
            fmax2 = max(fmax2, fi2)
        # a minimum with overlaps left: the disks are jammed at this size
        if fmax2 < (_JAM_FORCE * worst) ** 2:
            return step, worst, True
        if p > 0.0:
            n_pos += 1
            if n_pos > _N_DELAY:
                dt = min(dt * _F_INC, _DT_MAX)
                alpha *= _F_ALPHA
        else:
            n_pos = 0
            if step >= _N_DELAY:
                dt = max(dt * _F_DEC, _DT_MIN)
                alpha = _ALPHA0
            for i in range(n_mob):
                pos[i, 0] -= 0.5 * dt * v[i, 0]
                pos[i, 1] -= 0.5 * dt * v[i, 1]
                v[i, 0] = 0.0
                v[i, 1] = 0.0
        # semi-implicit Euler with FIRE mixing
        for i in range(n_mob):
            v[i, 0] += dt * f[i, 0]
            v[i, 1] += dt * f[i, 1]
        vnorm2 = 0.0
        for i in range(n_mob):
            vnorm2 += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
        if fnorm2 > 0.0:
            scale = alpha * math.sqrt(vnorm2 / fnorm2)
            for i in range(n_mob):
                v[i, 0] = (1.0 - alpha) * v[i, 0] + scale * f[i, 0]
                v[i, 1] = (1.0 - alpha) * v[i, 1] + scale * f[i, 1]
        for i in range(n_mob):
            pos[i, 0] += dt * v[i, 0]
            pos[i, 1] += dt * v[i, 1]
        _wrap(pos, n_mob, Lx, Ly, periodic_y)
        ncx, ncy = _build_cells(pos, n_all, Lx, ylo, height, cell, periodic_y, cell_of, start, order)
        worst = _forces(pos, diam, n_mob, Lx, Ly, periodic_y, plane, ncx, ncy, start, order, f)
        step += 1
    return step, worst, False


# ----------------------------------------------------------------------------- protocol
