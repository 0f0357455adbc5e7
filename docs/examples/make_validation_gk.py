"""Green-Kubo eta_B at Pe = 0 against the low-Pe plateau of sheared runs (docs/validation.md).

    python docs/examples/make_validation_gk.py run    [--out docs/validation_gk.json]
    python docs/examples/make_validation_gk.py report [--out docs/validation_gk.json]

``run``: at each phi of PROTOCOL, Brownian harmonic disks (N = 100, Lees-Edwards box) with a
k_n fixed once per phi by k_n = 1e4 P (P from a first equilibrium run at a guessed k_n; both
routes then use that k_n). Route 1 (Green-Kubo): REPLICAS independent packings at Pe = 0, each
equilibrated, then recorded with the stress_correlation observer. Route 2 (shear): from the first
replica's equilibrated state, Lees-Edwards shear at each Pe of the protocol, the stress
observer's eta = tau/gamma_dot. Every finished run goes into the JSON at once; a rerun skips what
is there. ``report`` prints the tables of docs/validation.md.

Units: d = 1, eta_f = 1, kT = 1; time in eta_f d^3/kT; eta in eta_f (eta_f d, d = 1).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from rheosim.core.statistics import mean_with_error
from rheosim.analysis.green_kubo import cost_at_equal_error, green_kubo
from rheosim.plugins.observers.multiple_tau import correlator_result, pooled_result
from rheosim.runtime.simulation import Simulation

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE.parent / "validation_gk.json"

N = 100
KN_OVER_P = 1.0e4
GK_EVERY = 5          # stress_correlation sampling [steps]: dt = 0.05 zeta/k_n, a contact relaxes in ~10
SHEAR_EVERY = 100     # stress sampling of the sheared runs [steps]
REPLICAS = 4
# phi: (guessed k_n, equilibration [time], GK production per replica [time], {Pe: sheared production [time]})
PROTOCOL = {
    0.60: (4.0e4, 50.0, 750.0, {0.01: 600.0, 0.03: 600.0, 0.1: 300.0}),
    0.67: (6.0e4, 80.0, 1000.0, {0.01: 600.0, 0.03: 600.0, 0.1: 300.0}),
}
SHEAR_EQ_STRAIN = 0.5  # discarded strain before each sheared production (after the Pe = 0 equilibration)


def scene(phi: float, kn: float, pe: float = 0.0, seed: int = 1, n: int = N, gk_every: int = GK_EVERY) -> dict:
    """Brownian harmonic disks in a Lees-Edwards box; at Pe = 0 with the stress_correlation observer."""
    obs = ([{"kind": "stress_correlation", "every": gk_every}, {"kind": "stress", "every": 500}] if pe == 0
           else [{"kind": "stress", "every": SHEAR_EVERY}])
    return {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": pe, "seed": seed},
            "potentials": [{"kind": "harmonic", "kn": kn}], "noise": {"kind": "brownian"},
            "boundary": {"kind": "lees_edwards"}, "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05},
            "observers": obs, "run": {"steps": 1, "chunk": 50000, "progress": False}}


def steps_of(sim: Simulation, t: float) -> int:
    return int(math.ceil(t / sim.dt))


def gk_run(phi: float, kn: float, t_eq: float, t_prod: float, seed: int, n: int = N, state=None,
           gk_every: int = GK_EVERY) -> tuple[dict, Simulation]:
    """One Green-Kubo run: equilibrate ``t_eq``, record ``t_prod``; the correlator's readout."""
    sim = Simulation(scene(phi, kn, 0.0, seed, n, gk_every), state=state)
    sim.compile()
    t0 = time.perf_counter()
    if t_eq:
        sim.run(steps=steps_of(sim, t_eq), record=False)
    t1 = time.perf_counter()
    sim.run(steps=steps_of(sim, t_prod))
    wall = time.perf_counter() - t1
    res = correlator_result(sim.observer_params[0])
    tau_s = gk_every * sim.dt
    p = sim.samples["stress"].values[:, 2]
    out = {"phi": phi, "kn": kn, "seed": seed, "n": n, "T": res["n"] * tau_s, "dt": sim.dt, "every": gk_every,
           "lag_t": (res["lag"] * tau_s).tolist(), "C": res["C"].tolist(), "count": res["count"].tolist(),
           "area": 1.0 / res["inv_area"], "mean_sxy": res["mean"], "samples": res["n"],
           "P": float(np.mean(p)), "P_err": float(mean_with_error(p).stderr),
           "wall_s": wall, "eq_wall_s": t1 - t0, "steps": int(sim.recorded_steps)}
    return out, sim


