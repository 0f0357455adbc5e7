"""The run-time state of a hard-core integrator's collision step between compiled chunks
(rheosim.compose.collisions): its parameters, its counts (kept with the State, in the Dataset)
and the per-pair separations of the last step, bound to the loop's arguments (COLLISION_ARGS)."""
from __future__ import annotations

import math

import numpy as np


class CollisionState:
    """``col_par`` = [tolerance, max_sweeps, the overlap a stopped step left]; ``col_i`` = [pairs
    pushed, sweeps, most sweeps in one step, steps, list rebuilds inside a step]; ``imp``: each listed pair's separation made in
    the step [d], as long as the list can grow (the neighbour list's capacity)."""

    def __init__(self, integ, sim):
        saved = sim.state.integrator or {}
        self.col_par = np.array([float(integ.tolerance), float(integ.max_sweeps), 0.0])
        self.col_i = np.array([int(saved.get("pushes", 0)), int(saved.get("sweeps", 0)),
                               int(saved.get("max_sweeps_in_a_step", 0)), int(saved.get("steps", 0)),
                               int(saved.get("list_rebuilds", 0))], dtype=np.int64)
        self.sim = sim

    def values(self) -> dict:
        """The collision step's loop arguments by name (``imp`` sized with the list, which may have grown)."""
        if getattr(self, "imp", None) is None or self.imp.size != self.sim.list_capacity:
            self.imp = np.zeros(self.sim.list_capacity)
        return {"col_par": self.col_par, "col_i": self.col_i, "imp": self.imp}

    def inside_step(self) -> bool:
        return False

    def snapshot(self):
        return self.col_i.copy()

    def restore(self, snap) -> None:
        self.col_i[:] = snap

    def returned(self, extra) -> None:
        """Nothing beyond (status, done)."""

    def saved(self) -> dict:
        """Kept in State.integrator: the counts go on in a run resumed from a snapshot."""
        pushes, sweeps, most, steps, rebuilds = (int(v) for v in self.col_i)
        return {"pushes": pushes, "sweeps": sweeps, "max_sweeps_in_a_step": most, "steps": steps,
                "list_rebuilds": rebuilds}

    def stats(self, steps: int) -> dict:
        """The collision step's counts: pairs parted (in all sweeps), the mean and largest sweeps per step."""
        pushes, sweeps, most, nsteps, rebuilds = (int(v) for v in self.col_i)
        return {"collision_pushes": pushes, "collision_steps": nsteps,
                "collision_pushes_per_step": pushes / nsteps if nsteps else math.nan,
                "collision_sweeps_per_step": sweeps / nsteps if nsteps else math.nan,
                "collision_max_sweeps": most, "collision_list_rebuilds": rebuilds}

    def stop_details(self) -> dict:
        """Fields of the status-8 message."""
        worst, sweeps = float(self.col_par[2]), int(self.col_par[1])
        what = (f"left an overlap of {worst:.3g} d_ij after integrator.max_sweeps = {sweeps} sweeps" if worst >= 0 else
                "needed its neighbour list rebuilt inside a step, and the list was full" if worst == -1.0 else
                "moved the disks further than the skin even after rebuilding its neighbour list 8 times in a step "
                "(raise run.skin)")
        return {"what": what, "tol": float(self.col_par[0])}
