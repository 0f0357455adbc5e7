"""Stability suite: stiff and extreme scenes, each either stable and correct or a clear stop.

Every case builds a small scene (N = 2 .. 100), runs it briefly and classifies what the
framework did:

``stable-and-correct``
    the run finished and agrees with a reference: the same scene at a quarter of the time step,
    or Euler-Maruyama at a small dt (the mean P, tau and, for harmonic contacts, z agree within
    three combined standard errors; for deterministic cases the trajectory agrees to a stated
    tolerance), or an exact solution;
``clear-stop``
    a SpecError before anything ran, or a SimulationError whose state is a good one, with a
    message naming the cause and a remedy (each case states the words it looks for);
``silent-wrong``
    the run finished but disagrees with the reference: the worst outcome;
``unclear-stop``
    it stopped, but the message misses the cause or the remedy (or the state kept is bad).

Each case also records its cost (wall seconds, steps, ns per particle-step of the case run,
the reference excluded). Units: d = 1, eta_f = 1, kT = 1 unless a case says otherwise.

    from rheosim.stability import run_stability_suite
    results = run_stability_suite(quick=True)     # the short form, under a minute here
    for r in results:
        print(r.name, r.outcome, r.message, r.wall_s, r.steps, r.ns_per_particle_step)
"""
from __future__ import annotations

import math
import re
import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from .analysis.errors import mean_with_error
from .simulation import Simulation, SimulationError, initial_state
from .specs import SpecError, parse_scene
from .state import State

STABLE = "stable-and-correct"
STOP = "clear-stop"
WRONG = "silent-wrong"
UNCLEAR = "unclear-stop"
OUTCOMES = (STABLE, STOP, WRONG, UNCLEAR)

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


# ----------------------------------------------------------------------------- scenes and states

def scene(potentials, *, n=64, phi=0.8, kT=1.0, Pe=None, shear_rate=None, noise=True, integrator=None,
          every=10, contacts=True, seed=3, **run):
    """A scene dict of the TOML shape (stress and contacts observers sampled every ``every`` steps)."""
    system = {"n": n, "phi": phi, "kT": kT, "seed": seed}
    if Pe is not None:
        system["Pe"] = Pe
    else:
        system["shear_rate"] = 0.0 if shear_rate is None else shear_rate
    obs = [{"kind": "stress", "every": every}]
    if contacts:
        obs.append({"kind": "contacts", "every": every})
    d = {"system": system, "potentials": potentials, "observers": obs, "run": {"steps": 1, **run}}
    if noise:
        d["noise"] = {"kind": "brownian"}
    if integrator is not None:
        d["integrator"] = integrator
    return d


def pair_gaps(state: State) -> np.ndarray:
    """Gaps h = r - d_ij of every pair (i < j), Lees-Edwards minimum image (O(N^2); small N only)."""
    p, d = state.positions, state.diameters
    dx = p[:, None, :] - p[None, :, :]
    ny = np.round(dx[..., 1] / state.Ly)
    dx[..., 1] -= state.Ly * ny
    dx[..., 0] -= state.offset * ny
    dx[..., 0] -= state.Lx * np.round(dx[..., 0] / state.Lx)
    r = np.sqrt((dx ** 2).sum(-1))
    iu = np.triu_indices(len(d), 1)
    return (r - 0.5 * (d[:, None] + d[None, :]))[iu]


def max_relative_overlap(state: State) -> float:
    """Largest (d_ij - r)/d_ij over all pairs (negative: no overlap)."""
    d = state.diameters
    iu = np.triu_indices(len(d), 1)
    dij = (0.5 * (d[:, None] + d[None, :]))[iu]
    return float((-pair_gaps(state) / dij).max())


def packing_state(n, phi, seed=3) -> State:
    """The framework's own initial packing of a Lees-Edwards scene."""
    return initial_state(parse_scene(scene([{"kind": "harmonic"}], n=n, phi=phi, Pe=1.0, seed=seed,
                                           contacts=False)))


