"""Long-time self-diffusion at rest, phi = 0.5: hard disks (heyes_melrose) against soft contacts.

    python docs/examples/make_validation_diffusion.py [--json docs/validation_diffusion.json]

docs/validation.md, "Brownian hard disks", long-time diffusion (issue 19, item 2). N = 400
polydisperse Brownian disks at phi = 0.5 in a periodic box at rest (kT = 1), seed 2 (the
stiffness and hard-disk records used seed 1), 1000 time units after 20 (zeta = 19 at phi = 0.5:
about 50 Brownian times d^2 zeta/kT; the fit window, 20-50, lies 1-2.6 of them after the origin). D_L from the non-affine MSD of the trajectory,
five segments of T_run/5 (rheosim.analysis.structure.long_time_diffusion: the slope of the MSD
over lags 0.1-0.25 T_s, error from the segments' scatter), in units of D_0 = kT/zeta.

* hard disks at dt = 4e-4, 1e-4, 2.5e-5 eta_f d^3/kT at the default drag (zeta = 19 eta_f d
  here, so 2e-5 ... 1.3e-6 Brownian times zeta d^2/kT: far finer than the equation of state's
  ladder, which ran at drag 1),
  and D_L's limit dt -> 0 by the collision step's dt^1/2 law (fit_dt_limit; chi^2 with 1 dof);
* soft harmonic contacts at k_n = 10^3 and 10^4 P_0 (P_0 = 1.66 kT/d^2 at phi = 0.5, the recipes'
  P_ZERO_SHEAR), Euler-Maruyama at dt = 0.05 zeta/k_n, and their limit k_n -> infinity by the
  thermal-contact law (k_n)^-1/2 through the two (no degree of freedom left: a straight line).

The verdict: the hard-disk limit against the soft limit, in combined standard errors.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

PHI = 0.5
P0 = 1.66              # kT/d^2 at phi = 0.5 (recipes/shared.py P_ZERO_SHEAR)
HARD_DTS = (4e-4, 1e-4, 2.5e-5)
SOFT_RATIOS = (1e3, 1e4)
FRAMES = 2500          # trajectory frames per run


def scene(kind: str, value: float, n: int, t_run: float, t_eq: float, seed: int) -> dict:
    """One run: kind 'hard' (value = dt) or 'soft' (value = k_n), ~FRAMES trajectory frames."""
    import rheosim
    base = {"system": {"n": n, "phi": PHI, "kT": 1.0, "Pe": 0.0, "seed": seed},
            "noise": {"kind": "brownian"}, "boundary": {"kind": "lees_edwards"}}
    if kind == "hard":
        dt = value
        spec = {**base, "potentials": [{"kind": "hard_core"}], "integrator": {"kind": "heyes_melrose", "dt": dt}}
    else:
        spec = {**base, "potentials": [{"kind": "harmonic", "kn": value}],
                "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05}}
        dt = rheosim.Simulation({**spec, "run": {"steps": 1}}).dt
    every = max(1, round(t_run / (FRAMES * dt)))
    spec["observers"] = [{"kind": "trajectory", "every": every}]
    spec["run"] = {"equilibration_steps": int(math.ceil(t_eq / dt)), "steps": every * FRAMES,
                   "chunk": max(every, 200_000 // every * every), "progress": False}
    return spec


def run_one(kind: str, value: float, n: int = 400, t_run: float = 1000.0, t_eq: float = 20.0, seed: int = 2) -> dict:
    """D_L/D_0 and its error for one run, with its cost."""
    import rheosim
    from rheosim.analysis.structure import long_time_diffusion, nonaffine_displacements, trajectory_arrays
    sim = rheosim.Simulation(scene(kind, value, n, t_run, t_eq, seed))
    t0 = time.perf_counter()
    sim.run_scene()
    wall = time.perf_counter() - t0
    a = trajectory_arrays(sim)
    u = nonaffine_displacements(a["positions"], a["times"], a["Lx"], a["Ly"], a["shear_rate"], a["offsets"])
    d, err = long_time_diffusion(u, a["times"])
    return {"kind": kind, "value": value, "dt": float(sim.dt), "steps": int(sim.steps_run), "wall_s": round(wall, 1),
            "D_over_D0": d * sim.zeta, "err": err * sim.zeta}


def limits(rows: list[dict]) -> dict:
    from rheosim.analysis.rigid_limit import fit_dt_limit, fit_rigid_limit
    hard = [r for r in rows if r["kind"] == "hard"]
    soft = [r for r in rows if r["kind"] == "soft"]
    fh = fit_dt_limit([r["dt"] for r in hard], [r["D_over_D0"] for r in hard], [r["err"] for r in hard], "sqrt")
    fs = fit_rigid_limit([r["value"] for r in soft], [r["D_over_D0"] for r in soft], [r["err"] for r in soft], "sqrt")
    dev = (fh.q_inf - fs.q_inf) / math.hypot(fh.q_inf_err, fs.q_inf_err)
    return {"hard": {"limit": fh.q_inf, "err": fh.q_inf_err, "chi2": fh.chi2, "dof": fh.dof},
            "soft": {"limit": fs.q_inf, "err": fs.q_inf_err, "dof": fs.dof},
            "deviation_sigma": dev}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default="docs/validation_diffusion.json")
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--t-run", type=float, default=1000.0)
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args(argv)
    rows = []
    for kind, values in (("hard", HARD_DTS), ("soft", [r * P0 for r in SOFT_RATIOS])):
        for v in values:
            rows.append(run_one(kind, v, args.n, args.t_run, seed=args.seed))
            print(json.dumps(rows[-1]), flush=True)
    record = {"phi": PHI, "n": args.n, "t_run": args.t_run, "seed": args.seed, "runs": rows, **limits(rows)}
    Path(args.json).write_text(json.dumps(record, indent=1) + "\n")
    print(json.dumps({k: record[k] for k in ("hard", "soft", "deviation_sigma")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
