"""NVT Monte Carlo of additive hard disks in a periodic square box, with the pressure from virtual
compressions (Eppenga and Frenkel, Mol. Phys. 52, 1303 (1984)): an exact method, independent of
any dynamics, against which the hard-disk integrator's equation of state is checked where the
SHY equation is only an approximation (phi >= 0.7).

Compressing the box by the area fraction xi scales every distance by (1 - xi)^1/2, and the
configuration survives unless some pair has r_ij/d_ij < (1 - xi)^-1/2. With Z(A) the
configurational integral, ln Z(A) - ln Z(A - xi A) = -N ln(1 - xi) - ln(1 - p(xi)), p(xi) the
probability that some pair overlaps after the compression; as xi -> 0, p(xi) is the mean number
of such pairs c(xi) (two at once are O(xi^2)), so

    Z = beta P / rho = 1 + lim_{xi -> 0} <c(xi)> / (N xi),

evaluated at several xi from each sampled configuration's pair counts (every pair contributes,
unlike the indicator of any overlap) and extrapolated linearly to xi -> 0.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _cell(x, L, nc):
    c = int((x / L + 0.5) * nc)
    return min(max(c, 0), nc - 1)


@njit(cache=True)
def _build_cells(pos, L, nc, cap):
    """Each disk's cell (cx, cy) and each cell's members (fixed capacity ``cap``)."""
    n = pos.shape[0]
    members = np.full((nc * nc, cap), -1, dtype=np.int64)
    count = np.zeros(nc * nc, dtype=np.int64)
    cell_of = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = _cell(pos[i, 0], L, nc) * nc + _cell(pos[i, 1], L, nc)
        members[c, count[c]] = i
        count[c] += 1
        cell_of[i] = c
    return members, count, cell_of


@njit(cache=True)
def _overlaps_any(k, x, y, pos, diam, L, nc, members, count):
    """Whether disk k placed at (x, y) overlaps another disk (the 3 x 3 cells around it)."""
    dk = diam[k]
    cx, cy = _cell(x, L, nc), _cell(y, L, nc)
    for ax in range(cx - 1, cx + 2):
        for ay in range(cy - 1, cy + 2):
            c = (ax % nc) * nc + (ay % nc)
            for m in range(count[c]):
                j = members[c, m]
                if j == k:
                    continue
                dx = x - pos[j, 0]
                dy = y - pos[j, 1]
                dx -= L * np.rint(dx / L)
                dy -= L * np.rint(dy / L)
                s = 0.5 * (dk + diam[j])
                if dx * dx + dy * dy < s * s:
                    return True
    return False


@njit(cache=True)
def mc_sweeps(pos, diam, L, sweeps, step, seed):
    """``sweeps`` sweeps of N single-disk trial moves, uniform in a square of side 2 ``step`` [d];
    a move is accepted when it makes no overlap (cells of side >= the largest diameter, at least
    3 a side). Returns the accepted fraction; ``pos`` is updated in place (in [-L/2, L/2))."""
    np.random.seed(seed)
    n = pos.shape[0]
    nc = max(3, int(L / diam.max()))
    cap = 64
    members, count, cell_of = _build_cells(pos, L, nc, cap)
    acc = 0
    for _ in range(sweeps):
        for _ in range(n):
            k = np.random.randint(n)
            x = pos[k, 0] + step * (2.0 * np.random.random() - 1.0)
            y = pos[k, 1] + step * (2.0 * np.random.random() - 1.0)
            x -= L * np.floor(x / L + 0.5)
            y -= L * np.floor(y / L + 0.5)
            if not _overlaps_any(k, x, y, pos, diam, L, nc, members, count):
                pos[k, 0] = x
                pos[k, 1] = y
                acc += 1
                c = _cell(x, L, nc) * nc + _cell(y, L, nc)
                old = cell_of[k]
                if c != old:
                    for m in range(count[old]):  # out of the old cell (the last member takes its place)
                        if members[old, m] == k:
                            members[old, m] = members[old, count[old] - 1]
                            count[old] -= 1
                            break
                    members[c, count[c]] = k
                    count[c] += 1
                    cell_of[k] = c
    return acc / (sweeps * n)


@njit(cache=True, inline="always")
def _contact_ratio(pos, diam, L, i, j):
    """r_ij/d_ij of disks i and j (minimum image in the L x L box)."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    dx -= L * np.rint(dx / L)
    dy -= L * np.rint(dy / L)
    return math.sqrt(dx * dx + dy * dy) / (0.5 * (diam[i] + diam[j]))


