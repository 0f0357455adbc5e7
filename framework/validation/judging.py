"""Outcomes of a stability case (stable-and-correct, clear-stop, silent-wrong, unclear-stop),
and the runs that decide them: timed statistics against a reference, trajectories, stops
judged by the words of their message."""
from __future__ import annotations

import math
import re
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from rheosim.core.statistics import mean_with_error
from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.scene.specs import SpecError
from rheosim.core.state import State
from rheosim.validation.fixtures import pair_gaps


STABLE = "stable-and-correct"
STOP = "clear-stop"
WRONG = "silent-wrong"
UNCLEAR = "unclear-stop"
UNRESOLVED = "stable-unresolved"  # ran without a stop; the comparison cannot resolve RESOLUTION
OUTCOMES = (STABLE, STOP, WRONG, UNCLEAR, UNRESOLVED)

ZETA_08 = 3 * math.pi / (1 - 0.8)  # drag at phi = 0.8 [force time/length]


@dataclass
class Result:
    """What one case gave. ``checks``: the numbers the verdict rests on."""

    name: str
    group: str
    params: str
    expected: str
    outcome: str
    message: str = ""
    wall_s: float = 0.0
    steps: int = 0
    ns_per_particle_step: float = math.nan
    ref_wall_s: float = 0.0
    checks: dict = field(default_factory=dict)
    note: str = ""
    known_gap: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Case:
    """One case: ``run(case) -> Result``; ``slow`` cases run only in the full suite."""

    name: str
    group: str
    params: str
    expected: str
    run: Callable
    kwargs: dict = field(default_factory=dict)
    slow: bool = False
    cause: str = ""  # regex the stop message must contain (case-insensitive)
    remedy: str = ""
    known_gap: str = ""  # why the framework currently misses the expected outcome, if it does

    def __call__(self) -> Result:
        res = self.run(self, **self.kwargs)
        res.known_gap = self.known_gap
        return res


# ----------------------------------------------------------------------------- running and judging

def _with_dt_over(spec: dict, factor: float) -> dict:
    """The scene with its time step divided by ``factor`` and the sampling period scaled to match."""
    spec = {**spec, "integrator": dict(spec.get("integrator") or {"kind": "euler_maruyama"})}
    integ = spec["integrator"]
    if integ.get("dt") is not None:
        integ["dt"] = float(f"{integ['dt'] / factor:.12g}")
    else:
        integ["dt_fraction"] = float(f"{integ.get('dt_fraction', 0.05) / factor:.12g}")
    spec["observers"] = [{**o, "every": int(round(o["every"] * factor))} for o in spec["observers"]]
    return spec


def _timed_run(sim: Simulation, t_eq: float, t_run: float):
    """Run t_eq (unrecorded) then t_run (recorded), in time units; return (wall s, steps)."""
    t0 = time.perf_counter()
    n_eq = int(round(t_eq / sim.dt))
    n_run = max(1, int(round(t_run / sim.dt)))
    if n_eq:
        sim.run(steps=n_eq, record=False)
    sim.run(steps=n_run)
    return time.perf_counter() - t0, n_eq + n_run


def _series(sim: Simulation, with_z: bool) -> dict[str, np.ndarray]:
    s = sim.samples["stress"].values
    out = {"P": s[:, 2], "tau": -s[:, 1]}
    if with_z and "contacts" in sim.samples:
        out["z"] = sim.samples["contacts"].values[:, 0]
    return out


def _judge_stop(case: Case, res: Result, err: Exception, sim: Simulation | None) -> Result:
    msg = str(err)
    res.message = msg.splitlines()[0] if msg else type(err).__name__
    res.checks["error"] = type(err).__name__
    ok_words = bool(re.search(case.cause, msg, re.I)) and bool(re.search(case.remedy, msg, re.I))
    res.checks["cause_named"] = bool(re.search(case.cause, msg, re.I))
    res.checks["remedy_named"] = bool(re.search(case.remedy, msg, re.I))
    good_state = True
    if isinstance(err, SimulationError):
        st = err.state
        good_state = bool(np.all(np.isfinite(st.positions))) and st.step <= err.step
        if sim is not None:
            good_state = good_state and np.array_equal(sim.state.positions, st.positions)
        res.checks["stop_step"] = int(err.step)
        res.checks["kept_step"] = int(st.step)
    res.checks["good_state"] = good_state
    res.outcome = STOP if (ok_words and good_state) else UNCLEAR
    return res


def _cost(res: Result, wall: float, steps: int, n: int) -> None:
    res.wall_s = round(wall, 3)
    res.steps = int(steps)
    res.ns_per_particle_step = round(wall / max(steps, 1) / n * 1e9, 1) if steps else math.nan


def _try_build(case, res, spec, state):
    try:
        sim = Simulation(spec, state=state)
    except SpecError as err:  # a scene refused before anything runs (the packing too: system.phi)
        _judge_stop(case, res, err, None)
        return None
    _warm(spec, state)
    return sim


