"""What each paper figure's full mode has cost so far, measured, from the figure_piece records.

    python docs/examples/figure_costs.py [--pieces docs/figure_pieces] [--json OUT] [--markdown]

A figure's sweeps are its recipe's (full mode, ``rheosim.sweeps.recipe_runner``); a sweep's record
is ``<recipe>_full_<key>.json`` in the pieces folder, written by ``figure_piece.py summary`` for
whichever recipe ran it (the figures share most sweeps: Fig. 4's ``brownian_pair`` serves Figs.
1-6). Per figure: its points done of all, the hours of the done points (the sum of their wall
times, as every record has them, and of their CPU times where all of a sweep's points record
one), the longest point (wall), and the sweeps not yet started. The total counts each sweep once.
A point here is one sweep point: a hard-disk point of the Brownian Pe <= 1 scans counts once per dt.
Estimates for what is not run are not made here: docs/performance.md states them beside this table.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
FIGURES = ("fig1", "fig2", "fig3", "fig4", "fig5", "fig6")


def records(pieces: Path) -> dict[str, dict]:
    """sweep key -> its record (the one with most points done where several recipes wrote one)."""
    out: dict[str, dict] = {}
    for path in sorted(pieces.glob("fig*_full_*.json")):
        rec = json.loads(path.read_text())
        if "sweep" not in rec or "points" not in rec:
            continue  # fig4_full_cost.json and the like
        had = out.get(rec["sweep"])
        if had is None or rec["points_done"] > had["points_done"]:
            out[rec["sweep"]] = rec
    return out


def sweep_cost(key: str, n_points: int, rec: dict | None) -> dict:
    """One sweep's measured numbers: points done/total, wall and CPU hours, longest point [h]."""
    if rec is None:
        return {"sweep": key, "done": 0, "total": n_points, "wall_hours": 0.0, "cpu_hours": None,
                "longest_hours": None, "started": False}
    pts = rec["points"]
    walls = [p["wall_time_s"] for p in pts if "wall_time_s" in p]
    cpu = [p["cpu_time_s"] for p in pts if "cpu_time_s" in p]
    return {"sweep": key, "done": rec["points_done"], "total": rec["points_total"],
            "wall_hours": sum(walls) / 3600.0,
            "cpu_hours": sum(cpu) / 3600.0 if pts and len(cpu) == len(pts) else None,
            "longest_hours": max(walls) / 3600.0 if walls else None, "started": True}


def costs(pieces: Path, figure_sweeps: dict[str, dict[str, int]]) -> dict:
    """Per figure and in all: the sums of :func:`sweep_cost` over its sweeps.
    ``figure_sweeps``: figure -> {sweep key: its number of points}."""
    recs = records(pieces)
    per_sweep = {k: sweep_cost(k, n, recs.get(k)) for sweeps in figure_sweeps.values() for k, n in sweeps.items()}

    def total(keys):
        rows = [per_sweep[k] for k in keys]
        cpu = [r["cpu_hours"] for r in rows if r["started"]]
        longest = [r["longest_hours"] for r in rows if r["longest_hours"] is not None]
        return {"points_done": sum(r["done"] for r in rows), "points": sum(r["total"] for r in rows),
                "wall_hours": sum(r["wall_hours"] for r in rows),
                "cpu_hours": sum(cpu) if cpu and all(c is not None for c in cpu) else None,
                "longest_hours": max(longest) if longest else None,
                "complete": all(r["done"] == r["total"] for r in rows),
                "not_started": sorted(r["sweep"] for r in rows if not r["started"])}

    out = {"figures": {f: {**total(list(s)), "sweeps": sorted(s)} for f, s in figure_sweeps.items()},
           "all": total(list(per_sweep)), "sweeps": per_sweep}
    return out


def recipe_sweeps() -> dict[str, dict[str, int]]:
    from rheosim.scene.sweep import expand
    from rheosim.sweeps import recipe_runner
    return {f: {k: sum(1 for _ in expand(sw)) for k, sw in recipe_runner.get(f).sweeps("full").items()}
            for f in FIGURES}


def markdown(res: dict) -> str:
    def h(x):
        return "—" if x is None else f"{x:.2f}"

    lines = ["| figure | runs done (a hard-disk point: one per dt) | wall hours (runs done) | CPU hours | longest run [h] | sweeps not started |",
             "|---|---|---|---|---|---|"]
    for f, r in list(res["figures"].items()) + [("all (each sweep once)", res["all"])]:
        left = ", ".join(f"`{k}`" for k in r["not_started"]) or "none"
        mark = " (complete)" if r["complete"] else ""
        lines.append(f"| {f} | {r['points_done']} of {r['points']}{mark} | {h(r['wall_hours'])} | "
                     f"{h(r['cpu_hours'])} | {h(r['longest_hours'])} | {left} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pieces", default=str(DOCS / "figure_pieces"))
    ap.add_argument("--json", default=None, help="write the numbers here")
    ap.add_argument("--markdown", action="store_true", help="print the table")
    args = ap.parse_args(argv)
    res = costs(Path(args.pieces), recipe_sweeps())
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    print(markdown(res) if args.markdown else json.dumps(res["all"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
