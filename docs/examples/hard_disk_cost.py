"""The cost of the full-mode hard-disk Brownian scans (recipes, Pe <= 1), from measured rates.

    python docs/examples/hard_disk_cost.py [--n 1000] [--markdown]
    python docs/examples/hard_disk_cost.py --ladder docs/figure_pieces/fig4_full_brownian_pair_lowpe_hd0.json

``--ladder``: the cost of the finer dts from the coarsest dt's runs themselves (a figure_piece
summary): each point's measured wall time, times the steps ratio dt_0/dt, times the validation's
ratio of the cost per disk-step at dt to that at dt_0 (the same phi, its Pe or the nearest of
0.01, 0.1, 1: fewer sweeps per step at a smaller dt), for every ladder's lowest Pe
(shared.Params.hard_ladder_min_pe).

An estimate, not a run: the rates are the hard-disk validation's sheared runs
(docs/validation_hard_disks.json, N = 200, 17 strains each, wall time per disk-step at each
(phi, Pe, dt), the first step's sweeps included). Assumptions, stated in the output:

* the cost per disk-step does not depend on N (the collision sweeps are local; the number of
  sweeps a step needs may grow with N, which would make this a lower bound);
* below Pe = 0.1 a step costs what it costs at Pe = 0.1 (the sweeps per step fall from Pe = 1 to
  0.1; if they fall further, this is an upper bound for those points);
* each point runs its least strain: 2 + 4 fresh (the highest Pe of a chain), 1 + 4 continued;
  the [precision] rule (tau to 2 %) may run a point longer (at most 40 strains).

steps of a point = strain / (Pe dt) (gamma_dot = Pe kT/(eta_f d^3), eta_f = kT = d = 1; dt in
eta_f d^3/kT, the validation's runs at the default drag zeta = 3 pi eta_f d/(1 - phi)).

A lower bound on the whole: the least strain (the precision rule may run a point up to 40
strains), brownian_pair only (brownian_map's six phi add their own), and at phi = 0.73 the
rates of the validation's dt nearest to the recipe's (a larger dt: fewer sweeps per step).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
PE = (1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)   # the full grid's Pe <= 1 (recipes/shared.py)
DTS = (1e-3, 2.5e-4, 6.25e-5)                   # shared.PARAMS["full"].hard_dts
FRESH, CONTINUED = 6.0, 5.0                     # least strain of a point (equilibration + production)


def rates() -> dict:
    """(phi, Pe, dt) -> seconds per disk-step, from the validation's sheared runs."""
    rec = json.loads((DOCS / "validation_hard_disks.json").read_text())["shear"]
    out = {}
    for entry in rec.values():
        for run in entry["runs"]:
            out[(entry["phi"], entry["Pe"], run["dt"])] = run["core_seconds"] / (run["steps"] * entry["n"])
    return out


def rate_at(r: dict, phi: float, pe: float, dt: float) -> float:
    pe_ref = 1.0 if pe > 0.1 else 0.1
    if (phi, pe_ref, dt) in r:
        return r[(phi, pe_ref, dt)]
    # a dt the validation did not run at this phi: the nearest measured one, scaled by nothing
    # (the sweeps per step fall with dt, so a larger measured dt overstates the cost of a step
    # and a smaller one understates it)
    near = min((k for k in r if k[0] == phi and k[1] == pe_ref), key=lambda k: abs(k[2] - dt))
    return r[near]


def estimate(n: int) -> list[dict]:
    r = rates()
    rows = []
    for phi in (0.73, 0.82):
        for dt in DTS:
            points = []
            for k, pe in enumerate(sorted(PE, reverse=True)):  # the chain runs from the highest Pe down
                strain = FRESH if k == 0 else CONTINUED
                steps = strain / (pe * dt)
                points.append((pe, steps * n * rate_at(r, phi, pe, dt) / 3600.0))
            rows.append({"phi": phi, "dt": dt, "core_hours": sum(h for _, h in points),
                         "longest_point_hours": max(h for _, h in points),
                         "longest_at_Pe": max(points, key=lambda p: p[1])[0]})
    return rows


def step_cost_ratio(r: dict, phi: float, pe: float, dt: float, dt0: float) -> float:
    """The validation's cost per disk-step at dt over that at dt0 (phi, the nearest measured Pe in
    log), interpolated in log-log between its measured dt; outside them, the nearest measured dt's
    cost (the cost per step falls with dt, so this overstates a smaller dt's)."""
    import math

    import numpy as np
    pes = sorted({k[1] for k in r if k[0] == phi})
    near = min(pes, key=lambda x: abs(math.log(x / pe)))
    runs = sorted((k[2], v) for k, v in r.items() if k[0] == phi and k[1] == near)
    x, y = np.log([d for d, _ in runs]), np.log([v for _, v in runs])
    return float(np.exp(np.interp(math.log(dt), x, y) - np.interp(math.log(dt0), x, y)))


def ladder_cost(pieces: Path, min_pes=(0.0, 0.01, 0.03, 0.1), dts=DTS) -> list[dict]:
    """Core-hours of the ladder's finer dts (dts[1:]) over the done points of the coarsest dt's
    sweep at Pe >= each lowest Pe, and its longest point."""
    r = rates()
    points = json.loads(pieces.read_text())["points"]
    rows = []
    for lo in min_pes:
        hours = []
        for pt in points:
            if pt["Pe"] < lo:
                continue
            for dt in dts[1:]:
                hours.append((pt["wall_time_s"] * (dts[0] / dt) * step_cost_ratio(r, pt["phi"], pt["Pe"], dt, dts[0])
                              / 3600.0, pt["phi"], pt["Pe"], dt))
        rows.append({"ladder_min_pe": lo, "points": len(hours), "core_hours": sum(h[0] for h in hours),
                     "longest_point_hours": max(h[0] for h in hours), "longest_at": max(hours)[1:]})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--ladder", type=Path, default=None, help="a figure_piece summary of the coarsest dt's sweep")
    args = ap.parse_args(argv)
    if args.ladder:
        print("| ladder from Pe | runs at the finer dts | core-hours | longest run [h] (φ, Pe, dt) |")
        print("|---|---|---|---|")
        for row in ladder_cost(args.ladder):
            at = row["longest_at"]
            print(f"| {row['ladder_min_pe']:g} | {row['points']} | {row['core_hours']:.1f} | "
                  f"{row['longest_point_hours']:.2f} ({at[0]:g}, {at[1]:g}, {at[2]:g}) |")
        return 0
    rows = estimate(args.n)
    if args.markdown:
        print("| φ | dt [η_f d³/kT] | core-hours (7 Pe ≤ 1) | longest point [h] (Pe) |")
        print("|---|---|---|---|")
        for row in rows:
            print(f"| {row['phi']} | {row['dt']:g} | {row['core_hours']:.1f} | "
                  f"{row['longest_point_hours']:.1f} ({row['longest_at_Pe']:g}) |")
        for phi in (0.73, 0.82):
            tot = sum(x["core_hours"] for x in rows if x["phi"] == phi)
            print(f"| {phi} | all three | **{tot:.1f}** | |")
    else:
        print(json.dumps({"n": args.n, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