def relaxed_entropic_state(n, phi, eps_c, seed=3, steps=20_000) -> State:
    """A start without overlaps for entropic_log: the packing relaxed (unsheared, athermal) under
    the generalized entropic force (finite at contact, k_n = 1e4), which opens every contact."""
    st = packing_state(n, phi, seed)
    pre = Simulation(scene([{"kind": "generalized_entropic", "kn": 1e4, "eps_c": eps_c}], n=n, phi=phi,
                           noise=False, contacts=False), state=st)
    pre.run(steps=steps, record=False)
    out = pre.state.copy()
    out.step = 0
    if pair_gaps(out).min() <= 0:
        raise RuntimeError("relaxed_entropic_state: overlaps left")
    return out


def squeezed_state(n, phi, overlap, pairs=4, seed=3) -> State:
    """The packing with ``pairs`` disjoint neighbour pairs pushed together to r = (1 - overlap) d_ij."""
    st = packing_state(n, phi, seed)
    p, d = st.positions, st.diameters
    used: set[int] = set()
    done = 0
    for i in range(n):
        if done == pairs:
            break
        if i in used:
            continue
        dxy = p - p[i]
        dxy -= np.array([st.Lx, st.Ly]) * np.round(dxy / np.array([st.Lx, st.Ly]))
        r = np.hypot(dxy[:, 0], dxy[:, 1])
        r[i] = np.inf
        r[list(used)] = np.inf
        j = int(np.argmin(r))
        dij = 0.5 * (d[i] + d[j])
        unit = dxy[j] / r[j]
        p[j] = p[i] + unit * (1 - overlap) * dij
        p[j] -= np.array([st.Lx, st.Ly]) * np.floor(p[j] / np.array([st.Lx, st.Ly]) + 0.5)
        used.update({i, j})
        # keep the pairs apart from each other: skip the neighbours of i and j
        for k in (i, j):
            dk = p - p[k]
            dk -= np.array([st.Lx, st.Ly]) * np.round(dk / np.array([st.Lx, st.Ly]))
            used.update(np.flatnonzero(np.hypot(dk[:, 0], dk[:, 1]) < 2.0).tolist())
        done += 1
    return State(positions=p, diameters=d, Lx=st.Lx, Ly=st.Ly)


def two_disks(gap, L=10.0) -> State:
    """Two unit disks on the x axis, edge-to-edge gap ``gap`` (negative: overlap)."""
    x = 0.5 * (1.0 + gap)
    return State(positions=[[-x, 0.0], [x, 0.0]], diameters=[1.0, 1.0], Lx=L, Ly=L)


def compressed_state(n=64, seed=3, squeeze=0.97) -> State:
    """A packing above jamming: phi = 0.82 compressed affinely by ``squeeze`` (phi ~ 0.87) and
    relaxed under harmonic contacts (k_n = 1e3, athermal, unsheared); every disk is caged."""
    st = packing_state(n, 0.82, seed)
    st = State(positions=st.positions * squeeze, diameters=st.diameters, Lx=st.Lx * squeeze,
               Ly=st.Ly * squeeze)
    pre = Simulation(scene([{"kind": "harmonic", "kn": 1e3}], n=n, noise=False, contacts=False,
                           integrator={"kind": "euler_maruyama", "dt_fraction": 0.1}), state=st)
    pre.run(steps=20_000, record=False)
    out = pre.state.copy()
    out.step = 0
    return out


def harmonic_hessian_lmax(state: State, kn: float) -> float:
    """Largest eigenvalue of the Hessian of sum_contacts kn (d_ij - r)^2 / 2 [force/length]."""
    p, d = state.positions, state.diameters
    n = len(d)
    H = np.zeros((2 * n, 2 * n))
    for i in range(n):
        for j in range(i + 1, n):
            v = p[i] - p[j]
            v -= np.array([state.Lx, state.Ly]) * np.round(v / np.array([state.Lx, state.Ly]))
            r = math.hypot(*v)
            dij = 0.5 * (d[i] + d[j])
            if r >= dij:
                continue
            u = v / r
            nn = np.outer(u, u)
            k = kn * nn - kn * (dij - r) / r * (np.eye(2) - nn)
            for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                H[2 * a:2 * a + 2, 2 * b:2 * b + 2] += s * k
    return float(np.linalg.eigvalsh(H)[-1])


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
        sig = math.hypot(ea.stderr, eb.stderr)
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


