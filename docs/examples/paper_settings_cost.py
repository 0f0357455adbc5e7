"""What a full figure's points would cost at the paper's settings, from measured rates, beside what
they cost at the full mode's settings (measured: the figure_piece records themselves).

    python docs/examples/paper_settings_cost.py [--recipe fig4] [--pieces docs/figure_pieces]
                                                 [--json OUT] [--markdown]

The paper ran every point with soft contacts at k_n = 1e4 P and Euler-Maruyama at dt = 0.05 zeta/k_n
(zeta = 3 pi eta_f d/(1 - phi), the recipes' drag). The full mode runs the Brownian Pe <= 1 points
as hard disks (three dt, docs/hard_disks.md) and the analogue's as its rigid limit (adaptive
steps, docs/accuracy.md); its Pe > 1 and rigid points are soft at the paper's rule already.

For a point the full mode ran otherwise, the paper's run is one soft run of the same strain (its
equilibration and production, as the point ran them: steps x dt x Pe) at k_n = 1e4 P, P the
point's own: steps = strain k_n / (0.05 zeta Pe), each costing N x the measured rate per
particle-step:

* Brownian, harmonic contacts with noise: 28.64 ns (benchmarks/results_core_2026-12-24.jsonl,
  case N1000-brownian, one thread);
* the analogue, generalized entropic contacts without noise: the CPU time per particle-step of
  the analogue's own soft run at phi = 0.73, Pe = 100 (its record, analogue_pair_highpe).

The Brownian point's P is that of its finest dt (hd2, else hd1, else hd0): below the hard-disk
limit by up to the dt bias (5-18 % at dt = 1e-3), so k_n and with it the paper's cost are lower
bounds by that much. The calibration of k_n (a few short runs per point) is not counted, nor
at the full mode's soft points. The full mode's own cost is each point's measured wall time (CPU
time where every point records it); the records' machines were shared, which can inflate wall
time up to about 2.7x (docs/figures.md).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
RATE_BROWNIAN_NS = 28.64   # benchmarks/results_core_2026-12-24.jsonl, N1000-brownian, framework loop
DT_FRACTION, KN_OVER_P = 0.05, 1.0e4
ANALOGUE_RATE_POINT = ("analogue_pair_highpe", "system=analogue__phi=0.73__Pe=100")


def zeta(phi: float) -> float:
    """The recipes' drag 3 pi eta_f d/(1 - phi) [eta_f d]."""
    return 3.0 * math.pi / (1.0 - phi)


def paper_steps(strain: float, P: float, phi: float, pe: float) -> float:
    """Steps of one soft run of ``strain`` at k_n = 1e4 P, dt = 0.05 zeta/k_n, gamma_dot = Pe."""
    dt = DT_FRACTION * zeta(phi) / (KN_OVER_P * P)
    return strain / (pe * dt)


def load(pieces: Path, recipe: str) -> dict:
    out = {}
    for path in sorted(pieces.glob(f"{recipe}_full_*.json")):
        rec = json.loads(path.read_text())
        if "sweep" in rec and "points" in rec:
            out[rec["sweep"]] = rec
    return out


def analogue_rate_ns(records: dict, n: int) -> float:
    key, point = ANALOGUE_RATE_POINT
    for r in records.get(key, {}).get("points", []):
        if r["key"] == point and r.get("cpu_time_s"):
            return r["cpu_time_s"] / (r["steps"] * n) * 1e9
    sys.exit(f"{key}: no point {point} with cpu_time_s to take the analogue's soft rate from")


