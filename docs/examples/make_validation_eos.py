"""The equilibrium equation of state against Santos-Lopez de Haro-Yuste (docs/validation.md).

    python docs/examples/make_validation_eos.py run    [--out docs/validation_eos.json]
    python docs/examples/make_validation_eos.py report [--out docs/validation_eos.json]

``run`` simulates unsheared Brownian disks (default size law, harmonic contacts, Lees-Edwards
box at zero shear) at each phi of PROTOCOL: a fresh packing is relaxed at the soft k_n = 1e4
(the structure relaxes ~10x faster per CPU second than at 1e5), then each k_n runs from the
last state, re-equilibrated for ``REEQ`` time units and then recorded. Every finished run is
written to the JSON at once (a crash loses nothing; a rerun skips what is there). ``report``
adds the extrapolation to hard disks and the SHY numbers, prints the table of docs/validation.md
and draws docs/img/validation_eos.png.

Units: d = 1 (mean diameter), eta_f = 1, kT = 1; time in eta_f d^3/kT; k_n in kT/d^2.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from rheosim.analysis import equation_of_state as eos
from rheosim.core.statistics import mean_with_error
from rheosim.runtime.simulation import Simulation

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "validation_eos.json"
PNG = HERE.parent / "img" / "validation_eos.png"

N = 500
SEED = 1
K_PRE = 1e4          # relaxation of the fresh packing [kT/d^2]
REEQ = 0.5           # re-equilibration after a change of k_n or dt [eta_f d^3/kT]
EVERY = 50           # stress sample every 50 steps (~5 contact times at dt_fraction 0.05)
# phi: pre-equilibration time, then {k_n: production time} [eta_f d^3/kT]
PROTOCOL = {
    0.3: (20.0, {1e4: 100.0, 1e5: 60.0, 1e6: 12.0}),
    0.5: (30.0, {1e4: 100.0, 1e5: 75.0, 1e6: 16.0}),
    0.6: (50.0, {1e4: 120.0, 1e5: 90.0, 1e6: 24.0}),
    0.7: (100.0, {1e4: 200.0, 1e5: 150.0, 1e6: 40.0}),
}
# the time-step checks at the densest phi: k_n, production time, dt_fraction (the default 0.05 halved)
DT_CHECK_PHI = 0.7
DT_CHECKS = ((1e4, 200.0, 0.025), (1e5, 80.0, 0.025))


# The one-component Z_s put into SHY: Kolafa-Rottner (simulation-based) in its fluid range, phi <= 0.691;
# at 0.7, past the one-component fluid's freezing, Henderson's (the metastable fluid branch, an
# extrapolation). The relative allowance the slow test grants the reference (docs/validation.md):
EOS_ALLOWANCE = {0.3: 0.005, 0.5: 0.005, 0.6: 0.005}
# points the page calls open: no reference good enough to pass or fail them (no allowance makes them pass)
EOS_OPEN = {0.7: "SHY with Henderson's Z_s is an extrapolation past freezing, and the three k_n do not follow "
                 "the sqrt law: not established until an exact reference for the mixture (NVT Monte Carlo)"}


def reference_zs(phi: float):
    """The one-component Z_s used for the SHY reference at this phi."""
    return eos.z_kolafa_rottner if phi <= eos.KR_ETA_MAX else eos.z_henderson


def scene(phi: float, kn: float, n: int = N, seed: int = SEED, dt_fraction: float = 0.05,
          every: int = EVERY) -> dict:
    """An unsheared Brownian scene: harmonic contacts k_n, Lees-Edwards box at Pe = 0."""
    return {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.0, "seed": seed},
            "potentials": [{"kind": "harmonic", "kn": kn}], "noise": {"kind": "brownian"},
            "integrator": {"kind": "euler_maruyama", "dt_fraction": dt_fraction},
            "observers": [{"kind": "stress", "every": every}], "run": {"steps": 1, "chunk": 20000}}


def z_series(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """(time, Z) of the recorded stress samples: Z = 1 + P_c A/(N kT), P_c = (S_xx + S_yy)/2."""
    s = sim.samples["stress"]
    st = sim.state
    area = st.Lx * st.Ly
    p_c = 0.5 * (s.values[:, 0] + s.values[:, 2])
    return s.steps * sim.dt, 1.0 + p_c * area / (st.n_mobile * sim.spec.system.kT)


def halves_sigma(first: float, second: float, err: float) -> float:
    """(second - first) in its standard errors, each half's error taken as sqrt(2) times the whole
    run's (a half's own blocking estimate is too short to trust when Z fluctuates slowly)."""
    return (second - first) / (2.0 * err)


def block_trend(blocks) -> float:
    """The least-squares slope of the block means against block index, in its standard errors
    (the scatter of the block means about the line sets the error; a drift shows as |t| >~ 3)."""
    y = np.asarray(blocks, dtype=float)
    x = np.arange(y.size) - (y.size - 1) / 2
    slope = float(np.sum(x * y) / np.sum(x * x))
    resid = y - y.mean() - slope * x
    se = math.sqrt(np.sum(resid**2) / (y.size - 2) / np.sum(x * x))
    return slope / se


def summarise(t: np.ndarray, z: np.ndarray, blocks: int = 8) -> dict:
    """Mean of Z with its block-averaging error, the two halves, and ``blocks`` block means."""
    est = mean_with_error(z)
    half = len(z) // 2
    h1, h2 = mean_with_error(z[:half]), mean_with_error(z[half:])
    parts = np.array_split(z, blocks)
    return {"Z": est.mean, "Z_err": est.stderr, "tau_int_time": est.tau_int * (t[1] - t[0]) if len(t) > 1 else math.nan,
            "method": est.method, "samples": int(len(z)),
            "first_half": [h1.mean, h1.stderr], "second_half": [h2.mean, h2.stderr],
            "halves_sigma": halves_sigma(h1.mean, h2.mean, est.stderr),
            "block_means": [float(p.mean()) for p in parts]}


def run_point(state, phi: float, kn: float, t_prod: float, reeq: float = REEQ, dt_fraction: float = 0.05,
              n: int = N, seed: int = SEED, every: int = EVERY):
    """Run k_n from ``state`` (None: a fresh packing): ``reeq`` unrecorded, then ``t_prod`` recorded.

    Returns (summary dict, the simulation)."""
    sim = Simulation(scene(phi, kn, n=n, seed=seed, dt_fraction=dt_fraction, every=every), state=state)
    if reeq > 0:
        sim.run(steps=int(math.ceil(reeq / sim.dt)), record=False)
    steps = int(math.ceil(t_prod / sim.dt))
    t0 = time.perf_counter()
    sim.run(steps=steps)
    wall = time.perf_counter() - t0
    t, z = z_series(sim)
    out = summarise(t, z)
    out.update(phi=phi, kn=kn, dt_fraction=dt_fraction, dt=sim.dt, steps=steps, time=t_prod, n=sim.state.n_mobile,
               wall_s=wall, ns_per_particle_step=wall / steps / sim.state.n_mobile * 1e9, phi_state=sim.phi)
    return out, sim


def _key(phi, kn, dt_fraction=0.05):
    return f"phi={phi:g} kn={kn:g} dtf={dt_fraction:g}"


def _save(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    tmp.replace(path)


def jobs() -> list[tuple[float, float, float, float]]:
    """(phi, k_n, production time, dt_fraction) in the order run: k_n <= 1e5 at every phi first, the
    cheap time-step check, the stiffest k_n, then the costly check (an interrupted run misses the last)."""
    first = [(phi, k, t, 0.05) for phi, (_, plan) in PROTOCOL.items() for k, t in sorted(plan.items()) if k <= 1e5]
    stiff = [(phi, k, t, 0.05) for phi, (_, plan) in reversed(PROTOCOL.items()) for k, t in sorted(plan.items())
             if k > 1e5]  # densest first: its soft deficit is the largest
    checks = [(DT_CHECK_PHI, k, t, f) for k, t, f in DT_CHECKS]
    cheap = [c for c in checks if c[1] <= K_PRE]
    return first + cheap + stiff + [c for c in checks if c not in cheap]


def _state(data: dict, phi: float):
    from rheosim.core.state import State

    s = data["states"][f"phi={phi:g}"]
    return State(positions=np.array(s["positions"]), diameters=np.array(s["diameters"]), Lx=s["Lx"], Ly=s["Ly"],
                 step=s["step"])


def run(out: Path) -> None:
    """Run every job not yet in ``out`` (JSON), writing it after each run."""
    data = json.loads(out.read_text()) if out.exists() else {"runs": {}, "states": {}}
    runs = data["runs"]
    t_start = time.perf_counter()
    for phi, k, t_prod, dtf in jobs():
        key = _key(phi, k, dtf)
        if key in runs:
            continue
        if k == K_PRE and dtf == 0.05:
            # a fresh packing relaxed at K_PRE (recorded, to show the drift), then the K_PRE production
            t_pre = PROTOCOL[phi][0]
            pre, sim = run_point(None, phi, K_PRE, t_pre, reeq=0.0)
            pre["moments_sample"] = eos.sample_moments(sim.state.diameters)
            runs[f"phi={phi:g} pre-equilibration"] = pre
            res, sim = run_point(sim.state.copy(), phi, k, t_prod, reeq=0.0)
            st = sim.state
            data["states"][f"phi={phi:g}"] = {"positions": st.positions.tolist(), "diameters": st.diameters.tolist(),
                                              "Lx": st.Lx, "Ly": st.Ly, "step": int(st.step)}
        else:
            res, sim = run_point(_state(data, phi), phi, k, t_prod, dt_fraction=dtf)
        res["moments_sample"] = eos.sample_moments(sim.state.diameters)
        runs[key] = res
        data["total_wall_s"] = data.get("total_wall_s", 0.0) + time.perf_counter() - t_start
        t_start = time.perf_counter()
        _save(out, data)
        print(f"{key}: Z = {res['Z']:.4f} +- {res['Z_err']:.4f} ({res['method']}), halves "
              f"{res['halves_sigma']:+.1f} sigma, {res['wall_s']:.0f} s "
              f"({res['ns_per_particle_step']:.0f} ns/particle-step)", flush=True)


def analyse(data: dict) -> dict:
    """Per phi: the SHY numbers, each k_n against its soft-contact expectation, the hard limit."""
    runs = data["runs"]
    exact = eos.uniform_moments()
    res = {}
    for phi, (_, plan) in PROTOCOL.items():
        pts = {k: runs[_key(phi, k)] for k in sorted(plan) if _key(phi, k) in runs}
        if not pts:
            continue
        m = next(iter(pts.values()))["moments_sample"]
        zs = reference_zs(phi)
        shy = float(eos.z_mixture(phi, m["m1"], m["m2"], zs))
        r = {"moments_sample": m, "moments_exact": exact, "Z_shy": shy, "Z_s": zs.__name__,
             "Z_shy_exact_moments": float(eos.z_mixture(phi, exact["m1"], exact["m2"], zs)),
             "Z_shy_henderson": float(eos.z_mixture(phi, m["m1"], m["m2"], eos.z_henderson)),
             "Z_shy_one_component_shy": float(eos.z_mixture(phi, m["m1"], m["m2"], eos.z_shy_one)),
             "points": []}
        for k, p in pts.items():
            soft = eos.soft_z(phi, m["m1"], m["m2"], k, z_one=zs)
            r["points"].append({"kn": k, "Z": p["Z"], "Z_err": p["Z_err"], "Z_soft_expected": soft,
                                "dev_sigma": (p["Z"] - soft) / p["Z_err"],
                                "halves_sigma": halves_sigma(p["first_half"][0], p["second_half"][0], p["Z_err"]),
                                "trend_sigma": block_trend(p["block_means"]),
                                "time": p["time"], "wall_s": p["wall_s"]})
        stiff = r["points"][-2:]  # the two stiffest k_n measured
        if len(stiff) >= 2:
            fit = eos.fit_hard_limit([q["kn"] for q in stiff], [q["Z"] for q in stiff], [q["Z_err"] for q in stiff])
            fit["kn_used"] = [q["kn"] for q in stiff]
            # the bias of a straight line through these k_n if the deficit follows BH + SHY exactly
            bh = eos.fit_hard_limit(fit["kn_used"], [q["Z_soft_expected"] for q in stiff], [1.0, 1.0])
            fit["line_bias_bh"] = bh["Z_hard"] - shy
            k1, k2 = stiff[0]["kn"], stiff[-1]["kn"]
            x1, x2 = 1 / math.sqrt(k1), 1 / math.sqrt(k2)
            fit["slope_bh"] = (eos.soft_z(phi, m["m1"], m["m2"], k2, z_one=zs)
                               - eos.soft_z(phi, m["m1"], m["m2"], k1, z_one=zs)) / (x1 - x2)
            fit["dev_sigma"] = (fit["Z_hard"] - shy) / fit["Z_hard_err"]
            fit["dev_rel"] = fit["Z_hard"] / shy - 1
            soft_pts = [q for q in r["points"] if q["kn"] < min(fit["kn_used"])]
            for q in soft_pts:  # the softest point against the straight line: the curvature, against BH's
                line = fit["Z_hard"] - fit["slope"] / math.sqrt(q["kn"])
                bh_line = eos.soft_z(phi, m["m1"], m["m2"], q["kn"], z_one=zs) - (shy - fit["slope_bh"] / math.sqrt(q["kn"]))
                fit[f"curvature_at_{q['kn']:g}"] = [q["Z"] - line, bh_line]
            r["hard"] = fit
        # model-assisted: each k_n corrected by the BH + SHY deficit, then their weighted mean
        corr = [(q["Z"] + shy - q["Z_soft_expected"], q["Z_err"]) for q in r["points"]]
        w = np.array([1 / e**2 for _, e in corr])
        zc = np.array([z for z, _ in corr])
        mean = float(np.sum(w * zc) / np.sum(w))
        r["hard_bh"] = {"Z_hard": mean, "Z_hard_err": float(1 / math.sqrt(np.sum(w))),
                        "chi2": float(np.sum(w * (zc - mean) ** 2)), "dof": len(corr) - 1,
                        "per_kn": [z for z, _ in corr]}
        r["hard_bh"]["dev_sigma"] = (mean - shy) / r["hard_bh"]["Z_hard_err"]
        r["hard_bh"]["dev_rel"] = mean / shy - 1
        pre = runs.get(f"phi={phi:g} pre-equilibration")
        if pre:
            r["pre_block_means"] = pre["block_means"]
        res[f"{phi:g}"] = r
    checks = []
    for k, _, f in DT_CHECKS:
        a, b = runs.get(_key(DT_CHECK_PHI, k)), runs.get(_key(DT_CHECK_PHI, k, f))
        if a and b:
            d = b["Z"] - a["Z"]
            e = math.hypot(a["Z_err"], b["Z_err"])
            checks.append({"phi": DT_CHECK_PHI, "kn": k, "dt_fraction": f, "Z_default": a["Z"], "Z_default_err": a["Z_err"],
                           "Z_half_dt": b["Z"], "Z_half_dt_err": b["Z_err"], "diff": d, "diff_err": e})
    return {"phis": res, "dt_checks": checks}


def markdown(an: dict, data: dict) -> str:
    """The tables of docs/validation.md: runs, hard limits, drift, time step, cost."""
    ref = {"z_kolafa_rottner": "KR", "z_henderson": "Henderson"}
    out = ["| φ | k_n d²/kT | time [η_f d³/kT] | Z ± err | SHY at BH diameters (Z_s) | deviation | halves, trend |",
           "|---|---|---|---|---|---|---|"]
    for phi, r in an["phis"].items():
        for q in r["points"]:
            out.append(f"| {phi} | {q['kn']:.0e} | {q['time']:g} | {q['Z']:.3f} ± {q['Z_err']:.3f} | "
                       f"{q['Z_soft_expected']:.3f} ({ref[r['Z_s']]}) | {q['dev_sigma']:+.1f} σ | "
                       f"{q['halves_sigma']:+.1f} σ, {q['trend_sigma']:+.1f} σ |")
    out += ["", "| φ | Z_hard ± err (line through k_n) | slope: measured, BH + SHY | line's bias under BH + SHY "
            "| Z_hard ± err, BH-assisted (χ²/dof) | SHY Z (Z_s) | deviation | SHY Z, Henderson Z_s |",
            "|---|---|---|---|---|---|---|---|"]
    for phi, r in an["phis"].items():
        h, hb = r.get("hard"), r["hard_bh"]
        if not h:
            continue
        used = ", ".join(f"{k:.0e}" for k in h["kn_used"])
        out.append(f"| {phi} | **{h['Z_hard']:.3f} ± {h['Z_hard_err']:.3f}** ({used}) | {h['slope']:.1f} ± "
                   f"{h['slope_err']:.1f}, {h['slope_bh']:.1f} | {h['line_bias_bh']:+.3f} | {hb['Z_hard']:.3f} ± "
                   f"{hb['Z_hard_err']:.3f} ({hb['chi2']:.1f}/{hb['dof']}) | {r['Z_shy']:.3f} ({ref[r['Z_s']]}) | "
                   f"**{h['dev_sigma']:+.1f} σ** ({100 * h['dev_rel']:+.1f} %); BH-assisted {hb['dev_sigma']:+.1f} σ "
                   f"({100 * hb['dev_rel']:+.1f} %) | {r['Z_shy_henderson']:.3f} |")
    out += ["", "Relaxation of the fresh packings at k_n = 1e4 (8 block means of Z over the relaxation run):", ""]
    for phi, r in an["phis"].items():
        if "pre_block_means" in r:
            t_pre = PROTOCOL[float(phi)][0]
            out.append(f"* φ = {phi} ({t_pre:g} time units): " + ", ".join(f"{z:.3f}" for z in r["pre_block_means"]))
    out += ["", "| φ | k_n | Z, dt_fraction 0.05 | Z, dt_fraction 0.025 | difference |", "|---|---|---|---|---|"]
    for c in an["dt_checks"]:
        out.append(f"| {c['phi']} | {c['kn']:.0e} | {c['Z_default']:.3f} ± {c['Z_default_err']:.3f} | "
                   f"{c['Z_half_dt']:.3f} ± {c['Z_half_dt_err']:.3f} | {c['diff']:+.3f} ± {c['diff_err']:.3f} "
                   f"({100 * c['diff'] / c['Z_default']:+.2f} %, {c['diff'] / c['diff_err']:+.1f} σ) |")
    runs = data["runs"]
    total = sum(v["wall_s"] for v in runs.values())
    out += ["", "| run | steps | wall [s] | ns per particle-step |", "|---|---|---|---|"]
    for k, v in runs.items():
        out.append(f"| {k} | {v['steps']:.3g} | {v['wall_s']:.0f} | {v['ns_per_particle_step']:.0f} |")
    out.append(f"| all (production and relaxation; re-equilibration and compilation not counted) | "
               f"{sum(v['steps'] for v in runs.values()):.3g} | {total:.0f} | |")
    return "\n".join(out)


def figure(an: dict, png: Path) -> None:
    """(a) Z against phi with the SHY curve; (b) the hard limit relative to SHY; (c) the soft deficit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exact = eos.uniform_moments()
    fig, (ax, cx, bx) = plt.subplots(1, 3, figsize=(15, 4.4))
    eta = np.linspace(0.0, 0.72, 200)
    ax.plot(eta, eos.z_mixture(eta, exact["m1"], exact["m2"]), "k-", lw=1, label="SHY mixture, Henderson $Z_s$")
    rel_shy1 = eos.z_mixture(eta, exact["m1"], exact["m2"], eos.z_shy_one) / eos.z_mixture(eta, exact["m1"], exact["m2"])
    cx.plot(eta, 100 * (rel_shy1 - 1), "k--", lw=0.8, label="SHY mixture with SHY-1995 $Z_s$")
    cx.axhline(0.0, color="k", lw=1, label="SHY mixture, Henderson $Z_s$")
    ek = eta[eta <= 0.68]  # (the fit bends into the fluid-hexatic transition above)
    rel_kr = eos.z_mixture(ek, exact["m1"], exact["m2"], eos.z_kolafa_rottner) / eos.z_mixture(ek, exact["m1"], exact["m2"])
    cx.plot(ek, 100 * (rel_kr - 1), "k-.", lw=0.8, label="SHY mixture with Kolafa-Rottner $Z_s$")
    ax.plot(ek, eos.z_mixture(ek, exact["m1"], exact["m2"], eos.z_kolafa_rottner), "k-.", lw=0.8,
            label="SHY mixture, Kolafa-Rottner $Z_s$")
    colours = {1e4: "tab:blue", 1e5: "tab:orange", 1e6: "tab:green"}
    for j, (phi, r) in enumerate(an["phis"].items()):
        href = r["Z_shy_henderson"]
        for q in r["points"]:
            off = {1e4: -0.006, 1e5: 0.0, 1e6: 0.006}[q["kn"]]
            ax.errorbar(float(phi) + off, q["Z"], q["Z_err"], fmt="o", ms=3, color=colours[q["kn"]],
                        label=f"$k_n d^2/kT$ = {q['kn']:.0e}" if j == 0 else None)
        if "hard" in r:
            h = r["hard"]
            ax.errorbar(float(phi) + 0.012, h["Z_hard"], h["Z_hard_err"], fmt="s", ms=4, color="tab:red",
                        label="hard limit" if j == 0 else None)
            cx.errorbar(float(phi) - 0.004, 100 * (h["Z_hard"] / href - 1), 100 * h["Z_hard_err"] / href, fmt="s", ms=4,
                        color="tab:red", label="linear in $(kT/k_n)^{1/2}$, two stiffest $k_n$" if j == 0 else None)
        hb = r["hard_bh"]
        cx.errorbar(float(phi) + 0.004, 100 * (hb["Z_hard"] / href - 1), 100 * hb["Z_hard_err"] / href, fmt="D", ms=3,
                    color="tab:purple", label="each $k_n$ + BH deficit, weighted mean" if j == 0 else None)
        # right: Z / Z_SHY against x = (kT/k_n)^(1/2), with the BH + SHY prediction
        xs = np.array([1 / math.sqrt(q["kn"]) for q in r["points"]])
        zs = np.array([q["Z"] for q in r["points"]]) / r["Z_shy"]
        es = np.array([q["Z_err"] for q in r["points"]]) / r["Z_shy"]
        line = bx.errorbar(xs, zs, es, fmt="o", ms=3, label=f"φ = {phi}")
        col = line[0].get_color()
        xx = np.linspace(1e-6, 0.0105, 60)
        m = r["moments_sample"]
        zs = reference_zs(float(phi))
        bx.plot(xx, [eos.soft_z(float(phi), m["m1"], m["m2"], 1 / x**2, z_one=zs) / r["Z_shy"] for x in xx], "-", lw=0.8,
                color=col)
        if "hard" in r:
            h = r["hard"]
            bx.errorbar([0.0], [h["Z_hard"] / r["Z_shy"]], [h["Z_hard_err"] / r["Z_shy"]], fmt="s", ms=4, color=col)
            bx.plot([0, xs[1]], [h["Z_hard"] / r["Z_shy"], (h["Z_hard"] - h["slope"] * xs[1]) / r["Z_shy"]], ":",
                    color=col, lw=1)
    ax.set_xlabel("φ"), ax.set_ylabel("Z = 1 + P_c/(ρ kT)"), ax.legend(fontsize=7)
    ax.set_title("(a) Brownian harmonic disks, N = 500, no shear", fontsize=9)
    cx.set_xlabel("φ"), cx.set_ylabel("Z_hard / Z_SHY(Henderson) − 1 [%]"), cx.legend(fontsize=7)
    cx.set_title("(b) hard limit against SHY", fontsize=9)
    bx.set_xlabel("$(kT/k_n d^2)^{1/2}$"), bx.set_ylabel("Z / Z_SHY (reference $Z_s$)"), bx.legend(fontsize=7)
    bx.set_title("(c) soft deficit; lines: SHY at Barker-Henderson diameters", fontsize=9)
    bx.axhline(1.0, color="k", lw=0.5)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)