# ----------------------------------------------------------------------------- case runners

def _kn_over_p(case, kn, strain):
    """Brownian harmonic disks, phi = 0.8, Pe = 1 (P ~ 90 kT/d^2), k_n set to reach k_n/P."""
    return _phi(case, 0.8, kn, strain)


def _kn_over_p_athermal(case, shear_rate, strain, kn=1e4, phi=0.8, rigid_ref=False):
    """Athermal harmonic disks (the rigid reference) sheared slowly: P ~ eta_f gamma_dot / J falls
    with the shear rate, so k_n/P reaches 10^6 at k_n = 10^4 (the time scales zeta/k_n and
    1/gamma_dot then lie 10^5 apart: 10^6 steps per percent of strain). The reference is the
    scene at dt/4, or with ``rigid_ref`` the rigid limit: k_n ten times stiffer (dt follows), whose
    P and tau must agree once k_n/P >> 1 (a different trajectory: a statistical comparison)."""
    dt = 0.05 * 3 * math.pi / (1 - phi) / kn
    t_run = strain / shear_rate
    spec = scene([{"kind": "harmonic", "kn": kn}], n=64, phi=phi, shear_rate=shear_rate, noise=False,
                 every=_every(t_run, dt))
    ref = None
    if rigid_ref:
        ref = (f"k_n = {10 * kn:.0e} (rigid limit)",
               scene([{"kind": "harmonic", "kn": 10 * kn}], n=64, phi=phi, shear_rate=shear_rate, noise=False,
                     every=_every(t_run, dt / 10)))
    return stat_case(case, spec, t_eq=0.2 * t_run, t_run=t_run, with_z=not rigid_ref, ref_scene=ref)


def _every(t_run, dt, samples=4000):
    """A sampling period giving about ``samples`` samples over t_run."""
    return max(1, int(t_run / dt / samples))


def _phi(case, phi, kn, strain, n=64):
    """Brownian harmonic disks at Pe = 1 (shear rate 1), ``strain`` of production."""
    dt = 0.05 * 3 * math.pi / (1 - phi) / kn
    spec = scene([{"kind": "harmonic", "kn": kn}], n=n, phi=phi, Pe=1.0, every=_every(strain, dt))
    return stat_case(case, spec, t_eq=0.2 * strain, t_run=strain, with_z=True)


def _pe(case, Pe, kn, length, integrator=None):
    """Brownian harmonic disks at phi = 0.8; ``length`` is a strain, or a time when Pe < 0.1."""
    t = length / Pe if Pe >= 0.1 else length
    dt_guess = 0.05 * ZETA_08 / kn if integrator is None else integrator["dt"]
    spec = scene([{"kind": "harmonic", "kn": kn}], n=64, Pe=Pe, every=_every(t, dt_guess), integrator=integrator)
    return stat_case(case, spec, t_eq=0.2 * t, t_run=t, with_z=True)


def _epsc(case, kind, eps_c, c_dt, strain, phi=0.8, Pe=0.1, integrator="euler_maruyama", ref_c=None):
    """The athermal analogue (no noise, kT = 1 the energy scale) sheared at Pe; with ``ref_c`` the
    reference is Euler-Maruyama at dt = ref_c zeta eps_c^2/kT (else the scene at dt/4)."""
    if kind == "generalized_entropic":
        pots = [{"kind": kind, "kn": 1e4, "eps_c": eps_c}]
        integ = {"kind": "euler_maruyama", "dt_fraction": c_dt}
        state = packing_state(64, phi)
        dt = c_dt * 3 * math.pi / (1 - phi) / 1e4
    else:  # entropic_log: dt = c_dt * zeta eps_c^2 / kT (the stiffness kT/h^2 at the cut-off)
        pots = [{"kind": kind, "eps_c": eps_c}]
        state = relaxed_entropic_state(64, phi, eps_c)
        dt = c_dt * 3 * math.pi / (1 - state.phi) * eps_c ** 2
        integ = {"kind": integrator, "dt": dt}
    reference = None
    if ref_c is not None:
        reference = {"kind": "euler_maruyama", "dt": ref_c * 3 * math.pi / (1 - state.phi) * eps_c ** 2}
    spec = scene(pots, n=64, phi=phi, Pe=Pe, noise=False, integrator=integ, every=_every(strain / Pe, dt))
    res = stat_case(case, spec, t_eq=0.1 / Pe, t_run=strain / Pe, state=state, reference=reference)
    res.checks["dt"] = _g(dt)
    return res


