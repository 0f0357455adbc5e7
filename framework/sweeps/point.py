"""One point of a sweep, on the worker that runs it: claim it, run its scene (resumed from its
checkpoint, or continued from its predecessor's final state, where the sweep says so) and commit
its region of the store atomically: done with its Dataset and final state, stopped with the last
good state, or failed with the error."""
from __future__ import annotations

import json
import math
import os
import socket
import time
import traceback

import numpy as np
import xarray as xr

from rheosim.scene.specs import parse_scene, scene_json
from rheosim.results.store import SweepStore
from rheosim.scene.sweep import Point
from rheosim.core.version import __version__


def _point_kn(spec) -> float:
    kns = [p.contact_stiffness for p in spec.potentials if p.contact_stiffness is not None]
    return max(kns) if kns else math.nan


def start_of(store, after: str | None) -> tuple:
    """(start State or None, provenance attrs) of a point continuing from ``after`` (a point key)."""
    if after is None:
        return None, {"start": "fresh"}
    state = store.final_state(after)
    if state is None:
        return None, {"start": "fresh", "continued_from": "",
                      "start_note": f"its predecessor {after} did not finish: started from a fresh packing"}
    return state, {"start": "continued", "continued_from": after, "continued_from_step": int(state.step)}


def run_point(store_path: str, point: Point, after: str | None = None) -> dict:
    """Claim, run and commit one point (runs on a worker); ``after``: the key of the point whose final
    state it starts from (continuation). Returns {key, state, wall_time_s, message}."""
    from rheosim.runtime.calibration import calibrated_simulation
    from rheosim.results.point_progress import PointProgress
    from rheosim.runtime.simulation import SimulationError

    store = SweepStore.open_light(store_path)
    key = point.key
    if not store.claim(key):
        return {"key": key, "state": "skipped", "wall_time_s": 0.0, "message": "held by another process"}
    t0, cpu0 = time.perf_counter(), time.process_time()
    try:
        with store.heartbeat(key):
            try:
                start, provenance = start_of(store, after)
                scene = parse_scene(point.scene)
                cont = store.sweep.continuation
                if start is not None and cont is not None and cont.equilibration_strain is not None:
                    scene = scene.model_copy(update={"run": scene.run.model_copy(
                        update={"equilibration_strain": cont.equilibration_strain})})
                    provenance["equilibration_strain"] = cont.equilibration_strain
                sim = _resumed(store, key, scene, provenance) or calibrated_simulation(scene, state=start)
                if scene.run.checkpoint_every is not None:  # a killed sweep resumes the point from its last one
                    sim.checkpoint_to = store.resume_path(key)
                sim.on_chunk = PointProgress(store.progress_path(key), started=t0,
                                             wall_before_s=provenance.get("wall_time_before_resume_s", 0.0))
                sim.run_scene()
            except SimulationError as err:
                return commit_stopped(store, point, err, t0)
            except Exception as err:  # bad parameters, a plugin's error: recorded, the sweep goes on
                return commit_error(store, point, err, t0)
            return commit_done(store, point, sim, t0, provenance, cpu0=cpu0)
    finally:
        store.release(key)


def _resumed(store, key: str, scene, provenance: dict):
    """The point's run resumed from its checkpoint (run.checkpoint_every), when one of this very scene
    exists (a sweep killed while the point ran); else None. The provenance says from which step."""
    from rheosim.runtime.checkpoint import CheckpointError, read_meta
    from rheosim.runtime.simulation import Simulation

    path = store.resume_path(key, create=False)
    if scene.run.checkpoint_every is None or not path.exists():
        return None
    try:
        same = read_meta(path)["scene"] == scene_json(scene)
    except (OSError, ValueError, KeyError):
        same = False
    if not same:  # another start (the continuation's predecessor finished since): begin afresh
        path.unlink(missing_ok=True)
        return None
    try:
        sim = Simulation.resume(path)
    except CheckpointError as err:  # it cannot resume the run as it was: the point begins afresh, saying why
        path.unlink(missing_ok=True)
        provenance["restarted"] = str(err)
        return None
    provenance["resumed_from_step"] = int(sim.state.step)
    provenance["wall_time_before_resume_s"] = float(sim.wall_seconds)  # the runs before the checkpoint
    if math.isfinite(sim.cpu_seconds):
        provenance["cpu_time_before_resume_s"] = float(sim.cpu_seconds)
    else:  # a checkpoint written before the CPU time was kept: the point's cpu_time_s is not recorded
        provenance["cpu_time_note"] = "resumed from a checkpoint without the CPU time before it: not recorded"
    return sim


