"""Hard disks (heyes_melrose) against soft contacts (harmonic, Euler-Maruyama) at one Brownian
corner, side by side in one process on one thread (issue 19, item 3): the core-seconds each needs
to reach the statistical error in P and mu of the soft run at the paper's setting (k_n = 10^4 P),
each at a setting whose systematic error is under ``--bound`` (1 %).

    NUMBA_NUM_THREADS=1 python benchmarks/bench_hard_disks.py [--phi 0.82] [--pe 0.01] [--n 200]
                                                              [--strain 8] [--bridge-dts 1e-3] [--json out.json]

What runs (N, phi, Pe and seed of the stiffness study, one strain of equilibration each):

1. **hard**: the hard-disk validation's dt ladder (``--dts``), each dt for ``--strain`` strains;
   the limit dt -> 0 from the weighted fit q = a + b dt^1/2 (``fit_dt_limit``). Its systematic
   error is that of the law (at rest, phi = 0.75, the free exponent was 0.37 +- 0.03 and its
   limit within 0.7 sigma of the sqrt fit's: docs/validation.md); its statistical error is the
   fit's, and its cost the ladder's core-seconds.
2. **soft** at the paper's setting: k_n = 10^4 P (the stiffness study's calibrated k_n for the
   corner, from docs/stiffness_study.json), dt = 0.05 zeta/k_n, ``--strain`` strains: P and mu with
   their errors (the errors to reach), ns per particle-step, steps per strain.
3. The soft setting for the bound: the soft run's shift from the hard limit, delta = 1 -
   P_soft/P_hard, sets k_n/P = 10^4 (delta/bound)^2, the sqrt law in k_n, the fastest approach the
   stiffness study measured (an approach that is slower, as at phi = 0.82, needs more: so this is
   a lower bound on the soft cost). Its ns per particle-step is measured by a short run at that
   k_n from the soft run's last state; its steps per strain grow as k_n.
4. Core-seconds to the soft run's errors, every run's equilibration counted once: soft at the
   bound's setting, its per-strain cost times the same strains (the error per strain is taken as
   the physics', the same at both k_n); hard, the ladder's equilibration plus its production
   strains times (limit error / target error)^2. Printed per observable with the ratio
   soft/hard, and as one JSON line (``--json`` writes it to a file too).
5. ``--bridge-dts``: heyes_melrose_bridge (the contacts within a step, on the Brownian bridge) at
   each of these dt, one run each and no extrapolation: its deviation from the ladder's limit (its
   dt bias, as far as the two errors resolve it) and its core-seconds to the same target, with the
   ratios to soft and to the ladder.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import rheosim  # noqa: E402
from rheosim.analysis.rigid_limit import fit_dt_limit  # noqa: E402

DOCS = Path(__file__).resolve().parents[1] / "docs"
OBSERVABLES = ("P", "mu")
EQUILIBRATION = 1.0  # strains before the measurement, in every run (and counted in its cost)
MAX_SWEEPS = 100_000  # the first step parts the packing's overlaps: many sweeps (as the validation)


def study_kn(phi: float, pe: float, n: int) -> float | None:
    """The stiffness study's calibrated k_n at k_n/P = 10^4 for this Brownian corner (None if not run)."""
    rec = json.loads((DOCS / "stiffness_study.json").read_text())
    if rec["meta"]["n"] != n:
        return None
    for p in rec["points"]:
        if (p["system"], p["phi"], p["Pe"], p["kn_over_P_target"]) == ("brownian", phi, pe, 1e4):
            return float(p["kn"])
    return None


def measured(sim, wall: float) -> dict:
    ds = rheosim.results_dataset(sim)
    out = {"core_seconds": wall, "steps": int(sim.steps_run), "dt": float(sim.dt),
           "ns_per_particle_step": 1e9 * wall / (sim.steps_run * sim.state.n_mobile),
           "steps_per_strain": 1.0 / (sim.gamma_dot * sim.dt)}
    for name in OBSERVABLES:
        out[name] = float(ds[name].values.ravel()[0])
        out[f"{name}_err"] = float(ds[f"{name}_err"].values.ravel()[0])
    return out


