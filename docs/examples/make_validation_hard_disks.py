"""Brownian hard disks (heyes_melrose + hard_core) against exact and independent numbers: the record
docs/validation_hard_disks.json behind the hard-disk section of docs/validation.md.

* ``two``: two disks (d = 1, drag 1, kT = 1) in a periodic L x L box, whose contact pressure is
  exact: P_c A/kT = A/(A - pi d^2) - 1.
* ``eos``: N polydisperse disks at rest, Z = 1 + P_c A/(N kT) against the SHY mixture
  (rheosim.analysis.equation_of_state), at phi = 0.3, 0.5, 0.6 (where SHY is accurate) and
  0.7, 0.75 (where it only approximates the metastable fluid: given beside, not a verdict).
* ``shear``: the corners of the stiffness study (Brownian, phi = 0.73 and 0.82, Pe = 1 and 0.1,
  N = 200, the study's seed and strains) against its soft contacts extrapolated to k_n -> inf
  (docs/stiffness_study.json).

Every number is measured at several dt and extrapolated to dt -> 0 with the stated law
value = a + b dt^(1/2) (the collision step resolves a step's contacts at its end), its chi^2
reported, so that the law is checked, not assumed. Seeds differ from the CI tests' (they use 7).

    python docs/examples/make_validation_hard_disks.py two eos shear   # all (about 1 h of one core)
    python docs/examples/make_validation_hard_disks.py eos --phi 0.3 0.5
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import rheosim
from rheosim.analysis.equation_of_state import z_mixture
from rheosim.core.statistics import mean_with_error
from rheosim.analysis.rigid_limit import fit_dt_limit

RECORD = Path(__file__).resolve().parents[1] / "validation_hard_disks.json"
STUDY = Path(__file__).resolve().parents[1] / "stiffness_study.json"
SEED = 11
TOLERANCE = 1e-9  # the collision step's at rest (the default, 1e-6, under shear)
SHEAR_MAX_SWEEPS = 100_000  # the first step parts the soft packing's overlaps (up to 0.3 d): many sweeps


def sqrt_dt_limit(dts, values, errors) -> dict:
    """The weighted fit value = a + b dt^1/2 (rheosim.analysis.rigid_limit.fit_dt_limit): a (the
    dt -> 0 limit), its error, b, chi^2, dof."""
    fit = fit_dt_limit(dts, values, errors, "sqrt")
    return {"limit": fit.q_inf, "limit_err": fit.q_inf_err, "slope": fit.c, "slope_err": fit.c_err,
            "chi2": fit.chi2, "dof": fit.dof}


def reduced_run(spec: dict, state, steps: int, piece: int, block: int, series) -> tuple[np.ndarray, float, object]:
    """Run ``steps`` in pieces of ``piece`` steps (a new Simulation from the last state each, so the
    samples never pile up), keeping of each piece the means of ``series(samples, state)`` over
    blocks of ``block`` samples. Returns (block means, core seconds, the last Simulation)."""
    means, t0, left, sim = [], time.perf_counter(), steps, None
    while left > 0:
        sim = rheosim.Simulation(spec, state=state)
        k = min(piece, left)
        sim.run(steps=k)
        x = series(sim.samples["stress"].values, sim.state)
        m = x.size // block
        means.append(x[: m * block].reshape(m, block).mean(axis=1))
        state, left = sim.state, left - k
    return np.concatenate(means), time.perf_counter() - t0, sim


def run_two(L: float = 3.0, dts=(1e-3, 2.5e-4, 6.25e-5), t_run: float = 20_000.0, kind: str = "heyes_melrose") -> dict:
    exact = L * L / (L * L - math.pi) - 1.0
    rows = []
    for dt in dts:
        spec = {"system": {"n": 2, "phi": 0.1, "kT": 1.0, "Pe": 0.0, "seed": SEED, "drag": 1.0},
                "potentials": [{"kind": "hard_core"}], "noise": {"kind": "brownian"},
                "integrator": {"kind": kind, "dt": dt, "tolerance": TOLERANCE},
                "observers": [{"kind": "stress", "every": 1}], "run": {"steps": 1, "chunk": 2_000_000, "progress": False}}
        state = rheosim.State(positions=np.array([[0.0, 0.0], [1.5, 0.0]]), diameters=np.ones(2), Lx=L, Ly=L)
        # blocks of 1e4 steps (the pair's relative diffusion over d takes 0.5/dt steps)
        blocks, wall, sim = reduced_run(spec, state, int(t_run / dt), 10_000_000, 10_000,
                                        lambda v, st: 0.5 * (v[:, 0] + v[:, 2]) * L * L)
        est = mean_with_error(blocks)
        rows.append({"dt": dt, "PcA_over_kT": est.mean, "err": est.stderr, "core_seconds": wall})
        print(f"two disks dt = {dt:g}: {est.mean:.4f} ± {est.stderr:.4f} (exact {exact:.4f}, {wall:.0f} s)", flush=True)
    fit = sqrt_dt_limit([r["dt"] for r in rows], [r["PcA_over_kT"] for r in rows], [r["err"] for r in rows])
    return {"L": L, "exact": exact, "runs": rows, "fit": fit,
            "deviation_sigma": (fit["limit"] - exact) / fit["limit_err"]}


def run_eos(phi: float, n: int = 400, dts=(4e-4, 1e-4, 2.5e-5), t_eq: float = 5.0, t_run: float = 100.0,
            kind: str = "heyes_melrose") -> dict:
    rows = []
    for dt in dts:
        spec = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.0, "seed": SEED, "drag": 1.0},
                "potentials": [{"kind": "hard_core"}], "noise": {"kind": "brownian"},
                "integrator": {"kind": kind, "dt": dt, "tolerance": TOLERANCE},
                "observers": [{"kind": "stress", "every": 20}], "run": {"steps": 1, "chunk": 200_000, "progress": False}}
        sim = rheosim.Simulation(spec)
        t0 = time.perf_counter()
        sim.run(steps=int(t_eq / dt), record=False)
        sim.run(steps=int(t_run / dt))
        st = sim.state
        s = sim.samples["stress"].values
        est = mean_with_error(1.0 + 0.5 * (s[:, 0] + s[:, 2]) * st.Lx * st.Ly / st.n_mobile)
        rows.append({"dt": dt, "Z": est.mean, "err": est.stderr, "core_seconds": time.perf_counter() - t0,
                     **{k: v for k, v in sim.integrator_stats.items() if k.endswith("per_step")}})
        print(f"eos phi = {phi} dt = {dt:g}: Z = {est.mean:.4f} ± {est.stderr:.4f} "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    d = st.diameters
    eta = math.pi * float(np.sum(d**2)) / (4 * st.Lx * st.Ly)
    shy = float(z_mixture(eta, float(d.mean()), float(np.mean(d**2))))
    return eos_entry(phi, eta, n, shy, rows)


def eos_entry(phi: float, eta: float, n: int, shy: float, rows: list) -> dict:
    """The record of one phi: its runs, the dt^1/2 fit (two dt or more; with four or more also the
    free exponent, the law's check) and the deviation from SHY."""
    dts, zs, errs = [r["dt"] for r in rows], [r["Z"] for r in rows], [r["err"] for r in rows]
    out = {"phi": phi, "eta": eta, "n": n, "shy": shy, "runs": rows}
    if len(rows) >= 2:
        fit = sqrt_dt_limit(dts, zs, errs)
        out.update(fit=fit, deviation_sigma=(fit["limit"] - shy) / fit["limit_err"])
    if len(rows) >= 4:
        free = fit_dt_limit(dts, zs, errs, "power")
        out["free_exponent"] = {"limit": free.q_inf, "limit_err": free.q_inf_err, "exponent": free.exponent,
                                "exponent_err": free.exponent_err, "chi2": free.chi2, "dof": free.dof}
    return out


MC_STEP = {0.3: 0.4, 0.5: 0.2, 0.6: 0.12, 0.7: 0.08, 0.75: 0.06}  # trial move half-width [d]: ~50 % accepted


def run_mc(phi: float, n: int = 400, samples: int = 600_000, equilibration: int = 20_000) -> dict:
    """Z of the same mixture (N, seed) by NVT Monte Carlo with virtual compressions
    (rheosim.validation.hard_disk_mc): the exact method beside SHY where SHY only approximates."""
    from rheosim.validation.hard_disk_mc import mc_sweeps, sample_counts, virtual_pressure

    spec = {"system": {"n": n, "phi": phi, "kT": 0.0, "shear_rate": 0.0, "seed": SEED, "drag": 1.0},
            "potentials": [{"kind": "hard_core"}], "integrator": {"kind": "heyes_melrose", "dt": 1e-3, "tolerance": 1e-12},
            "observers": [], "run": {"steps": 1, "progress": False}}
    st = rheosim.Simulation(spec).run(steps=1).state  # the packing's overlaps removed
    d, L, pos = st.diameters, st.Lx, st.positions.copy()
    step = MC_STEP.get(phi, 0.1)
    t0 = time.perf_counter()
    mc_sweeps(pos, d, L, equilibration, step, 1)
    counts, acc, pos = sample_counts(pos, d, L, samples, 2, step, 1000)
    vp = virtual_pressure(counts, n)
    eta = math.pi * float(np.sum(d**2)) / (4 * L * L)
    shy = float(z_mixture(eta, float(d.mean()), float(np.mean(d**2))))
    out = {"phi": phi, "eta": eta, "n": n, "samples": samples, "sweeps_between": 2, "equilibration_sweeps": equilibration,
           "acceptance": acc, "core_seconds": time.perf_counter() - t0, "Z": vp["Z"], "Z_err": vp["Z_err"],
           "Z_at_xi": vp["Z_at_xi"], "xis": vp["xis"], "shy": shy}
    print(f"mc phi = {phi}: Z = {vp['Z']:.4f} ± {vp['Z_err']:.4f} (SHY {shy:.4f}, accepted {acc:.2f}, "
          f"{out['core_seconds']:.0f} s)", flush=True)
    return out


def soft_limit(phi: float, pe: float, observable: str) -> dict | None:
    for f in json.loads(STUDY.read_text())["fits"]:
        if (f["system"], f["phi"], f["Pe"], f["observable"]) == ("brownian", phi, pe, observable):
            return {"q_inf": f["q_inf"], "q_inf_err": f["q_inf_err"], "law": f["law"], "p_value": f["p_value"],
                    **({"free_q_inf": f["free_q_inf"], "free_q_inf_err": f["free_q_inf_err"]} if "free_q_inf" in f else {})}
    return None


def run_shear(phi: float, pe: float, dts, n: int = 200, strain: float = 16.0, eq: float = 1.0,
              kind: str = "heyes_melrose") -> dict:
    rows = []
    for dt in dts:
        steps_per_strain = 1.0 / (pe * dt)
        every = max(5, int(steps_per_strain / 200))
        spec = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": pe, "seed": 1},
                "potentials": [{"kind": "hard_core"}], "noise": {"kind": "brownian"},
                "integrator": {"kind": kind, "dt": dt, "max_sweeps": SHEAR_MAX_SWEEPS},
                "observers": [{"kind": "stress", "every": every}],
                "run": {"equilibration_strain": eq, "strain": strain, "chunk": 200_000, "progress": False}}
        sim = rheosim.Simulation(spec)
        t0 = time.perf_counter()
        sim.run_scene()
        ds = rheosim.results_dataset(sim)
        row = {"dt": dt, "core_seconds": time.perf_counter() - t0, "steps": int(sim.steps_run),
               **{k: v for k, v in sim.integrator_stats.items() if k.endswith(("per_step", "max_sweeps"))}}
        for name in ("P", "tau", "mu", "eta"):
            row[name] = float(ds[name].values.ravel()[0])
            row[f"{name}_err"] = float(ds[f"{name}_err"].values.ravel()[0])
        rows.append(row)
        print(f"shear phi = {phi} Pe = {pe} dt = {dt:g}: P = {row['P']:.4g} ± {row['P_err']:.2g}, "
              f"mu = {row['mu']:.4f} ± {row['mu_err']:.4f} ({row['core_seconds']:.0f} s, {row['steps']} steps)", flush=True)
    out = {"phi": phi, "Pe": pe, "n": n, "strain": strain, "runs": rows}
    for name in ("P", "tau", "mu", "eta"):
        fit = sqrt_dt_limit([r["dt"] for r in rows], [r[name] for r in rows], [r[f"{name}_err"] for r in rows])
        soft = soft_limit(phi, pe, name)
        out[name] = {"fit": fit, "soft_limit": soft,
                     "deviation_sigma": ((fit["limit"] - soft["q_inf"]) / math.hypot(fit["limit_err"], soft["q_inf_err"])
                                         if soft else None)}
    return out