@njit(cache=True)
def smallest_ratio(pos, diam, L):
    """The smallest r_ij/d_ij over all pairs (minimum image)."""
    n = pos.shape[0]
    best = np.inf
    for i in range(n):
        for j in range(i + 1, n):
            q = _contact_ratio(pos, diam, L, i, j)
            if q < best:
                best = q
    return best


@njit(cache=True)
def pair_counts(pos, diam, L, limits, out):
    """out[m] = the number of pairs with r_ij/d_ij < limits[m] (cells; limits[m] d_max below a cell)."""
    n = pos.shape[0]
    top = limits.max()
    nc = max(3, int(L / (top * diam.max())))
    members, count, cell_of = _build_cells(pos, L, nc, 64)
    for m in range(limits.size):
        out[m] = 0.0
    for i in range(n):
        cx, cy = cell_of[i] // nc, cell_of[i] % nc
        for ax in range(cx - 1, cx + 2):
            for ay in range(cy - 1, cy + 2):
                c = (ax % nc) * nc + (ay % nc)
                for mm in range(count[c]):
                    j = members[c, mm]
                    if j <= i:
                        continue
                    q = _contact_ratio(pos, diam, L, i, j)
                    if q < top:
                        for m in range(limits.size):
                            if q < limits[m]:
                                out[m] += 1.0


XIS = (2e-4, 4e-4, 6e-4, 8e-4, 1e-3)


def sample_counts(pos, diam, L: float, samples: int, sweeps_between: int, step: float, seed: int, xis=XIS):
    """(pair counts per sample and xi, shape (samples, len(xis)); acceptance; the last configuration)
    after each ``sweeps_between`` sweeps."""
    pos = np.array(pos, dtype=float)
    diam = np.asarray(diam, dtype=float)
    if smallest_ratio(pos, diam, L) < 1.0 - 1e-9:
        raise ValueError("the start configuration has an overlap beyond 1e-9 d_ij")
    limits = (1.0 - np.asarray(xis, dtype=float)) ** -0.5
    out = np.empty((samples, limits.size))
    acc = 0.0
    for s in range(samples):
        acc += mc_sweeps(pos, diam, L, sweeps_between, step, seed + s)
        pair_counts(pos, diam, L, limits, out[s])
    return out, acc / samples, pos


def _z_line(counts, n: int, xis) -> float:
    """The intercept at xi = 0 of the straight line through Z(xi) = 1 + <c(xi)>/(N xi)."""
    zs = 1.0 + counts.mean(axis=0) / (n * np.asarray(xis))
    return float(np.polyfit(np.asarray(xis), zs, 1)[1])


def virtual_pressure(counts, n: int, xis=XIS, blocks: int = 20) -> dict:
    """Z = beta P/rho from the pair counts of the samples (:func:`sample_counts`): Z(xi) = 1 +
    <c(xi)>/(N xi) at each xi, a straight line in xi extrapolated to xi -> 0. Its error is the
    jackknife over ``blocks`` consecutive blocks of the samples (which carries the correlation
    between samples and the one between the nested thresholds)."""
    counts = np.asarray(counts, dtype=float)
    z = _z_line(counts, n, xis)
    parts = np.array_split(counts, blocks)
    leave = np.array([_z_line(np.concatenate(parts[:b] + parts[b + 1:]), n, xis) for b in range(blocks)])
    err = math.sqrt((blocks - 1) / blocks * float(np.sum((leave - leave.mean()) ** 2)))
    zs = 1.0 + counts.mean(axis=0) / (n * np.asarray(xis))
    return {"Z": z, "Z_err": err, "xis": list(map(float, xis)), "Z_at_xi": list(map(float, zs))}


__all__ = ["mc_sweeps", "pair_counts", "sample_counts", "smallest_ratio", "virtual_pressure"]
