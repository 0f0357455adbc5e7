"""Cost per step against N and against phi: is the framework's cost linear in N?

    python benchmarks/bench_scaling.py [--quick] [--n 250 1000 4000 16000 64000 100000]
                                       [--phi 0.5 0.6 0.7 0.8 0.84]
    python benchmarks/bench_scaling.py --sort [--n 1000 10000 100000 1000000] [--seconds 3]

``--sort``: the spatial-sorting scan (run.sort): for each N, Brownian and athermal (the same
scene without noise), unsorted (run.sort = "none") and sorted ("cell", "hilbert"), from one
packing per N (N >= 200 000: a 62 500-disk packing tiled k x k, packing such sizes directly takes
too long; a tiled state is a valid periodic packing of the larger cell). Each case runs in
segments alternating with the same case at N = 1000, so that the ratio to N = 1000 is measured in
the same conditions on a shared machine.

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

from rheosim.runtime.simulation import Simulation, initial_state  # noqa: E402
from rheosim.scene.specs import parse_scene  # noqa: E402


def scene(n: int, phi: float, noise: bool = True, sort: str = "none") -> dict:
    d = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.1, "seed": 1},
         "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "noise": {"kind": "brownian"},
         "observers": [{"kind": "stress", "every": 100}], "run": {"steps": 1000, "sort": sort, "loop": "serial"}}
    if not noise:
        del d["noise"]
    return d


TILE_BASE = 62_500  # disks of the packing tiled for N >= 200 000


def packing(n: int, phi: float):
    """(state, seconds): the start state of the scene with n disks."""
    from rheosim.core.state import State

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
    from rheosim.geometry.spatial_sort import locality

    return {"N": n, "phi": phi, "noise": noise, "sort": sim.sort, "ns_per_particle_step": round(per / n * 1e9, 2),
            "steps_per_s": round(1 / per, 1), "timed_steps": 3 * steps,
            "builds_per_1000_steps": round((int(sim._nl[2]) - builds0) / (sim.steps_run - steps0) * 1000, 2),
            "pairs_per_particle": round(int(sim._start[-1]) / state.diameters.size, 3),
            "pair_index_distance": round(locality(sim._start, sim._nbr), 1),
            "packing_s": round(packing_s, 2), "loadavg_1min": round(os.getloadavg()[0], 2)}


class _Case:
    """One warmed-up Simulation of the sort scan, timed in segments of ``steps`` steps."""

    def __init__(self, n: int, noise: bool, sort: str, state, seconds: float):
        self.n, self.noise = n, noise
        self.sim = Simulation(parse_scene(scene(n, 0.8, noise, sort)), state=state)
        self.sim.run(steps=50, record=False)  # compile / load, first neighbour list
        t = time.perf_counter()
        self.sim.run(steps=50, record=False)
        # a segment of ~seconds, and at least 30 steps (at N = 10^6 a Brownian run rebuilds every ~10)
        self.steps = max(30, int(seconds / ((time.perf_counter() - t) / 50)))
        self.builds0, self.steps0, self.times = int(self.sim._nl[2]), self.sim.steps_run, []

    def segment(self) -> float:
        t = time.perf_counter()
        self.sim.run(steps=self.steps)
        self.times.append((time.perf_counter() - t) / self.steps / self.n * 1e9)
        return self.times[-1]

    def row(self) -> dict:
        from rheosim.geometry.spatial_sort import locality

        sim = self.sim
        per = float(np.median(self.times))
        return {"N": self.n, "noise": self.noise, "sort": sim.sort, "ns_per_particle_step": round(per, 2),
                "steps_per_s": round(1e9 / (per * self.n), 1), "timed_steps": self.steps * len(self.times),
                "builds_per_1000_steps": round((int(sim._nl[2]) - self.builds0) / (sim.steps_run - self.steps0) * 1000, 2),
                "pair_index_distance": round(locality(sim._start, sim._nbr), 1)}


def sort_scan(ns, seconds: float, rounds: int = 5) -> None:
    """The run.sort scan (see the module docstring): for each N > 1000 and noise, the three sorts at
    N and at N = 1000 run in alternating segments, ``rounds`` of each, so that every ratio to
    N = 1000 compares segments run minutes apart at most; one JSON line per case (medians, and the
    median over the rounds of the ratio to the N = 1000 segment of the same round, sort and noise)."""
    ref_state, _ = packing(1000, 0.8)
    for n in [m for m in ns if m != 1000]:
        state, packing_s = packing(n, 0.8)
        for noise in (True, False):
            cases = [(_Case(1000, noise, s, ref_state, seconds / 4), _Case(n, noise, s, state, seconds))
                     for s in ("none", "cell", "hilbert")]
            ratios = {s: [] for s in ("none", "cell", "hilbert")}
            for _ in range(rounds):
                for ref, big in cases:
                    r0 = ref.segment()
                    r1 = big.segment()
                    ratios[big.sim.sort].append(r1 / r0)
            unsorted_ref = cases[0][0].row()["ns_per_particle_step"]
            for ref, big in cases:
                out = big.row()
                rr = ref.row()
                out.update(ref_1000_ns=rr["ns_per_particle_step"],
                           ratio_to_1000=round(float(np.median(ratios[out["sort"]])), 3),
                           ratio_to_unsorted_1000=round(out["ns_per_particle_step"] / unsorted_ref, 3),
                           packing_s=round(packing_s, 1), loadavg_1min=round(os.getloadavg()[0], 2))
                print(json.dumps({"scan": "sort", **out}), flush=True)
            del cases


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
