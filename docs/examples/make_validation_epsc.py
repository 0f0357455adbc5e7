"""The analogue's cut-off eps_c against the Brownian system (docs/validation.md, issue 11 section 3).

    python docs/examples/make_validation_epsc.py run    [--out docs/validation_epsc.json]
    python docs/examples/make_validation_epsc.py report [--out docs/validation_epsc.json]
    python docs/examples/make_validation_epsc.py run --out held.json --seed 2 --n 400 --eps 0.1 \
        --points 0.73:0.01,0.73:0.1,0.73:1,0.82:0.1                  # held apart (issue 22 item 4)
    python docs/examples/make_validation_epsc.py confirm held.json [more.json ...]

``confirm`` prints, for each record, eps_c = 0.1 d against the Brownian system at each (phi, Pe)
in % and paired standard errors, beside the choosing record's numbers: the choice of 0.1 d was
made on N = 400, seed 1 (the default record), and is confirmed only on runs that did not make it.

``run`` simulates, at each phi of PHIS and Pe of PES, the Brownian system and the analogue at each
eps_c of EPS_C, built as the recipes build them (recipes/shared.py, quick mode: Lees-Edwards
shear, the rule k_n = 1e4 P calibrated per point, the quick stiffness table and stress sampling),
at N disks and the production strain STRAIN after EQ_STRAIN. Every finished point is written to
the JSON at once (a rerun skips what is there). ``report`` prints the tables of docs/validation.md
(each analogue against the Brownian system, in standard errors and in %; the chi^2 of the
eps_c > d/10 curves about their weighted mean) and draws docs/img/validation_epsc.png.

Units: d = 1, eta_f = 1, kT = 1; P in kT/d^2 (particle-borne, S_yy), eta = tau/gamma_dot in eta_f.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy import stats

from rheosim.core.statistics import mean_with_error
from rheosim.results.io import results_dataset
from rheosim.recipes import shared
from rheosim.runtime.calibration import calibrated_simulation
from rheosim.scene.specs import parse_scene

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "validation_epsc.json"
PNG = HERE.parent / "img" / "validation_epsc.png"

N = 400
MODE = "quick"                               # the recipes' mode whose parameters are used
EPS_C = (0.055, 0.1, 0.15, 0.2, 0.3)         # d
PHIS = (0.73, 0.82)
# The grid as recorded in docs/validation_epsc.json (the default of ``run``): the quick Pe grid
# (0.01 ... 100 in half decades, shared.PARAMS["quick"].pe) cut to its decades at phi = 0.73 and to
# Pe = 0.1 at 0.82, to fit 55 min of one core. A point costs ~ P/Pe steps: at phi = 0.82 Pe = 0.1
# takes ~2 min at N = 400, Pe = 0.01 would take ~20. ``run --grid quick`` runs the whole quick grid
# (Pe >= 0.1 at 0.82), in the order of PRIORITY first; the record also holds two points of an
# earlier run order beyond the default (phi = 0.82, Pe = 100: Brownian and eps_c = 0.055 d).
PES = {0.73: (0.01, 0.1, 1.0, 10.0, 100.0), 0.82: (0.1,)}
PES_QUICK = {0.73: shared.PARAMS[MODE].pe, 0.82: tuple(v for v in shared.PARAMS[MODE].pe if v >= 0.1)}
# the order run, most telling first (the budget ends the run; docs/validation.md says what it reached):
# phi = 0.73 over the decades, the low-Pe point of 0.82, then Pe = 0.01 at 0.73 (the recipes' quick
# mode found the analogue's P 19 % above the Brownian there), then 0.82's decades
PRIORITY = ((0.73, 100.0), (0.73, 10.0), (0.73, 1.0), (0.73, 0.1), (0.82, 0.1), (0.73, 0.01),
            (0.82, 1.0), (0.82, 10.0), (0.82, 100.0))
EQ_STRAIN = shared.PARAMS[MODE].equilibration_strain   # 0.3
STRAIN = shared.PARAMS[MODE].strain                    # 1.0
SEED = 1
BINS = 100                                   # strain bins of the stored P and tau series
ABOVE = (0.15, 0.2, 0.3)                     # the eps_c > d/10 of the paper's statement


def scene(system: str, eps_c: float | None, phi: float, pe: float, n: int = N, strain: float = STRAIN,
          eq_strain: float = EQ_STRAIN, seed: int = SEED) -> dict:
    """The recipes' sheared scene (shared.sheared_base, the quick parameters) for one point:
    ``system`` "brownian" (harmonic + noise) or "analogue" (generalized entropic, cut-off eps_c)."""
    p = shared.PARAMS[MODE]
    high = pe > 1
    base = shared.sheared_base(p, n, high)
    base["system"].update(phi=phi, Pe=pe, seed=seed)
    if system == "brownian":
        base.update(shared.brownian(p)["set"])
    elif system == "analogue":
        base.update(shared.analogue(p, eps_c, p.kn_start_high if high else p.kn_start)["set"])
    else:
        raise ValueError(f"system: {system!r} is not 'brownian' or 'analogue'")
    base["run"].update(strain=strain, equilibration_strain=eq_strain, progress=False)
    return base


def _v(ds, name):
    return float(ds[name].values.ravel()[0])


def run_point(system: str, eps_c, phi: float, pe: float, **kw) -> dict:
    """One point: P, eta (and tau, mu) with their errors, the error warnings, k_n, steps, wall seconds."""
    t0 = time.perf_counter()
    sim = calibrated_simulation(parse_scene(scene(system, eps_c, phi, pe, **kw)))
    sim.run_scene()
    wall = time.perf_counter() - t0
    ds = results_dataset(sim)
    out = {"system": system, "eps_c": eps_c, "phi": phi, "Pe": pe, "n": int(sim.state.n_mobile),
           "wall_s": wall, "steps": int(sim.steps_run), "dt": float(sim.dt),
           "kn": float(sim.calibration.get("kn_calibrated", math.nan)),
           "calibration_converged": int(sim.calibration.get("calibration_converged", 0))}
    for name in ("P", "eta", "tau", "mu"):
        out[name], out[f"{name}_err"] = _v(ds, name), _v(ds, f"{name}_err")
    for name in ("P", "tau"):  # eta = tau/gamma_dot: its error bar is tau's, and so is its warning
        out[f"{name}_warning"] = ds[name].attrs.get("error_warning", "")
        out[f"{name}_n_eff"] = float(ds[name].attrs.get("n_eff", math.nan))
    out["eta_warning"] = out["tau_warning"]
    # P and tau averaged over BINS equal bins of the production strain: the curves of one (phi, Pe)
    # start from one packing and are correlated, so their differences take a paired error
    strain = ds["strain"].values.ravel()
    edges = np.linspace(strain.min(), strain.max() + 1e-12, BINS + 1)
    idx = np.clip(np.digitize(strain, edges) - 1, 0, BINS - 1)
    for name in ("P", "tau"):
        series = ds[f"{name}_series"].values.ravel()
        out[f"{name}_bins"] = [float(series[idx == b].mean()) if np.any(idx == b) else math.nan for b in range(BINS)]
    return out


def key(system: str, eps_c, phi: float, pe: float) -> str:
    return f"{system} eps_c={eps_c if eps_c is not None else '-'} phi={phi:g} Pe={pe:g}"


def jobs(phis=PHIS, pes=None, eps=EPS_C):
    """(system, eps_c, phi, Pe) in the order run: the (phi, Pe) of PRIORITY first, then the rest of
    the grid (phi = 0.73 first, large Pe first); at each (phi, Pe) the Brownian point and every eps_c
    together (an interrupted run misses whole (phi, Pe), never part of one)."""
    pes = PES if pes is None else pes
    grid = [(phi, v) for phi in phis for v in sorted(pes[phi] if isinstance(pes, dict) else pes, reverse=True)]
    order = [g for g in PRIORITY if g in grid] + [g for g in grid if g not in PRIORITY]
    out = []
    for phi, pe in order:
        out.append(("brownian", None, phi, pe))
        out += [("analogue", e, phi, pe) for e in eps]
    return out


def _save(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(path)


def run(out: Path, phis=PHIS, pes=None, eps=EPS_C, **kw) -> dict:
    """Run every point not yet in ``out``, writing the JSON after each."""
    data = json.loads(out.read_text()) if out.exists() else {"points": {}}
    data["protocol"] = {"n": kw.get("n", N), "mode": MODE, "eq_strain": kw.get("eq_strain", EQ_STRAIN),
                        "strain": kw.get("strain", STRAIN), "seed": kw.get("seed", SEED),
                        "kn_over_P": shared.PARAMS[MODE].stiffness["kn_over_P"],
                        "stiffness": shared.PARAMS[MODE].stiffness}
    for system, e, phi, pe in jobs(phis, pes, eps):
        k = key(system, e, phi, pe)
        if k in data["points"]:
            continue
        res = run_point(system, e, phi, pe, **kw)
        data["points"][k] = res
        _save(out, data)
        print(f"{k}: P = {res['P']:.4g} +- {res['P_err']:.2g}, eta = {res['eta']:.4g} +- {res['eta_err']:.2g}, "
              f"{res['steps']} steps, {res['wall_s']:.0f} s {res['P_warning'] or ''}", flush=True)
    return data


def chi2_agreement(vals, errs) -> dict:
    """chi^2 of values about their weighted mean, its dof and p-value."""
    v, e = np.asarray(vals, float), np.asarray(errs, float)
    w = 1 / e**2
    m = float(np.sum(w * v) / np.sum(w))
    c2 = float(np.sum(w * (v - m) ** 2))
    dof = v.size - 1
    return {"mean": m, "chi2": c2, "dof": dof, "p": float(stats.chi2.sf(c2, dof)) if dof > 0 else math.nan}


def _bins(p: dict, q: str) -> np.ndarray:
    """The strain-binned series of P, or of eta = tau/gamma_dot (gamma_dot = tau/eta of the point)."""
    if q == "P":
        return np.asarray(p["P_bins"], float)
    return np.asarray(p["tau_bins"], float) * (p["eta"] / p["tau"])


def paired(a: dict, b: dict, q: str) -> dict:
    """a - b for quantity q, with the paired error: the block-averaged error of the bin-by-bin
    difference series (both runs start from one packing; their noise is partly common)."""
    d = _bins(a, q) - _bins(b, q)
    d = d[np.isfinite(d)]
    est = mean_with_error(d)
    diff = a[q] - b[q]
    return {"diff": diff, "paired_err": float(est.stderr), "paired_sigma": diff / float(est.stderr),
            "independent_sigma": diff / math.hypot(a[f"{q}_err"], b[f"{q}_err"]), "rel": a[q] / b[q] - 1,
            "paired_method": str(est.method)}


def analyse(data: dict) -> dict:
    """Per (phi, Pe): each analogue against the Brownian point and the eps_c > d/10 analogues
    against each other (paired and independent sigma, %), and their chi^2 about their weighted mean
    with the independent errors; per phi: the largest deviations."""
    pts = data["points"]
    rows, summary = [], {}
    phis = sorted({p["phi"] for p in pts.values()})
    for phi in phis:
        pes = sorted({p["Pe"] for p in pts.values() if p["phi"] == phi})
        tot = {q: [0.0, 0] for q in ("P", "eta")}
        worst = {q: {"paired_sigma": 0.0, "rel": 0.0} for q in ("P", "eta")}
        for pe in pes:
            b = pts.get(key("brownian", None, phi, pe))
            ana = {p["eps_c"]: p for p in pts.values() if p["system"] == "analogue" and p["phi"] == phi and p["Pe"] == pe}
            row = {"phi": phi, "Pe": pe, "analogue": {}, "pairs_above": {}}
            for e, a in sorted(ana.items()):
                if b:
                    row["analogue"][f"{e:g}"] = {q: paired(a, b, q) for q in ("P", "eta")}
            above = [e for e in ABOVE if e in ana]
            for i, e1 in enumerate(above):
                for e2 in above[i + 1:]:
                    pr = {q: paired(ana[e2], ana[e1], q) for q in ("P", "eta")}
                    row["pairs_above"][f"{e2:g}-{e1:g}"] = pr
                    for q in ("P", "eta"):
                        if abs(pr[q]["paired_sigma"]) > abs(worst[q]["paired_sigma"]):
                            worst[q] = {"paired_sigma": pr[q]["paired_sigma"], "rel": pr[q]["rel"], "Pe": pe,
                                        "pair": f"{e2:g}-{e1:g}"}
            if len(above) >= 2:
                for q in ("P", "eta"):
                    c = chi2_agreement([ana[e][q] for e in above], [ana[e][f"{q}_err"] for e in above])
                    c["spread_rel"] = (max(ana[e][q] for e in above) - min(ana[e][q] for e in above)) / c["mean"]
                    row[f"{q}_above"] = c
                    tot[q][0] += c["chi2"]
                    tot[q][1] += c["dof"]
            rows.append(row)
        summary[f"{phi:g}"] = {q: {"chi2": c2, "dof": dof, "p": float(stats.chi2.sf(c2, dof)) if dof else math.nan,
                                   "worst_pair": worst[q]} for q, (c2, dof) in tot.items()}
    return {"rows": rows, "above": summary, "eps_c_above": list(ABOVE),
            "total_wall_s": sum(p["wall_s"] for p in pts.values()), "n_points": len(pts)}


def _pm(v, e):
    if not (math.isfinite(v) and math.isfinite(e)) or e <= 0:
        return f"{v:.3g}"
    digits = max(0, 1 - int(math.floor(math.log10(e))))
    return f"{v:.{digits}f} ± {e:.{digits}f}"


def markdown(an: dict) -> str:
    """The tables of docs/validation.md."""
    eps = sorted({float(e) for r in an["rows"] for e in r["analogue"]})
    out = []
    for q, label in (("P", "P d²/kT"), ("eta", "η/η_f")):
        out += [f"**{label}** (flags: * = a warning on the error bar, n_eff < 30 or drift)", "",
                "| φ | Pe | Brownian | " + " | ".join(f"ε_c = {e:g}" for e in eps) + " | χ²/dof, ε_c > 0.1 (p) |",
                "|---|---|---|" + "---|" * len(eps) + "---|"]
        for r in an["rows"]:
            b = an["_points"].get(key("brownian", None, r["phi"], r["Pe"]))
            flag = (lambda p: "*" if p[q + "_warning"] else "")
            cells = [f"{_pm(b[q], b[q + '_err'])}{flag(b)}" if b else "–"]
            for e in eps:
                a = an["_points"].get(key("analogue", e, r["phi"], r["Pe"]))
                d = r["analogue"].get(f"{e:g}", {})
                if not a:
                    cells.append("–")
                    continue
                dev = (f" ({100 * d[q]['rel']:+.0f} %, {d[q]['paired_sigma']:+.1f} σ)" if q in d else "")
                cells.append(f"{_pm(a[q], a[q + '_err'])}{flag(a)}{dev}")
            c = r.get(f"{q}_above")
            cells.append(f"{c['chi2']:.1f}/{c['dof']} ({c['p']:.2g})" if c else "–")
            out.append(f"| {r['phi']:g} | {r['Pe']:g} | " + " | ".join(cells) + " |")
        out.append("")
    pairs = sorted({k for r in an["rows"] for k in r["pairs_above"]})
    out += ["**ε_c > d/10 against each other** (difference in %, paired σ)", "",
            "| φ | Pe | " + " | ".join(f"P: {k}" for k in pairs) + " | " + " | ".join(f"η: {k}" for k in pairs) + " |",
            "|---|---|" + "---|" * (2 * len(pairs))]
    for r in an["rows"]:
        cells = []
        for q in ("P", "eta"):
            for k in pairs:
                d = r["pairs_above"].get(k)
                cells.append(f"{100 * d[q]['rel']:+.1f} % ({d[q]['paired_sigma']:+.1f} σ)" if d else "–")
        out.append(f"| {r['phi']:g} | {r['Pe']:g} | " + " | ".join(cells) + " |")
    out += ["", "Sum over Pe of the χ² of the ε_c > d/10 curves about their weighted mean (independent errors):", ""]
    for phi, s in an["above"].items():
        out.append(f"* φ = {phi}: P χ² = {s['P']['chi2']:.2f}/{s['P']['dof']} (p = {s['P']['p']:.2g}); "
                   f"η χ² = {s['eta']['chi2']:.2f}/{s['eta']['dof']} (p = {s['eta']['p']:.2g}); largest paired "
                   f"differences: P {s['P']['worst_pair']}, η {s['eta']['worst_pair']}")
    out.append(f"\n{an['n_points']} points, {an['total_wall_s']:.0f} s of wall time in all (one core).")
    return "\n".join(out)


def figure(data: dict, png: Path) -> None:
    """P and eta against Pe, one column per phi, one curve per eps_c and the Brownian one; below
    them each analogue's P and eta over the Brownian one at the same (phi, Pe)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = list(data["points"].values())
    phis = sorted({p["phi"] for p in pts})
    fig, axes = plt.subplots(4, len(phis), figsize=(5.2 * len(phis), 13.5), squeeze=False)
    eps = sorted({p["eps_c"] for p in pts if p["system"] == "analogue"})
    cmap = plt.get_cmap("viridis")
    curves = [("brownian", None, "k", "Brownian", "s")] + [
        ("analogue", e, cmap(i / max(1, len(eps) - 1)), f"analogue, ε_c = {e:g} d", "o") for i, e in enumerate(eps)]
    labels = {"P": "P d²/kT", "eta": "η/η_f (particle-borne)"}
    for j, phi in enumerate(phis):
        brown = {p["Pe"]: p for p in pts if p["phi"] == phi and p["system"] == "brownian"}
        for i, (q, ratio) in enumerate((("P", False), ("eta", False), ("P", True), ("eta", True))):
            ax = axes[i, j]
            for k, (system, e, col, label, mk) in enumerate(curves):
                sel = sorted((p for p in pts if p["phi"] == phi and p["system"] == system and p["eps_c"] == e
                              and (not ratio or p["Pe"] in brown)), key=lambda p: p["Pe"])
                if not sel or (ratio and system == "brownian"):
                    continue
                shift = 10 ** (0.025 * (k - len(curves) / 2))  # spread the markers a little along Pe
                x = np.array([p["Pe"] for p in sel]) * shift
                y = np.array([p[q] for p in sel])
                err = np.array([p[f"{q}_err"] for p in sel])
                if ratio:  # the analogue's error bar only (the Brownian one is the grey band)
                    ref = np.array([brown[p["Pe"]][q] for p in sel])
                    y, err = y / ref, err / ref
                ax.errorbar(x, y, err, color=col, marker=mk, ms=4, capsize=2,
                            lw=1.4 if system == "brownian" else 1, label=label)
            if ratio:
                xb = np.array(sorted(brown))
                rel = np.array([brown[v][f"{q}_err"] / brown[v][q] for v in xb])
                ax.fill_between(xb, 1 - rel, 1 + rel, color="0.8", label="Brownian ± 1 error")
                ax.axhline(1.0, color="k", lw=0.8)
                ax.set(xscale="log", xlabel="Pe", ylabel=f"{q} analogue / {q} Brownian")
            else:
                ax.set(xscale="log", yscale="log", xlabel="Pe", ylabel=labels[q])
            ax.set_title(f"φ = {phi:g}, N = {pts[0]['n']}", fontsize=9)
            if j == 0 and i in (0, 2):
                ax.legend(fontsize=7)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)