def _warm(spec, state) -> None:
    """Load (or compile) the scene's loop with a throwaway one-step run, so that the case's cost
    is the steady cost, not the first call's compilation."""
    try:
        Simulation(spec, state=state).run(steps=1)
    except SimulationError:
        pass


_REFERENCES: dict = {}


def _reference(spec, state, run):
    """A reference run, memoised by (scene, start state, lengths): cases that share it run it once."""
    import json

    st_key = None if state is None else (state.positions.tobytes(), state.diameters.tobytes(), state.Lx,
                                         state.Ly, state.step)
    key = (json.dumps(spec, sort_keys=True), st_key, run)
    if key not in _REFERENCES:
        ref = Simulation(spec, state=state)
        t0 = time.perf_counter()
        try:
            if run[0] == "t":
                _timed_run(ref, run[1], run[2])
            else:
                ref.run(steps=run[1])
            _REFERENCES[key] = (ref, time.perf_counter() - t0, None)
        except SimulationError as err:
            _REFERENCES[key] = (ref, time.perf_counter() - t0, err)
    return _REFERENCES[key]


def _with_integrator(spec: dict, integrator: dict, every_factor: float) -> dict:
    """The scene with another integrator (a reference), sampling ``every_factor`` times as often in steps."""
    spec = {**spec, "integrator": dict(integrator)}
    spec["observers"] = [{**o, "every": max(1, int(round(o["every"] * every_factor)))} for o in spec["observers"]]
    return spec


RESOLUTION = 0.05  # a stat_case verdict must resolve a 5 % difference at its sigmas (paired)


def stat_case(case: Case, spec: dict, t_eq: float, t_run: float, state=None, with_z=False,
              ref_factor: float = 4.0, sigmas: float = 3.0, reference: dict | None = None,
              ref_scene: tuple[str, dict] | None = None) -> Result:
    """Run ``spec`` and the same scene at dt / ref_factor (or with the ``reference`` integrator, an
    explicit dt; or ``ref_scene`` = (label, another scene)); compare the means of P, tau (and z)."""
    res = Result(case.name, case.group, case.params, case.expected, UNCLEAR)
    sim = _try_build(case, res, spec, state)
    if sim is None:
        return res
    res.checks["dt_k_over_zeta"] = _dt_k_over_zeta(sim)
    try:
        wall, steps = _timed_run(sim, t_eq, t_run)
    except SimulationError as err:
        _cost(res, sim.wall_seconds, sim.steps_run, sim.state.n_mobile)
        return _judge_stop(case, res, err, sim)
    _cost(res, wall, steps, sim.state.n_mobile)
    _adaptive_stats(res, sim)
    if ref_scene is not None:
        res.checks["reference"], ref_spec = ref_scene
    elif reference is None:
        ref_spec = _with_dt_over(spec, ref_factor)
    else:
        ref_spec = _with_integrator(spec, reference, sim.dt / reference["dt"])
        res.checks["reference"] = f"{reference['kind']} dt {reference['dt']:.3g}"
    ref, ref_wall, err = _reference(ref_spec, state, ("t", t_eq, t_run))
    res.ref_wall_s = round(ref_wall, 3)
    if err is not None:
        res.outcome = UNCLEAR
        res.message = "the run finished but its reference stopped: " + str(err).splitlines()[0]
        res.checks["reference_stopped"] = True
        return res
    a, b = _series(sim, with_z), _series(ref, with_z)
    worst = 0.0
    for key in a:
        ea, eb = mean_with_error(a[key]), mean_with_error(b[key])
        # paired: the two runs share their start (and, athermal, all their dynamics at first), so
        # the error of the difference comes from the difference series (same sampling times)
        m = min(a[key].size, b[key].size)
        ed = mean_with_error(a[key][:m] - b[key][:m])
        sig = ed.stderr
        res.checks[key + "_independent_sigma"] = _g(math.hypot(ea.stderr, eb.stderr))
        res.checks[key + "_paired_sigma"] = _g(sig)
        dev = abs(ea.mean - eb.mean) / sig if sig > 0 else (0.0 if ea.mean == eb.mean else math.inf)
        res.checks[key] = _g(ea.mean)
        res.checks[key + "_err"] = _g(ea.stderr)
        res.checks[key + "_ref"] = _g(eb.mean)
        res.checks[key + "_ref_err"] = _g(eb.stderr)
        res.checks[key + "_dev_sigma"] = round(dev, 2)
        if not (ea.method.startswith("blocking") and eb.method.startswith("blocking")) or \
                ":" in ea.method + eb.method:
            res.checks[key + "_method"] = f"{ea.method} / {eb.method}"
        worst = max(worst, dev)
    kn = _kn(spec)
    if kn and res.checks.get("P", 0) > 0:
        res.checks["kn_over_P"] = _g(kn / res.checks["P"])
    res.checks["worst_dev_sigma"] = round(worst, 2)
    res.outcome = STABLE if worst <= sigmas else WRONG
    # a comparison that cannot resolve a RESOLUTION difference (3 paired sigma), or whose paired
    # error did not converge, says so instead of passing
    blind = [k for k in a if not res.checks[k + "_ref"] or
             sigmas * res.checks[k + "_paired_sigma"] > RESOLUTION * abs(res.checks[k + "_ref"])]
    res.checks["resolves"] = not blind
    if res.outcome == STABLE and blind:
        res.outcome = UNRESOLVED
        res.message = (f"no stop, but cannot resolve a {RESOLUTION:.0%} difference in {', '.join(blind)} at "
                       f"{sigmas:g} paired sigma: stable, correctness not shown (lengthen the run)")
        return res
    which = f"dt/{ref_factor:g}" if reference is None else res.checks["reference"]
    res.message = "" if res.outcome == STABLE else \
        f"no stop, but {max((k for k in a), key=lambda k: res.checks[k + '_dev_sigma'])} differs from " \
        f"the reference ({which}) by {worst:.1f} sigma"
    return res