SHEAR_DTS = {0.73: (2e-3, 5e-4, 1.25e-4), 0.82: (1e-3, 2.5e-4, 6.25e-5)}


def _runs(rows, key, err) -> str:
    return " / ".join(f"{r[key]:.4g} ± {r[err]:.2g}" for r in rows)


def markdown(record: dict) -> str:
    """The tables of docs/validation.md's hard-disk section, from the record."""
    out = []
    two = record.get("two_disks")
    if two:
        f = two["fit"]
        out += ["| check | dt | measured at each dt | dt -> 0 (a + b dt^1/2) | chi^2 (dof) | exact | deviation |",
                "|---|---|---|---|---|---|---|",
                f"| two disks, P_c A/kT, L = {two['L']:g} | {' / '.join(f'{r[chr(100) + chr(116)]:g}' for r in two['runs'])} | "
                f"{_runs(two['runs'], 'PcA_over_kT', 'err')} | {f['limit']:.4f} ± {f['limit_err']:.4f} | "
                f"{f['chi2']:.2f} ({f['dof']}) | {two['exact']:.4f} | {two['deviation_sigma']:+.1f}σ |", ""]
    eos, mc = record.get("eos"), record.get("mc", {})
    if eos:
        out += ["| φ | η | dt | Z at each dt | Z at dt -> 0 | chi^2 (dof) | SHY mixture | vs SHY | Monte Carlo (exact) | vs MC |",
                "|---|---|---|---|---|---|---|---|---|---|"]
        for key, e in eos.items():
            f = e["fit"]
            m = mc.get(key)
            mc_txt = f"{m['Z']:.4f} ± {m['Z_err']:.4f}" if m else "-"
            vs_mc = f"{(f['limit'] - m['Z']) / math.hypot(f['limit_err'], m['Z_err']):+.1f}σ" if m else "-"
            fe = e.get("free_exponent")
            if fe:  # the law's check: the exponent free (four dt or more)
                free_vs = (f"; free: {(fe['limit'] - m['Z']) / math.hypot(fe['limit_err'], m['Z_err']):+.1f}σ" if m else "")
                vs_mc += free_vs
            free_txt = (f"; exponent free: a = {fe['exponent']:.2f} ± {fe['exponent_err']:.2f}, "
                        f"{fe['limit']:.4f} ± {fe['limit_err']:.4f}, chi^2 {fe['chi2']:.2f} ({fe['dof']})" if fe else "")
            out.append(f"| {e['phi']:g} | {e['eta']:.4f} | {' / '.join(f'{r[chr(100) + chr(116)]:g}' for r in e['runs'])} | "
                       f"{_runs(e['runs'], 'Z', 'err')} | {f['limit']:.4f} ± {f['limit_err']:.4f}{free_txt} | {f['chi2']:.2f} ({f['dof']}) | "
                       f"{e['shy']:.4f} | {e['deviation_sigma']:+.1f}σ | {mc_txt} | {vs_mc} |")
        out.append("")
    shear = record.get("shear")
    if shear:
        out += ["| corner | observable | at each dt | dt -> 0 | chi^2 (dof) | soft contacts, k_n -> inf (law, p) | deviation |",
                "|---|---|---|---|---|---|---|"]
        for key, c in shear.items():
            for name in ("P", "mu", "eta"):
                q = c[name]
                f, soft = q["fit"], q["soft_limit"]
                ref = f"{soft['q_inf']:.4g} ± {soft['q_inf_err']:.2g} ({soft['law']}, p = {soft['p_value']:.2g})" if soft else "-"
                dev = f"{q['deviation_sigma']:+.1f}σ" if q["deviation_sigma"] is not None else "-"
                out.append(f"| φ = {c['phi']:g}, Pe = {c['Pe']:g} | {name} | {_runs(c['runs'], name, name + '_err')} | "
                           f"{f['limit']:.4g} ± {f['limit_err']:.2g} | {f['chi2']:.2f} ({f['dof']}) | {ref} | {dev} |")
        out.append("")
        out += ["| corner | dt | steps | core-s | sweeps per step (most) | pairs parted per step |", "|---|---|---|---|---|---|"]
        for key, c in shear.items():
            for r in c["runs"]:
                out.append(f"| φ = {c['phi']:g}, Pe = {c['Pe']:g} | {r['dt']:g} | {r['steps']} | {r['core_seconds']:.0f} | "
                           f"{r['collision_sweeps_per_step']:.1f} ({r['collision_max_sweeps']}) | {r['collision_pushes_per_step']:.0f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("parts", nargs="*", choices=["two", "eos", "mc", "shear", "table"])
    ap.add_argument("--phi", nargs="*", type=float, default=None)
    ap.add_argument("--pe", nargs="*", type=float, default=[1.0, 0.1])
    ap.add_argument("--record", type=Path, default=RECORD, help="the record to read and extend")
    ap.add_argument("--dts", nargs="*", type=float, default=None, help="eos: the time steps (default 4e-4 1e-4 2.5e-5)")
    ap.add_argument("--merge", nargs="*", type=Path, default=[],
                    help="records of pieces run apart (--record): their two, mc and shear entries replace these, "
                         "their eos runs join these (refitted)")
    args = ap.parse_args(argv)
    RECORD_PATH = args.record
    record = json.loads(RECORD_PATH.read_text()) if RECORD_PATH.exists() else {}
    record.setdefault("meta", {})
    record["meta"].update({"rheosim_version": rheosim.__version__, "seed": SEED, "tolerance": TOLERANCE,
                           "law": "value = a + b dt^(1/2), weighted least squares; a is the dt -> 0 limit"})
    for other in args.merge:
        piece = json.loads(other.read_text())
        for key in ("two_disks", "mc", "shear"):
            if key in piece:
                record.setdefault(key, {}) if key != "two_disks" else None
                if key == "two_disks":
                    record[key] = piece[key]
                else:
                    record[key].update(piece[key])
        for phi, e in piece.get("eos", {}).items():
            have = record.setdefault("eos", {}).get(phi)
            rows = {r["dt"]: r for r in (have["runs"] if have else [])} | {r["dt"]: r for r in e["runs"]}
            rows = [rows[dt] for dt in sorted(rows, reverse=True)]
            record["eos"][phi] = eos_entry(e["phi"], e["eta"], e["n"], e["shy"], rows)
        RECORD_PATH.write_text(json.dumps(record, indent=1))
    if "two" in args.parts:
        record["two_disks"] = run_two()
        RECORD_PATH.write_text(json.dumps(record, indent=1))
    if "eos" in args.parts:
        eos = record.setdefault("eos", {})
        for phi in args.phi or (0.3, 0.5, 0.6, 0.7, 0.75):
            eos[f"{phi:g}"] = run_eos(phi, dts=tuple(args.dts)) if args.dts else run_eos(phi)
            RECORD_PATH.write_text(json.dumps(record, indent=1))
    if "mc" in args.parts:
        mc = record.setdefault("mc", {})
        for phi in args.phi or (0.5, 0.6, 0.7, 0.75):
            mc[f"{phi:g}"] = run_mc(phi)
            RECORD_PATH.write_text(json.dumps(record, indent=1))
    if "shear" in args.parts:
        shear = record.setdefault("shear", {})
        for phi in args.phi or (0.73, 0.82):
            for pe in args.pe:
                shear[f"{phi:g}_Pe{pe:g}"] = run_shear(phi, pe, SHEAR_DTS[phi])
                RECORD_PATH.write_text(json.dumps(record, indent=1))
    if "table" in args.parts:
        print(markdown(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
