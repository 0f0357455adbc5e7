"""Hard disks (heyes_melrose) against soft contacts (harmonic, Euler-Maruyama) at one Brownian
corner: the core-seconds each needs for the same statistical error in P and mu, each at the
setting that keeps its systematic error under a bound (issue 19, item 3).

The settings come from the records, not from this run:

* soft: the k_n/P at which the stiffness study's fitted shift of P (docs/stiffness_study.json,
  the corner's sqrt law) is ``--bound`` (1 %): k_n/P = (shift at 10^4 / bound)^2 10^4;
* hard: the dt at which the hard-disk validation's fitted dt^1/2 bias of P
  (docs/validation_hard_disks.json, the corner's shear fit) is ``--bound``: dt = (bound a / |b|)^2.
  The sheared fits have one degree of freedom, and at rest the dt^1/2 law fails at phi = 0.6-0.7
  (the bias falls as dt^0.4 there): this dt is a first guess, to be checked by the fits' own runs.

Run long enough for the errors to converge (several strains): the core-seconds to the target
scale with the squared errors, which short runs misestimate.

Both scenes (N, phi, Pe, seed of the stiffness study) run ``--strain`` strains after one of
equilibration, one after the other in this process on one thread; the statistical error of a
mean falls as 1/sqrt(run length), so the core-seconds to reach the error ``--target`` (relative)
is t (err/target)^2. Printed: ns per particle-step, steps per strain, core-seconds for the run,
P and mu with their errors, the core-seconds to the target and the ratio soft/hard.

    NUMBA_NUM_THREADS=1 python benchmarks/bench_hard_disks.py --phi 0.73 --pe 1 --strain 4
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import rheosim

DOCS = Path(__file__).resolve().parents[1] / "docs"


def soft_ratio(phi: float, pe: float, bound: float) -> float:
    for f in json.loads((DOCS / "stiffness_study.json").read_text())["fits"]:
        if (f["system"], f["phi"], f["Pe"], f["observable"]) == ("brownian", phi, pe, "P"):
            at = {s["kn_over_P_target"]: s["rel_shift"] for s in f["shifts"]}[1e4]
            return 1e4 * (abs(at) / bound) ** 2
    raise SystemExit(f"no stiffness-study fit of P at phi = {phi}, Pe = {pe}")


def hard_dt(phi: float, pe: float, bound: float) -> float:
    rec = json.loads((DOCS / "validation_hard_disks.json").read_text())["shear"][f"{phi:g}_Pe{pe:g}"]["P"]["fit"]
    return (bound * rec["limit"] / abs(rec["slope"])) ** 2


def run(spec: dict) -> dict:
    sim = rheosim.Simulation(spec)
    sim.compile()
    t0 = time.perf_counter()
    sim.run_scene()
    wall = time.perf_counter() - t0
    ds = rheosim.results_dataset(sim)
    out = {"core_seconds": wall, "steps": int(sim.steps_run),
           "ns_per_particle_step": 1e9 * wall / (sim.steps_run * sim.state.n_mobile),
           "steps_per_strain": 1.0 / (sim.gamma_dot * sim.dt), "dt": float(sim.dt)}
    for name in ("P", "mu"):
        out[name], out[f"{name}_err"] = float(ds[name].values.ravel()[0]), float(ds[f"{name}_err"].values.ravel()[0])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--phi", type=float, default=0.73)
    ap.add_argument("--pe", type=float, default=1.0)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--strain", type=float, default=4.0)
    ap.add_argument("--bound", type=float, default=0.01, help="systematic error allowed in P [relative]")
    ap.add_argument("--target", type=float, default=0.01, help="statistical error to reach in P [relative]")
    args = ap.parse_args(argv)
    ratio, dt = soft_ratio(args.phi, args.pe, args.bound), hard_dt(args.phi, args.pe, args.bound)
    base = {"system": {"n": args.n, "phi": args.phi, "kT": 1.0, "Pe": args.pe, "seed": 1}, "noise": {"kind": "brownian"},
            "run": {"equilibration_strain": 1.0, "strain": args.strain, "chunk": 200_000, "progress": False}}
    every = 50
    soft = {**base, "potentials": [{"kind": "harmonic", "kn": 10.0 * ratio}],  # k_n set by the rule below
            "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05},
            "observers": [{"kind": "stress", "every": every * 20}],
            "stiffness": {"kn_over_P": ratio, "tolerance": 0.05, "max_iterations": 6, "strain": 0.5,
                          "equilibration_strain": 0.3}}
    hard = {**base, "potentials": [{"kind": "hard_core"}], "integrator": {"kind": "heyes_melrose", "dt": dt},
            "observers": [{"kind": "stress", "every": every}]}
    cal = rheosim.calibrated_simulation(soft)  # the calibration's own cost is not counted
    soft = {**soft, "potentials": [p.model_dump() for p in cal.spec.potentials], "stiffness": None}
    rows = {"soft": run(soft), "hard": run(hard)}
    print(f"phi = {args.phi}, Pe = {args.pe}, N = {args.n}, {args.strain:g} strains; systematic bound {args.bound:.0%}: "
          f"soft k_n/P = {ratio:.3g}, hard dt = {dt:.3g}")
    to_target = {}
    for name, r in rows.items():
        to_target[name] = r["core_seconds"] * (r["P_err"] / (args.target * abs(r["P"]))) ** 2
        print(f"{name:5s}: {r['ns_per_particle_step']:8.1f} ns/particle-step, {r['steps_per_strain']:.3g} steps/strain, "
              f"{r['core_seconds']:.1f} core-s; P = {r['P']:.4g} ± {r['P_err']:.2g}, mu = {r['mu']:.4f} ± {r['mu_err']:.4f}; "
              f"{to_target[name]:.3g} core-s to {args.target:.0%} in P")
    print(f"ratio soft/hard (core-seconds to the same error in P): {to_target['soft'] / to_target['hard']:.3g}")
    print(json.dumps({"args": vars(args), "soft_kn_over_P": ratio, "hard_dt": dt, "rows": rows,
                      "to_target": to_target, "ratio": to_target["soft"] / to_target["hard"]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
