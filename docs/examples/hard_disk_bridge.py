"""The hard disks with the Brownian bridge (heyes_melrose_bridge) against exact and independent
numbers, at single time steps (no dt extrapolation): the record docs/hard_disk_bridge.json behind
the bridge's part of docs/validation.md ("Brownian hard disks", "Contacts within a step").

* ``two``: two disks in a periodic 3 x 3 box against the exact P_c A/kT = A/(A - pi d^2) - 1.
* ``eos``: N = 400 polydisperse disks at rest (the validation's packing, seed 11), Z against the
  Monte Carlo of the same mixture (docs/validation_hard_disks.json, "mc") and SHY.
* ``shear``: the stiffness study's Brownian corners (N = 200, seed 1, 16 strains after 1) against
  the plain step's dt -> 0 limits from its three-dt ladders (docs/validation_hard_disks.json).
* ``ladder``: two more dt at phi = 0.82, Pe = 0.1, the corner whose two dt differ most: the
  bridge's own dt dependence, fitted with the laws dt and dt^1/2.

Each run is compared as it is, at its dt: the deviation (value - reference)/sqrt(err^2 + ref_err^2).
The runs themselves are those of the plain step's validation (make_validation_hard_disks), with the
integrator's kind swapped.

    python docs/examples/hard_disk_bridge.py two eos shear ladder   # about 50 min of one core
    python docs/examples/hard_disk_bridge.py table             # the tables, from the record
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_validation_hard_disks as plain  # noqa: E402

import rheosim  # noqa: E402

RECORD = Path(__file__).resolve().parents[1] / "hard_disk_bridge.json"
PLAIN = Path(__file__).resolve().parents[1] / "validation_hard_disks.json"
BRIDGE = "heyes_melrose_bridge"
TWO_DTS = (4e-3, 2e-3, 1e-3)
EOS_DTS = (4e-4, 1e-4)
# the plain ladder's largest dt at each phi, and half of it
SHEAR_DTS = {0.73: (2e-3, 1e-3), 0.82: (1e-3, 5e-4)}
CORNERS = ((0.73, 1.0), (0.73, 0.1), (0.73, 0.01), (0.82, 1.0), (0.82, 0.1), (0.82, 0.01))


def deviation(value: float, err: float, ref: float, ref_err: float = 0.0) -> float:
    return (value - ref) / math.hypot(err, ref_err)


def run_two() -> dict:
    out = plain.run_two(dts=TWO_DTS, t_run=8000.0, kind=BRIDGE)
    for r in out["runs"]:
        r["relative"] = r["PcA_over_kT"] / out["exact"] - 1.0
        r["deviation_sigma"] = deviation(r["PcA_over_kT"], r["err"], out["exact"])
    return out


def run_eos(phis) -> dict:
    ref = json.loads(PLAIN.read_text())
    out = {}
    for phi in phis:
        e = plain.run_eos(phi, dts=EOS_DTS, kind=BRIDGE)
        mc = ref["mc"].get(str(phi))
        for r in e["runs"]:
            r["vs_shy_sigma"] = deviation(r["Z"], r["err"], e["shy"])
            if mc:
                r["vs_mc_sigma"] = deviation(r["Z"], r["err"], mc["Z"], mc["Z_err"])
                r["vs_mc_relative"] = r["Z"] / mc["Z"] - 1.0
        e["mc"] = {"Z": mc["Z"], "Z_err": mc["Z_err"]} if mc else None
        # the plain step at the same dt (its own record), beside
        e["plain_runs"] = [r for r in ref["eos"][str(phi)]["runs"] if r["dt"] in EOS_DTS]
        out[str(phi)] = e
    return out


def run_shear(corners) -> dict:
    ref = json.loads(PLAIN.read_text())["shear"]
    out = {}
    for phi, pe in corners:
        key = f"{phi}_Pe{pe:g}"
        s = plain.run_shear(phi, pe, SHEAR_DTS[phi], kind=BRIDGE)
        limits = {name: ref[key][name]["fit"] for name in ("P", "tau", "mu", "eta")}
        for r in s["runs"]:
            for name, fit in limits.items():
                r[f"{name}_vs_plain_limit_sigma"] = deviation(r[name], r[f"{name}_err"], fit["limit"], fit["limit_err"])
                r[f"{name}_vs_plain_limit_relative"] = r[name] / fit["limit"] - 1.0
        out[key] = {"phi": phi, "Pe": pe, "n": s["n"], "strain": s["strain"], "runs": s["runs"],
                    "plain_limits": limits, "plain_runs": ref[key]["runs"]}
    return out


LADDER = {(0.82, 0.1): (2.5e-4, 6.25e-5)}  # the corner whose two dt differ most in P and tau: two more dt


def run_ladder(corners) -> dict:
    """The bridge at more dt at a corner (beside the shear part's two): its dt dependence, fitted
    with q0 + c dt (the bridge's expected order) and q0 + c dt^1/2 (the plain step's), chi^2 each."""
    from rheosim.analysis.rigid_limit import fit_dt_limit

    rec = json.loads(RECORD.read_text()) if RECORD.exists() else {}
    out = {}
    for phi, pe in corners:
        key = f"{phi}_Pe{pe:g}"
        s = plain.run_shear(phi, pe, LADDER[(phi, pe)], kind=BRIDGE)
        out[key] = ladder_entry(phi, pe, rec.get("shear", {}).get(key, {}).get("runs", []) + s["runs"])
    return out


def ladder_entry(phi: float, pe: float, runs: list) -> dict:
    """A corner's runs at every dt, largest first, with the fits of P, tau and mu in dt and dt^1/2."""
    from rheosim.analysis.rigid_limit import fit_dt_limit

    runs = sorted(runs, key=lambda r: -r["dt"])
    fits = {}
    for name in ("P", "tau", "mu"):
        q, e, dts = [r[name] for r in runs], [r[f"{name}_err"] for r in runs], [r["dt"] for r in runs]
        for law in ("inverse", "sqrt"):
            f = fit_dt_limit(dts, q, e, law)
            fits[f"{name}_{law}"] = {"limit": f.q_inf, "limit_err": f.q_inf_err, "chi2": f.chi2, "dof": f.dof}
    return {"phi": phi, "Pe": pe, "runs": runs, "fits": fits}


def table(record: dict) -> str:
    lines = []
    if "two_disks" in record:
        t = record["two_disks"]
        lines += [f"Two disks, L = {t['L']:g}: exact P_c A/kT = {t['exact']:.4f}", "",
                  "| dt | bridge | deviation | core-s |", "|---|---|---|---|"]
        lines += [f"| {r['dt']:g} | {r['PcA_over_kT']:.4f} ± {r['err']:.4f} | {r['relative']:+.2%} ({r['deviation_sigma']:+.1f}σ) "
                  f"| {r['core_seconds']:.0f} |" for r in t["runs"]]
        lines.append("")
    if "eos" in record:
        lines += ["| φ | dt | Z, bridge | Z, plain step | Monte Carlo | bridge vs MC | SHY | core-s |",
                  "|---|---|---|---|---|---|---|---|"]
        for e in record["eos"].values():
            plain_z = {r["dt"]: r for r in e["plain_runs"]}
            for r in e["runs"]:
                p, mc = plain_z.get(r["dt"]), e["mc"]
                cells = [f"{e['phi']}", f"{r['dt']:g}", f"{r['Z']:.3f} ± {r['err']:.3f}",
                         f"{p['Z']:.3f} ± {p['err']:.3f}" if p else "—",
                         f"{mc['Z']:.3f} ± {mc['Z_err']:.3f}" if mc else "—",
                         f"{r['vs_mc_relative']:+.2%} ({r['vs_mc_sigma']:+.1f}σ)" if mc else
                         f"vs SHY {r['vs_shy_sigma']:+.1f}σ",
                         f"{e['shy']:.3f}", f"{r['core_seconds']:.0f}"]
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    if "ladder" in record:
        for c in record["ladder"].values():
            lines += [f"φ = {c['phi']}, Pe = {c['Pe']:g}, the bridge's dt dependence:", "",
                      "| dt | P | τ | μ | core-s |", "|---|---|---|---|---|"]
            lines += [f"| {r['dt']:g} | {r['P']:.4g} ± {r['P_err']:.2g} | {r['tau']:.4g} ± {r['tau_err']:.2g} | "
                      f"{r['mu']:.4f} ± {r['mu_err']:.4f} | {r['core_seconds']:.0f} |" for r in c["runs"]]
            lines += [f"| dt → 0, {law} | " + " | ".join(
                f"{c['fits'][f'{n}_{law}']['limit']:.4g} ± {c['fits'][f'{n}_{law}']['limit_err']:.2g} "
                f"(χ² {c['fits'][f'{n}_{law}']['chi2']:.2f}, {c['fits'][f'{n}_{law}']['dof']} dof)"
                for n in ("P", "tau", "mu")) + " | |" for law in ("inverse", "sqrt")]
            lines.append("")
    if "shear" in record:
        lines += ["| corner | dt | P (vs plain limit) | μ (vs plain limit) | η (vs plain limit) | core-s | plain ladder core-s |",
                  "|---|---|---|---|---|---|---|"]
        for s in record["shear"].values():
            ladder = sum(r["core_seconds"] for r in s["plain_runs"])
            for r in s["runs"]:
                cells = []
                for name, fmt in (("P", ".4g"), ("mu", ".4f"), ("eta", ".4g")):
                    lim = s["plain_limits"][name]
                    cells.append(f"{r[name]:{fmt}} ± {r[name + '_err']:.2g} vs {lim['limit']:{fmt}} ± {lim['limit_err']:.2g} "
                                 f"({r[name + '_vs_plain_limit_sigma']:+.1f}σ)")
                lines.append(f"| φ = {s['phi']}, Pe = {s['Pe']:g} | {r['dt']:g} | " + " | ".join(cells)
                             + f" | {r['core_seconds']:.0f} | {ladder:.0f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("parts", nargs="*", choices=["two", "eos", "shear", "ladder", "table"])
    ap.add_argument("--phi", nargs="*", type=float, default=[0.3, 0.5, 0.6, 0.7, 0.75], help="eos: the phi")
    ap.add_argument("--corners", nargs="*", default=None, help="shear: phi:Pe pairs (default: all six)")
    ap.add_argument("--record", type=Path, default=RECORD)
    args = ap.parse_args(argv)
    record = json.loads(args.record.read_text()) if args.record.exists() else {}
    record.setdefault("meta", {})["rheosim_version"] = rheosim.__version__
    corners = ([tuple(float(v) for v in c.split(":")) for c in args.corners] if args.corners else CORNERS)
    for part in args.parts:
        if part == "two":
            record["two_disks"] = run_two()
        elif part == "eos":
            record.setdefault("eos", {}).update(run_eos(args.phi))
        elif part == "shear":
            record.setdefault("shear", {}).update(run_shear(corners))
        elif part == "ladder":
            record.setdefault("ladder", {}).update(run_ladder(list(LADDER)))
        if part != "table":  # each part is kept as soon as it is done
            args.record.write_text(json.dumps(record, indent=1) + "\n")
    print(table(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