def gk_of(run: dict):
    return green_kubo(np.array(run["lag_t"]), np.array(run["C"]), run["T"], run["area"], 1.0)


def shear_run(phi: float, kn: float, pe: float, t_prod: float, state, n: int = N, seed: int = 1) -> dict:
    """One sheared run from ``state``: SHEAR_EQ_STRAIN discarded, then ``t_prod`` recorded."""
    sim = Simulation(scene(phi, kn, pe, seed, n), state=state)
    sim.compile()
    t0 = time.perf_counter()
    sim.run(strain=SHEAR_EQ_STRAIN, record=False)
    t1 = time.perf_counter()
    sim.run(steps=steps_of(sim, t_prod))
    wall = time.perf_counter() - t1
    s = sim.samples["stress"].values
    tau = mean_with_error(-s[:, 1])
    gdot = sim.gamma_dot
    return {"phi": phi, "kn": kn, "Pe": pe, "T": t_prod, "eta": float(tau.mean / gdot),
            "eta_err": float(tau.stderr / gdot), "method": tau.method, "n_eff": float(tau.n_eff),
            "P": float(np.mean(s[:, 2])), "wall_s": wall, "eq_wall_s": t1 - t0, "steps": int(sim.recorded_steps)}


def _load(out: Path) -> dict:
    return json.loads(out.read_text()) if out.exists() else {"kn": {}, "gk": {}, "shear": {}}


def _save(data: dict, out: Path) -> None:
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(out)


def run(out: Path = DEFAULT_OUT) -> dict:
    data = _load(out)
    for phi, (kn_guess, t_eq, t_gk, shear) in PROTOCOL.items():
        key = f"{phi:.2f}"
        if key not in data["kn"]:  # k_n = 1e4 P, P from an equilibrium run at the guess
            first, _ = gk_run(phi, kn_guess, t_eq, 20.0, seed=1)
            data["kn"][key] = float(f"{KN_OVER_P * first['P']:.2g}")
            _save(data, out)
        kn = data["kn"][key]
        states = {}
        for rep in range(1, REPLICAS + 1):
            rk = f"{key}/{rep}"
            if rk in data["gk"] and rep > 1:
                continue
            r, sim = gk_run(phi, kn, t_eq, t_gk if rk not in data["gk"] else 0.0, seed=rep)
            states[rep] = sim.state.copy()
            if rk not in data["gk"]:
                data["gk"][rk] = r
                _save(data, out)
                print(f"GK phi={phi} rep={rep} kn={kn:g}: eta={gk_of(r).eta:.3g} +- {gk_of(r).eta_err:.2g} "
                      f"({r['wall_s']:.0f} s)", flush=True)
        for pe, t_prod in shear.items():
            sk = f"{key}/{pe:g}"
            if sk in data["shear"]:
                continue
            if 1 not in states:
                states[1] = gk_run(phi, kn, t_eq, 0.0, seed=1)[1].state.copy()
            data["shear"][sk] = shear_run(phi, kn, pe, t_prod, states[1])
            _save(data, out)
            s = data["shear"][sk]
            print(f"shear phi={phi} Pe={pe:g}: eta={s['eta']:.3g} +- {s['eta_err']:.2g} ({s['wall_s']:.0f} s)",
                  flush=True)
    return data


def plateau(points: list[dict]) -> tuple[float, float]:
    """Inverse-variance mean of sheared eta over the given points."""
    w = np.array([1.0 / p["eta_err"] ** 2 for p in points])
    v = np.array([p["eta"] for p in points])
    return float((w * v).sum() / w.sum()), float(w.sum() ** -0.5)


