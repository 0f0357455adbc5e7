"""Speed-up of the parallel CPU loop (run.loop = "parallel") with the number of threads.

    python benchmarks/bench_threads.py [--n 1000 10000 100000] [--steps 400] [--threads 1 2]

Scene of bench_core.py (phi = 0.8, Lees-Edwards at Pe = 0.1, harmonic k_n = 1e4, Euler-Maruyama,
Brownian noise, stress every 100 steps), the disks sorted in space (run.sort = "cell"). For each N:
the serial loop, then the parallel loop at each thread count, each timed over the same steps from
the same start (the median of 3 segments after a warm-up). One JSON line per case: ns per
particle-step, steps/s, and the speed-up over the parallel loop on one thread and over the serial
loop. The parallel loop gives the same positions for every thread count (checked here too).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import rheosim


def scene(n: int, loop: str, threads: int | None) -> dict:
    return {"system": {"n": n, "phi": 0.8, "kT": 1.0, "Pe": 0.1, "seed": 1},
            "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "noise": {"kind": "brownian"},
            "observers": [{"kind": "stress", "every": 100}],
            "run": {"steps": 1000, "chunk": 100_000, "loop": loop, "threads": threads, "sort": "cell"}}


def timed(n: int, loop: str, threads: int | None, steps: int, state) -> tuple[float, np.ndarray]:
    sim = rheosim.Simulation(scene(n, loop, threads), state=state)
    sim.run(steps=20, record=False)  # compiles, builds the list
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        sim.run(steps=steps)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), sim.state.positions.copy()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    for n in args.n:
        state = rheosim.Simulation(scene(n, "serial", None)).state
        steps = max(20, args.steps * 1000 // n) if n < 1000 else args.steps if n <= 10_000 else max(20, args.steps // 10)
        serial, _ = timed(n, "serial", None, steps, state)
        base, ref = None, None
        for t in args.threads:
            sec, pos = timed(n, "parallel", t, steps, state)
            base = sec if base is None else base
            same = bool(np.array_equal(pos, ref)) if ref is not None else True
            ref = pos if ref is None else ref
            print(json.dumps({"n": n, "threads": t, "steps": steps, "ns_per_particle_step": round(1e9 * sec / (n * steps), 2),
                              "steps_per_s": round(steps / sec, 1), "speedup_vs_1_thread": round(base / sec, 3),
                              "speedup_vs_serial": round(serial / sec, 3),
                              "serial_ns_per_particle_step": round(1e9 * serial / (n * steps), 2),
                              "same_positions_as_1_thread": same}))
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
