"""The near list on against off, in one process: the bench_core scene run by this checkout's loop
with run.near_list = "on", with "off", and by the hand-written kernel, interleaved.

    python benchmarks/ab_loop.py [--n 1000 10000] [--noise brownian none] [--segments 15] [--steps 3000]
                                 [--old-python /path/to/other/venv/bin/python]

All implementations advance the same start state in turn, ``--steps`` steps a segment, ``--segments``
rounds; one JSON line per case (N x noise) with, per implementation, the median and smallest ns
per particle-step and, what a loaded machine leaves most reliable, the medians over segments of
the time ratios (``on_over_off``: < 1, the near list is faster; ``hand_over_on``/``hand_over_off``:
bench_core's ratio, >= 1 as fast as hand-written), whether all end bit for bit at the same
positions, and the load average. ``--old-python``: also another checkout's loop, from a Python whose
``rheosim`` is that checkout (it prints the loop module it generates; this process imports that
text and runs it in a Simulation of this checkout, so the loop contract must be the same):
``old`` and ``on_over_old``. ``--cold R``: instead, R rounds of cold starts of the athermal scene
(a new process with empty kernel caches builds the Simulation from a given state and runs one
step), near list on and off alternately: ``cold_start_s``.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.util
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_core import Hand, scene  # noqa: E402

_SOURCE = r"""
import json, sys
from rheosim.compose import compose
from rheosim.scene.specs import parse_scene
spec = parse_scene(json.loads(sys.argv[1]))
c = compose(list(spec.potentials), spec.noise, spec.boundary, spec.integrator, list(spec.observers))
sys.stdout.write(c.source)
"""


def old_module(python: str, spec: dict, name: str, tmp: Path):
    """The other checkout's loop module for ``spec``, imported here."""
    text = subprocess.run([python, "-c", _SOURCE, json.dumps(spec)], capture_output=True, text=True,
                          check=True).stdout
    path = tmp / f"{name}.py"
    path.write_text(text)
    mspec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(mspec)
    sys.modules[name] = module
    mspec.loader.exec_module(module)
    return module


def _with_near(spec: dict, mode: str) -> dict:
    return {**spec, "run": {**spec["run"], "near_list": mode}}


def ab_case(n: int, noise: str, python: str | None, segments: int, steps: int, tmp: Path) -> dict:
    spec = scene(n, noise)
    sim = Simulation(_with_near(spec, "off"), state=initial_state(parse_scene(spec)))
    sim.run(steps=500, record=False)
    start = sim.state.copy()
    sims = {"on": Simulation(_with_near(spec, "on"), state=start), "off": Simulation(_with_near(spec, "off"), state=start)}
    assert sims["on"].near_list and not sims["off"].near_list
    if python:
        old = Simulation(_with_near(spec, "off"), state=start)
        old.composition = dataclasses.replace(old.composition, module=old_module(python, spec, f"old_loop_{noise}_{n}", tmp))
        sims["old"] = old
    hand = Hand(sims["off"], start)
    for s in sims.values():
        s.run(steps=200)
    hand.run(200)
    runs = {k: (lambda s=s: s.run(steps=steps)) for k, s in sims.items()}
    runs["hand"] = lambda: hand.run(steps)
    times = {k: [] for k in runs}
    load0 = os.getloadavg()
    for _ in range(segments):
        for key, go in runs.items():
            t = time.perf_counter()
            go()
            times[key].append(time.perf_counter() - t)
    ns = {k: np.array(v) / steps / n * 1e9 for k, v in times.items()}
    load1 = os.getloadavg()
    ratios = {"on_over_off": ("on", "off"), "hand_over_on": ("hand", "on"), "hand_over_off": ("hand", "off")}
    if python:
        ratios["on_over_old"] = ("on", "old")
    same = all(np.array_equal(s.state.positions, hand.pos) for s in sims.values())
    return {"case": f"N{n}-{noise}", "N": n, "noise": noise, "steps_per_segment": steps, "segments": segments,
            **{f"{k}_ns_median": round(float(np.median(v)), 2) for k, v in ns.items()},
            **{f"{k}_ns_min": round(float(np.min(v)), 2) for k, v in ns.items()},
            **{name: round(float(np.median(ns[a] / ns[b])), 3) for name, (a, b) in ratios.items()},
            "same_positions": bool(same),
            "loadavg_1_5_15_start": [round(x, 2) for x in load0], "loadavg_1_5_15_end": [round(x, 2) for x in load1]}


_COLD = r"""
import json, os, sys, time
sys.path.insert(0, sys.argv[4])
from bench_core import scene
from rheosim.runtime.simulation import Simulation, initial_state
from rheosim.scene.specs import parse_scene
n, noise, mode = int(sys.argv[1]), sys.argv[2], sys.argv[3]
spec = scene(n, noise)
spec["run"] = {**spec["run"], "near_list": mode}
state = initial_state(parse_scene(spec))
t = time.perf_counter()
sim = Simulation(spec, state=state)
sim.run(steps=1)
print(json.dumps({"N": n, "noise": noise, "near_list": mode, "near": bool(sim.near_list),
                  "cold_start_s": round(time.perf_counter() - t, 2), "load1": round(os.getloadavg()[0], 2)}))
"""


def cold_starts(n: int, rounds: int) -> bool:
    """Cold starts of the athermal scene, near list on and off alternately (one JSON line each)."""
    ok = True
    for _ in range(rounds):
        for mode in ("on", "off"):
            with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
                env = {**os.environ, "RHEOSIM_CACHE_DIR": a, "NUMBA_CACHE_DIR": b, "NUMBA_NUM_THREADS": "1"}
                proc = subprocess.run([sys.executable, "-c", _COLD, str(n), "none", mode, str(Path(__file__).parent)],
                                      env=env, capture_output=True, text=True)
            ok &= proc.returncode == 0
            print(proc.stdout.strip() or proc.stderr[-2000:], flush=True)
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old-python", default=None, help="a Python whose rheosim is another checkout (optional)")
    ap.add_argument("--n", type=int, nargs="+", default=[1000])
    ap.add_argument("--segments", type=int, default=15)
    ap.add_argument("--steps", type=int, default=3000, help="steps per segment (at N = 1000; scaled by 1000/N)")
    ap.add_argument("--noise", nargs="+", default=["brownian", "none"], choices=["brownian", "none"])
    ap.add_argument("--cold", type=int, default=0, help="rounds of cold starts (on, off) instead of the A/B")
    args = ap.parse_args(argv)
    if args.cold:
        return 0 if all(cold_starts(n, args.cold) for n in args.n) else 1
    ok = True
    with tempfile.TemporaryDirectory(prefix="rheosim_ab_") as tmp:
        for n in args.n:
            for noise in args.noise:
                steps = max(50, args.steps * 1000 // n)
                res = ab_case(n, noise, args.old_python, args.segments, steps, Path(tmp))
                ok &= res["same_positions"]
                print(json.dumps(res), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