def _log_from_packing(case, integrator="euler_maruyama"):
    """entropic_log from the built-in packing, which leaves overlaps below 1 % of d_ij."""
    dt = 0.05 * ZETA_08 * 0.1 ** 2
    spec = scene([{"kind": "entropic_log", "eps_c": 0.1}], n=64, Pe=0.1, noise=False,
                 integrator={"kind": integrator, "dt": dt})
    res = traj_case(case, spec, 100, packing_state(64, 0.8), tol=1e-3)
    res.checks["min_gap_start"] = _g(float(pair_gaps(packing_state(64, 0.8)).min()))
    return res


def _log_pair(case, h0, dt, eps_c=0.1, integrator="euler_maruyama"):
    """Two free disks at gap h0 under the pure kT/h force, no shear, no noise: the exact gap is
    h(t) = sqrt(h0^2 + 4 kT t / zeta) until it reaches eps_c, where the force stops."""
    spec = scene([{"kind": "entropic_log", "eps_c": eps_c}], n=2, noise=False, contacts=False,
                 integrator={"kind": integrator, "dt": dt})
    state = two_disks(h0)
    zeta = 3 * math.pi / (1 - state.phi)
    t_end = 2.0 * zeta * (eps_c ** 2) / 4.0  # twice the time the exact gap needs to reach eps_c
    steps = int(math.ceil(t_end / dt))

    def exact(sim):
        z = sim.zeta
        t = sim.state.step * sim.dt
        h_exact = min(math.sqrt(h0 ** 2 + 4 * t / z), eps_c)
        return float(pair_gaps(sim.state)[0]), h_exact

    return traj_case(case, spec, steps, state, tol=0.05, exact=exact)


def _log_dense_dt(case, eps_c, c_dt, strain=0.05, phi=0.8):
    return _epsc(case, "entropic_log", eps_c, c_dt, strain, phi=phi)


def _overlap_start(case, pot, overlap, max_overlap=None):
    """Athermal, unsheared: a packing with 4 pairs squeezed to overlap ``overlap`` d_ij relaxes."""
    state = squeezed_state(64, 0.7, overlap)
    run = {} if max_overlap is None else {"max_overlap": max_overlap}
    spec = scene([pot], n=64, phi=0.7, noise=False, contacts=False, **run)
    kn = pot.get("kn", 1e4)
    steps = int(round(10.0 / 0.05))  # ten relaxation times zeta/(2 k_n) of a pair at dt = 0.05 zeta/k_n
    res = traj_case(case, spec, steps * 5, state, tol=1e-3)
    res.checks["max_overlap_start"] = _g(max_relative_overlap(state))
    res.checks["kn"] = kn
    return res


def _dt_explicit(case, c, phi=0.8, noise=False, strain=4.0, integrator="euler_maruyama"):
    """Sheared dense harmonic disks (k_n = 1e4, Pe = 1) with dt = c zeta / k_n; the reference is
    Euler-Maruyama at dt = min(c/4, 0.0125) zeta/k_n."""
    zk = 3 * math.pi / (1 - phi) / 1e4
    dt = c * zk
    spec = scene([{"kind": "harmonic", "kn": 1e4}], n=100, phi=phi, Pe=1.0, noise=noise,
                 integrator={"kind": integrator, "dt": dt}, every=_every(strain, dt))
    ref_dt = float(f"{min(c / 4, 0.0125) * zk:.12g}")
    return stat_case(case, spec, t_eq=0.5, t_run=strain, with_z=True,
                     reference={"kind": "euler_maruyama", "dt": ref_dt})


# ----------------------------------------------------------------------------- bisection