def report(out: Path, png: Path) -> dict:
    data = json.loads(out.read_text())
    an = analyse(data)
    an["_points"] = data["points"]
    print(markdown(an))
    an.pop("_points")
    figure(data, png)
    return an


CHOSEN = 0.1  # shared.EPS_C_LONG, chosen on the default record


def confirm(paths, chosen: float = CHOSEN, reference: Path = DEFAULT_OUT) -> list[dict]:
    """eps_c = ``chosen`` against the Brownian system, per (phi, Pe), in each record of ``paths``
    and in the choosing record: P and eta in % and paired sigma (printed, and returned as rows)."""
    rows = []
    for path in [reference, *paths]:
        data = json.loads(Path(path).read_text())
        proto = data.get("protocol", {})
        pts = data["points"]
        for (phi, pe) in sorted({(p["phi"], p["Pe"]) for p in pts.values()}):
            b, a = pts.get(key("brownian", None, phi, pe)), pts.get(key("analogue", chosen, phi, pe))
            if not (a and b):
                continue
            row = {"record": str(path), "n": proto.get("n"), "seed": proto.get("seed"), "phi": phi, "Pe": pe,
                   "chose": Path(path).resolve() == Path(reference).resolve()}
            for q in ("P", "eta"):
                row[q] = paired(a, b, q)
            rows.append(row)
            print(f"{'choosing' if row['chose'] else 'held apart'} N = {row['n']} seed {row['seed']}: phi = {phi:g}, "
                  f"Pe = {pe:g}: P {100 * row['P']['rel']:+.1f} % ({row['P']['paired_sigma']:+.1f} paired sigma), "
                  f"eta {100 * row['eta']['rel']:+.1f} % ({row['eta']['paired_sigma']:+.1f})", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "report", "confirm"])
    ap.add_argument("records", nargs="*", type=Path, help="confirm: the held-apart records")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--png", type=Path, default=PNG)
    ap.add_argument("--grid", choices=["recorded", "quick"], default="recorded",
                    help="recorded: the grid of docs/validation_epsc.json (PES); quick: the recipes' whole quick grid")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--n", type=int, default=N)
    ap.add_argument("--eps", help="comma-separated eps_c [d] (default: EPS_C)")
    ap.add_argument("--points", help="comma-separated phi:Pe (default: the --grid's)")
    args = ap.parse_args()
    if args.what == "run":
        pes = PES if args.grid == "recorded" else PES_QUICK
        phis = PHIS
        if args.points:
            pairs = [tuple(float(v) for v in item.split(":")) for item in args.points.split(",")]
            phis = tuple(sorted({phi for phi, _ in pairs}))
            pes = {phi: tuple(pe for f, pe in pairs if f == phi) for phi in phis}
        eps = tuple(float(v) for v in args.eps.split(",")) if args.eps else EPS_C
        run(args.out, phis=phis, pes=pes, eps=eps, n=args.n, seed=args.seed)
    elif args.what == "confirm":
        confirm(args.records)
    else:
        report(args.out, args.png)


if __name__ == "__main__":
    main()
