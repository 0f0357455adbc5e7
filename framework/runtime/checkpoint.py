"""Periodic checkpoints of a run, and resuming from one bit for bit (``run.checkpoint_every``).

A run with ``run.checkpoint_every = K`` ends a chunk at every step that is a multiple of K and
rebuilds its neighbour list at the next step, whether a checkpoint is written there or not:
the list, and with it the order of every force sum, then depends on the state at that step
alone. A checkpoint written there holds what the run needs to go on: the State, the loop's disk
order (``ids``) and box, the samples so far, every observer parameter array as it stands (the
state of one that accumulates in place of rows, ``Observer.keeps_rows = False``: the multiple-tau
correlator), the counters and how far ``run_scene`` had got. A
Simulation resumed from it rebuilds its list at the same step, so the rest of the run, and the
Dataset, are the uninterrupted run's bit for bit (tests/test_checkpoint.py, with a real SIGTERM).
:meth:`rheosim.Simulation.resume` builds the run from a checkpoint.
Checkpoints are steps apart, not seconds, because a checkpoint at a wall-clock time would make the
trajectory depend on the machine's speed.

File: one .npz written through a temporary file and a rename (a kill leaves the previous one).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from rheosim.scene.specs import scene_json
from rheosim.core.state import State

FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot resume its run as it was (it lacks state the run needs)."""


def save_checkpoint(sim, path: str | Path, scene_steps_done: int) -> Path:
    """Write ``sim``'s checkpoint to ``path`` atomically (``scene_steps_done``: the steps of run_scene
    completed, equilibration included)."""
    path = Path(path)
    st = sim.state
    sim.collect_samples()  # the samples so far, one array per observer (as a run's end makes them)
    samples = {}
    for k, obs in enumerate(sim.spec.observers):
        samples[f"samples_{k}_values"] = sim.samples[obs.kind].values
        samples[f"samples_{k}_steps"] = sim.samples[obs.kind].steps
        if isinstance(sim.observer_params[k], np.ndarray):  # an array the chunks may accumulate into (a
            samples[f"observer_state_{k}"] = sim.observer_params[k]  # correlator): kept as it stands
    meta = {"format": FORMAT, "scene": sim.scene_json, "spec": scene_json(sim.spec), "calibration": sim.calibration,
            "stiffness_rule": (sim.stiffness_rule.model_dump(mode="json") if sim.calibration else None),
            "scene_steps_done": int(scene_steps_done), "steps_run": int(sim.steps_run),
            "recorded_steps": int(sim.recorded_steps), "wall_seconds": float(sim.wall_seconds),
            "cpu_seconds": float(sim.cpu_seconds) if math.isfinite(sim.cpu_seconds) else None,
            "production_seconds": float(sim.production_seconds), "gamma_dot": float(sim.gamma_dot),
            "step": int(st.step), "integrator": st.integrator}
    tmp = path.with_name(f".{path.name}.tmp.npz")
    np.savez(tmp, positions=st.positions, diameters=st.diameters, wall=st.wall,
             box=np.array([st.Lx, st.Ly, st.strain, st.offset, np.nan if st.area is None else st.area]),
             loop_box=sim.loop_box, ids=sim.stored_ids, meta=np.array(json.dumps(meta)), **samples)
    tmp.replace(path)
    return path


def read_meta(path: str | Path) -> dict:
    with np.load(path) as f:
        meta = json.loads(str(f["meta"]))
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: not a rheosim run checkpoint of format {FORMAT}")
    return meta


def load_checkpoint(path: str | Path) -> tuple[State, dict, dict]:
    """(State, meta, arrays) of a checkpoint; :meth:`rheosim.Simulation.resume` builds the run from them."""
    meta = read_meta(path)
    with np.load(path) as f:
        Lx, Ly, strain, offset, area = (float(v) for v in f["box"])
        state = State(positions=f["positions"], diameters=f["diameters"], wall=f["wall"], Lx=Lx, Ly=Ly,
                      strain=strain, offset=offset, step=meta["step"], area=None if np.isnan(area) else area,
                      integrator=meta["integrator"])
        arrays = {name: f[name] for name in f.files}
    return state, meta, arrays
