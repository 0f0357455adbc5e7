"""Neighbour-list build: ns per disk of the builders of rheosim.geometry.neighbours against the
implementation they replaced (2026-12-18, kept below as ``old_build_pairs`` /
``old_build_pairs_half``), serial and threaded.

    python benchmarks/bench_build.py [--n 10000 100000 1000000] [--rounds 15] [--states DIR]

Scenes: the packings of bench_scaling.py (phi = 0.8, diameters uniform in [0.5, 1.5] d; N >= 200 000
a 62 500-disk packing tiled), ``extra`` = reach + skin = 0.3 d, a Lees-Edwards offset of 0.37 Lx;
"sorted": the disks in the order run.sort = "cell" gives them (rheosim.geometry.spatial_sort.spatial_order at
the list's width d_max + extra), "unsorted": the packing's order. ``nbr`` is sized as Simulation sizes
it, and reused between builds (as in the loop). Per N and order, every builder runs once per round,
all interleaved (old, new, threaded at 1 and 2 threads, for both stencils), so that they see the same
load; one JSON line per builder: median ns per disk, the median over rounds of its time over the old
builder's of the same stencil, pairs and candidates per disk, the one-minute load. Every builder's
output is checked equal to the old one's (start, nbr[:start[n]], count) before timing.
``--states DIR`` keeps the packings there as .npz (packing 10^5 disks takes about a minute).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "2")

import numba
import numpy as np
from numba import njit
from rheosim.geometry import neighbours as nb
from rheosim.geometry import neighbours_par as nbp
from rheosim.geometry.neighbours import _cell_grid, _cell_x, general_minimum_image
from rheosim.geometry.spatial_sort import spatial_order

EXTRA = 0.3
OFFSET = 0.37  # Lees-Edwards offset [Lx]


# ---- the builders as they were before 2026-12-18 (the reference of the comparison) ----

@njit(cache=True)
def _old_bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, descending):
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
def old_build_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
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
    cell, cstart, sj, sx, sy, sd = _old_bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, True)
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


@njit(cache=True, error_model="numpy")
def old_build_pairs_half(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr):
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
        return old_build_pairs(pos, diam, Lx, Ly, offset, periodic_y, extra, start, nbr)
    cap = nbr.size
    cell, cstart, sj, sx, sy, sd = _old_bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, False)  # increasing index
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


# ---- the benchmark ----

def _state(n: int, states: Path | None):
    """(pos, diam, Lx, Ly) of bench_scaling's packing of n disks at phi = 0.8."""
    f = states / f"packing_{n}.npz" if states else None
    if f is not None and f.exists():
        z = np.load(f)
        return z["pos"], z["diam"], float(z["Lx"]), float(z["Ly"])
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_scaling import packing

    st, _ = packing(n, 0.8)
    if f is not None:
        states.mkdir(parents=True, exist_ok=True)
        np.savez(f, pos=st.positions, diam=st.diameters, Lx=st.Lx, Ly=st.Ly)
    return st.positions, st.diameters, st.Lx, st.Ly


def _candidates(pos, diam, Lx, Ly, half):
    """Candidates tested per disk by the stencil (pairs of disks in neighbouring cells)."""
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, True, EXTRA)
    counts = np.bincount(nb._bin_cells(pos, diam, Lx, ncx, ncy, ymin, height, False, False)[0], minlength=ncx * ncy)
    grid = counts.reshape(ncy, ncx).astype(float)
    around = sum(np.roll(np.roll(grid, a, 0), b, 1) for a in (-1, 0, 1) for b in (-1, 0, 1))
    tot = float((grid * around).sum() - grid.sum())  # ordered pairs in neighbouring cells (LE shift aside)
    return round(tot / 2 / pos.shape[0] if half else tot / pos.shape[0], 2)


def run_case(n: int, order: str, pos, diam, Lx, Ly, rounds: int, threads: list[int]) -> list[dict]:
    off = OFFSET * Lx
    density = n / (Lx * Ly)
    start = np.zeros(n + 1, dtype=np.int64)
    nbr = np.zeros(int(n * density * math.pi * (diam.max() + EXTRA) ** 2) + 64, dtype=np.int64)
    cases = []  # (stencil, label, function, threads)
    for stencil, old, new, par in (("half", old_build_pairs_half, nb.build_pairs_half, nbp.build_pairs_half_par),
                                   ("full", old_build_pairs, nb.build_pairs, nbp.build_pairs_par)):
        cases += [(stencil, "old", old, 1), (stencil, "new", new, 1)] + [(stencil, "par", par, t) for t in threads]
    want = {}
    for stencil, label, f, t in cases:  # compile, and check the output against the old builder's
        numba.set_num_threads(t)
        count = f(pos, diam, Lx, Ly, off, True, EXTRA, start, nbr)
        got = (count, start.copy(), nbr[:start[n]].copy())
        if label == "old":
            want[stencil] = got
        ok = got[0] == want[stencil][0] and np.array_equal(got[1], want[stencil][1]) \
            and np.array_equal(got[2], want[stencil][2])
        if not ok:
            raise SystemExit(f"{stencil} {label} ({t} threads) differs from the old builder at N = {n} {order}")
    times = [[] for _ in cases]
    for _ in range(rounds):
        for k, (stencil, label, f, t) in enumerate(cases):
            numba.set_num_threads(t)
            t0 = time.perf_counter()
            f(pos, diam, Lx, Ly, off, True, EXTRA, start, nbr)
            times[k].append(time.perf_counter() - t0)
    rows = []
    for k, (stencil, label, f, t) in enumerate(cases):
        ref = next(i for i, c in enumerate(cases) if c[0] == stencil and c[1] == "old")
        rows.append({"bench": "build", "N": n, "order": order, "stencil": stencil, "builder": label, "threads": t,
                     "ns_per_disk": round(float(np.median(times[k])) / n * 1e9, 1),
                     "ratio_to_old": round(float(np.median(np.array(times[k]) / np.array(times[ref]))), 3),
                     "pairs_per_disk": round(want[stencil][0] / n, 3),
                     "candidates_per_disk": _candidates(pos, diam, Lx, Ly, stencil == "half"),
                     "rounds": rounds, "loadavg_1min": round(os.getloadavg()[0], 2)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="threads of the threaded builders")
    ap.add_argument("--states", type=Path, default=None, help="folder to keep the packings in (.npz)")
    args = ap.parse_args(argv)
    if max(args.threads) > numba.config.NUMBA_NUM_THREADS:
        print(f"--threads {max(args.threads)} needs NUMBA_NUM_THREADS >= {max(args.threads)}", file=sys.stderr)
        return 2
    for n in args.n:
        pos, diam, Lx, Ly = _state(n, args.states)
        perm = spatial_order(pos, n, Lx, Ly, True, float(diam.max()) + EXTRA, False)
        for order, p, d in (("sorted", pos[perm].copy(), diam[perm].copy()), ("unsorted", pos, diam)):
            for row in run_case(n, order, p, d, Lx, Ly, args.rounds, args.threads):
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