def _linear_growth(state: State, kn: float, c: float, steps: int = 400, eps: float = 1e-9) -> float:
    """Growth factor of a tiny perturbation over ``steps`` Euler steps at dt = c zeta/k_n, for
    harmonic contacts in ``state`` (athermal, unsheared): > 1 means linearly unstable."""
    spec = scene([{"kind": "harmonic", "kn": kn}], n=state.n_mobile, noise=False, contacts=False,
                 integrator={"kind": "euler_maruyama", "dt_fraction": c}, max_overlap=0.9, max_step=10.0,
                 max_dt_stiffness=2.0)  # probing beyond the refusal bound on purpose
    a = Simulation(spec, state=state)
    pert = state.copy()
    rng = np.random.default_rng(0)
    pert.positions = pert.positions + eps * rng.standard_normal(pert.positions.shape)
    b = Simulation(spec, state=pert)
    try:
        a.run(steps=steps)
        b.run(steps=steps)
    except SimulationError:
        return math.inf
    d = b.positions - a.positions
    d -= np.array([state.Lx, state.Ly]) * np.round(d / np.array([state.Lx, state.Ly]))
    return float(np.abs(d).max() / eps)


def bisect(stable: Callable[[float], bool], lo: float, hi: float, tol: float = 0.005) -> float:
    """Largest c in [lo, hi] with stable(c), assuming stable(lo) and not stable(hi)."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


def pair_overshoot_limit(fixed_partner: bool = False) -> tuple[float, float]:
    """Largest dt k/zeta (bisection) at which one Euler step of an overlapping pair does not
    overshoot into a gap (the overlap shrinks monotonically); returns (measured, theory).

    Two mobile disks: the overlap obeys h' = -2 k h/zeta, so the step multiplies it by
    1 - 2c: monotone for c < 1/2, stable for c < 1. A disk against a fixed partner: 1 - c,
    monotone for c < 1 and stable for c < 2 (the textbook single-contact limit).
    """
    def ok(c):
        if fixed_partner:
            # two mobile disks, each against a glued wall disk (walls boundary, no shear)
            st = State(positions=[[0.0, -2.0 + 0.99], [0.0, 2.0 - 0.99], [0.0, -2.0], [0.0, 2.0]],
                       diameters=[1.0] * 4, Lx=10.0, Ly=4.0, wall=[0, 0, -1, 1])
            sp = scene([{"kind": "harmonic", "kn": 1e4}], n=2, noise=False, contacts=False,
                       integrator={"kind": "euler_maruyama", "dt_fraction": c}, max_overlap=0.9,
                       max_dt_stiffness=2.0)
            sp["boundary"] = {"kind": "walls"}
        else:
            st = two_disks(-0.01)
            sp = scene([{"kind": "harmonic", "kn": 1e4}], n=2, noise=False, contacts=False,
                       integrator={"kind": "euler_maruyama", "dt_fraction": c}, max_overlap=0.9,
                       max_dt_stiffness=2.0)
        sim = Simulation(sp, state=st)
        sim.run(steps=1)
        p = sim.state.positions
        r = math.hypot(*(p[0] - p[2])) if fixed_partner else math.hypot(*(p[0] - p[1]))
        return r <= 1.0 + 1e-12
    return bisect(ok, 0.01, 0.999 if fixed_partner else 0.99, tol=0.002), (1.0 if fixed_partner else 0.5)


def dense_stability_limit(n=64, kn=1e4) -> tuple[float, float]:
    """Largest dt k/zeta (bisection) at which a perturbation of a compressed packing does not grow,
    and the theory 2 k/lambda_max from the packing's Hessian."""
    st = compressed_state(n)
    lmax = harmonic_hessian_lmax(st, kn)
    measured = bisect(lambda c: _linear_growth(st, kn, c) < 1.0, 0.02, 0.99, tol=0.002)
    return measured, 2.0 * kn / lmax


# ----------------------------------------------------------------------------- the cases

_STEP = r"time step|dt"
_EXPLICIT_DT = r"lower integrator\.dt(?!_fraction)"