def run_scene(spec: dict):
    sim = rheosim.Simulation(spec)
    sim.compile()
    t0 = time.perf_counter()
    sim.run_scene()
    return sim, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--phi", type=float, default=0.82)
    ap.add_argument("--pe", type=float, default=0.01)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--strain", type=float, default=8.0, help="strains per run, after one of equilibration")
    ap.add_argument("--dts", type=float, nargs="+", default=[1e-3, 2.5e-4, 6.25e-5], help="the hard dt ladder")
    ap.add_argument("--bridge-dts", type=float, nargs="*", default=[],
                    help="also run heyes_melrose_bridge at these dt (one run each, no ladder), against the ladder's limit")
    ap.add_argument("--bound", type=float, default=0.01, help="systematic error allowed [relative]")
    ap.add_argument("--probe-steps", type=int, default=100_000, help="steps of the soft rate probe at the bound's k_n")
    ap.add_argument("--json", default=None, help="also write the JSON record here")
    ap.add_argument("--summary", default=None, help="rerun nothing: derive and print the numbers of this record")
    args = ap.parse_args(argv)
    if args.summary:
        return report(json.loads(Path(args.summary).read_text()), args.json)
    base = {"system": {"n": args.n, "phi": args.phi, "kT": 1.0, "Pe": args.pe, "seed": 1}, "noise": {"kind": "brownian"},
            "run": {"equilibration_strain": EQUILIBRATION, "strain": args.strain, "chunk": 200_000, "progress": False}}

    def hard_run(kind: str, dt: float) -> dict:
        every = max(5, int(1.0 / (args.pe * dt) / 200))
        spec = {**base, "potentials": [{"kind": "hard_core"}],
                "integrator": {"kind": kind, "dt": dt, "max_sweeps": MAX_SWEEPS},
                "observers": [{"kind": "stress", "every": every}]}
        sim, wall = run_scene(spec)
        r = measured(sim, wall)
        print(f"{kind} dt = {dt:g}: {r['ns_per_particle_step']:.1f} ns/particle-step, {r['steps_per_strain']:.3g} "
              f"steps/strain, {wall:.0f} core-s; P = {r['P']:.4g} ± {r['P_err']:.2g}, mu = {r['mu']:.4f} ± {r['mu_err']:.4f}",
              flush=True)
        return r

    hard_rows = [hard_run("heyes_melrose", dt) for dt in args.dts]
    bridge_rows = [hard_run("heyes_melrose_bridge", dt) for dt in args.bridge_dts]
    hard = hard_limit(hard_rows)

    kn = study_kn(args.phi, args.pe, args.n)
    calibrated = kn is None
    soft_spec = {**base, "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05},
                 "observers": [{"kind": "stress", "every": 1000}]}
    if calibrated:  # no record for this corner: calibrate (its cost is not counted)
        cal = rheosim.calibrated_simulation({**soft_spec, "potentials": [{"kind": "harmonic", "kn": 1e5}],
                                             "stiffness": {"kn_over_P": 1e4, "tolerance": 0.05, "max_iterations": 6,
                                                           "strain": 0.5, "equilibration_strain": 0.3}})
        kn = float(cal.spec.potentials[0].kn)
    sim, wall = run_scene({**soft_spec, "potentials": [{"kind": "harmonic", "kn": kn}]})
    soft = measured(sim, wall)
    soft["kn"] = kn
    print(f"soft k_n = {kn:.4g} (k_n/P = {kn / soft['P']:.3g}): {soft['ns_per_particle_step']:.1f} ns/particle-step, "
          f"{soft['steps_per_strain']:.3g} steps/strain, {wall:.0f} core-s; P = {soft['P']:.4g} ± {soft['P_err']:.2g}, "
          f"mu = {soft['mu']:.4f} ± {soft['mu_err']:.4f}", flush=True)

    factor = kn_factor(soft, hard, args.bound)
    probe_spec = {**soft_spec, "potentials": [{"kind": "harmonic", "kn": kn * factor}],
                  "run": {"steps": args.probe_steps, "chunk": 50_000, "progress": False}}
    probe = rheosim.Simulation(probe_spec, state=sim.state)
    probe.compile()
    t0 = time.perf_counter()
    probe.run(steps=args.probe_steps, record=False)
    probe_ns = 1e9 * (time.perf_counter() - t0) / (args.probe_steps * probe.state.n_mobile)
    raw = {"args": vars(args), "hard_runs": hard_rows, "bridge_runs": bridge_rows, "soft": soft, "soft_kn_calibrated_here": calibrated,
           "kn_factor_for_bound": factor, "soft_probe_ns_per_particle_step": probe_ns,
           "rheosim": rheosim.__version__, "loadavg_1min": os.getloadavg()[0]}
    return report(raw, args.json)


