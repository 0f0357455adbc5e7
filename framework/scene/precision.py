"""Run until a chosen observable reaches a target relative error (or a budget is spent).

A scene may carry::

    [precision]
    observable = "tau"        # tau, P, N1, P_iso or mu (from the stress observer)
    rel_error = 0.02          # stop when stderr/|mean| <= 2 %
    max_strain = 50.0         # budget of production strain (or max_steps for unsheared scenes)
    check_strain = 1.0        # how much more to run between checks

The production first runs the scene's ``run.strain`` (or ``run.steps``) as the minimum, then
continues in ``check_strain`` (``check_steps``) segments. The error is the block-averaging
standard error of the whole production series (mu: of the linearised series tau - mu P), so
it only trusts an estimate whose blocking converged. The outcome (reached or not, the error,
strain and seconds spent) is recorded with the results.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

from rheosim.core.statistics import mean_with_error, ratio_with_error
from rheosim.core.registry import STRESS_OBSERVER

OBSERVABLES = ("tau", "P", "N1", "P_iso", "mu")


class PrecisionSpec(BaseModel):
    """Target relative error of one observable, and the budget to reach it."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)
    observable: str = Field("tau", description=f"observable whose error is targeted: one of {', '.join(OBSERVABLES)}")
    rel_error: float = Field(..., gt=0, lt=1, description="target standard error over |mean| [-]")
    max_strain: float | None = Field(None, gt=0, description="most production strain to spend [-]")
    max_steps: int | None = Field(None, ge=1, description="most production steps to spend (unsheared scenes) [-]")
    check_strain: float = Field(1.0, gt=0, description="production strain between checks [-]")
    check_steps: int = Field(100_000, ge=1, description="production steps between checks (unsheared scenes) [-]")

    @model_validator(mode="after")
    def _check(self):
        if self.observable not in OBSERVABLES:
            raise ValueError(f"precision.observable = {self.observable!r}: choose one of {OBSERVABLES}")
        if self.max_strain is None and self.max_steps is None:
            raise ValueError("precision: give a budget, max_strain (sheared) or max_steps")
        return self


@dataclass(frozen=True)
class PrecisionOutcome:
    """What a precision-targeted run reached."""

    observable: str
    target: float
    reached: bool
    mean: float
    stderr: float
    rel_error: float
    n_eff: float
    method: str
    production_steps: int
    message: str

    def attrs(self) -> dict:
        return {"precision_observable": self.observable, "precision_target": self.target,
                "precision_reached": int(self.reached), "precision_rel_error": self.rel_error,
                "precision_message": self.message}


def estimate(sim, observable: str):
    """(mean, stderr, n_eff, method) of an observable over the recorded production samples."""
    if STRESS_OBSERVER not in sim.samples or sim.samples[STRESS_OBSERVER].values.shape[0] == 0:
        return math.nan, math.nan, math.nan, "no samples"
    v = sim.samples[STRESS_OBSERVER].values
    sxx, sxy, syy = v[:, 0], v[:, 1], v[:, 2]
    series = {"tau": -sxy, "P": syy, "N1": sxx - syy, "P_iso": 0.5 * (sxx + syy)}
    if observable == "mu":
        est = ratio_with_error(-sxy, syy)
        return float(est.mean), float(est.stderr), float(est.n_eff), str(est.method)
    est = mean_with_error(series[observable])
    return float(est.mean), float(est.stderr), float(est.n_eff), str(est.method)


def precision_steps(sim, rule: PrecisionSpec) -> tuple[int, int]:
    """(budget, segment) of ``rule`` in steps: the most recorded steps the production may reach, and
    the steps between its checks (from max_strain and check_strain when sheared)."""
    if sim.gamma_dot > 0 and rule.max_strain is not None:
        per_strain = 1.0 / (sim.gamma_dot * sim.dt)
        return int(math.ceil(rule.max_strain * per_strain)), max(1, int(math.ceil(rule.check_strain * per_strain)))
    if rule.max_steps is None:
        raise ValueError("precision: an unsheared scene needs precision.max_steps")
    return rule.max_steps, rule.check_steps


def run_to_precision(sim, rule: PrecisionSpec) -> PrecisionOutcome:
    """Continue ``sim``'s production until ``rule`` is met or its budget is spent.

    ``sim`` has run its minimum production already (``Simulation.run_scene`` does both).
    """
    if not any(o.kind == STRESS_OBSERVER for o in sim.spec.observers):
        raise ValueError("precision needs the stress observer in the scene")
    sheared = sim.gamma_dot > 0
    per_strain = 1.0 / (sim.gamma_dot * sim.dt) if sheared else math.nan
    budget, chunk = precision_steps(sim, rule)
    # the checks fall at the minimum production plus whole segments, counted from the recorded
    # steps: a run resumed inside a segment (rheosim.runtime.checkpoint) first completes it, then checks
    # exactly where the uninterrupted run did
    r = sim.spec.run
    base = r.steps if r.steps is not None else sim.steps_for_strain(r.strain)
    while True:
        into = (sim.recorded_steps - base) % chunk if sim.recorded_steps > base else 0
        if into and sim.recorded_steps < budget:
            sim.run(steps=min(chunk - into, budget - sim.recorded_steps))
            continue
        mean, err, n_eff, method = estimate(sim, rule.observable)
        rel = abs(err / mean) if mean and math.isfinite(err) else math.inf
        trusted = not method.endswith(("unconverged", "too-few-samples", "window-not-converged"))
        if trusted and rel <= rule.rel_error:
            reached = True
            break
        if sim.recorded_steps >= budget:
            reached = False
            break
        sim.run(steps=min(chunk, budget - sim.recorded_steps))
    spent = (f"strain {sim.recorded_steps / per_strain:.3g}" if sheared else f"{sim.recorded_steps} steps")
    if reached:
        msg = f"{rule.observable}: relative error {rel:.3g} <= {rule.rel_error:g} after production {spent}"
    else:
        msg = (f"{rule.observable}: relative error {rel:.3g} ({method}) still above {rule.rel_error:g} when the "
               f"budget was spent (production {spent}); raise precision.max_strain/max_steps or accept it")
    return PrecisionOutcome(rule.observable, rule.rel_error, reached, mean, err, rel, n_eff, method,
                            int(sim.recorded_steps), msg)


__all__ = ["PrecisionSpec", "PrecisionOutcome", "estimate", "run_to_precision"]
