"""Core benchmark: the composed step loop against the same scene written by hand.

    python benchmarks/bench_core.py [--quick] [--n 1000 10000] [--segments 15] [--seconds 6]

Scene: N disks at phi = 0.8 (sizes uniform in [0.5, 1.5] d), Lees-Edwards shear at Pe = 0.1
(kT = 1), harmonic contacts k_n = 1e4, Euler-Maruyama at the default dt, the stress sampled
every 100 steps; with Brownian noise ("brownian") and without ("none"). One JSON line per
case (N x noise). Two hand-written kernels of the scene:

* ``hand_fused.run_hand``, the straightforward one (one pass over every listed pair, the stress
  tested per pair): ``hand_*`` and ``ratio``;
* ``hand_lean.run_lean``, the lean one, in each of its pair-pass variants (``lean-branch``,
  ``lean-compact``, ``lean-all``, ``lean-rows``, ``lean-compactrows``, see its docstring):
  ``lean_ns_per_particle_step``, ``lean_ratio``; ``lean_best`` is the fastest variant of the case
  and ``framework_over_lean_best`` its ratio, the figure issue 20 asks to be >= 0.95.

``framework_ns_per_particle_step`` / ``framework_steps_per_s``: ``Simulation.run`` (whole chunks,
observers recording); medians over interleaved segments (all implementations in turn, each
round; the framework gets ``--seconds`` in all, 2 s by default, 0.3 s with --quick) after a
warm-up. Every ratio is hand time / framework time, the median over rounds of the per-round
ratio (>= 1: the framework is as fast as that kernel).
* ``agree_max_abs_diff``: largest position difference after 1000 steps of the framework and any
  hand kernel from the same state (the same sums in the same order: 0.0 expected), ``agree`` =
  that <= 1e-12 and the same stress samples.
* ``cold_compile_s``: a new process with empty kernel caches (RHEOSIM_CACHE_DIR and
  NUMBA_CACHE_DIR) builds the Simulation from a given state and runs its first step;
  ``cached_start_s``: the same again in another new process, caches warm. Both time from just
  before ``Simulation(spec, state)`` to after ``sim.run(steps=1)``: imports and the random
  packing (not compilation) are excluded.
* ``builds_per_1000_steps``: neighbour-list rebuilds in the timed runs; ``pairs_per_particle``.

Single-threaded (NUMBA_NUM_THREADS=1). Timings on a shared machine are noisy: the segments
are interleaved so that both implementations see the same conditions, and the one-minute
load average is reported with each line.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from rheosim.runtime.simulation import Simulation, initial_state  # noqa: E402
from rheosim.scene.specs import parse_scene  # noqa: E402
from rheosim.core.state import State  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hand_fused import run_hand  # noqa: E402
from hand_lean import PASS_ALL, PASS_BRANCH, PASS_COMPACT, PASS_COMPACT_ROWS, PASS_ROWS, run_lean  # noqa: E402

LEAN_PASSES = {"branch": PASS_BRANCH, "compact": PASS_COMPACT, "all": PASS_ALL, "rows": PASS_ROWS,
               "compactrows": PASS_COMPACT_ROWS}

KN = 1.0e4
PE = 0.1
PHI = 0.8
EVERY = 100
SEED = 1


def scene(n: int, noise: str) -> dict:
    d = {"system": {"n": n, "phi": PHI, "kT": 1.0, "Pe": PE, "seed": SEED},
         "potentials": [{"kind": "harmonic", "kn": KN}],
         "boundary": {"kind": "lees_edwards"},
         "observers": [{"kind": "stress", "every": EVERY}],
         "run": {"steps": 1000, "loop": "serial"}}  # the single-core loop (auto would thread N >= 4000)
    if noise == "brownian":
        d["noise"] = {"kind": "brownian"}
    return d


class Hand:
    """The hand-written kernel with its own arrays, continuing one trajectory across calls."""

    def __init__(self, sim: Simulation, state: State, kernel: str = "fused"):
        st = state.copy()
        self.kernel = kernel  # "fused" (hand_fused) or "lean-<pass>" (hand_lean)
        spec = sim.spec
        self.pos = st.positions
        self.diam = st.diameters
        self.n = self.diam.shape[0]
        self.step = st.step
        self.skin = float(spec.run.skin)
        self.r_list = float(self.diam.max()) + 0.0 + self.skin  # d_max + reach + skin
        self.start = np.zeros(self.n + 1, dtype=np.int64)
        self.nbr = np.zeros(sim._nbr.size, dtype=np.int64)
        self.delta = np.zeros((self.n, 2))
        self.ref_y = np.zeros(self.n)
        self.force = np.zeros((self.n, 2))
        self.box = np.array([st.Lx, st.Ly, st.offset, st.strain, st.strain])
        self.nl = np.array([1, 0], dtype=np.int64)
        self.gdot = sim.gamma_dot
        self.dt = sim.dt
        self.zeta = sim.zeta
        self.noisy = spec.noise is not None
        self.key = sim.noise_key
        self.amp = sim.noise_amp
        self.max_step = float(spec.run.max_step)
        self.min_ratio = 1.0 - float(spec.run.max_overlap)
        self.stress = []

    def run(self, steps: int) -> None:
        while steps > 0:
            out = np.zeros((steps // EVERY + 2, 3))
            args = (steps, self.step, self.pos, self.diam, self.start, self.nbr, self.delta, self.ref_y,
                    self.force, self.box, self.nl, self.gdot, self.dt, self.zeta, KN, self.skin,
                    self.r_list, self.noisy, self.key, self.amp, EVERY, out, self.max_step, self.min_ratio)
            if self.kernel == "fused":
                status, done, rows = run_hand(*args)
            else:
                parts = self.kernel.split("-")
                status, done, rows = run_lean(*args, LEAN_PASSES[parts[1]], len(parts) > 2 and parts[2] == "inmove")
            self.step += done
            steps -= done
            self.stress.append(out[:rows].copy())
            if status == 1:
                self.nbr = np.zeros(2 * self.nbr.size, dtype=np.int64)
                self.nl[0] = 1
            elif status != 0:
                raise RuntimeError(f"hand-written kernel stopped with status {status}")


_START_CODE = r"""
import json, sys, time
import numpy as np
from rheosim.runtime.simulation import Simulation
from rheosim.core.state import State
spec = json.loads(sys.argv[1])
state = State.load(sys.argv[2])
t0 = time.perf_counter()
sim = Simulation(spec, state=state)
sim.run(steps=1)
print(json.dumps({"seconds": time.perf_counter() - t0}))
"""


def start_times(spec: dict, state: State) -> tuple[float, float]:
    """(cold, cached) seconds for Simulation(spec, state) + run(steps=1) in new processes."""
    with tempfile.TemporaryDirectory(prefix="rheosim_bench_") as tmp:
        tmp = Path(tmp)
        state_path = tmp / "state.npz"
        state.save(state_path)
        env = dict(os.environ, RHEOSIM_CACHE_DIR=str(tmp / "kernels"), NUMBA_CACHE_DIR=str(tmp / "numba"),
                   NUMBA_NUM_THREADS="1")
        out = []
        for _ in range(2):
            res = subprocess.run([sys.executable, "-c", _START_CODE, json.dumps(spec), str(state_path)],
                                 env=env, capture_output=True, text=True, check=True)
            out.append(json.loads(res.stdout.strip().splitlines()[-1])["seconds"])
    return out[0], out[1]


def agreement(spec: dict, state: State, steps: int = 1000, kernels=("fused",)) -> tuple[float, bool]:
    """Max |position difference| after ``steps`` from the same state between the framework and
    each hand kernel, and whether all their stress samples match."""
    sim = Simulation(spec, state=state)
    hands = [Hand(sim, state, k) for k in kernels]
    sim.run(steps=steps)
    s_fw = sim.samples["stress"].values
    diff, same_stress = 0.0, True
    for hand in hands:
        hand.run(steps)
        diff = max(diff, float(np.max(np.abs(sim.state.positions - hand.pos))))
        s_hand = np.concatenate(hand.stress)
        same_stress &= s_fw.shape == s_hand.shape and bool(
            np.max(np.abs(s_fw - s_hand), initial=0.0) <= 1e-12 * max(1.0, float(np.max(np.abs(s_fw), initial=0.0))))
    return diff, same_stress


LEAN_KERNELS = tuple(f"lean-{name}" for name in LEAN_PASSES)


def bench_case(n: int, noise: str, state0: State, seconds: float, segments: int) -> dict:
    spec = scene(n, noise)
    parse_scene(spec)
    cold, cached = start_times(spec, state0)

    # a common, warmed-up starting state
    sim = Simulation(spec, state=state0)
    sim.run(steps=500, record=False)
    state = sim.state.copy()
    diff, same_stress = agreement(spec, state)
    lean_diff, lean_same = agreement(spec, state, kernels=LEAN_KERNELS)

    sim = Simulation(spec, state=state)
    hands = {k: Hand(sim, state, k) for k in ("fused",) + LEAN_KERNELS}
    # warm-up (compilation, caches), then a first speed estimate from a second, warm run
    sim.run(steps=200)
    for h in hands.values():
        h.run(200)
    t = time.perf_counter()
    sim.run(steps=500)
    per_step = (time.perf_counter() - t) / 500
    steps = max(50, int(seconds / segments / per_step))
    times = {k: [] for k in ("framework",) + tuple(hands)}
    builds0, steps0 = int(sim._nl[2]), sim.steps_run
    load0 = os.getloadavg()[0]
    for _ in range(segments):  # interleaved: every implementation sees the same conditions
        t = time.perf_counter()
        sim.run(steps=steps)
        times["framework"].append(time.perf_counter() - t)
        for k, h in hands.items():
            t = time.perf_counter()
            h.run(steps)
            times[k].append(time.perf_counter() - t)
    t_fw = np.array(times["framework"])
    ns = {k: float(np.median(v)) / steps / n * 1e9 for k, v in times.items()}
    ns_min = {k: float(np.min(v)) / steps / n * 1e9 for k, v in times.items()}
    # per-round time ratios (hand / framework): the most robust figure on a loaded machine
    ratio = {k: float(np.median(np.array(times[k]) / t_fw)) for k in hands}
    lean_best = min(LEAN_KERNELS, key=lambda k: ns[k])
    builds = (int(sim._nl[2]) - builds0) / (sim.steps_run - steps0) * 1000
    fw = ns["framework"]
    return {
        "case": f"N{n}-{noise}",
        "N": n,
        "noise": noise,
        "framework_ns_per_particle_step": round(fw, 2),
        "framework_steps_per_s": round(1e9 / (fw * n), 1),
        "hand_ns_per_particle_step": round(ns["fused"], 2),
        "hand_steps_per_s": round(1e9 / (ns["fused"] * n), 1),
        "ratio": round(ratio["fused"], 3),
        "lean_ns_per_particle_step": {k: round(ns[k], 2) for k in LEAN_KERNELS},
        "lean_ratio": {k: round(ratio[k], 3) for k in LEAN_KERNELS},
        "lean_best": lean_best,
        "framework_over_lean_best": round(ratio[lean_best], 3),
        "framework_ns_min": round(ns_min["framework"], 2),
        "hand_ns_min": round(ns_min["fused"], 2),
        "lean_best_ns_min": round(ns_min[lean_best], 2),
        "timed_steps_each": steps * segments,
        "segments": segments,
        "cold_compile_s": round(cold, 3),
        "cached_start_s": round(cached, 3),
        "agree_max_abs_diff": max(diff, lean_diff),
        "agree": bool(max(diff, lean_diff) <= 1e-12 and same_stress and lean_same),
        "builds_per_1000_steps": round(builds, 2),
        "pairs_per_particle": round(int(sim._start[-1]) / n, 3),
        "loadavg_1min": round(0.5 * (load0 + os.getloadavg()[0]), 2),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short timings (about 0.3 s per implementation and case)")
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10000], help="system sizes")
    ap.add_argument("--noise", nargs="+", default=["brownian", "none"], choices=["brownian", "none"])
    ap.add_argument("--segments", type=int, default=None, help="interleaved rounds (default 5; 3 with --quick)")
    ap.add_argument("--seconds", type=float, default=None,
                    help="framework time per case over all rounds (default 2; 0.3 with --quick)")
    args = ap.parse_args(argv)
    seconds, segments = (0.3, 3) if args.quick else (2.0, 5)
    seconds = args.seconds or seconds
    segments = args.segments or segments
    ok = True
    for n in args.n:
        state0 = initial_state(parse_scene(scene(n, "none")))
        for noise in args.noise:
            res = bench_case(n, noise, state0, seconds, segments)
            ok &= res["agree"]
            print(json.dumps(res), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
