"""Particle-steps per second of the CUDA backend (run.backend = "cuda") on a GPU.

    python benchmarks/bench_gpu.py [--steps 2000] [--systems 1 32 256] [--n 1000]

Scene: the scene of bench_core.py (phi = 0.8, Lees-Edwards at Pe = 0.1, harmonic k_n = 1e4,
Euler-Maruyama, Brownian noise, stress every 100 steps), N = 1000 disks per system, run as an
ensemble of 1, 32 and 256 systems (other seeds) in one launch per chunk (rheosim.gpu.ensemble),
after a warm-up chunk that compiles the kernel. One JSON line per case: systems, N, steps,
seconds, particle-steps/s, ns per particle-step (of the whole ensemble), and the same scene's CPU
rate on one core for comparison. One large system (N = 1e5, 1e6) is not run by this version of
the backend (its list build is O(N^2) per block), and the script says so.

Without a GPU it prints one line saying that nothing was measured, and exits 0: GPU rates are
recorded in docs/performance.md only from a run on a GPU.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")


def scene(n: int, seed: int, backend: str, steps: int) -> dict:
    return {"system": {"n": n, "phi": 0.8, "kT": 1.0, "Pe": 0.1, "seed": seed},
            "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "noise": {"kind": "brownian"},
            "observers": [{"kind": "stress", "every": 100}],
            "run": {"steps": steps, "chunk": steps, "backend": backend}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--systems", type=int, nargs="+", default=[1, 32, 256])
    ap.add_argument("--n", type=int, default=1000)
    args = ap.parse_args()
    from numba import cuda

    import rheosim
    from rheosim.gpu.ensemble import run_ensemble

    if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1" or not cuda.is_available():
        print(json.dumps({"measured": False, "reason": "no CUDA GPU here (or the simulator): GPU rates not measured"}))
        return 0
    cpu = rheosim.Simulation(scene(args.n, 0, "cpu", args.steps))
    cpu.run(steps=200, record=False)
    t0 = time.perf_counter()
    cpu.run(steps=args.steps)
    cpu_rate = args.n * args.steps / (time.perf_counter() - t0)
    for count in args.systems:
        sims = [rheosim.Simulation(scene(args.n, seed, "cuda", args.steps)) for seed in range(count)]
        run_ensemble(sims, steps=200, record=False)  # compiles, builds the lists
        t0 = time.perf_counter()
        errors = run_ensemble(sims, steps=args.steps)
        sec = time.perf_counter() - t0
        rate = count * args.n * args.steps / sec
        print(json.dumps({"measured": True, "device": cuda.get_current_device().name.decode()
                          if isinstance(cuda.get_current_device().name, bytes) else str(cuda.get_current_device().name),
                          "systems": count, "n": args.n, "steps": args.steps, "seconds": round(sec, 3),
                          "particle_steps_per_s": round(rate), "ns_per_particle_step": round(1e9 / rate, 3),
                          "cpu_one_core_particle_steps_per_s": round(cpu_rate), "stopped": sum(e is not None for e in errors)}))
        sys.stdout.flush()
    for n in (100_000, 1_000_000):
        print(json.dumps({"measured": False, "n": n, "reason": "one large system is not in this version of the "
                          "CUDA backend (O(N^2) list build per block); not measured"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
