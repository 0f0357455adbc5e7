"""A sweep's points on the GPU: the points of one scene (the same components and N) run as one
ensemble (:func:`~rheosim.runtime.gpu_ensemble.run_scenes`), each still claimed, heart-beaten and
committed on its own, atomically, so that a killed sweep resumes as on the CPU."""
from __future__ import annotations

import time
from contextlib import ExitStack

from rheosim.runtime.calibration import calibrated_simulation
from rheosim.runtime.simulation import SimulationError
from rheosim.scene.specs import parse_scene
from rheosim.results.store import SweepStore
from rheosim.sweeps.point import commit_done, commit_error, commit_stopped, run_point
from rheosim.runtime.gpu_ensemble import run_scenes


def run_points_on_gpu(store_path: str, points: list, record) -> None:
    """Run ``points`` (those of a sweep still to do) grouped into ensembles; ``record(result, 0)``
    gets each point's {key, state, wall_time_s, message} as run_point returns it."""
    store = SweepStore.open_light(store_path)
    t0 = time.perf_counter()
    groups: dict[tuple, list] = {}
    for point in points:
        if not store.claim(point.key):
            record({"key": point.key, "state": "skipped", "wall_time_s": 0.0, "message": "held by another process"}, 0)
            continue
        try:
            sim = calibrated_simulation(parse_scene(point.scene))
        except Exception as err:  # bad parameters: recorded, the others go on
            record(commit_error(store, point, err, t0), 0)
            store.release(point.key)
            continue
        if sim.gpu_loop is None or sim.spec.precision is not None or getattr(sim.gpu_loop, "large", False):  # alone
            store.release(point.key)
            record(run_point(store_path, point), 0)
            continue
        groups.setdefault((sim.gpu_loop.key, sim.gpu_loop.n), []).append((point, sim))
    for members in groups.values():
        with ExitStack() as stack:
            for point, _ in members:
                stack.enter_context(store.heartbeat(point.key))
            try:
                errors = run_scenes([sim for _, sim in members])
            except Exception as err:  # pragma: no cover - a failure of the ensemble itself
                errors = [err] * len(members)
            for (point, sim), err in zip(members, errors):
                try:
                    if err is None:
                        record(commit_done(store, point, sim, t0), 0)
                    elif isinstance(err, SimulationError):
                        record(commit_stopped(store, point, err, t0), 0)
                    else:
                        record(commit_error(store, point, err, t0), 0)
                finally:
                    store.release(point.key)
