"""How far a running sweep point has got: ``claims/<key>.progress.json``, rewritten (atomically,
at most every ``every_s`` seconds) after the chunks of the point's run, removed with its claim.
``rheosim status`` shows it beside the running point: the strain (or steps) run and planned, the
wall time so far and how old the file is. It only reads the Simulation: the run is the same with
or without it.

Fields: ``step`` (the State's step), ``scene_steps`` (steps of this point's run_scene, equilibration
included; a resumed point counts from its checkpoint's), ``strain_run`` (scene_steps gamma_dot dt),
``planned`` (:func:`planned`: equilibration, least and most steps of run_scene, steps per strain),
``wall_s`` (since the point started, its calibration included, plus its time before a resumed
checkpoint), ``updated`` (Unix time). The CPU loops write it (not the GPU ensembles).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

PROGRESS = ".progress.json"  # claims/<key> + this


def planned(sim) -> dict:
    """The run's plan in steps of its run_scene (Simulation.scene_stages): equilibration,
    equilibration + the least production, and equilibration + the [precision] budget (None without
    one; rheosim.scene.precision.precision_steps)."""
    from rheosim.scene.precision import precision_steps

    stages = sim.scene_stages()
    eq = sum(steps for steps, recorded in stages if not recorded)
    least = sum(steps for steps, recorded in stages if recorded)
    rule = sim.spec.precision
    most = None if rule is None else precision_steps(sim, rule)[0]
    return {"equilibration_steps": int(eq), "least_steps": int(eq + least),
            "most_steps": None if most is None else int(eq + most),
            "steps_per_strain": 1.0 / (sim.gamma_dot * sim.dt) if sim.gamma_dot > 0 else None}


class PointProgress:
    """Callable for ``Simulation.on_chunk``: writes the progress file, throttled to ``every_s``.
    ``started``: the point's start on the ``time.perf_counter`` clock (its calibration included),
    ``wall_before_s``: its time before a resumed checkpoint."""

    def __init__(self, path: Path, started: float | None = None, wall_before_s: float = 0.0, every_s: float = 20.0):
        self.path = Path(path)
        self.every_s = float(every_s)
        self.t0 = (time.perf_counter() if started is None else float(started)) - float(wall_before_s)
        self.plan = None
        self._last = -math.inf

    def __call__(self, sim) -> None:
        now = time.perf_counter()
        if now - self._last < self.every_s:
            return
        self._last = now
        if self.plan is None:
            self.plan = planned(sim)
        steps = int(sim.scene_steps_done)
        record = {"step": int(sim.state.step), "scene_steps": steps,
                  "strain_run": steps * float(sim.gamma_dot) * float(sim.dt), "planned": self.plan,
                  "wall_s": now - self.t0, "updated": time.time()}
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        try:
            tmp.write_text(json.dumps(record))
            tmp.replace(self.path)
        except OSError:  # a progress file is a convenience: never a reason to stop a run
            pass


def read_progress(path: Path) -> dict | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def progress_text(p: dict, now: float | None = None) -> str:
    """'strain 12.3 of 5 (at most 41) run, 35 min, updated 20 s ago' (steps for an unsheared run);
    an unreadable record: 'progress unreadable'."""
    now = time.time() if now is None else now
    try:
        plan, steps = p["planned"], p["scene_steps"]
        most = plan.get("most_steps")
        per = plan.get("steps_per_strain")
        if per:
            done = f"strain {steps / per:.3g} of {plan['least_steps'] / per:.3g}"
            done += f" (at most {most / per:.3g}) run" if most else " run"
        else:
            done = f"step {steps:,} of {plan['least_steps']:,}" + (f" (at most {most:,})" if most else "")
        return f"{done}, {p['wall_s'] / 60:.0f} min, updated {max(0.0, now - p['updated']):.0f} s ago"
    except (KeyError, TypeError, ValueError, AttributeError, ZeroDivisionError):
        return "progress unreadable"
