"""The rigid limit at low J under an imposed pressure (docs/validation.md, issue 11 section 4).

    python docs/examples/make_validation_rigid.py run    [--out docs/validation_rigid.json] [--only N]
    python docs/examples/make_validation_rigid.py report [--out docs/validation_rigid.json]

``run`` simulates the recipes' ``rigid_pressure`` scene (recipes/shared.py: harmonic contacts,
no noise, rough walls under an imposed normal stress P = 1, k_n = 1e4 P, Euler-Maruyama at
dt = 0.05 or 0.2 zeta/k_n (FAST_DT, see ORDER), start phi = 0.80) at each (N, J, dt) of ORDER, for the strains of STRAINS, and
writes every finished point to the JSON at once (a rerun skips what is there). J is the
nominal eta_f gamma_dot / P (the shear rate imposed on the walls); the analysis uses the paper's J
at the output phi from the bulk shear rate fitted to u_x(y), as Fig. 4 does
(recipes/fig4._pressure_grid). The stress, gap and profile are sampled SAMPLES_PER_STRAIN times
per strain whatever J (a fixed number of steps would store 10^6 samples per strain at J = 1e-5).

``report`` prints the tables of docs/validation.md: per point mu, phi, the band pressure against
the imposed one (the recipe's settling criterion, fig4._settled) and the drift of mu between the
production's halves; the fits mu = mu_c + a J^nu (nu free, with the mu_c-nu correlation, and
nu = 1/2) on each N and on the lowest-J windows; and docs/img/validation_rigid.png.

Units: d = 1, eta_f = 1, kT = 1 (unused: no noise); P = 1 sets the stress unit.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from rheosim.results.io import results_dataset
from rheosim.recipes import shared
from rheosim.runtime.simulation import Simulation
from rheosim.scene.specs import parse_scene
from rheosim.scene.sweep import expand

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "validation_rigid.json"
PNG = HERE.parent / "img" / "validation_rigid.png"

MODE = "quick"
PHI0 = shared.PHI_PRESSURE_START            # 0.80, the start packing (phi is an output)
KN_OVER_P = 1.0e4
DT_FRACTION = 0.05
SAMPLES_PER_STRAIN = 2000
SEED = 1
# (N, J): N = 100 from 1e-2 to 1e-5, N = 400 from 1e-2 to 1e-4 (the finite-size check where they overlap)
J_100 = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
J_400 = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
# (equilibration, production) strain per J: the gap settles within a strain ~ J zeta n Ly dLy / 8
# (pressure_walls; < 0.1 for J <= 1e-3 at these N), the shear fabric within ~0.3
STRAINS = {1e-2: (1.0, 6.0), 3e-3: (0.5, 6.0), 1e-3: (0.5, 5.0), 3e-4: (0.5, 4.0),
           1e-4: (0.5, 3.0), 3e-5: (0.4, 2.5), 1e-5: (0.3, 2.0)}
# A point is (N, J, dt_fraction). The sheared recipes' dt = 0.05 zeta/k_n down to J = 3e-4 at N = 100 and
# 1e-3 at N = 400; below, dt = 0.2 zeta/k_n (stable and correct in docs/stability.md's athermal case
# at Pe 1), four times cheaper, checked against 0.05 at J = 1e-2 ... 3e-4 (N = 100): the cheaper
# route for the one expensive regime (a strain at J = 1e-5 costs ~5e10 particle-steps at N = 100
# at dt = 0.05 zeta/k_n).
FAST_DT = 0.2
ORDER = ([(100, j, DT_FRACTION) for j in J_100 if j >= 3e-4] + [(100, j, FAST_DT) for j in (1e-2, 3e-3, 1e-3, 3e-4)]
         + [(400, j, DT_FRACTION) for j in J_400 if j >= 1e-3]
         + [(400, 3e-4, FAST_DT), (400, 1e-4, FAST_DT)]
         + [(100, 1e-4, FAST_DT), (100, 3e-5, FAST_DT), (100, 1e-5, FAST_DT)])


def zeta0() -> float:
    """The drag of every disk in the run, the paper's 3 pi eta_f d/(1 - phi) at the start phi."""
    return 3.0 * math.pi / (1.0 - PHI0)


def steps_per_strain(j: float, dt_fraction: float = DT_FRACTION) -> float:
    """Steps of dt = dt_fraction zeta/k_n per unit strain at gamma_dot = J P/eta_f (P = 1)."""
    return 1.0 / (j * dt_fraction * zeta0() / KN_OVER_P)