def costs(records: dict, n: int) -> dict:
    """Per group of points: the full mode's measured hours and longest point, the paper's estimated
    hours and longest point, and the points counted."""
    rate_a = analogue_rate_ns(records, n)
    groups = {}

    def add(group, ours_s, paper_s, note):
        g = groups.setdefault(group, {"points": 0, "ours_hours": 0.0, "ours_longest_hours": 0.0,
                                      "paper_hours": 0.0, "paper_longest_hours": 0.0, "paper_from": note})
        g["points"] += 1
        g["ours_hours"] += ours_s / 3600
        g["ours_longest_hours"] = max(g["ours_longest_hours"], ours_s / 3600)
        g["paper_hours"] += paper_s / 3600
        g["paper_longest_hours"] = max(g["paper_longest_hours"], paper_s / 3600)

    hard = sorted(k for k in records if "_lowpe_hd" in k)
    by_point = {}
    for key in hard:
        for r in records[key]["points"]:
            by_point.setdefault((r["system"], r["phi"], r["Pe"]), {})[key] = r
    for (system, phi, pe), runs in sorted(by_point.items()):
        ours = sum(r["wall_time_s"] for r in runs.values())
        first = runs[hard[0]] if hard[0] in runs else next(iter(runs.values()))
        finest = runs[max(runs)]
        strain = first["steps"] * first["dt"] * pe
        steps = paper_steps(strain, finest["P"], phi, pe)
        add(f"{system} Pe <= 1", ours, steps * n * RATE_BROWNIAN_NS * 1e-9,
            f"harmonic k_n = 1e4 P, {RATE_BROWNIAN_NS} ns/particle-step")
    for key, rec in records.items():
        if "_lowpe_hd" in key:
            continue
        for r in rec["points"]:
            ours = r.get("wall_time_s", math.nan)
            if key == "analogue_pair_lowpe":  # the rigid limit: the paper's soft run instead
                strain = r["steps"] * r["dt"] * r["Pe"]
                paper = paper_steps(strain, r["P"], r["phi"], r["Pe"]) * n * rate_a * 1e-9
                add("analogue Pe <= 1", ours, paper, f"generalized entropic k_n = 1e4 P, {rate_a:.1f} ns/particle-step")
            else:  # run at the paper's rule already: the same cost
                add({"brownian_pair_highpe": "brownian Pe > 1", "analogue_pair_highpe": "analogue Pe > 1"}.get(key, key),
                    ours, ours, "as run (the paper's rule)")
    return {"n": n, "rate_brownian_ns": RATE_BROWNIAN_NS, "rate_analogue_ns": rate_a, "groups": groups,
            "total": {k: sum(g[k] for g in groups.values()) for k in ("points", "ours_hours", "paper_hours")},
            "longest": {"ours_hours": max(g["ours_longest_hours"] for g in groups.values()),
                        "paper_hours": max(g["paper_longest_hours"] for g in groups.values())}}


def markdown(res: dict) -> str:
    rows = ["| points | count | full mode: hours | its longest point [h] | paper's settings: hours | its longest point [h] | paper's run |",
            "|---|---|---|---|---|---|---|"]
    for name, g in res["groups"].items():
        rows.append(f"| {name} | {g['points']} | {g['ours_hours']:.2f} | {g['ours_longest_hours']:.2f} | "
                    f"{g['paper_hours']:.1f} | {g['paper_longest_hours']:.1f} | {g['paper_from']} |")
    t, lg = res["total"], res["longest"]
    rows.append(f"| all | {t['points']} | **{t['ours_hours']:.1f}** | {lg['ours_hours']:.2f} | "
                f"**{t['paper_hours']:.0f}** | {lg['paper_hours']:.1f} | |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", default="fig4")
    ap.add_argument("--pieces", type=Path, default=DOCS / "figure_pieces")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    records = load(args.pieces, args.recipe)
    if not records:
        sys.exit(f"{args.pieces}: no {args.recipe}_full_*.json records")
    res = costs(records, args.n)
    res["records"] = {k: f"{v['points_done']}/{v['points_total']}" for k, v in sorted(records.items())}
    print(markdown(res) if args.markdown else json.dumps(res, indent=1))
    if args.json:
        tmp = args.json.with_suffix(".tmp")
        tmp.write_text(json.dumps(res, indent=1) + "\n")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
