"""How far a running sweep point has got: ``claims/<key>.progress.json``, rewritten (atomically,
at most every ``every_s`` seconds) after the chunks of the point's run, removed with its claim.
``rheosim status`` shows it beside the running point: the strain (or steps) run and planned, the
wall time so far and how old the file is. It only reads the Simulation: the run is the same with
or without it.

Fields: ``step`` (the State's step), ``scene_steps`` (steps of this point's run_scene, equilibration
included; a resumed point counts from its checkpoint's), ``strain_run`` (scene_steps gamma_dot dt),
``planned`` (equilibration_strain, strain, max_strain of [precision], or steps), ``wall_s`` (since
the point started, plus its time before a resumed checkpoint), ``updated`` (Unix time).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

PROGRESS = ".progress.json"  # claims/<key> + this


def planned(scene) -> dict:
    """The run's plan: strains (sheared), or steps (an unsheared scene), and precision's most."""
    run = scene.run
    out = {k: getattr(run, k) for k in ("equilibration_strain", "strain", "equilibration_steps", "steps")
           if getattr(run, k, None) is not None}
    if scene.precision is not None:
        out["max_strain"] = scene.precision.max_strain
    return out


class PointProgress:
    """Callable for ``Simulation.on_chunk``: writes the progress file, throttled to ``every_s``."""

    def __init__(self, path: Path, scene, wall_before_s: float = 0.0, every_s: float = 20.0):
        self.path = Path(path)
        self.plan = planned(scene)
        self.every_s = float(every_s)
        self.t0 = time.perf_counter() - float(wall_before_s)
        self._last = -math.inf

    def __call__(self, sim) -> None:
        now = time.perf_counter()
        if now - self._last < self.every_s:
            return
        self._last = now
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
    """'strain 12.3 run (1 + 4 ... 40 planned), 35 min, 20 s ago' (or steps for an unsheared run)."""
    now = time.time() if now is None else now
    plan = p.get("planned", {})
    if "strain" in plan:
        most = f" ... {plan['max_strain']:g}" if "max_strain" in plan else ""
        done = f"strain {p['strain_run']:.3g} run ({plan.get('equilibration_strain', 0):g} + {plan['strain']:g}{most} planned)"
    else:
        total = plan.get("equilibration_steps", 0) + plan.get("steps", 0)
        done = f"step {p['scene_steps']:,} of {total:,}"
    return f"{done}, {p['wall_s'] / 60:.0f} min, updated {max(0.0, now - p['updated']):.0f} s ago"