def report(out: Path, png: Path) -> dict:
    data = json.loads(out.read_text())
    an = analyse(data)
    print(markdown(an, data))
    print(json.dumps(an, indent=1))
    figure(an, png)
    return an


LONG = (0.7, 1e6, 150.0, 5.0)   # phi, k_n, production, re-equilibration: the phi = 0.7 limitation
LONG_OUT = HERE.parent / "validation_eos_long.json"


def run_long(out: Path = DEFAULT_OUT, long_out: Path = LONG_OUT, spec=LONG) -> dict:
    """One long k_n = 1e6 run at phi = 0.7 from the recorded k_n = 1e4 state (``out``): its Z, its
    drift (halves, trend of 8 block means) against the recorded 40-time-unit run at the same k_n."""
    phi, kn, t_prod, reeq = spec
    data = json.loads(out.read_text())
    res, sim = run_point(_state(data, phi), phi, kn, t_prod, reeq=reeq)
    res["trend_sigma"] = block_trend(res["block_means"])
    res["reference_run"] = data["runs"][_key(phi, kn)]
    _save(long_out, {"run": res, "protocol": {"phi": phi, "kn": kn, "time": t_prod, "reeq": reeq}})
    print(f"phi={phi:g} kn={kn:g} {t_prod:g} time units: Z = {res['Z']:.4f} +- {res['Z_err']:.4f}, halves "
          f"{res['halves_sigma']:+.1f} sigma, trend {res['trend_sigma']:+.1f} sigma, {res['wall_s']:.0f} s", flush=True)
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "report", "long"])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--png", type=Path, default=PNG)
    args = ap.parse_args()
    if args.what == "run":
        run(args.out)
    elif args.what == "long":
        run_long(args.out)
    else:
        report(args.out, args.png)


if __name__ == "__main__":
    main()