def hard_limit(hard_rows: list) -> dict:
    """The ladder's cost and its dt -> 0 limits: the dt^1/2 fit (used), the dt^0.4 fit beside it, and
    their distance (``*_law_sys``: the law's systematic error, as the recipes store it)."""
    hard = {"core_seconds": sum(r["core_seconds"] for r in hard_rows)}
    dts = [r["dt"] for r in hard_rows]
    for name in OBSERVABLES:
        q, e = [r[name] for r in hard_rows], [r[f"{name}_err"] for r in hard_rows]
        fit, dense = fit_dt_limit(dts, q, e, "sqrt"), fit_dt_limit(dts, q, e, "dense")
        hard[name], hard[f"{name}_err"], hard[f"{name}_chi2"] = fit.q_inf, fit.q_inf_err, fit.chi2
        hard[f"{name}_dense"], hard[f"{name}_law_sys"] = dense.q_inf, abs(dense.q_inf - fit.q_inf)
    return hard


def soft_shift(soft: dict, hard: dict) -> tuple[float, float]:
    """The soft run's relative shift of P from the hard limit, 1 - P_soft/P_hard, and its error."""
    delta = 1.0 - soft["P"] / hard["P"]
    return delta, math.hypot(soft["P_err"] / hard["P"], soft["P"] * hard["P_err"] / hard["P"] ** 2)


def kn_factor(soft: dict, hard: dict, bound: float) -> float:
    """k_n of the bound / k_n of the paper, from the shift by the sqrt law in k_n (at least 1)."""
    return max(1.0, (abs(soft_shift(soft, hard)[0]) / bound) ** 2)


def bridge_costs(raw: dict, hard: dict, rows: dict, soft_bound_cost: float) -> list:
    """Each bridge run (one dt, no ladder) against the ladder's limit: its deviation (the estimate of
    its dt bias, with the combined error) and its core-seconds to the soft run's error, scaled as
    the ladder's (production strains as err^2, equilibration once), with the ratios to soft."""
    args, out = raw["args"], []
    prod = args["strain"] / (EQUILIBRATION + args["strain"])
    for r in raw.get("bridge_runs", []):
        row = {"dt": r["dt"]}
        for name in OBSERVABLES:
            target = rows[name]["target_err"]
            cost = r["core_seconds"] * (1.0 - prod + prod * (r[f"{name}_err"] / target) ** 2)
            dev = r[name] / hard[name] - 1.0
            dev_err = math.hypot(r[f"{name}_err"] / hard[name], r[name] * hard[f"{name}_err"] / hard[name] ** 2)
            row[name] = {"value": r[name], "err": r[f"{name}_err"], "vs_ladder_limit": dev, "vs_ladder_limit_err": dev_err,
                         "core_seconds_to_target": cost, "ratio_soft_bound_over_bridge": soft_bound_cost / cost,
                         "ratio_soft_paper_over_bridge": raw["soft"]["core_seconds"] / cost,
                         "ratio_ladder_over_bridge": rows[name]["hard_core_seconds"] / cost}
            b = row[name]
            print(f"bridge dt = {r['dt']:g}, {name}: {r[name]:.4g} ± {r[f'{name}_err']:.2g}, {dev:+.1%} ± {dev_err:.1%} from "
                  f"the ladder's limit; to ± {target:.3g}: {cost:.3g} core-s; soft at the bound / bridge "
                  f"{b['ratio_soft_bound_over_bridge']:.3g}, soft at the paper's setting / bridge "
                  f"{b['ratio_soft_paper_over_bridge']:.3g}, ladder / bridge {b['ratio_ladder_over_bridge']:.3g}")
        out.append(row)
    return out