def traj_case(case: Case, spec: dict, steps: int, state: State, tol: float, ref_factor: float = 4.0,
              exact: Callable | None = None) -> Result:
    """Deterministic: run ``steps`` at dt and (steps * ref_factor) at dt / ref_factor from ``state``;
    pass when the final positions differ by at most ``tol`` d (or, with ``exact(sim)`` giving
    (measured, exact), when they differ by at most ``tol`` relative)."""
    res = Result(case.name, case.group, case.params, case.expected, UNCLEAR)
    sim = _try_build(case, res, spec, state)
    if sim is None:
        return res
    res.checks["dt_k_over_zeta"] = _dt_k_over_zeta(sim)
    t0 = time.perf_counter()
    try:
        sim.run(steps=steps)
    except SimulationError as err:
        _cost(res, sim.wall_seconds, sim.steps_run, sim.state.n_mobile)
        return _judge_stop(case, res, err, sim)
    _cost(res, time.perf_counter() - t0, steps, sim.state.n_mobile)
    _adaptive_stats(res, sim)
    if exact is not None:
        got, want = exact(sim)
        dev = abs(got - want) / abs(want)
        res.checks.update(measured=_g(got), exact=_g(want), rel_dev=_g(dev), tol=tol)
        ok = dev <= tol
        what = f"{got:.4g} against the exact {want:.4g}"
    else:
        ref, ref_wall, err = _reference(_with_dt_over(spec, ref_factor), state,
                                        ("n", int(round(steps * ref_factor))))
        res.ref_wall_s = round(ref_wall, 3)
        if err is not None:
            res.outcome = UNCLEAR
            res.message = "the run finished but its reference stopped: " + str(err).splitlines()[0]
            return res
        dr = sim.positions - ref.positions
        dr -= np.array([sim.state.Lx, sim.state.Ly]) * np.round(dr / np.array([sim.state.Lx, sim.state.Ly]))
        moved = state.positions - sim.positions
        moved -= np.array([sim.state.Lx, sim.state.Ly]) * np.round(moved / np.array([sim.state.Lx, sim.state.Ly]))
        dev = float(np.abs(dr).max())
        res.checks.update(max_dr=_g(dev), max_moved=_g(float(np.abs(moved).max())), tol=tol,
                          min_gap=_g(float(pair_gaps(sim.state).min())),
                          min_gap_ref=_g(float(pair_gaps(ref.state).min())))
        ok = dev <= tol
        what = f"positions differ from the dt/{ref_factor:g} run by {dev:.3g} d"
    res.outcome = STABLE if ok else WRONG
    res.message = "" if ok else f"no stop, but {what}"
    return res


def _adaptive_stats(res: Result, sim: Simulation) -> None:
    stats = getattr(sim, "integrator_stats", {}) or {}
    if stats:
        res.checks["accepted"] = stats["accepted"]
        res.checks["rejected"] = stats["rejected"]
        res.checks["min_substep"] = _g(stats["min_dt"])
        res.checks["mean_substep"] = _g(stats["mean_dt"])


def _dt_k_over_zeta(sim: Simulation) -> float:
    ks = [p.stiffness(sim.context) for p in sim.spec.potentials]
    ks = [k for k in ks if k is not None]
    return _g(sim.dt * max(ks) / sim.zeta) if ks else math.nan


def _kn(spec: dict) -> float:
    return max((p.get("kn", 0.0) for p in spec["potentials"]), default=0.0)


def _g(x: float, digits: int = 4) -> float:
    """Round to ``digits`` significant figures (for the record)."""
    x = float(x)
    if x == 0 or not math.isfinite(x):
        return x
    return float(f"{x:.{digits}g}")
