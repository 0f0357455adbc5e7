"""The zero-shear pressure of Fig. 5 (docs/validation.md, issue 11 section 6).

    python docs/examples/make_validation_zero_shear.py run    [--out docs/validation_zero_shear.json]
    python docs/examples/make_validation_zero_shear.py report [--out docs/validation_zero_shear.json]

Two protocols for "the zero-shear pressure" of Brownian disks, against the hard-disk fluid's
equation of state (SHY, rheosim.analysis.equation_of_state):

* ``unsheared``: the Pe = 0 scene of docs/validation.md's equation of state (harmonic contacts,
  Brownian noise, Lees-Edwards box at rest), N = N_REST, k_n = KN_REST, from a fresh packing (FIRE,
  overlaps below 1 %), for AGING_TIME Brownian times tau_B = zeta d^2/kT at each phi of PHI_REST;
  the contact pressure P_c = (S_xx + S_yy)/2 in windows of [0, 0.3], [0.3, 1], [1, 3], [3, 10] tau_B
  shows whether it still drifts (ages) or has reached a steady value.
* ``sheared``: the recipes' quick sheared Brownian scene (recipes/shared.py: N = 100, the k_n = 1e4 P
  calibration, 0.3 + 1 strain) at the lowest Pe of the quick grid, 0.01, at each phi of PHI_SHEAR:
  the low-Pe end of Fig. 5's curves.

``report`` fits P = A (phi_J - phi)^-2 (the paper's inset law) to each, and to the SHY fluid itself,
and prints the tables of docs/validation.md and docs/img/validation_zero_shear.png.

Units: d = 1, eta_f = 1, kT = 1; P in kT/d^2, particle-borne (no ideal-gas n kT).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from rheosim.analysis.equation_of_state import contact_pressure, sample_moments, soft_z, z_henderson, z_shy_one
from rheosim.core.statistics import mean_with_error
from rheosim.results.io import results_dataset
from rheosim.runtime.simulation import Simulation

import make_validation_eos as eos
import make_validation_epsc as epsc

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "validation_zero_shear.json"
PNG = HERE.parent / "img" / "validation_zero_shear.png"

N_REST = 256
KN_REST = 1.0e5            # kT/d^2: Fig. 5's quick k_n; k_n/P >= 2500 at phi <= 0.82
SEED = 1
PHI_REST = (0.70, 0.73, 0.76, 0.79, 0.82)
AGING_TIME = {0.70: 3.0, 0.73: 3.0, 0.76: 5.0, 0.79: 10.0, 0.82: 10.0}  # tau_B = zeta d^2/kT, zeta = 3 pi/(1 - phi)
WINDOWS = (0.0, 0.3, 1.0, 3.0, 10.0)   # tau_B
SAMPLES_PER_TAU = 1000
PHI_SHEAR = (0.60, 0.67, 0.73, 0.76, 0.79, 0.82)
PE_SHEAR = 0.01
N_SHEAR = 100


def tau_b(phi: float) -> float:
    """The Brownian time zeta d^2/kT of one disk at phi [eta_f d^3/kT]."""
    return 3.0 * math.pi / (1.0 - phi)


def run_unsheared(phi: float, n: int = N_REST, kn: float = KN_REST, time_tau: float | None = None,
                  seed: int = SEED) -> dict:
    """One aging run from a fresh packing: P_c windows in tau_B, the sample moments, the cost."""
    time_tau = AGING_TIME[phi] if time_tau is None else time_tau
    probe = Simulation(eos.scene(phi, kn, n=n, seed=seed))
    steps_per_tau = tau_b(phi) / probe.dt
    every = max(10, int(round(steps_per_tau / SAMPLES_PER_TAU)))
    sim = Simulation(eos.scene(phi, kn, n=n, seed=seed, every=every))
    steps = int(math.ceil(time_tau * steps_per_tau))
    t0 = time.perf_counter()
    sim.run(steps=steps)
    wall = time.perf_counter() - t0
    t, z = eos.z_series(sim)
    st = sim.state
    rho = st.n_mobile / (st.Lx * st.Ly)
    p_c = (z - 1.0) * rho                          # kT = 1
    tt = t / tau_b(phi)
    windows = []
    for lo, hi in zip(WINDOWS[:-1], WINDOWS[1:]):
        sel = (tt >= lo) & (tt < hi) if hi < WINDOWS[-1] else (tt >= lo)
        if np.count_nonzero(sel) < 16:
            continue
        est = mean_with_error(p_c[sel])
        windows.append({"from_tau": lo, "to_tau": hi, "P": est.mean, "P_err": est.stderr,
                        "method": est.method, "n_eff": float(est.n_eff)})
    mom = sample_moments(st.diameters[:st.n_mobile])
    return {"phi": phi, "n": int(st.n_mobile), "kn": kn, "rho": rho, "dt": float(sim.dt), "steps": steps,
            "every": every, "time_tau": time_tau, "wall_s": wall,
            "ns_per_particle_step": 1e9 * wall / steps / st.n_mobile, "m1": mom["m1"], "m2": mom["m2"],
            "windows": windows}


def run_sheared(phi: float, pe: float = PE_SHEAR, n: int = N_SHEAR, seed: int = SEED) -> dict:
    """The recipes' quick sheared Brownian point (the epsc study's scene builder)."""
    res = epsc.run_point("brownian", None, phi, pe, n=n, seed=seed)
    res.pop("P_bins", None)
    res.pop("tau_bins", None)
    return res


def _save(path: Path, data: dict) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(path)


def jobs(which: str | None = None) -> list[tuple[str, float]]:
    out = []
    if which in (None, "sheared"):
        out += [("sheared", phi) for phi in PHI_SHEAR]
    if which in (None, "unsheared"):
        out += [("unsheared", phi) for phi in PHI_REST]
    return out


def run(out: Path, which: str | None = None, seed: int = SEED) -> dict:
    """Run every point not yet in ``out``, merging each into the JSON as it finishes (``seed``:
    another seed replicates the record instead of replaying it)."""
    protocol = {"n_rest": N_REST, "kn_rest": KN_REST, "seed": seed, "aging_time_tau": {f"{k:g}": v for k, v in AGING_TIME.items()},
                "windows_tau": list(WINDOWS), "pe_shear": PE_SHEAR, "n_shear": N_SHEAR}
    data = json.loads(out.read_text()) if out.exists() else {"points": {}}
    for kind, phi in jobs(which):
        k = f"{kind} phi={phi:g}"
        if k in data["points"]:
            continue
        res = run_unsheared(phi, seed=seed) if kind == "unsheared" else run_sheared(phi, seed=seed)
        data = json.loads(out.read_text()) if out.exists() else {"points": {}}
        data["protocol"] = protocol
        data["points"][k] = res
        _save(out, data)
        if kind == "unsheared":
            w = " ".join(f"{x['P']:.3f}+-{x['P_err']:.3f}" for x in res["windows"])
            print(f"{k}: P_c windows {w}; {res['wall_s']:.0f} s", flush=True)
        else:
            print(f"{k}: P = {res['P']:.4g} +- {res['P_err']:.2g}, {res['wall_s']:.0f} s", flush=True)
    return data


def shy_pressure(phi, m1: float, m2: float, kn: float | None = None, z_one=z_henderson) -> float:
    """The SHY mixture's contact pressure rho kT (Z - 1) [kT/d^2] (one-component Z_s: Henderson's,
    or z_shy_one, diverging at hexagonal close packing), hard or at the Barker-Henderson diameters
    of k_n (soft_z); rho = 4 phi/(pi m2) for mean-diameter units."""
    if kn is None:
        return float(contact_pressure(phi, m1, m2, z_one=z_one))
    return 4.0 * phi / (math.pi * m2) * (soft_z(phi, m1, m2, kn, z_one=z_one) - 1.0)


PAPER_PHI_J = 0.85         # the paper's inset and Fig. 3's eta_H divergence (the recipes' quick Fig. 3: 0.851)
SHY_GRID = np.round(np.arange(0.60, 0.8201, 0.01), 3)
FIT_RANGE = (0.60, 0.82)


def _divergence(phis, ps, errs, beta: float | None = 2.0):
    """P = A (phi_J - phi)^-beta (rheosim.analysis.rheology.viscosity_divergence), beta = 2 (the
    paper's inset law) or free."""
    from rheosim.analysis.rheology import viscosity_divergence  # noqa: PLC0415
    try:
        f = viscosity_divergence(np.asarray(phis), np.asarray(ps), np.asarray(errs), beta=beta)
    except ValueError as err:
        return {"failed": str(err)}
    return {"A": f.params["A"], "A_err": f.errors["A"], "phi_J": f.params["phi_J"], "phi_J_err": f.errors["phi_J"],
            "beta": f.params["beta"], "beta_err": f.errors["beta"], "chi2": f.chi2, "dof": f.dof, "n": f.n_points}


def analyse(data: dict) -> dict:
    """The unsheared windows against SHY (hard, and at k_n), the sheared low-Pe P, and the fits."""
    pts = data["points"]
    rest = sorted((p for k, p in pts.items() if k.startswith("unsheared")), key=lambda p: p["phi"])
    shear = sorted((p for k, p in pts.items() if k.startswith("sheared")), key=lambda p: p["phi"])
    m1, m2 = (rest[0]["m1"], rest[0]["m2"]) if rest else (1.0, 13.0 / 12.0)
    out = {"unsheared": [], "sheared": [], "m1": m1, "m2": m2}
    for p in rest:
        last, prev = p["windows"][-1], p["windows"][-2]
        drift = (last["P"] - prev["P"]) / math.hypot(last["P_err"], prev["P_err"])
        out["unsheared"].append({"phi": p["phi"], "P": last["P"], "P_err": last["P_err"], "windows": p["windows"],
                                 "drift_sigma": drift, "shy_soft": shy_pressure(p["phi"], p["m1"], p["m2"], p["kn"]),
                                 "shy_hard": shy_pressure(p["phi"], p["m1"], p["m2"]),
                                 "shy_soft_2": shy_pressure(p["phi"], p["m1"], p["m2"], p["kn"], z_shy_one),
                                 "wall_s": p["wall_s"],
                                 "time_tau": p["time_tau"]})
    for p in shear:
        out["sheared"].append({"phi": p["phi"], "P": p["P"], "P_err": p["P_err"], "kn": p["kn"], "wall_s": p["wall_s"],
                               "shy_hard": shy_pressure(p["phi"], m1, m2), "warning": p.get("P_warning", "")})
    fits = {}
    for name, z_one in (("Henderson", z_henderson), ("SHY 1995", z_shy_one)):
        shy = np.array([shy_pressure(x, m1, m2, z_one=z_one) for x in SHY_GRID])
        fits[f"hard-disk fluid, SHY mixture with {name} Z_s (0.60-0.82, 1 % weights)"] = _divergence(SHY_GRID, shy, 0.01 * shy)
    def fit(label, rows, lo=0.0, hi=1.0, beta=2.0):
        rows = [q for q in rows if lo - 1e-9 <= q["phi"] <= hi + 1e-9]
        if len(rows) >= (3 if beta is not None else 4):
            fits[label] = _divergence([q["phi"] for q in rows], [q["P"] for q in rows], [q["P_err"] for q in rows], beta)

    fit("unsheared P0, last window", out["unsheared"])
    fit("unsheared P0, last window, phi <= 0.79", out["unsheared"], hi=0.79)
    fit(f"sheared, Pe = {PE_SHEAR:g}", out["sheared"])
    fit(f"sheared, Pe = {PE_SHEAR:g}, phi >= 0.73", out["sheared"], lo=0.73)
    fit(f"sheared, Pe = {PE_SHEAR:g}, phi >= 0.73, beta free", out["sheared"], lo=0.73, beta=None)
    out["fits"] = fits
    return out


def _pm(v, e, nd=2):
    return f"{v:.{nd}f} ± {e:.{nd}f}"


def markdown(an: dict) -> str:
    lines = ["| φ | P_c, windows of τ_B (0–0.3, 0.3–1, 1–3, 3–10) | last − previous | SHY at k_n (BH): Henderson, SHY Z_s | SHY hard (Henderson) | last / SHY at k_n |",
             "|---|---|---|---|---|---|"]
    for q in an["unsheared"]:
        w = "; ".join(_pm(x["P"], x["P_err"]) for x in q["windows"])
        lines.append(f"| {q['phi']:.2f} | {w} | {q['drift_sigma']:+.1f}σ | {q['shy_soft']:.2f}, {q['shy_soft_2']:.2f} | {q['shy_hard']:.2f} | "
                     f"{q['P'] / q['shy_soft']:.3f} ± {q['P_err'] / q['shy_soft']:.3f} |")
    lines += ["", f"| φ | sheared P, Pe = {PE_SHEAR:g} (N = {N_SHEAR}) | k_n | SHY hard | ratio | wall [s] |",
              "|---|---|---|---|---|---|"]
    for q in an["sheared"]:
        lines.append(f"| {q['phi']:.2f} | {_pm(q['P'], q['P_err'])} | {q['kn']:.3g} | {q['shy_hard']:.2f} | "
                     f"{q['P'] / q['shy_hard']:.2f} | {q['wall_s']:.0f} |")
    lines += ["", "| data fitted with A (φ_J − φ)^−β | A | φ_J | β | χ²/dof |", "|---|---|---|---|---|"]
    for label, f in an["fits"].items():
        if "failed" in f:
            lines.append(f"| {label} | failed: {f['failed']} | | | |")
        else:
            beta = "2" if f["beta_err"] == 0 else _pm(f["beta"], f["beta_err"])
            lines.append(f"| {label} | {_pm(f['A'], f['A_err'], 3)} | {_pm(f['phi_J'], f['phi_J_err'], 4)} | {beta} | "
                         f"{f['chi2']:.1f}/{f['dof']} |")
    return "\n".join(lines)


def figure(an: dict, png: Path) -> None:
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    fig, ax = plt.subplots(figsize=(5.2, 4.0))
    x = np.linspace(0.55, 0.84, 200)
    ax.plot(x, [shy_pressure(v, an["m1"], an["m2"]) for v in x], "k-", lw=1, label="hard-disk fluid (SHY, Henderson Z_s)")
    ax.plot(x, [shy_pressure(v, an["m1"], an["m2"], z_one=z_shy_one) for v in x], "k--", lw=0.8,
            label="hard-disk fluid (SHY, SHY Z_s)")
    u, s = an["unsheared"], an["sheared"]
    if u:
        ax.errorbar([q["phi"] for q in u], [q["P"] for q in u], [q["P_err"] for q in u], fmt="s", ms=4,
                    color="tab:blue", label=f"unsheared, last window (N = {N_REST})")
    if s:
        ax.errorbar([q["phi"] for q in s], [q["P"] for q in s], [q["P_err"] for q in s], fmt="o", mfc="none", ms=5,
                    color="tab:red", label=f"sheared, Pe = {PE_SHEAR:g} (N = {N_SHEAR})")
        f = an["fits"].get(f"sheared, Pe = {PE_SHEAR:g}, phi >= 0.73, beta free", {})
        if "phi_J" in f:
            xx = np.linspace(0.72, f["phi_J"] - 0.003, 200)
            ax.plot(xx, f["A"] * (f["phi_J"] - xx) ** -f["beta"], "r--", lw=0.8,
                    label=f"A (φ_J − φ)^−β, φ ≥ 0.73: φ_J = {f['phi_J']:.3f}, β = {f['beta']:.2f}")
    ax.axvline(PAPER_PHI_J, color="0.6", ls=":", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("φ")
    ax.set_ylabel("P d²/kT (particle-borne)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=130)


def report(out: Path, png: Path) -> dict:
    an = analyse(json.loads(out.read_text()))
    print(markdown(an))
    figure(an, png)
    return an


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("run", "report"))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--only", choices=("sheared", "unsheared"), default=None)
    a = ap.parse_args()
    if a.what == "run":
        run(a.out, a.only)
    else:
        report(a.out, PNG)


if __name__ == "__main__":
    main()
