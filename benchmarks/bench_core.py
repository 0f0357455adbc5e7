"""Core benchmark: the composed step loop against the same scene written by hand.

    python benchmarks/bench_core.py [--quick] [--n 1000 10000]

Scene: N disks at phi = 0.8 (sizes uniform in [0.5, 1.5] d), Lees-Edwards shear at Pe = 0.1
(kT = 1), harmonic contacts k_n = 1e4, Euler-Maruyama at the default dt, the stress sampled
every 100 steps; with Brownian noise ("brownian") and without ("none"). One JSON line per
case (N x noise):

* ``framework_ns_per_particle_step`` / ``framework_steps_per_s``: ``Simulation.run`` (whole
  chunks, observers recording), ``hand_*`` the same for ``hand_fused.run_hand``; medians over
  interleaved segments (each implementation gets >= 2 s, 0.3 s with --quick) after a warm-up.
  ``ratio`` = hand time / framework time (>= 1: the framework is as fast as hand-written code).
* ``agree_max_abs_diff``: largest position difference after 1000 steps of both from the same
  state (they do the same arithmetic: 0.0 expected), ``agree`` = that <= 1e-12 and the same
  stress samples.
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

    def __init__(self, sim: Simulation, state: State):
        st = state.copy()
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
            status, done, rows = run_hand(
                steps, self.step, self.pos, self.diam, self.start, self.nbr, self.delta, self.ref_y,
                self.force, self.box, self.nl, self.gdot, self.dt, self.zeta, KN, self.skin,
                self.r_list, self.noisy, self.key, self.amp, EVERY, out, self.max_step, self.min_ratio)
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


def agreement(spec: dict, state: State, steps: int = 1000) -> tuple[float, bool]:
    """Max |position difference| after ``steps`` from the same state, and whether samples match."""
    sim = Simulation(spec, state=state)
    hand = Hand(sim, state)
    sim.run(steps=steps)
    hand.run(steps)
    diff = float(np.max(np.abs(sim.state.positions - hand.pos)))
    s_fw = sim.samples["stress"].values
    s_hand = np.concatenate(hand.stress)
    same_stress = s_fw.shape == s_hand.shape and bool(np.max(np.abs(s_fw - s_hand), initial=0.0) <= 1e-12 *
                                                        max(1.0, float(np.max(np.abs(s_fw), initial=0.0))))
    return diff, same_stress


def bench_case(n: int, noise: str, state0: State, seconds: float, segments: int) -> dict:
    spec = scene(n, noise)
    parse_scene(spec)
    cold, cached = start_times(spec, state0)

    # a common, warmed-up starting state
    sim = Simulation(spec, state=state0)
    sim.run(steps=500, record=False)
    state = sim.state.copy()
    diff, same_stress = agreement(spec, state)

    sim = Simulation(spec, state=state)
    hand = Hand(sim, state)
    # warm-up (compilation, caches) and a first speed estimate
    t = time.perf_counter()
    sim.run(steps=200)
    per_step = (time.perf_counter() - t) / 200
    hand.run(200)
    steps = max(50, int(seconds / segments / per_step))
    t_fw, t_hand = [], []
    builds0, steps0 = int(sim._nl[2]), sim.steps_run
    load0 = os.getloadavg()[0]
    for _ in range(segments):
        t = time.perf_counter()
        sim.run(steps=steps)
        t_fw.append(time.perf_counter() - t)
        t = time.perf_counter()
        hand.run(steps)
        t_hand.append(time.perf_counter() - t)
    fw = float(np.median(t_fw)) / steps
    hd = float(np.median(t_hand)) / steps
    builds = (int(sim._nl[2]) - builds0) / (sim.steps_run - steps0) * 1000
    return {
        "case": f"N{n}-{noise}",
        "N": n,
        "noise": noise,
        "framework_ns_per_particle_step": round(fw / n * 1e9, 2),
        "framework_steps_per_s": round(1.0 / fw, 1),
        "hand_ns_per_particle_step": round(hd / n * 1e9, 2),
        "hand_steps_per_s": round(1.0 / hd, 1),
        "ratio": round(hd / fw, 3),
        "framework_ns_min": round(min(t_fw) / steps / n * 1e9, 2),
        "hand_ns_min": round(min(t_hand) / steps / n * 1e9, 2),
        "timed_steps_each": steps * segments,
        "cold_compile_s": round(cold, 3),
        "cached_start_s": round(cached, 3),
        "agree_max_abs_diff": diff,
        "agree": bool(diff <= 1e-12 and same_stress),
        "builds_per_1000_steps": round(builds, 2),
        "pairs_per_particle": round(int(sim._start[-1]) / n, 3),
        "loadavg_1min": round(0.5 * (load0 + os.getloadavg()[0]), 2),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short timings (about 0.3 s per implementation and case)")
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10000], help="system sizes")
    ap.add_argument("--noise", nargs="+", default=["brownian", "none"], choices=["brownian", "none"])
    args = ap.parse_args(argv)
    seconds, segments = (0.3, 3) if args.quick else (2.0, 5)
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