def cases(quick: bool = True) -> list[Case]:
    """All cases; with ``quick`` the slow ones are left out."""
    c = []
    add = c.append
    # 1. contact stiffness k_n/P, Brownian harmonic, phi = 0.8, Pe = 1 (P ~ 90)
    for kn, strain, slow in ((1e4, 4.0, False), (1e5, 1.0, False), (1e6, 0.1, False), (1e6, 1.0, True),
                             (1e7, 0.02, True), (1e8, 0.004, True)):
        add(Case(f"kn_over_P_{kn:.0e}" + ("_long" if slow and kn == 1e6 else ""), "stiffness",
                 f"k_n = {kn:.0e}, phi 0.8, Pe 1, N 64, strain {strain:g}",
                 STABLE, _kn_over_p, {"kn": kn, "strain": strain}, slow=slow))
    # the rigid limit: athermal, a slow shear (P ~ 1e-2 at gamma_dot = 1e-4: k_n/P ~ 1e6)
    for gdot, strain, rigid_ref in ((1e-2, 1.0, True), (1e-4, 0.02, False)):
        against = "k_n = 1e5 (rigid limit)" if rigid_ref else "dt/4"
        add(Case(f"kn_over_P_athermal_shear_{gdot:.0e}", "stiffness",
                 f"athermal harmonic k_n = 1e4, phi 0.8, shear rate {gdot:.0e}, N 64, strain {strain:g}; "
                 f"against {against}", STABLE, _kn_over_p_athermal,
                 {"shear_rate": gdot, "strain": strain, "rigid_ref": rigid_ref}))
    # 2. area fraction
    for phi, kn, strain, n in ((0.5, 1e4, 2.0, 64), (0.7, 1e4, 2.0, 64), (0.83, 1e5, 0.5, 64),
                               (0.84, 1e5, 0.5, 100)):
        add(Case(f"phi_{phi:g}", "phi", f"phi {phi:g}, k_n = {kn:.0e}, Pe 1, N {n}", STABLE, _phi,
                 {"phi": phi, "kn": kn, "strain": strain, "n": n}))
    for phi in (0.85, 0.88):
        add(Case(f"phi_{phi:g}_refused", "phi", f"phi {phi:g} (above jamming), N 64", STOP, _phi,
                 {"phi": phi, "kn": 1e4, "strain": 1.0}, cause=r"phi|jam", remedy=r"lower (system\.)?phi"))
    # 3. Peclet number, k_n ~ 1e3 P
    for Pe, kn, length, slow in ((1e-4, 3e4, 5.0, False), (1e-2, 3e4, 5.0, False), (1.0, 1e5, 0.5, False),
                                 (1e2, 1e7, 1.0, False), (1e4, 1e9, 1.0, False)):
        add(Case(f"Pe_{Pe:.0e}", "Pe", f"Pe {Pe:.0e}, k_n = {kn:.0e}, phi 0.8, N 64", STABLE, _pe,
                 {"Pe": Pe, "kn": kn, "length": length}, slow=slow))
    add(Case("Pe_1e+04_soft_default_dt", "Pe", "Pe 1e4, k_n = 1e4, dt default", STOP, _pe,
             {"Pe": 1e4, "kn": 1e4, "length": 1.0}, cause=r"strain per step", remedy=r"lower integrator\.dt"))
    add(Case("Pe_1e+03_soft_dt_1e-6", "Pe", "Pe 1e3, k_n = 1e4, dt = 1e-6 (k_n/P ~ 0.1)", STOP, _pe,
             {"Pe": 1e3, "kn": 1e4, "length": 1.0, "integrator": {"kind": "euler_maruyama", "dt": 1e-6}},
             cause=r"overlap", remedy=r"raise k_n"))
    # 4. cut-off eps_c: the analogue (no noise) at Pe 0.1
    for eps in (0.1, 0.02, 0.005):
        add(Case(f"gen_entropic_eps_{eps:g}", "eps_c", f"generalized_entropic, eps_c {eps:g}, k_n 1e4, "
                 "phi 0.8, Pe 0.1, N 64", STABLE, _epsc,
                 {"kind": "generalized_entropic", "eps_c": eps, "c_dt": 0.05, "strain": 1.0}))
    for eps, c_dt, strain, slow, expected, gap in (
            (0.1, 0.0003, 0.2, False, STABLE, ""), (0.02, 0.01, 0.2, False, STABLE, ""),
            (0.005, 0.05, 0.2, False, STABLE, ""), (0.1, 0.0003, 1.0, True, STABLE, ""),
            # the same dt over a longer run meets a smaller gap: no step control, so it stops
            (0.005, 0.05, 1.0, True, STOP, "")):
        add(Case(f"entropic_log_eps_{eps:g}_c{c_dt:g}" + ("_long" if slow else ""), "eps_c",
                 f"entropic_log, eps_c {eps:g}, dt = {c_dt:g} zeta eps_c^2/kT, phi 0.8, Pe 0.1, N 64, "
                 f"strain {strain:g}", expected, _epsc,
                 {"kind": "entropic_log", "eps_c": eps, "c_dt": c_dt, "strain": strain},
                 slow=slow, cause=_STEP, remedy=_EXPLICIT_DT, known_gap=gap))
    # 5. the pure 1/h force near contact
    add(Case("entropic_log_dense_dt_too_large", "entropic_log",
             "entropic_log, eps_c 0.1, dt = 0.05 zeta eps_c^2/kT, phi 0.8, Pe 0.1", STOP, _log_dense_dt,
             {"eps_c": 0.1, "c_dt": 0.05}, cause=r"gap", remedy=_EXPLICIT_DT))
    add(Case("entropic_log_eps_0.005_dt_too_large", "entropic_log",
             "entropic_log, eps_c 0.005, dt = 1.0 zeta eps_c^2/kT, phi 0.8, Pe 0.1", STOP, _log_dense_dt,
             {"eps_c": 0.005, "c_dt": 1.0}, cause=r"gap|" + _STEP, remedy=_EXPLICIT_DT))
    add(Case("entropic_log_from_overlapping_packing", "entropic_log",
             "entropic_log from the built-in packing (overlaps < 1 %)", STOP, _log_from_packing, {},
             cause=r"overlap|contact|touch", remedy=r"without overlaps|no overlap|generalized_entropic"))
    for h0, dt, expected, gap in ((1e-2, 1e-5, STABLE, ""), (1e-3, 1e-6, STABLE, ""),
                                  (1e-5, 2e-5, STOP, ""), (1e-6, 1e-5, STOP, "")):
        add(Case(f"entropic_log_pair_gap_{h0:.0e}", "entropic_log",
                 f"two disks, gap {h0:.0e} d, dt {dt:.0e}, eps_c 0.1 (exact: sqrt(h0^2 + 4kT t/zeta))",
                 expected, _log_pair, {"h0": h0, "dt": dt}, cause=r"gap|step", remedy=_EXPLICIT_DT,
                 known_gap=gap))
    # 6. large overlaps at the start
    add(Case("overlap_0.4_start_default_bound", "overlap", "harmonic k_n 1e4, 4 pairs at overlap 0.4 d_ij, "
             "run.max_overlap 0.3", STOP, _overlap_start, {"pot": {"kind": "harmonic", "kn": 1e4}, "overlap": 0.4},
             cause=r"initial|start|given state", remedy=r"max_overlap|relax"))
    for pot, ov in (({"kind": "harmonic", "kn": 1e4}, 0.3), ({"kind": "harmonic", "kn": 1e4}, 0.5),
                    ({"kind": "generalized_entropic", "kn": 1e4, "eps_c": 0.1}, 0.5)):
        add(Case(f"overlap_{ov:g}_start_{pot['kind']}", "overlap",
                 f"{pot['kind']} k_n 1e4, 4 pairs at overlap {ov:g} d_ij, run.max_overlap 0.6", STABLE,
                 _overlap_start, {"pot": pot, "overlap": ov, "max_overlap": 0.6}))
    # 7. dt against the stiffness (explicit integrator.dt = c zeta/k_n), dense sheared harmonic
    # run.max_dt_stiffness (default 0.3) refuses everything above 0.3 before it runs
    add(Case("dt_0.4_zeta_over_k_athermal_long", "dt", "harmonic k_n 1e4, phi 0.8, Pe 1, N 100, athermal, "
             "integrator.dt = 0.4 zeta/k_n, strain 20", STOP, _dt_explicit, {"c": 0.4, "strain": 20.0},
             slow=True, cause=r"too large", remedy=r"largest stable dt|" + _EXPLICIT_DT))
    for cdt, expected, gap, noise in ((0.2, STABLE, "", False), (0.4, STOP, "", False),
                                      (0.35, STOP, "", True),
                                      (0.6, STOP, "", False), (0.8, STOP, "", False),
                                      (0.8, STOP, "", True), (1.0, STOP, "", False),
                                      (1.5, STOP, "", False)):
        tag = "brownian" if noise else "athermal"
        add(Case(f"dt_{cdt:g}_zeta_over_k_{tag}", "dt", f"harmonic k_n 1e4, phi 0.8, Pe 1, N 100, {tag}, "
                 f"integrator.dt = {cdt:g} zeta/k_n", expected, _dt_explicit, {"c": cdt, "noise": noise},
                 cause=r"too large", remedy=r"largest stable dt|" + _EXPLICIT_DT, known_gap=gap))
    # 8. the adaptive integrator (adaptive_heun: embedded Heun-Euler, dt is the macro step)
    AH = "adaptive_heun"
    add(Case("adaptive_entropic_log_eps_0.1", "adaptive", "adaptive_heun, entropic_log eps_c 0.1, macro dt = "
             "0.05 zeta eps_c^2/kT, phi 0.8, Pe 0.1, N 64, strain 0.2; reference EM at 1e-4 zeta eps_c^2/kT",
             STABLE, _epsc, {"kind": "entropic_log", "eps_c": 0.1, "c_dt": 0.05, "strain": 0.2,
                             "integrator": AH, "ref_c": 1e-4}))
    add(Case("adaptive_entropic_log_eps_0.005", "adaptive", "adaptive_heun, entropic_log eps_c 0.005, macro dt = "
             "1.0 zeta eps_c^2/kT, phi 0.8, Pe 0.1, N 64, strain 0.2; reference EM at 0.0125 zeta eps_c^2/kT",
             STABLE, _epsc, {"kind": "entropic_log", "eps_c": 0.005, "c_dt": 1.0, "strain": 0.2,
                             "integrator": AH, "ref_c": 0.0125}))
    for h0, dt in ((1e-5, 2e-5), (1e-6, 1e-5)):
        add(Case(f"adaptive_entropic_log_pair_gap_{h0:.0e}", "adaptive",
                 f"adaptive_heun, two disks, gap {h0:.0e} d, macro dt {dt:.0e}, eps_c 0.1 (exact reference)",
                 STABLE, _log_pair, {"h0": h0, "dt": dt, "integrator": AH}))
    add(Case("adaptive_entropic_log_from_overlapping_packing", "adaptive",
             "adaptive_heun, entropic_log from the built-in packing (overlaps < 1 %)", STOP, _log_from_packing,
             {"integrator": AH}, cause=r"overlap", remedy=r"without overlaps|no overlap|generalized_entropic"))
    for cdt, noise in ((0.8, False), (0.8, True), (1.5, False)):
        tag = "brownian" if noise else "athermal"
        add(Case(f"adaptive_dt_{cdt:g}_zeta_over_k_{tag}", "adaptive",
                 f"adaptive_heun, harmonic k_n 1e4, phi 0.8, Pe 1, N 100, {tag}, macro dt = {cdt:g} zeta/k_n; "
                 "reference EM at 0.0125 zeta/k_n", STABLE, _dt_explicit,
                 {"c": cdt, "noise": noise, "integrator": AH}))
    return [x for x in c if not (quick and x.slow)]


def run_stability_suite(quick: bool = True, names: list[str] | None = None,
                        progress: Callable[[Result], None] | None = None) -> list[Result]:
    """Run every case (the short form when ``quick``), optionally only those in ``names``."""
    out = []
    for case in cases(quick):
        if names is not None and case.name not in names:
            continue
        res = case()
        out.append(res)
        if progress is not None:
            progress(res)
    return out


__all__ = ["Case", "Result", "OUTCOMES", "STABLE", "STOP", "WRONG", "UNCLEAR", "cases",
           "run_stability_suite", "pair_overshoot_limit", "dense_stability_limit", "bisect",
           "pair_gaps", "harmonic_hessian_lmax"]
