"""Does the hard disks' dt bias depend on Pe at low Pe? The record docs/hard_disk_bias_transfer.json.

The collision step (heyes_melrose) resolves a step's contacts at its end, so its stresses are low
by a relative bias r(dt) = 1 - q(dt)/q(0) that falls as dt^(1/2) (dt^0.4 in dense equilibrium:
docs/validation.md). The bias is set by the gaps between near neighbours against the Brownian
step (2 D dt)^(1/2). As Pe -> 0 those gaps tend to the quiescent ones, so r should tend to its
value at rest, where a ladder in dt is cheap (the pressure needs no strain). If r is flat from
Pe = 0 up to some Pe, the dear low-Pe points need only the coarsest dt and the factor 1/(1 - r)
measured at rest or at a neighbouring Pe, instead of a ladder of ever longer runs.

Measured at phi = 0.73 and 0.82 (N = 200, Brownian hard disks): at rest (Pe = 0) and at
Pe = 3e-3 and 1e-3, each at dt = 1e-3, 2.5e-4, 6.25e-5; the sheared Pe = 0.01, 0.1 and 1 are read from the
hard-disk validation record (docs/validation_hard_disks.json, the same N and seed). For each
(phi, Pe) and observable (P; tau under shear) the fit q = q0 + c dt^(1/2) gives r(1e-3) =
-c (1e-3)^(1/2) / q0 with its error (the fit's covariance propagated), and its chi^2.

    python docs/examples/hard_disk_bias_transfer.py rest shear table          # Pe = 3e-3: 50 min of one core
    python docs/examples/hard_disk_bias_transfer.py shear table --pe 1e-3 --strain 3   # about 70 min
    python docs/examples/hard_disk_bias_transfer.py rest table --phi 0.73 --t-run 2000 # 10 min
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import rheosim
from rheosim.core.statistics import mean_with_error

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_validation_hard_disks import run_shear  # noqa: E402

DOCS = Path(__file__).resolve().parents[1]
RECORD = DOCS / "hard_disk_bias_transfer.json"
VALIDATION = DOCS / "validation_hard_disks.json"
DTS = (1e-3, 2.5e-4, 6.25e-5)
DT_REF = 1e-3  # the full mode's coarsest dt (shared.PARAMS['full'].hard_dts[0])
N = 200
SEED = 1  # run_shear's (the validation's shear corners)


def run_rest(phi: float, dts=DTS, n: int = N, t_eq: float = 20.0, t_run: float = 200.0) -> dict:
    """P at rest at each dt (the collision step's default tolerance, as under shear)."""
    rows = []
    for dt in dts:
        spec = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.0, "seed": SEED},
                "potentials": [{"kind": "hard_core"}], "noise": {"kind": "brownian"},
                "integrator": {"kind": "heyes_melrose", "dt": dt, "max_sweeps": 100_000},
                "observers": [{"kind": "stress", "every": max(1, int(0.05 / dt))}],
                "run": {"steps": 1, "chunk": 200_000, "progress": False}}
        sim = rheosim.Simulation(spec)
        t0 = time.perf_counter()
        sim.run(steps=int(t_eq / dt), record=False)
        sim.run(steps=int(t_run / dt))
        s = sim.samples["stress"].values
        est = mean_with_error(0.5 * (s[:, 0] + s[:, 2]))  # the stress tensor's isotropic part: P
        rows.append({"dt": dt, "P": float(est.mean), "P_err": float(est.stderr),
                     "core_seconds": time.perf_counter() - t0})
        print(f"rest phi = {phi} dt = {dt:g}: P = {est.mean:.4g} ± {est.stderr:.2g} "
              f"({rows[-1]['core_seconds']:.0f} s)", flush=True)
    return {"phi": phi, "Pe": 0.0, "n": n, "t_run": t_run, "runs": rows}


