"""Speed-up of the parallel CPU loop (run.loop = "parallel") with the number of threads.

    python benchmarks/bench_threads.py [--n 1000 10000 100000] [--steps 400] [--threads 1 2] [--rounds 5]
                                       [--noise brownian|none]

Scene of bench_core.py (phi = 0.8, Lees-Edwards at Pe = 0.1, harmonic k_n = 1e4, Euler-Maruyama,
Brownian noise or none, stress every 100 steps), the disks sorted in space (run.sort = "cell"). For
each N: the serial loop and the parallel loop at each thread count, from the same start, timed in
interleaved segments (serial, 1 thread, 2 threads, then again: each round sees the same machine).
One JSON line per case: the median and best ns per particle-step, the speed-up over the serial
loop (the median over rounds of the per-round ratio, and each round's), the one-minute load. The
parallel loop gives the same positions for every thread count (checked here too).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

import rheosim


def scene(n: int, loop: str, threads: int | None) -> dict:
    return {"system": {"n": n, "phi": 0.8, "kT": 1.0, "Pe": 0.1, "seed": 1},
            "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "noise": {"kind": "brownian"},
            "observers": [{"kind": "stress", "every": 100}],
            "run": {"steps": 1000, "chunk": 100_000, "loop": loop, "threads": threads, "sort": "cell"}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--steps", type=int, default=400, help="steps per segment at N = 1000 (scaled as 1/N above 10^4)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--noise", choices=["brownian", "none"], default="brownian")
    args = ap.parse_args()
    for n in args.n:
        def make(loop, threads):
            spec = scene(n, loop, threads)
            if args.noise == "none":
                spec["noise"] = None
            return spec
        state = rheosim.Simulation(make("serial", None)).state
        steps = args.steps if n <= 10_000 else max(20, args.steps * 10_000 // n)
        cases = {"serial": rheosim.Simulation(make("serial", None), state=state)}
        cases.update({f"parallel_{t}": rheosim.Simulation(make("parallel", t), state=state) for t in args.threads})
        for sim in cases.values():
            sim.run(steps=20, record=False)  # compiles, builds the list
        secs = {k: [] for k in cases}
        loads = []
        for _ in range(args.rounds):  # interleaved: every case sees the same conditions
            loads.append(os.getloadavg()[0])
            for k, sim in cases.items():
                t0 = time.perf_counter()
                sim.run(steps=steps)
                secs[k].append(time.perf_counter() - t0)
        pos = {k: sim.state.positions for k, sim in cases.items()}
        par = [k for k in cases if k != "serial"]
        same = all(np.array_equal(pos[k], pos[par[0]]) for k in par)
        serial = np.array(secs["serial"])
        for k in cases:
            s = np.array(secs[k])
            print(json.dumps({"n": n, "noise": args.noise, "case": k, "steps": steps, "rounds": args.rounds,
                              "ns_per_particle_step": round(1e9 * float(np.median(s)) / (n * steps), 2),
                              "ns_best": round(1e9 * float(s.min()) / (n * steps), 2),
                              "speedup_vs_serial": round(float(np.median(serial / s)), 3),
                              "speedup_vs_serial_rounds": [round(float(x), 3) for x in serial / s],
                              "same_positions_every_thread_count": same,
                              "load_1min": [round(x, 2) for x in loads]}))
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