def scene(n: int, j: float, eq_strain: float, strain: float, dt_fraction: float = DT_FRACTION,
          seed: int = SEED) -> dict:
    """The recipes' rigid_pressure point (shared.rigid_pressure) at N disks and nominal J."""
    base = copy.deepcopy(expand(shared.rigid_pressure(MODE)["rigid_pressure"])[0].scene)
    every = max(20, int(round(steps_per_strain(j, dt_fraction) / SAMPLES_PER_STRAIN)))
    base["system"].update(n=n, Pe=j, seed=seed, phi=PHI0)
    base["potentials"] = [shared.harmonic(KN_OVER_P)]
    base.pop("stiffness", None)
    base["integrator"] = {"kind": "euler_maruyama", "dt_fraction": dt_fraction}
    base["observers"] = [{"kind": "stress", "every": every}, {"kind": "contacts", "every": 10 * every},
                         {"kind": "wall_gap", "every": every}, {"kind": "velocity_profile", "every": every}]
    chunk = every * max(1, int(round(2.0e5 / every)))
    base["run"] = {"equilibration_strain": eq_strain, "strain": strain, "chunk": chunk, "progress": False}
    return base


def _v(ds, name):
    return float(ds[name].values.ravel()[0])


def run_point(n: int, j: float, dt_fraction: float = DT_FRACTION, **kw) -> dict:
    """One point: mu, tau, P (band), phi, the bulk shear rate, z, the halves of mu, cost."""
    eq, strain = kw.pop("strains", STRAINS[j])
    t0 = time.perf_counter()
    sim = Simulation(parse_scene(scene(n, j, eq, strain, dt_fraction, **kw)))
    sim.run_scene()
    wall = time.perf_counter() - t0
    ds = results_dataset(sim)
    out = {"n": n, "J_nominal": j, "dt_fraction": dt_fraction, "eq_strain": eq, "strain": strain, "wall_s": wall,
           "steps": int(sim.steps_run), "dt": float(sim.dt), "n_total": len(sim.state.diameters),
           "particle_steps": float(sim.steps_run) * len(sim.state.diameters)}
    for name in ("mu", "tau", "P", "phi_measured", "z"):
        if name in ds:
            out[name] = _v(ds, name)
            if f"{name}_err" in ds:
                out[f"{name}_err"] = _v(ds, f"{name}_err")
    out["shear_rate_bulk"] = _v(ds, "shear_rate_bulk")
    for name in ("tau", "P"):
        out[f"{name}_warning"] = ds[name].attrs.get("error_warning", "")
        out[f"{name}_n_eff"] = float(ds[name].attrs.get("n_eff", math.nan))
        out[f"{name}_error_method"] = ds[name].attrs.get("error_method", "")
    # halves of the production: the drift check (mu of each half from its tau and P means)
    tau_s, p_s = ds["tau_series"].values.ravel(), ds["P_series"].values.ravel()
    h = len(tau_s) // 2
    out["mu_halves"] = [float(tau_s[:h].mean() / p_s[:h].mean()), float(tau_s[h:].mean() / p_s[h:].mean())]
    if "wall_gap_Ly_series" in ds:  # the gap over the production's halves (the wall_gap observer)
        ly = ds["wall_gap_Ly_series"].values.ravel()
        g = len(ly) // 2
        out["Ly_halves"] = [float(ly[:g].mean()), float(ly[g:].mean())]
    return out


def key(n: int, j: float, dt_fraction: float = DT_FRACTION) -> str:
    return f"N={n} J={j:g}" + ("" if dt_fraction == DT_FRACTION else f" dt={dt_fraction:g}")


def _save(path: Path, data: dict) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(path)


def run(out: Path, order=ORDER, only: int | None = None, n: int | None = None, seed: int = SEED) -> dict:
    """Run every point of ``order`` (of ``n`` disks only, if given) not yet in ``out``, writing the
    JSON after each: re-read and merged at each write, so that one run per N can share the file.
    ``seed``: another seed replicates the record instead of replaying it."""
    data = json.loads(out.read_text()) if out.exists() else {"points": {}}
    protocol = {"mode": MODE, "phi_start": PHI0, "kn_over_P": KN_OVER_P, "dt_fraction": DT_FRACTION,
                        "samples_per_strain": SAMPLES_PER_STRAIN, "seed": seed, "pressure": 1.0,
                        "strains": {f"{j:g}": list(v) for j, v in STRAINS.items()}}
    done = 0
    for size, j, dtf in order:
        k = key(size, j, dtf)
        if (n is not None and size != n) or k in data["points"]:
            continue
        res = run_point(size, j, dtf, seed=seed)
        data = json.loads(out.read_text()) if out.exists() else {"points": {}}
        data["protocol"] = protocol
        data["points"][k] = res
        _save(out, data)
        print(f"{k}: mu = {res['mu']:.4f} +- {res.get('mu_err', math.nan):.4f}, phi = {res['phi_measured']:.4f}, "
              f"P = {res['P']:.3f} +- {res.get('P_err', math.nan):.3f}, {res['steps']} steps, {res['wall_s']:.0f} s, "
              f"{1e9 * res['wall_s'] / res['particle_steps']:.1f} ns/particle-step", flush=True)
        done += 1
        if only is not None and done >= only:
            break
    return data