def _who() -> dict:
    return {"host": socket.gethostname(), "pid": os.getpid(), "rheosim_version": __version__}


def commit_stopped(store, point: Point, err, t0: float) -> dict:
    """Record a point whose run stopped (a SimulationError), with its last good state."""
    wall = time.perf_counter() - t0
    st = err.state
    last = xr.Dataset({"positions": (("disk", "xy"), st.positions),
                       "diameters": (("disk",), st.diameters),
                       "wall": (("disk",), st.wall.astype(np.int8))})
    attrs = {**_who(), "message": str(err), "error_type": "SimulationError", "failed_at_step": int(err.step),
             "last_good_box": json.dumps({"Lx": st.Lx, "Ly": st.Ly, "strain": st.strain,
                                          "offset": st.offset, "step": st.step}),
             "spec": scene_json(parse_scene(point.scene)),
             "wall_time_s": wall}
    store.commit(point, None, attrs, extra=last)
    return {"key": point.key, "state": "failed", "wall_time_s": wall, "message": str(err)}


def commit_error(store, point: Point, err: Exception, t0: float) -> dict:
    """Record a point that could not run (bad parameters, a plugin's error), with the traceback."""
    wall = time.perf_counter() - t0
    msg = f"{type(err).__name__}: {err}"
    attrs = {**_who(), "message": msg, "error_type": type(err).__name__, "spec": scene_json(parse_scene(point.scene)),
             "traceback": traceback.format_exc(limit=8), "wall_time_s": wall}
    store.commit(point, None, attrs)
    return {"key": point.key, "state": "failed", "wall_time_s": wall, "message": msg}


def commit_done(store, point: Point, sim, t0: float, provenance: dict | None = None, cpu0: float | None = None) -> dict:
    """Record a point's results Dataset, its bookkeeping and start (``provenance``) and its final state.
    ``cpu0``: the process's CPU clock at the point's start: ``cpu_time_s`` is then the point's
    core-seconds (this process's CPU time, plus the runs' before a resumed checkpoint), which unlike
    ``wall_time_s`` does not grow when other work shares the cores."""
    from rheosim.results.io import results_dataset

    ds = results_dataset(sim)
    prov = provenance or {}
    wall = time.perf_counter() - t0 + prov.get("wall_time_before_resume_s", 0.0)  # the whole point
    cpu = ({} if cpu0 is None or "cpu_time_note" in prov else
           {"cpu_time_s": time.process_time() - cpu0 + prov.get("cpu_time_before_resume_s", 0.0)})
    attrs = {**_who(), "wall_time_s": wall, "run_wall_time_s": float(sim.wall_seconds),
             "steps_per_second": float(sim.steps_per_second), "steps": int(sim.steps_run),
             "dt": float(sim.dt), "phi_actual": float(sim.phi), "kn": _point_kn(sim.spec), **cpu, **sim.calibration,
             **(provenance or {"start": "fresh"})}
    if (provenance or {}).get("start") == "continued":
        drift = [v for v in ("tau", "P") if v in ds and "drift" in str(ds[v].attrs.get("error_warning", ""))]
        attrs["continuation_warning"] = (
            f"{', '.join(drift)} drift between the halves of the production: the start's memory may not have "
            "been discarded; lengthen run.equilibration_strain" if drift else "")
    store.commit(point, ds, attrs, final_state=sim.state)
    store.resume_path(point.key, create=False).unlink(missing_ok=True)  # the point is whole: its checkpoint has served
    return {"key": point.key, "state": "done", "wall_time_s": wall, "message": ""}
