"""The stability cases (:func:`cases`) and their runners, and :func:`run_stability_suite`."""
from __future__ import annotations

import math
from typing import Callable


from rheosim.validation.judging import Case, OUTCOMES, Result, STABLE, STOP, UNCLEAR, WRONG, ZETA_08, _g, stat_case, traj_case
from rheosim.validation.fixtures import harmonic_hessian_lmax, max_relative_overlap, packing_state, pair_gaps, relaxed_entropic_state, scene, squeezed_state, two_disks
from rheosim.validation.limits import bisect, dense_stability_limit, pair_overshoot_limit


# ----------------------------------------------------------------------------- case runners

# Short forms that the paired comparison (the error of the difference of two runs from one start)
# finds different from their dt/4 reference; independent errors had hidden it. Whether the
# difference is a dt bias or the transient of a 0.1-strain equilibration is open: each needs a
# long form that resolves it (measured 2026-12-23).
PAIRED_GAPS = {
    "phi_0.84": "paired comparison: P 787 vs 692 at dt/4 (+14 %, 3.5 paired sigma, both blockings unconverged)",
    "Pe_1e-04": "paired comparison: tau differs from dt/4 by 4.2 paired sigma (P 35.9 vs 31.7)",
}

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
    # contacts observed as in the dense entropic_log cases: the pair runs their compiled loops
    spec = scene([{"kind": "entropic_log", "eps_c": eps_c}], n=2, noise=False, contacts=True,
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
        gap = PAIRED_GAPS.get(f"phi_{phi:g}", "")
        add(Case(f"phi_{phi:g}", "phi", f"phi {phi:g}, k_n = {kn:.0e}, Pe 1, N {n}", STABLE, _phi,
                 {"phi": phi, "kn": kn, "strain": strain, "n": n}, known_gap=gap))
    for phi in (0.85, 0.88):
        add(Case(f"phi_{phi:g}_refused", "phi", f"phi {phi:g} (above jamming), N 64", STOP, _phi,
                 {"phi": phi, "kn": 1e4, "strain": 1.0}, cause=r"phi|jam", remedy=r"lower (system\.)?phi"))
    # 3. Peclet number, k_n ~ 1e3 P
    for Pe, kn, length, slow in ((1e-4, 3e4, 5.0, False), (1e-2, 3e4, 5.0, False), (1.0, 1e5, 0.5, False),
                                 (1e2, 1e7, 1.0, False), (1e4, 1e9, 1.0, False)):
        add(Case(f"Pe_{Pe:.0e}", "Pe", f"Pe {Pe:.0e}, k_n = {kn:.0e}, phi 0.8, N 64", STABLE, _pe,
                 {"Pe": Pe, "kn": kn, "length": length}, slow=slow, known_gap=PAIRED_GAPS.get(f"Pe_{Pe:.0e}", "")))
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
