"""Before/after in one process: the bench_core scene run by this checkout's loop, by another
checkout's loop, and by the hand-written kernel, interleaved.

    python benchmarks/ab_loop.py --old-python /path/to/old/venv/bin/python [--segments 15] [--steps 3000]

``--old-python`` is a Python whose ``rheosim`` is the other checkout: it prints the loop module it
generates for the scene, and this process imports that text as a module and runs it in a
Simulation of this checkout in place of its own (the same run_chunk arguments by name, so the
other checkout must have the same loop contract). All three advance the same start state in
turn, ``--steps`` steps a segment, ``--segments`` rounds; one JSON line per case with, per
implementation, the median and smallest ns per particle-step and, what a loaded machine leaves
most reliable, the medians over segments of the time ratios (``new_over_old``: this loop's time
over the other's, < 1 faster; ``hand_over_new``: bench_core's ratio, >= 1 as fast as
hand-written), whether the three end bit for bit at the same positions, and the load average.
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

from rheosim.simulation import Simulation, initial_state  # noqa: E402
from rheosim.specs import parse_scene  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_core import Hand, scene  # noqa: E402

_SOURCE = r"""
import json, sys
from rheosim.compose import compose
from rheosim.specs import parse_scene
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


def ab_case(n: int, noise: str, python: str, segments: int, steps: int, tmp: Path) -> dict:
    spec = scene(n, noise)
    sim = Simulation(spec, state=initial_state(parse_scene(spec)))
    sim.run(steps=500, record=False)
    start = sim.state.copy()
    new = Simulation(spec, state=start)
    old = Simulation(spec, state=start)
    old.composition = dataclasses.replace(old.composition, module=old_module(python, spec, f"old_loop_{noise}", tmp))
    hand = Hand(new, start)
    new.run(steps=200)
    old.run(steps=200)
    hand.run(200)
    times = {"new": [], "old": [], "hand": []}
    load0 = os.getloadavg()
    for _ in range(segments):
        for key, go in (("new", lambda: new.run(steps=steps)), ("old", lambda: old.run(steps=steps)),
                        ("hand", lambda: hand.run(steps))):
            t = time.perf_counter()
            go()
            times[key].append(time.perf_counter() - t)
    ns = {k: np.array(v) / steps / n * 1e9 for k, v in times.items()}
    load1 = os.getloadavg()
    return {"case": f"N{n}-{noise}", "N": n, "noise": noise, "steps_per_segment": steps, "segments": segments,
            **{f"{k}_ns_median": round(float(np.median(v)), 2) for k, v in ns.items()},
            **{f"{k}_ns_min": round(float(np.min(v)), 2) for k, v in ns.items()},
            "new_over_old": round(float(np.median(ns["new"] / ns["old"])), 3),
            "hand_over_new": round(float(np.median(ns["hand"] / ns["new"])), 3),
            "hand_over_old": round(float(np.median(ns["hand"] / ns["old"])), 3),
            "same_positions": bool(np.array_equal(new.state.positions, old.state.positions)
                                   and np.array_equal(new.state.positions, hand.pos)),
            "loadavg_1_5_15_start": [round(x, 2) for x in load0], "loadavg_1_5_15_end": [round(x, 2) for x in load1]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old-python", required=True, help="a Python whose rheosim is the other checkout")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--segments", type=int, default=15)
    ap.add_argument("--steps", type=int, default=3000, help="steps per segment")
    ap.add_argument("--noise", nargs="+", default=["brownian", "none"], choices=["brownian", "none"])
    args = ap.parse_args(argv)
    ok = True
    with tempfile.TemporaryDirectory(prefix="rheosim_ab_") as tmp:
        for noise in args.noise:
            res = ab_case(args.n, noise, args.old_python, args.segments, args.steps, Path(tmp))
            ok &= res["same_positions"]
            print(json.dumps(res), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