PAPER_MU_C = 0.09          # the paper's rigid reference (Fig. 4)
LITERATURE = ("Peyneau & Roux 2008 (3D frictionless spheres, quasistatic): mu_c ~ 0.10; "
              "DeGiuli et al. 2015 (2D frictionless disks, overdamped): mu_c ~ 0.1")


def j_paper(p: dict) -> float:
    """The paper's J at the output phi (recipes/fig4._pressure_grid): (gamma_dot_bulk/P) (1 - phi)/(1 - phi_0)."""
    return p["shear_rate_bulk"] / p["P"] * (1.0 - p["phi_measured"]) / (1.0 - PHI0)


def settled(p: dict) -> bool:
    """The recipe's criterion (fig4._settled): the band pressure is the imposed P = 1."""
    return abs(p["P"] - 1.0) <= 3.0 * p["P_err"] + 0.05


def series(data: dict, n: int) -> list[dict]:
    """The points of one N used in the fits, by J: dt = 0.05 zeta/k_n where run, else the fast dt."""
    by_j = {}
    for p in data["points"].values():
        if p["n"] != n:
            continue
        j = p["J_nominal"]
        if j not in by_j or p.get("dt_fraction", DT_FRACTION) == DT_FRACTION:
            by_j[j] = p
    return [by_j[j] for j in sorted(by_j, reverse=True)]


def _fit(js, mus, errs, nu=None):
    from rheosim.analysis.rheology import herschel_bulkley  # noqa: PLC0415
    try:
        f = herschel_bulkley(np.asarray(js), np.asarray(mus), np.asarray(errs), nu=nu)
    except ValueError as err:
        return {"failed": str(err)}
    out = {k: f.params[k] for k in ("mu_c", "a", "nu")}
    out.update({f"{k}_err": f.errors[k] for k in ("mu_c", "a", "nu")}, chi2=f.chi2, dof=f.dof,
               scaled=f.errors_scaled, n=f.n_points, j_range=list(f.x_range))
    if nu is None and f.errors["nu"] > 0 and f.errors["mu_c"] > 0:
        out["corr_mu_c_nu"] = float(f.cov[0, 2] / math.sqrt(f.cov[0, 0] * f.cov[2, 2]))
    return out


def analyse(data: dict) -> dict:
    """Per N: the points (J of the paper, settled, drift) and the fits on windows of J."""
    out = {"sizes": {}, "dt_checks": []}
    for n in sorted({p["n"] for p in data["points"].values()}):
        pts = [dict(p, J=j_paper(p), settled=settled(p)) for p in series(data, n)]
        use = [p for p in pts if p["settled"]]
        fits = {}
        for top in (1.1e-2, 3.5e-3, 1.1e-3, 3.5e-4):
            win = [p for p in use if p["J_nominal"] <= top]
            if len(win) >= 3:
                js, mus, es = ([p[k] for p in win] for k in ("J", "mu", "mu_err"))
                fits[f"J<={top:.2g} nu=1/2"] = _fit(js, mus, es, nu=0.5)
                if len(win) >= 4:
                    fits[f"J<={top:.2g} nu free"] = _fit(js, mus, es)
        out["sizes"][str(n)] = {"points": pts, "fits": fits}
    for p in data["points"].values():
        if p.get("dt_fraction", DT_FRACTION) != DT_FRACTION:
            ref = data["points"].get(key(p["n"], p["J_nominal"]))
            if ref is not None:
                e = math.hypot(p["mu_err"], ref["mu_err"])
                ephi = math.hypot(p["phi_measured_err"], ref["phi_measured_err"])
                out["dt_checks"].append({"n": p["n"], "J": p["J_nominal"], "dt_fraction": p.get("dt_fraction", DT_FRACTION),
                                         "mu": p["mu"], "mu_ref": ref["mu"], "sigma_mu": (p["mu"] - ref["mu"]) / e,
                                         "phi": p["phi_measured"], "phi_ref": ref["phi_measured"],
                                         "sigma_phi": (p["phi_measured"] - ref["phi_measured"]) / ephi,
                                         "cost_ratio": p["wall_s"] / ref["wall_s"]})
    return out


