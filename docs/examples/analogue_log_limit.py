"""The analogue at its k_n -> infinity limit: entropic_log in its "generalized_limit" form
(f = kT/h - kT/r for 0 < h < eps_c: generalized_entropic with its contact length s0 -> 0) under
the adaptive Heun integrator, against the soft generalized_entropic contacts of the stiffness
study (docs/stiffness_study.json) at the same corner, N, seed and strains.

    python docs/examples/analogue_log_limit.py [--phi 0.82] [--pe 0.1] [--n 200] [--strain 16]
                                               [--tolerances 1e-3 2.5e-4 6.25e-5] [--form generalized_limit]
                                               [--json out.json]

The start has no overlaps: the soft analogue (k_n = 1e5) sheared for 0.3 strain at Pe <= 0.1,
then run on until no pair overlaps. Each setting then runs 1 strain of equilibration and ``--strain`` of
production: the tolerances (the adaptive step's local error bound [d]) at the default gap control
(run.max_gap_closure = "auto", 0.5: a sub-step closing a gap by more than half is retried
smaller), then the last tolerance at the tighter ``--gap-closures``. Printed:
core-seconds per strain, sub-steps, tau, P, mu with errors; and the soft points of the study.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import rheosim
from rheosim.validation.fixtures import pair_gaps

EPS_C = 0.1  # d, the recipes' analogue (shared.EPS_C_LONG)
EQUILIBRATION = 1.0  # strain discarded, as the stiffness study


def relaxed_start(n: int, phi: float, pe: float, seed: int):
    """A sheared state of the soft analogue (k_n = 1e5) at Pe <= 0.1 (faster shear keeps contacts
    closed), run on until no pair overlaps."""
    base = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": min(pe, 0.1), "seed": seed},
            "potentials": [{"kind": "generalized_entropic", "kn": 1e5, "eps_c": EPS_C}],
            "run": {"steps": 1, "chunk": 20000, "progress": False}}
    sim = rheosim.Simulation(base)
    sim.run(steps=int(0.3 / (sim.gamma_dot * sim.dt)), record=False)
    for _ in range(50):
        if pair_gaps(sim.state).min() > 0:
            break
        sim.run(steps=20000, record=False)
    st = sim.state.copy()
    st.step = 0
    if pair_gaps(st).min() <= 0:
        raise SystemExit("the soft analogue did not open every contact")
    return st


def log_run(state, phi, pe, n, seed, tolerance, strain, dt_macro, form, gap_closure="auto"):
    every = 10
    spec = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": pe, "seed": seed},
            "potentials": [{"kind": "entropic_log", "eps_c": EPS_C, "form": form}],
            "integrator": {"kind": "adaptive_heun", "dt": dt_macro, "tolerance": tolerance},
            "observers": [{"kind": "stress", "every": every}],
            "run": {"equilibration_strain": EQUILIBRATION, "strain": strain, "chunk": 2000, "progress": False,
                    "max_gap_closure": gap_closure}}
    sim = rheosim.Simulation(spec, state=state)
    sim.compile()
    t0 = time.perf_counter()
    sim.run_scene()
    wall = time.perf_counter() - t0
    ds = rheosim.results_dataset(sim)
    stats = {k: ds.attrs[k] for k in ds.attrs if k.startswith("integrator_")}
    out = {"tolerance": tolerance, "max_gap_closure": gap_closure, "form": form, "dt_macro": dt_macro, "core_seconds": wall,
           "strain": EQUILIBRATION + strain, "core_seconds_per_strain": wall / (EQUILIBRATION + strain), "stats": stats}
    for q in ("tau", "P", "mu"):
        out[q] = float(ds[q].values.ravel()[0])
        out[q + "_err"] = float(ds[f"{q}_err"].values.ravel()[0])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--phi", type=float, default=0.82)
    ap.add_argument("--pe", type=float, default=0.1)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--strain", type=float, default=16.0)
    ap.add_argument("--dt-macro", type=float, default=None,
                    help="the adaptive macro step [time] (default min(1e-3, 1e-4/Pe): at most 1e-4 strain)")
    ap.add_argument("--tolerances", type=float, nargs="+", default=[1e-3, 2.5e-4, 6.25e-5])
    ap.add_argument("--gap-closures", type=float, nargs="*", default=[0.25, 0.125],
                    help="run.max_gap_closure of further runs at the last tolerance (auto: 0.5)")
    ap.add_argument("--form", default="generalized_limit", choices=["generalized_limit", "pure"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.dt_macro is None:
        args.dt_macro = min(1e-3, 1e-4 / args.pe)
    t0 = time.perf_counter()
    state = relaxed_start(args.n, args.phi, args.pe, args.seed)
    rows = {"args": vars(args), "start_core_seconds": time.perf_counter() - t0, "runs": []}
    print(f"start: {rows['start_core_seconds']:.0f} s, smallest gap {pair_gaps(state).min():.3g} d", flush=True)
    settings = [(tol, "auto") for tol in args.tolerances] + [(args.tolerances[-1], g) for g in args.gap_closures]
    for tol, gap in settings:
        r = log_run(state, args.phi, args.pe, args.n, args.seed, tol, args.strain, args.dt_macro, args.form, gap)
        rows["runs"].append(r)
        print(f"tolerance {tol:g}, max_gap_closure {gap}: {r['core_seconds_per_strain']:.2f} core-s/strain; tau = {r['tau']:.4g} ± {r['tau_err']:.2g}, "
              f"P = {r['P']:.4g} ± {r['P_err']:.2g}, mu = {r['mu']:.4f} ± {r['mu_err']:.4f}; {r['stats']}", flush=True)
    study = Path(__file__).resolve().parents[1] / "stiffness_study.json"
    if study.exists():
        pts = json.loads(study.read_text())
        pts = pts["points"] if isinstance(pts, dict) else pts
        for p in pts:
            if p.get("system") == "analogue" and p.get("phi") == args.phi and p.get("Pe") == args.pe:
                strains = 17.0
                print(f"soft k_n = {p['kn']:.3g}: {p['wall_time_s'] / strains:.1f} core-s/strain (with calibration), "
                      f"P = {p['P']:.4g} ± {p['P_err']:.2g}, mu = {p['mu']:.4f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
