"""Cost per step against N and against phi: is the framework's cost linear in N?

    python benchmarks/bench_scaling.py [--quick] [--n 250 1000 4000 16000 64000 100000]
                                       [--phi 0.5 0.6 0.7 0.8 0.84]
    python benchmarks/bench_scaling.py --sort [--n 1000 10000 100000 1000000] [--seconds 3]

``--sort``: the spatial-sorting scan (run.sort): for each N, Brownian and athermal (the same
scene without noise), unsorted (run.sort = "none") and sorted ("cell", "hilbert"), from one
packing per N (N >= 200 000: a 62 500-disk packing tiled k x k, packing such sizes directly takes
too long; a tiled state is a valid periodic packing of the larger cell). The N = 1000 reference is
measured again at the end, so that the ratios compare runs made in the same conditions.

Scene: Lees-Edwards shear at Pe = 0.1 (kT = 1), harmonic contacts k_n = 1e4, Euler-Maruyama at
the default dt, Brownian noise, the stress sampled every 100 steps (the scene of
bench_core.py). One JSON line per case: ns per particle-step and steps/s (the median of 3
timed segments after a warm-up), neighbour-list builds per 1000 steps, listed pairs per disk,
and the seconds the packing took (not part of the step cost). The N scan is at phi = 0.8,
the phi scan at N = 1000. Single-threaded (NUMBA_NUM_THREADS=1).

Linear cost means ns/particle-step flat in N; the summary line gives the fitted exponent b of
time per step ~ N^b over the N scan.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rheosim.simulation import Simulation, initial_state  # noqa: E402
from rheosim.specs import parse_scene  # noqa: E402


def scene(n: int, phi: float, noise: bool = True, sort: str = "none") -> dict:
    d = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.1, "seed": 1},
         "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "noise": {"kind": "brownian"},
         "observers": [{"kind": "stress", "every": 100}], "run": {"steps": 1000, "sort": sort}}
    if not noise:
        del d["noise"]
    return d


TILE_BASE = 62_500  # disks of the packing tiled for N >= 200 000


def packing(n: int, phi: float):
    """(state, seconds): the start state of the scene with n disks."""
    from rheosim.state import State

    t = time.perf_counter()
    k = int(round(np.sqrt(n / TILE_BASE)))
    if n < 200_000 or k * k * TILE_BASE != n:
        state = initial_state(parse_scene(scene(n, phi)))
    else:
        base = initial_state(parse_scene(scene(TILE_BASE, phi)))
        shifts = [(base.Lx * (a - (k - 1) / 2), base.Ly * (b - (k - 1) / 2)) for b in range(k) for a in range(k)]
        pos = np.concatenate([base.positions + np.array(s) for s in shifts])
        state = State(positions=pos, diameters=np.tile(base.diameters, k * k), Lx=k * base.Lx, Ly=k * base.Ly)
    return state, time.perf_counter() - t


def bench(n: int, phi: float, seconds: float, noise: bool = True, sort: str = "none", state=None,
          min_steps: int = 20) -> dict:
    spec = parse_scene(scene(n, phi, noise, sort))
    packing_s = 0.0
    if state is None:
        state, packing_s = packing(n, phi)
    sim = Simulation(spec, state=state)
    sim.run(steps=50, record=False)  # compile / load, first neighbour list
    t = time.perf_counter()
    sim.run(steps=50, record=False)
    per_step = (time.perf_counter() - t) / 50
    steps = max(min_steps, int(seconds / 3 / per_step))
    builds0, steps0 = int(sim._nl[2]), sim.steps_run
    times = []
    for _ in range(3):
        t = time.perf_counter()
        sim.run(steps=steps)
        times.append((time.perf_counter() - t) / steps)
    per = float(np.median(times))
    from rheosim.spatial_sort import locality

    return {"N": n, "phi": phi, "noise": noise, "sort": sim.sort, "ns_per_particle_step": round(per / n * 1e9, 2),
            "steps_per_s": round(1 / per, 1), "timed_steps": 3 * steps,
            "builds_per_1000_steps": round((int(sim._nl[2]) - builds0) / (sim.steps_run - steps0) * 1000, 2),
            "pairs_per_particle": round(int(sim._start[-1]) / state.diameters.size, 3),
            "pair_index_distance": round(locality(sim._start, sim._nbr), 1),
            "packing_s": round(packing_s, 2), "loadavg_1min": round(os.getloadavg()[0], 2)}


def sort_scan(ns, seconds: float) -> None:
    """The run.sort scan (see the module docstring): one JSON line per case, then the ratios."""
    rows = []
    for n in list(ns) + ([1000] if 1000 in ns else []):
        state, packing_s = packing(n, 0.8)
        for noise in (True, False):
            for sort in ("none", "cell", "hilbert"):
                # at least 3 x 50 timed steps: at N = 10^6 a Brownian run rebuilds its list every ~10
                row = bench(n, 0.8, seconds, noise, sort, state=state, min_steps=50)
                row["packing_s"] = round(packing_s, 2)
                rows.append(row)
                print(json.dumps({"scan": "sort", **row}), flush=True)
    ref = {}
    for r in rows:  # the last N = 1000 rows (the repeat) are the reference
        if r["N"] == 1000:
            ref[(r["noise"], r["sort"])] = r["ns_per_particle_step"]
    for r in rows:
        key = (r["noise"], r["sort"])
        if key in ref:
            print(json.dumps({"summary": "ratio to N = 1000, same noise and sort", "N": r["N"], "noise": r["noise"],
                              "sort": r["sort"], "ratio": round(r["ns_per_particle_step"] / ref[key], 2),
                              "ratio_to_unsorted_1000": round(r["ns_per_particle_step"] / ref[(r["noise"], "none")], 2)}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short timings and N up to 16000")
    ap.add_argument("--n", type=int, nargs="+", default=None)
    ap.add_argument("--phi", type=float, nargs="+", default=[0.5, 0.6, 0.7, 0.8, 0.84])
    ap.add_argument("--sort", action="store_true", help="the run.sort scan (sorted against unsorted)")
    ap.add_argument("--seconds", type=float, default=None, help="timed seconds per case (default 3, --quick 0.6)")
    args = ap.parse_args(argv)
    if args.sort:
        sort_scan(args.n or [1000, 10000, 100000, 1000000], args.seconds or (0.6 if args.quick else 3.0))
        return 0
    ns = args.n or ([250, 1000, 4000, 16000] if args.quick else [250, 1000, 4000, 16000, 64000, 100000])
    seconds = args.seconds or (0.6 if args.quick else 3.0)
    rows = []
    for n in ns:
        rows.append(bench(n, 0.8, seconds))
        print(json.dumps({"scan": "N", **rows[-1]}), flush=True)
    for phi in args.phi:
        print(json.dumps({"scan": "phi", **bench(1000, phi, seconds)}), flush=True)
    if len(rows) >= 2:
        n = np.array([r["N"] for r in rows], float)
        t = np.array([1 / r["steps_per_s"] for r in rows])
        b = np.polyfit(np.log(n), np.log(t), 1)[0]
        print(json.dumps({"summary": "time per step ~ N^b", "b": round(float(b), 3),
                          "ns_per_particle_step_range": [min(r["ns_per_particle_step"] for r in rows),
                                                         max(r["ns_per_particle_step"] for r in rows)]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