def _pm(v, e, nd=3):
    return f"{v:.{nd}f} ± {e:.{nd}f}"


def markdown(an: dict) -> str:
    lines = []
    for n, block in an["sizes"].items():
        lines += [f"**N = {n}**", "",
                  "| J nominal | J (paper's, at the output φ) | μ | φ (output) | P in the band | settled | μ halves | dt k/ζ | strain | wall [s] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for p in block["points"]:
            lines.append(f"| {p['J_nominal']:.0e} | {p['J']:.2e} | {_pm(p['mu'], p['mu_err'])} | "
                         f"{_pm(p['phi_measured'], p['phi_measured_err'], 4)} | {_pm(p['P'], p['P_err'])} | "
                         f"{'yes' if p['settled'] else '**no**'} | {p['mu_halves'][0]:.3f}, {p['mu_halves'][1]:.3f} | "
                         f"{p.get('dt_fraction', DT_FRACTION):g} | {p['eq_strain']:g} + {p['strain']:g} | {p['wall_s']:.0f} |")
        lines += ["", "| fit window | μ_c | a | ν | corr(μ_c, ν) | χ²/dof |", "|---|---|---|---|---|---|"]
        for label, f in block["fits"].items():
            if "failed" in f:
                lines.append(f"| {label} | failed: {f['failed']} | | | | |")
                continue
            nu = "½" if f["nu_err"] == 0 else _pm(f["nu"], f["nu_err"], 2)
            corr = f"{f['corr_mu_c_nu']:+.2f}" if "corr_mu_c_nu" in f else ""
            lines.append(f"| {label} | {_pm(f['mu_c'], f['mu_c_err'])} | {_pm(f['a'], f['a_err'], 2)} | {nu} | "
                         f"{corr} | {f['chi2']:.1f}/{f['dof']} |")
        lines.append("")
    if an["dt_checks"]:
        lines += ["| check | μ (dt k/ζ = 0.2) | μ (0.05) | Δ | φ (0.2) | φ (0.05) | Δ | cost ratio |",
                  "|---|---|---|---|---|---|---|---|"]
        for c in an["dt_checks"]:
            lines.append(f"| N = {c['n']}, J = {c['J']:.0e} | {c['mu']:.4f} | {c['mu_ref']:.4f} | {c['sigma_mu']:+.1f}σ | "
                         f"{c['phi']:.4f} | {c['phi_ref']:.4f} | {c['sigma_phi']:+.1f}σ | {c['cost_ratio']:.2f} |")
    return "\n".join(lines)


def figure(an: dict, png: Path) -> None:
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 3.8))
    for (n, block), c in zip(an["sizes"].items(), ("tab:blue", "tab:red")):
        pts = [p for p in block["points"] if p["settled"]]
        js = np.array([p["J"] for p in pts])
        ax.errorbar(js, [p["mu"] for p in pts], [p["mu_err"] for p in pts], fmt="o", color=c, ms=4, label=f"N = {n}")
        bx.errorbar(js, [p["phi_measured"] for p in pts], [p["phi_measured_err"] for p in pts], fmt="o", color=c, ms=4)
        f = block["fits"].get("J<=0.011 nu free") or {}
        if "mu_c" in f:
            x = np.logspace(math.log10(js.min()) - 0.3, math.log10(js.max()), 100)
            ax.plot(x, f["mu_c"] + f["a"] * x ** f["nu"], "-", color=c, lw=0.8)
    ax.axhline(PAPER_MU_C, color="k", ls=":", lw=0.8, label="paper's μ_c")
    ax.set_xscale("log")
    ax.set_xlabel("J = η_f γ̇_bulk/P at the output φ")
    ax.set_ylabel("μ = τ/P")
    ax.legend(fontsize=7)
    bx.set_xscale("log")
    bx.set_xlabel("J")
    bx.set_ylabel("φ (output)")
    fig.tight_layout()
    fig.savefig(png, dpi=130)


def report(out: Path, png: Path) -> dict:
    data = json.loads(out.read_text())
    an = analyse(data)
    print(markdown(an))
    figure(an, png)
    return an


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("run", "report"))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--only", type=int, default=None, help="run at most this many new points")
    ap.add_argument("--n", type=int, default=None, help="run only the points of this N")
    a = ap.parse_args()
    if a.what == "run":
        run(a.out, only=a.only, n=a.n)
    else:
        report(a.out, PNG)


if __name__ == "__main__":
    main()
