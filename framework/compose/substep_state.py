"""The run-time state of an adaptive integrator's sub-stepping loop between compiled chunks
(rheosim.compose.substep_loop): the controller's parameters, the persisted sub-step bookkeeping
and the noise stack, bound to the loop's arguments (SUBSTEP_ARGS) by name, saved with the State
and restored on a stop."""
from __future__ import annotations

import math

import numpy as np

from rheosim.scene.specs import SpecError


class SubstepState:
    """``ad_par`` = [tolerance, dt_min, safety, factor_min, factor_max, error_exponent];
    ``ad_f`` = [proposed h, time into the macro step, smallest and largest accepted h, error at a
    failure, sum of the accepted h, then the running sums of the time-averaged observers];
    ``ad_i`` = [draw counter, accepted, rejected, last attempt rejected, stack depth, predictor
    rebuilds]; ``st_t``, ``st_w`` the noise stack (durations, increments per disk)."""

    def __init__(self, integ, sim):
        saved = sim.state.integrator or {}
        dt = sim.dt
        dt_min = float(integ.dt_min) if integ.dt_min is not None else 1e-9 * dt
        h0 = float(integ.dt_initial) if integ.dt_initial is not None else dt
        if not dt_min <= h0 <= dt:
            raise SpecError(f"integrator: need dt_min ({dt_min:.3g}) <= dt_initial ({h0:.3g}) <= dt ({dt:.3g})")
        self.ad_par = (float(integ.tolerance), dt_min, float(integ.safety), float(integ.factor_min),
                       float(integ.factor_max), float(integ.error_exponent))
        n_avg = sum(obs.n_accumulators for obs in sim.spec.observers if obs.n_accumulators and obs.time_average)
        self.ad_f = np.array([float(saved.get("dt_next", h0)), 0.0, math.inf, 0.0, 0.0,
                              float(saved.get("time", 0.0))] + [0.0] * n_avg)
        self.ad_i = np.array([int(saved.get("draws", 0)), int(saved.get("accepted", 0)),
                              int(saved.get("rejected", 0)), int(saved.get("retried", 0)), 0,
                              int(saved.get("list_retries", 0))], dtype=np.int64)
        self.st_t = np.zeros(8)
        self.st_w = np.zeros((8, sim.state.n_mobile, 2))
        self.dt = dt

    def values(self) -> dict:
        """The sub-stepping loop's own arguments (rheosim.compose.substep_loop.SUBSTEP_ARGS), by name."""
        return {"ad_par": self.ad_par, "ad_f": self.ad_f, "ad_i": self.ad_i, "st_t": self.st_t, "st_w": self.st_w}

    def inside_step(self) -> bool:
        """A chunk stopped inside a macro step (a list overflow): its start was sampled already."""
        return bool(self.ad_f[1] > 0.0)

    def snapshot(self):
        return self.ad_f.copy(), self.ad_i.copy(), self.st_t.copy(), self.st_w.copy()

    def restore(self, snap) -> None:
        self.ad_f, self.ad_i, self.st_t, self.st_w = snap

    def returned(self, extra) -> None:
        """What run_chunk returns beyond (status, done): the noise stack, reallocated when deep."""
        self.st_t, self.st_w = extra

    def saved(self) -> dict:
        """Kept in State.integrator (a run resumed from a snapshot goes on with the same controller)."""
        return {"dt_next": float(self.ad_f[0]), "time": float(self.ad_f[5]), "draws": int(self.ad_i[0]),
                "accepted": int(self.ad_i[1]), "rejected": int(self.ad_i[2]), "retried": int(self.ad_i[3]),
                "list_retries": int(self.ad_i[5])}

    def stats(self, steps: int) -> dict:
        acc, rej = int(self.ad_i[1]), int(self.ad_i[2])
        return {"accepted": acc, "rejected": rej,
                "acceptance_rate": acc / (acc + rej) if acc + rej else math.nan,
                "mean_dt": steps * self.dt / acc if acc else math.nan,
                "min_dt": float(self.ad_f[2]) if acc else math.nan,
                "max_dt": float(self.ad_f[3]) if acc else math.nan,
                "next_dt": float(self.ad_f[0]), "time": float(self.ad_f[5]), "noise_draws": int(self.ad_i[0]),
                "list_retries": int(self.ad_i[5])}

    def stop_details(self) -> dict:
        """Fields of the status-7 message (a rejection at dt_min)."""
        e2 = float(self.ad_f[4])
        return {"dt_min": self.ad_par[1], "tol": self.ad_par[0],
                "err": math.sqrt(e2) * self.ad_par[0] if math.isfinite(e2) else math.inf}
