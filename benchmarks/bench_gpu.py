"""Particle-steps per second of the CUDA backend (run.backend = "cuda") on a GPU.

    python benchmarks/bench_gpu.py [--steps 2000] [--systems 1 32 256] [--n 1000]
                                   [--large 100000 1000000] [--large-steps 500]

Scene: the scene of bench_core.py (phi = 0.8, Lees-Edwards at Pe = 0.1, harmonic k_n = 1e4,
Euler-Maruyama, Brownian noise, stress every 100 steps), N = 1000 disks per system, run as an
ensemble of 1, 32 and 256 systems (other seeds) in one launch per chunk (rheosim.runtime.gpu_ensemble),
after a warm-up chunk that compiles the kernel. One JSON line per case: systems, N, steps,
seconds, particle-steps/s, ns per particle-step (of the whole ensemble), and the same scene's CPU
rate on one core for comparison. Then one large system of each --large N (default 1e5 and 1e6),
which takes the backend's large path (rheosim.gpu.large: many blocks, a device cell list; from
LARGE_MIN_N disks on), for --large-steps steps after a warm-up of 100: the same fields with
systems = 1 and path = "large".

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


def device_name() -> str:
    from numba import cuda

    name = cuda.get_current_device().name
    return name.decode() if isinstance(name, bytes) else str(name)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--systems", type=int, nargs="+", default=[1, 32, 256])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--large", type=int, nargs="*", default=[100_000, 1_000_000])
    ap.add_argument("--large-steps", type=int, default=500)
    args = ap.parse_args()
    import rheosim
    from numba import cuda
    from rheosim.runtime.gpu_ensemble import run_ensemble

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
        print(json.dumps({"measured": True, "device": device_name(), "systems": count, "n": args.n, "steps": args.steps, "seconds": round(sec, 3),
                          "particle_steps_per_s": round(rate), "ns_per_particle_step": round(1e9 / rate, 3),
                          "cpu_one_core_particle_steps_per_s": round(cpu_rate), "stopped": sum(e is not None for e in errors)}))
        sys.stdout.flush()
    from rheosim.gpu.backend import LARGE_MIN_N

    for n in args.large:
        sim = rheosim.Simulation(scene(n, 0, "cuda", args.large_steps))
        path = "large" if n >= LARGE_MIN_N else "one block"
        sim.run(steps=100, record=False)  # compiles, builds the list
        t0 = time.perf_counter()
        sim.run(steps=args.large_steps)
        sec = time.perf_counter() - t0
        rate = n * args.large_steps / sec
        print(json.dumps({"measured": True, "device": device_name(), "systems": 1, "n": n,
                          "path": path, "steps": args.large_steps, "seconds": round(sec, 3),
                          "particle_steps_per_s": round(rate), "ns_per_particle_step": round(1e9 / rate, 3),
                          "list_builds": int(sim._nl[2])}))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