def relative_bias(dts, q, q_err, dt_ref: float = DT_REF) -> dict:
    """r(dt_ref) = 1 - q(dt_ref)/q0 from the weighted fit q = q0 + c dt^(1/2), with the error of
    the ratio from the fit's full covariance, and the fit's chi^2 (dof)."""
    x = np.sqrt(np.asarray(dts, float))
    w = 1.0 / np.asarray(q_err, float) ** 2
    a = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(a.T @ (a * w[:, None]))
    q0, c = cov @ (a.T @ (w * np.asarray(q, float)))
    chi2 = float(np.sum(w * (np.asarray(q, float) - q0 - c * x) ** 2))
    s = math.sqrt(dt_ref)
    r = -c * s / q0
    grad = np.array([c * s / q0**2, -s / q0])  # d r / d(q0, c)
    return {"r": float(r), "r_err": float(math.sqrt(grad @ cov @ grad)), "q0": float(q0),
            "q0_err": float(math.sqrt(cov[0, 0])), "chi2": chi2, "dof": len(dts) - 2}


def table(record: dict) -> str:
    """The markdown table: r(1e-3) per phi, Pe and observable."""
    out = ["| φ | Pe | observable | r(dt = 10⁻³) = 1 − q(10⁻³)/q(0) | q(0) | χ² (dof) | source |",
           "|---|---|---|---|---|---|---|"]
    for e in sorted(record["entries"], key=lambda e: (e["phi"], e["Pe"], e["observable"])):
        out.append(f"| {e['phi']:g} | {e['Pe']:g} | {e['observable']} | {e['r']:.3f} ± {e['r_err']:.3f} | "
                   f"{e['q0']:.4g} ± {e['q0_err']:.2g} | {e['chi2']:.2f} ({e['dof']}) | {e['source']} |")
    return "\n".join(out)


def entries(record: dict) -> list[dict]:
    """One entry per (phi, Pe, observable) from this record's runs and the validation's shear corners."""
    out = []
    for key, c in record.get("rest", {}).items():
        rows = c["runs"]
        out.append({"phi": c["phi"], "Pe": 0.0, "observable": "P", "source": "rest (this record)",
                    **relative_bias([r["dt"] for r in rows], [r["P"] for r in rows], [r["P_err"] for r in rows])})
    corners = list(record.get("shear", {}).values())
    corners += [dict(c, source="docs/validation_hard_disks.json")
                for c in json.loads(VALIDATION.read_text()).get("shear", {}).values()]
    for c in corners:
        rows = c["runs"]
        for name in ("P", "tau"):
            out.append({"phi": c["phi"], "Pe": c["Pe"], "observable": name,
                        "source": c.get("source", "sheared (this record)"),
                        **relative_bias([r["dt"] for r in rows], [r[name] for r in rows], [r[f"{name}_err"] for r in rows])})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("parts", nargs="*", choices=["rest", "shear", "table"])
    ap.add_argument("--phi", nargs="*", type=float, default=[0.73, 0.82])
    ap.add_argument("--pe", type=float, default=3e-3, help="shear: the Pe")
    ap.add_argument("--strain", type=float, default=6.0, help="shear: production strain (after 1)")
    ap.add_argument("--t-run", type=float, default=200.0, help="rest: production time [eta_f d^3/kT]")
    ap.add_argument("--record", type=Path, default=RECORD)
    args = ap.parse_args(argv)
    record = json.loads(args.record.read_text()) if args.record.exists() else {}
    record["meta"] = {"rheosim_version": rheosim.__version__, "seed": SEED, "n": N, "dts": list(DTS),
                      "law": "q = q0 + c dt^(1/2), weighted least squares; r(dt) = -c dt^(1/2) / q0"}
    for part in args.parts:
        for phi in args.phi:
            if part == "rest":
                record.setdefault("rest", {})[f"{phi:g}"] = run_rest(phi, t_run=args.t_run)
            elif part == "shear":  # Pe = 3e-3: 6 strains after 1 (P to ~1 %); 1e-3: 3 after 1
                record.setdefault("shear", {})[f"{phi:g}_Pe{args.pe:g}"] = run_shear(phi, args.pe, DTS, strain=args.strain)
            args.record.write_text(json.dumps(record, indent=1))
    record["entries"] = entries(record)
    args.record.write_text(json.dumps(record, indent=1))
    if "table" in args.parts:
        print(table(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
