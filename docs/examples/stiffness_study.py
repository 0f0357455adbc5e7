"""The stiffness study of docs/accuracy.md ("The rigid limit"): tau, P, mu, eta against k_n/P.

    python docs/examples/stiffness_study.py run [--out-dir stiffness_runs] [--only brownian_0.82]
                                                [--until 17:40]
    python docs/examples/stiffness_study.py summary [--out-dir stiffness_runs] [--json docs/stiffness_study.json]
                                                    [--table framework/analysis/stiffness_shifts.json]

Each corner (system, phi, Pe) is run at k_n/P = 1e2 ... 3e4 under the paper's other settings
(Euler-Maruyama, dt = 0.05 zeta/k_n, Lees-Edwards, the [stiffness] calibration k_n = ratio * P).
Every point is a one-point sweep store of its own (resumable: a killed run restarted with the
same command runs only what is missing), so the stress sampling interval can follow the point's
steps per strain: it is set from the P of the corner's previous (softer) point so that the
softest point keeps ~20 samples per strain (the stress decorrelates within ~0.1 strain).
``--until`` starts no new point after that wall-clock time (the point in flight finishes).
``summary`` reads every finished store and writes one JSON record per point, and the package's
table of the stiffness systematic error (rheosim.analysis.stiffness_systematics) derived from it. Points of the
committed record (docs/stiffness_study.json, same N, strains and seed) count as done: on a fresh
machine ``run`` goes on with the missing ones and ``summary`` keeps the recorded ones.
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
# a point's run checkpoints every this many steps (about 10 min at N = 200), so that a point of
# hours (brownian 0.82 at 3e4 P) spans working periods: the killed study, restarted with the
# same command, goes on from the last checkpoint (run.checkpoint_every, resumed bit for bit)
CHECKPOINT_EVERY = 100_000_000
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
        "run": {"equilibration_strain": EQUILIBRATION_STRAIN, "strain": STRAIN, "chunk": 200_000,
                "checkpoint_every": CHECKPOINT_EVERY},
        "stiffness": {"kn_over_P": ratio, "tolerance": 0.05, "max_iterations": 6,
                      "strain": 0.5, "equilibration_strain": 0.3},
    }
    if system == "brownian":
        out["noise"] = {"kind": "brownian"}
    return out


def studied_scenes() -> dict:
    """system -> the potential kinds and boundary its scenes ran (the systematic-error table serves
    only scenes of the same make)."""
    out = {}
    for system, phi, pe, p_guess in CORNERS:
        sc = scene(system, phi, pe, RATIOS[0], p_guess)
        out[system] = {"potentials": [p["kind"] for p in sc["potentials"]], "boundary": sc["boundary"]["kind"]}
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


def recorded_points(json_path) -> dict:
    """(system, phi, Pe, ratio) -> the point of a committed record made with this script's settings
    (N, strains, seed), so that a fresh machine resumes the study instead of redoing it."""
    path = Path(json_path)
    if not path.exists():
        return {}
    data = json.loads(path.read_text())
    meta = data.get("meta", {})
    if (meta.get("n"), meta.get("strain"), meta.get("equilibration_strain"), meta.get("seed")) != \
            (N, STRAIN, EQUILIBRATION_STRAIN, SEED):
        return {}
    return {(r["system"], r["phi"], r["Pe"], r["kn_over_P_target"]): r for r in data.get("points", [])}


def run(args) -> None:
    from rheosim.scene.sweep import parse_sweep
    from rheosim.sweeps.runner import run_sweep

    out_dir = Path(args.out_dir)
    done = recorded_points(args.json)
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
            rec = read_point(path) or done.get((system, phi, pe, ratio))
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


LAWS = {"brownian": "sqrt", "analogue": "inverse", "rigid": "inverse"}  # stated, then checked by "power"
FIT_MIN_RATIO = 300.0  # the fits use k_n/P >= 300 (at 100 the overlaps reach ~10 % of d)
TARGET = 0.02          # the recipes' target statistical error (full mode: tau to 2 %)


def corner_fits(rows: list[dict]) -> list[dict]:
    """Per corner and observable: the stated law's fit, the free exponent, each ratio's shift."""
    from rheosim.analysis.rigid_limit import fit_rigid_limit

    out = []
    for system, phi, pe, _ in CORNERS:
        pts = [r for r in rows if (r["system"], r["phi"], r["Pe"]) == (system, phi, pe)
               and r["kn_over_P_target"] >= FIT_MIN_RATIO]
        for q in ("P", "tau", "mu", "eta"):
            use = [r for r in pts if f"{q}_err" in r and r[f"{q}_err"] > 0]
            if len(use) < 3:
                continue
            k = [r["kn"] for r in use]
            args = (k, [r[q] for r in use], [r[f"{q}_err"] for r in use])
            law = LAWS[system]
            fit = fit_rigid_limit(*args, law)
            rec = {"system": system, "phi": phi, "Pe": pe, "observable": q, "law": law, "n_points": len(use),
                   "q_inf": fit.q_inf, "q_inf_err": fit.q_inf_err, "c": fit.c, "c_err": fit.c_err,
                   "chi2": fit.chi2, "dof": fit.dof, "p_value": fit.p_value}
            if len(use) >= 4:
                try:
                    free = fit_rigid_limit(*args, "power")
                except RuntimeError as err:  # the least squares did not converge: no law to read off
                    free = None
                    rec["free_exponent_note"] = f"the free-exponent fit did not converge ({err})"
                # the free exponent says something only where it and its coefficient are resolved
                if free is not None and free.exponent > 0 and free.exponent_err < 0.5 * free.exponent \
                        and abs(free.c) > 2 * free.c_err:
                    rec.update(free_exponent=free.exponent, free_exponent_err=free.exponent_err,
                               free_q_inf=free.q_inf, free_q_inf_err=free.q_inf_err, free_chi2=free.chi2)
                elif free is not None:
                    rec["free_exponent_note"] = (f"not resolved (a = {free.exponent:.2g} ± {free.exponent_err:.2g}): "
                                                 "the data do not constrain a law")
            rec["shifts"] = []
            for r in [r for r in rows if (r["system"], r["phi"], r["Pe"]) == (system, phi, pe)]:
                rel, rel_e = fit.relative_shift(r["kn"])
                rec["shifts"].append({"kn_over_P_target": r["kn_over_P_target"], "kn": r["kn"],
                                      "rel_shift": rel, "rel_shift_err": rel_e,
                                      "below_half_target": bool(abs(rel) + 2 * rel_e < TARGET / 2)})
            out.append(rec)
    return out


def summary(args) -> None:
    out_dir = Path(args.out_dir)
    done = recorded_points(args.json)  # points of the committed record a fresh machine has no store of
    rows = []
    for system, phi, pe, _ in CORNERS:
        for ratio in RATIOS:
            rec = read_point(point_store(out_dir, system, phi, pe, ratio))
            if rec is not None:
                rows.append({"system": system, "phi": phi, "Pe": pe, "kn_over_P_target": ratio,
                             "kn_over_P": rec["kn"] / rec["P"], **rec})
            elif (system, phi, pe, ratio) in done:
                rows.append(done[(system, phi, pe, ratio)])
    meta = {"n": N, "equilibration_strain": EQUILIBRATION_STRAIN, "strain": STRAIN, "seed": SEED,
            "integrator": "euler_maruyama", "dt_fraction": DT_FRACTION, "eps_c": EPS_C,
            "laws": LAWS, "fit_min_ratio": FIT_MIN_RATIO, "target": TARGET, "scenes": studied_scenes(),
            "script": "docs/examples/stiffness_study.py"}
    fits = corner_fits(rows)
    study = {"meta": meta, "points": rows, "fits": fits}
    Path(args.json).write_text(json.dumps(study, indent=1) + "\n")
    print(f"{len(rows)} points, {len(fits)} fits -> {args.json}")
    if args.table:  # the package's table of the stiffness systematic error (rheosim.analysis.stiffness_systematics)
        from rheosim.analysis.stiffness_systematics import shift_table

        Path(args.table).write_text(json.dumps(shift_table(study), indent=1) + "\n")
        print(f"systematic-error table -> {args.table}")
    for f in fits:
        free = (f" free a = {f['free_exponent']:.2f} ± {f['free_exponent_err']:.2f}, q_inf = {f['free_q_inf']:.4g} ± "
                f"{f['free_q_inf_err']:.2g}" if "free_exponent" in f else "")
        print(f"{f['system']:9s} phi={f['phi']:.2f} Pe={f['Pe']:<6g} {f['observable']:4s} {f['law']:7s} "
              f"q_inf = {f['q_inf']:.4g} ± {f['q_inf_err']:.2g}  chi2/dof = {f['chi2']:.1f}/{f['dof']}{free}")
    if args.png:
        picture(rows, fits, args.png)
    if args.markdown:
        Path(args.markdown).write_text(markdown(rows, fits))
        print(f"tables -> {args.markdown}")


def _pm(v, e, digits=3):
    return f"{v:.{digits}g} ± {e:.2g}"


def markdown(rows, fits) -> str:
    """The tables of docs/accuracy.md: the runs per corner, then the fits."""
    out = ["| corner | k_n/P (asked → got) | k_n [kT/d²] | P | τ | μ | shift of P from the limit | of τ |",
           "|---|---|---|---|---|---|---|---|"]
    fit_of = {(f["system"], f["phi"], f["Pe"], f["observable"]): f for f in fits}
    for r in rows:
        key = (r["system"], r["phi"], r["Pe"])
        shifts = []
        for q in ("P", "tau"):
            f = fit_of.get(key + (q,))
            sh = next((x for x in (f or {}).get("shifts", []) if x["kn"] == r["kn"]), None)
            shifts.append(f"{100 * sh['rel_shift']:+.1f} ± {100 * sh['rel_shift_err']:.1f} %" if sh else "—")
        out.append(f"| {r['system']} φ = {r['phi']}, Pe = {r['Pe']:g} | {r['kn_over_P_target']:g} → "
                   f"{r['kn_over_P']:.3g} | {r['kn']:.3g} | {_pm(r['P'], r['P_err'], 4)} | {_pm(r['tau'], r['tau_err'], 4)} | "
                   f"{_pm(r['mu'], r['mu_err'])} | {shifts[0]} | {shifts[1]} |")
    out += ["", "| corner | observable | law | limit k_n → ∞ | χ²/dof (p) | free exponent a | free-law limit |",
            "|---|---|---|---|---|---|---|"]
    for f in fits:
        free = (f"{f['free_exponent']:.2f} ± {f['free_exponent_err']:.2f}", _pm(f["free_q_inf"], f["free_q_inf_err"], 4)) \
            if "free_exponent" in f else ("not resolved" if "free_exponent_note" in f else "—", "—")
        p = f"{f['p_value']:.2g}" if f["dof"] > 0 else "—"
        out.append(f"| {f['system']} φ = {f['phi']}, Pe = {f['Pe']:g} | {f['observable']} | {f['law']} | "
                   f"{_pm(f['q_inf'], f['q_inf_err'], 4)} | {f['chi2']:.1f}/{f['dof']} ({p}) | {free[0]} | {free[1]} |")
    return "\n".join(out) + "\n"


def picture(rows, fits, png) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    corners = [c for c in CORNERS if any((r["system"], r["phi"], r["Pe"]) == c[:3] for r in rows)]
    fig, axes = plt.subplots(2, len(corners), figsize=(3.2 * len(corners), 5.6), squeeze=False)
    for col, (system, phi, pe, _) in enumerate(corners):
        pts = sorted([r for r in rows if (r["system"], r["phi"], r["Pe"]) == (system, phi, pe)],
                     key=lambda r: r["kn"])
        for row, q in enumerate(("P", "mu")):
            ax = axes[row, col]
            kn = np.array([r["kn"] for r in pts])
            ax.errorbar(kn, [r[q] for r in pts], [r[f"{q}_err"] for r in pts], fmt="o", ms=4, capsize=2,
                        label="runs")
            for r in pts:
                ax.annotate(f"{r['kn_over_P_target']:g}", (r["kn"], r[q]), fontsize=6, xytext=(3, -9),
                            textcoords="offset points")
            fit = next((f for f in fits if (f["system"], f["phi"], f["Pe"], f["observable"]) ==
                        (system, phi, pe, q)), None)
            if fit is not None:
                kk = np.geomspace(kn.min(), 30 * kn.max(), 100)
                a = {"sqrt": 0.5, "inverse": 1.0}[fit["law"]]
                ax.plot(kk, fit["q_inf"] + fit["c"] * kk ** -a, "-", lw=1, label=f"{fit['law']} law")
                ax.axhspan(fit["q_inf"] - fit["q_inf_err"], fit["q_inf"] + fit["q_inf_err"], color="0.88")
                if "free_exponent" in fit:
                    c = (np.mean([r[q] for r in pts if r["kn"] == kn.max()]) - fit["free_q_inf"]) * kn.max() ** fit["free_exponent"]
                    ax.plot(kk, fit["free_q_inf"] + c * kk ** -fit["free_exponent"], "--", lw=1,
                            label=f"free: a = {fit['free_exponent']:.2f}")
            lo = min(r[q] - 2 * r[f"{q}_err"] for r in pts if r["kn_over_P_target"] >= FIT_MIN_RATIO / 3)
            hi = max(r[q] + 2 * r[f"{q}_err"] for r in pts)
            ax.set_ylim(lo - 0.1 * (hi - lo), hi + 0.25 * (hi - lo))
            ax.set_xscale("log")
            ax.set_xlabel("k_n [kT/d^2] (labels: k_n/P)")
            ax.set_ylabel(q)
            ax.legend(fontsize=6)
            if row == 0:
                ax.set_title(f"{system}, phi={phi}, Pe={pe:g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    print(f"picture -> {png}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "summary"])
    ap.add_argument("--out-dir", default="stiffness_runs")
    ap.add_argument("--only", action="append")
    ap.add_argument("--until")
    ap.add_argument("--json", default=str(Path(__file__).resolve().parents[1] / "stiffness_study.json"))
    ap.add_argument("--table", default=str(Path(__file__).resolve().parents[2] / "framework" / "analysis"
                                           / "stiffness_shifts.json"),
                    help="write the package's stiffness systematic-error table here ('' for none)")
    ap.add_argument("--markdown", default=None, help="write the tables of docs/accuracy.md here")
    ap.add_argument("--png", default=str(Path(__file__).resolve().parents[1] / "img" / "stiffness_study.png"))
    args = ap.parse_args(argv)
    (run if args.what == "run" else summary)(args)


if __name__ == "__main__":
    main(sys.argv[1:])
