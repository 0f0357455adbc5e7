"""The stiffness study of docs/accuracy.md ("The rigid limit"): tau, P, mu, eta against k_n/P.

    python docs/examples/stiffness_study.py run [--out-dir stiffness_runs] [--only brownian_0.82]
                                                [--until 17:40]
    python docs/examples/stiffness_study.py summary [--out-dir stiffness_runs] [--json docs/stiffness_study.json]

Each corner (system, phi, Pe) is run at k_n/P = 1e2 ... 3e4 under the paper's other settings
(Euler-Maruyama, dt = 0.05 zeta/k_n, Lees-Edwards, the [stiffness] calibration k_n = ratio * P).
Every point is a one-point sweep store of its own (resumable: a killed run restarted with the
same command runs only what is missing), so the stress sampling interval can follow the point's
steps per strain: it is set from the P of the corner's previous (softer) point so that the
softest point keeps ~20 samples per strain (the stress decorrelates within ~0.1 strain).
``--until`` starts no new point after that wall-clock time (the point in flight finishes).
``summary`` reads every finished store and writes one JSON record per point.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import sys
import time
from pathlib import Path

import xarray as xr

N = 200
EQUILIBRATION_STRAIN = 1.0
STRAIN = 16.0
SEED = 1
DT_FRACTION = 0.05
RATIOS = (1e2, 3e2, 1e3, 3e3, 1e4, 3e4)
EPS_C = 0.1  # d: the analogue of Figs. 2, 4, 5 (recipes/shared.py EPS_C_LONG)

# (system, phi, Pe, first guess of P [kT/d^2]) in the order they run; the rigid label Pe is gamma_dot
CORNERS = [
    ("brownian", 0.82, 0.1, 100.0),
    ("brownian", 0.82, 1.0, 400.0),
    ("brownian", 0.73, 0.1, 12.0),
    ("brownian", 0.73, 1.0, 40.0),
    ("rigid", 0.82, 1.0, 50.0),
    ("rigid", 0.73, 1.0, 10.0),
    ("analogue", 0.82, 0.1, 64.0),
    ("analogue", 0.73, 0.1, 8.0),
    ("analogue", 0.82, 1.0, 300.0),
    ("analogue", 0.73, 1.0, 30.0),
    ("brownian", 0.82, 100.0, 2.0e4),
    ("brownian", 0.73, 100.0, 2.0e3),
    ("analogue", 0.82, 100.0, 2.0e4),
    ("analogue", 0.73, 100.0, 2.0e3),
    ("brownian", 0.82, 0.01, 60.0),
    ("brownian", 0.73, 0.01, 6.0),
]


def corner_name(system: str, phi: float, pe: float) -> str:
    return f"{system}_{phi:.2f}_Pe{pe:g}"


def steps_per_strain(kn: float, phi: float, pe: float) -> float:
    """1/(gamma_dot dt) with dt = DT_FRACTION zeta/k_n, zeta = 3 pi/(1 - phi), gamma_dot = Pe."""
    zeta = 3 * math.pi / (1 - phi)
    return kn / (DT_FRACTION * zeta * pe)


def scene(system: str, phi: float, pe: float, ratio: float, p_guess: float) -> dict:
    kn0 = float(f"{ratio * p_guess:.2g}")
    every = max(5, int(steps_per_strain(RATIOS[0] * p_guess, phi, pe) / 20))
    pot = ({"kind": "generalized_entropic", "kn": kn0, "eps_c": EPS_C} if system == "analogue"
           else {"kind": "harmonic", "kn": kn0})
    out = {
        "system": {"n": N, "phi": phi, "kT": 1.0, "Pe": pe, "seed": SEED},
        "potentials": [pot],
        "boundary": {"kind": "lees_edwards"},
        "integrator": {"kind": "euler_maruyama", "dt_fraction": DT_FRACTION},
        "observers": [{"kind": "stress", "every": every}],
        "run": {"equilibration_strain": EQUILIBRATION_STRAIN, "strain": STRAIN, "chunk": 200_000},
        "stiffness": {"kn_over_P": ratio, "tolerance": 0.05, "max_iterations": 6,
                      "strain": 0.5, "equilibration_strain": 0.3},
    }
    if system == "brownian":
        out["noise"] = {"kind": "brownian"}
    return out


def point_store(out_dir: Path, system, phi, pe, ratio) -> Path:
    return out_dir / corner_name(system, phi, pe) / f"kn_over_P_{ratio:g}.zarr"


def read_point(path: Path) -> dict | None:
    """The finished point of a one-point store, or None."""
    if not path.exists():
        return None
    try:
        ds = xr.open_zarr(path, consolidated=False)
    except Exception:  # noqa: BLE001 - a store still being created
        return None
    if "status" not in ds or int(ds["status"].values.ravel()[0]) != 1:  # 1 = done (store.py)
        return None
    rec = {}
    for name in ("tau", "P", "mu", "eta", "N1", "kn", "steps", "dt", "wall_time_s"):
        if name in ds:
            rec[name] = float(ds[name].values.ravel()[0])
        if f"{name}_err" in ds:
            rec[f"{name}_err"] = float(ds[f"{name}_err"].values.ravel()[0])
    return rec


def run(args) -> None:
    from rheosim.sweep import parse_sweep
    from rheosim.sweep_runner import run_sweep

    out_dir = Path(args.out_dir)
    until = None
    if args.until:
        h, m = (int(x) for x in args.until.split(":"))
        until = _dt.datetime.now().replace(hour=h, minute=m, second=0, microsecond=0)
    for system, phi, pe, p_guess in CORNERS:
        name = corner_name(system, phi, pe)
        if args.only and not any(o in name for o in args.only):
            continue
        p_est = p_guess
        for ratio in RATIOS:
            if until and _dt.datetime.now() > until:
                print("stop: past --until", flush=True)
                return
            path = point_store(out_dir, system, phi, pe, ratio)
            rec = read_point(path)
            if rec is None:
                path.parent.mkdir(parents=True, exist_ok=True)
                sw = parse_sweep({"name": f"stiff_{name}_{ratio:g}", "base": scene(system, phi, pe, ratio, p_est),
                                  "grid": {"system.seed": [SEED]}})
                t0 = time.time()
                report = run_sweep(sw, path, workers=1, progress=False)
                print(f"{name} k_n/P = {ratio:g}: {time.time() - t0:.0f} s, failed {report.failed}", flush=True)
                rec = read_point(path)
            if rec is not None and rec.get("P", 0) > 0:
                p_est = rec["P"]
                print(f"  {name} k_n/P = {ratio:g}: k_n = {rec['kn']:.3g}, P = {rec['P']:.4g} ± {rec['P_err']:.2g}, "
                      f"tau = {rec['tau']:.4g} ± {rec['tau_err']:.2g}, mu = {rec['mu']:.4f} ± {rec['mu_err']:.4f}",
                      flush=True)


def summary(args) -> None:
    out_dir = Path(args.out_dir)
    rows = []
    for system, phi, pe, _ in CORNERS:
        for ratio in RATIOS:
            rec = read_point(point_store(out_dir, system, phi, pe, ratio))
            if rec is not None:
                rows.append({"system": system, "phi": phi, "Pe": pe, "kn_over_P_target": ratio,
                             "kn_over_P": rec["kn"] / rec["P"], **rec})
    meta = {"n": N, "equilibration_strain": EQUILIBRATION_STRAIN, "strain": STRAIN, "seed": SEED,
            "integrator": "euler_maruyama", "dt_fraction": DT_FRACTION, "eps_c": EPS_C,
            "script": "docs/examples/stiffness_study.py"}
    Path(args.json).write_text(json.dumps({"meta": meta, "points": rows}, indent=1) + "\n")
    print(f"{len(rows)} points -> {args.json}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "summary"])
    ap.add_argument("--out-dir", default="stiffness_runs")
    ap.add_argument("--only", action="append")
    ap.add_argument("--until")
    ap.add_argument("--json", default=str(Path(__file__).resolve().parents[1] / "stiffness_study.json"))
    args = ap.parse_args(argv)
    (run if args.what == "run" else summary)(args)


if __name__ == "__main__":
    main(sys.argv[1:])