def report(raw: dict, json_path: str | None = None) -> int:
    """Everything derived from the measurements ``raw``, printed and recorded (also ``--summary``)."""
    args, soft = raw["args"], raw["soft"]
    hard = hard_limit(raw["hard_runs"])
    delta, delta_err = soft_shift(soft, hard)
    factor = raw["kn_factor_for_bound"]
    steps_bound = soft["steps_per_strain"] * factor  # dt = 0.05 zeta / k_n
    per_strain_bound = raw["soft_probe_ns_per_particle_step"] * 1e-9 * args["n"] * steps_bound
    soft_bound_cost = per_strain_bound * (EQUILIBRATION + args["strain"])  # counted as the others: the whole run
    for r in raw["hard_runs"]:
        print(f"hard dt = {r['dt']:g}: {r['ns_per_particle_step']:.1f} ns/particle-step, {r['steps_per_strain']:.3g} "
              f"steps/strain, {r['core_seconds']:.0f} core-s; P = {r['P']:.4g} ± {r['P_err']:.2g}, "
              f"mu = {r['mu']:.4f} ± {r['mu_err']:.4f}")
    print(f"soft k_n = {soft['kn']:.4g} (k_n/P = {soft['kn'] / soft['P']:.3g}): {soft['ns_per_particle_step']:.1f} "
          f"ns/particle-step, {soft['steps_per_strain']:.3g} steps/strain, {soft['core_seconds']:.0f} core-s; "
          f"P = {soft['P']:.4g} ± {soft['P_err']:.2g}, mu = {soft['mu']:.4f} ± {soft['mu_err']:.4f}")
    print(f"soft shift from the hard limit at k_n/P = 1e4: {delta:+.2%} ± {delta_err:.2%}; the {args['bound']:.0%} bound "
          f"needs k_n x {factor:.3g} (sqrt law): {raw['soft_probe_ns_per_particle_step']:.1f} ns/particle-step, "
          f"{steps_bound:.3g} steps/strain, {per_strain_bound:.3g} core-s/strain")
    rows = {}
    for name in OBSERVABLES:
        target = soft[f"{name}_err"]
        # the production strains scale with the squared error ratio, the equilibration does not
        prod = args["strain"] / (EQUILIBRATION + args["strain"])
        hard_cost = hard["core_seconds"] * (1.0 - prod + prod * (hard[f"{name}_err"] / target) ** 2)
        rows[name] = {"target_err": target, "hard_core_seconds": hard_cost, "soft_paper_core_seconds": soft["core_seconds"],
                      "soft_bound_core_seconds": soft_bound_cost, "ratio_soft_bound_over_hard": soft_bound_cost / hard_cost,
                      "ratio_soft_paper_over_hard": soft["core_seconds"] / hard_cost,
                      "hard_law_sys_rel": hard[f"{name}_law_sys"] / abs(hard[name])}
        r = rows[name]
        print(f"{name}: to ± {target:.3g}: hard {hard_cost:.3g} core-s (limit {hard[name]:.4g} ± {hard[f'{name}_err']:.2g} "
              f"from {hard['core_seconds']:.0f} s; the dt^0.4 law gives {hard[f'{name}_dense']:.4g}: law systematic "
              f"{r['hard_law_sys_rel']:.1%}); soft at the bound {soft_bound_cost:.3g} core-s, at the paper's setting "
              f"{soft['core_seconds']:.3g} (systematic {delta:+.1%} in P); ratio soft/hard "
              f"{r['ratio_soft_bound_over_hard']:.3g} (paper's setting: {r['ratio_soft_paper_over_hard']:.3g})")
    bridge = bridge_costs(raw, hard, rows, soft_bound_cost)
    record = {**raw, "hard": hard, "bridge": bridge, "soft_shift": delta, "soft_shift_err": delta_err,
              "soft_bound_steps_per_strain": steps_bound, "soft_bound_core_seconds_per_strain": per_strain_bound,
              "to_target": rows}
    print(json.dumps(record))
    if json_path:
        Path(json_path).write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