def analyse(data: dict, plateau_pe=(0.01, 0.03)) -> dict:
    """Per phi: each replica's GK, the pooled GK (the result), the replicas' scatter, the sheared
    points, the plateau (the points at ``plateau_pe``), deviation and cost at equal error."""
    out = {}
    for key in sorted(data["kn"]):
        reps = [r for k, r in sorted(data["gk"].items()) if k.startswith(key + "/")]
        if not reps:
            continue
        per = [gk_of(r) for r in reps]
        pooled = pooled_result([{"lag": np.round(np.array(r["lag_t"]) / (r["every"] * r["dt"])).astype(np.int64),
                                 "C": np.array(r["C"]), "count": np.array(r["count"]), "level": np.zeros(len(r["C"])),
                                 "n": r["samples"], "mean": r["mean_sxy"], "mean_sq": 0.0,
                                 "inv_area": 1.0 / r["area"]} for r in reps])
        tau_s = reps[0]["every"] * reps[0]["dt"]
        t_lag = pooled["lag"] * tau_s
        gk = green_kubo(t_lag, pooled["C"], sum(r["T"] for r in reps), 1.0, 1.0)
        etas = np.array([g.eta for g in per])
        scatter = float(etas.std(ddof=1) / math.sqrt(len(etas))) if len(etas) > 1 else math.nan
        shear = {float(k.split("/")[1]): s for k, s in data["shear"].items() if k.startswith(key + "/")}
        plat = [shear[pe] for pe in plateau_pe if pe in shear]
        eta_s, err_s = plateau(plat) if plat else (math.nan, math.nan)
        cost_gk = sum(r["wall_s"] for r in reps)
        cost_s = sum(p["wall_s"] for p in plat)
        dev = (gk.eta - eta_s) / math.hypot(gk.eta_err, err_s)
        out[key] = {"kn": data["kn"][key], "gk": gk, "per_replica": per, "replica_scatter": scatter,
                    "reps": reps, "shear": shear, "plateau": (eta_s, err_s), "deviation": dev,
                    "cost_gk": cost_gk, "cost_shear": cost_s, "T_gk": sum(r["T"] for r in reps),
                    "T_shear": sum(p["T"] for p in plat),
                    "cost_ratio": cost_at_equal_error(err_s, cost_s, gk.eta_err, cost_gk)}
    return out


def report(out: Path = DEFAULT_OUT) -> dict:
    an = analyse(_load(out))
    print("| phi | k_n | eta_B Green-Kubo (pooled) | replicas | eta, sheared plateau (Pe = 0.01, 0.03) | deviation | "
          "GK cost [s] (time) | shear cost [s] (time) | cost GK/shear at equal error |")
    for key, a in an.items():
        g = a["gk"]
        reps = ", ".join(f"{p.eta:.2f} ± {p.eta_err:.2f}" for p in a["per_replica"])
        print(f"| {key} | {a['kn']:.2g} | {g.eta:.2f} ± {g.eta_err:.2f} (tail {g.tail:.2f}, t_b = {g.t_cut:.3g}) | "
              f"{reps}; scatter error {a['replica_scatter']:.2f} | {a['plateau'][0]:.2f} ± {a['plateau'][1]:.2f} | "
              f"{a['deviation']:+.1f} σ | {a['cost_gk']:.0f} ({a['T_gk']:.0f}) | {a['cost_shear']:.0f} "
              f"({a['T_shear']:.0f}) | {a['cost_ratio']:.2g} |")
        for pe, s in sorted(a["shear"].items()):
            print(f"    sheared Pe = {pe:g}: eta = {s['eta']:.2f} ± {s['eta_err']:.2f} (n_eff {s['n_eff']:.0f}, "
                  f"{s['wall_s']:.0f} s, P = {s['P']:.3g})")
        print(f"    G_inf = {g.G_inf:.1f} ± {g.G_inf_err:.1f}; P(Pe=0) = {np.mean([r['P'] for r in a['reps']]):.3g}; "
              f"mean S_xy = {np.mean([r['mean_sxy'] for r in a['reps']]):.2g}; {g.note}; {g.warning}")
    return an


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=["run", "report"])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args()
    (run if args.what == "run" else report)(args.out)
