"""What a full figure's points would cost at the paper's settings, from measured rates, beside what
they cost at the full mode's settings (measured: the figure_piece records themselves).

    python docs/examples/paper_settings_cost.py [--recipe fig4] [--pieces docs/figure_pieces]
                                                 [--json OUT] [--markdown]
    python docs/examples/paper_settings_cost.py --figures [--json OUT] [--markdown]

``--figures``: the same for every paper figure's full-mode sweeps done so far (and all of them,
each sweep once), from whichever recipe's record holds a sweep, each point's N from the recipe.
The points at rest (the Green-Kubo, zero-shear and gaps runs) are priced as a soft run of the
same time at k_n = 1e4 P: Brownian disks at the soft rate measured at rest (the full mode's soft
Green-Kubo runs, docs/figure_pieces/soft_green_kubo, 13.1 and 18.5 ns at phi = 0.5 and 0.6) and
the benchmark's 28.64 ns at phi = 0.8, log-linear in phi; the analogue at its soft rate (below).
An analogue packing at rest with P <= 0 has no k_n by the rule: unpriced. A sweep not started
adds nothing (the table lists them). --figures ignores --recipe.

The paper ran every point with soft contacts at k_n = 1e4 P and Euler-Maruyama at dt = 0.05 zeta/k_n
(zeta = 3 pi eta_f d/(1 - phi), the recipes' drag). The full mode runs the Brownian Pe <= 1 points
as hard disks (three dt, docs/hard_disks.md) and the analogue's as its rigid limit (adaptive
steps, docs/accuracy.md); its Pe > 1 and rigid points are soft, calibrated to that rule.

Every point is priced as one soft run of the same strain (equilibration and production as the
point ran them: steps x dt x Pe; for a hard-disk point, those of its coarsest dt) at exactly
k_n = 1e4 P, P the point's own: steps = strain k_n / (0.05 zeta Pe), each costing N x the measured
rate per particle-step (one thread, N = 1000):

* Brownian, harmonic contacts with noise: 28.64 ns; athermal harmonic contacts (rigid): 21.88 ns
  (benchmarks/results_core_2026-12-24.jsonl, cases N1000-brownian and N1000-none);
* the analogue, generalized entropic contacts without noise: the CPU time per particle-step of
  its own soft run at phi = 0.73, Pe = 100 (its record, analogue_pair_highpe), calibration and
  compilation included: an upper bound by up to about 10 %.

The Brownian point's P is that of its finest dt (hd2, else hd1, else hd0): below the hard-disk
limit by up to the dt bias (5-18 % at dt = 1e-3), so k_n and with it the paper's cost are lower
bounds by that much. The calibration of k_n (a few short runs per point) is not priced.
``rigid_pressure`` (walls under an imposed P) is not a run of the paper: priced as it ran.

The full mode's own cost is each point's measured wall time, its calibration included; the
records' machines were shared, which can inflate wall time up to about 2.7x (docs/figures.md).
Its soft points ran at the k_n their calibration found: continued points within 0.91-1.04 of
1e4 P, fresh ones up to 1.85 times it (kn_over_rule in the output), so they cost up to that
much more than the rule's run.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

DOCS = Path(__file__).resolve().parents[1]
RATE_BROWNIAN_NS = 28.64   # benchmarks/results_core_2026-12-24.jsonl, N1000-brownian, framework loop
RATE_ATHERMAL_NS = 21.88   # the same file, N1000-none (harmonic contacts, no noise)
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


RATE_BROWNIAN_PHI = 0.8  # the benchmark's packing (benchmarks/bench_core.py)


def rest_rate_ns(pieces: Path) -> dict[float, float]:
    """phi -> the CPU time per particle-step [ns] of soft Brownian disks: the runs at rest that the
    full mode ran before its Green-Kubo points became hard disks (docs/figure_pieces/soft_green_kubo:
    harmonic k_n = 1e4 P0, Euler-Maruyama at 0.05 zeta/k_n, N = 1000, the correlator every 5
    steps; 13.1 and 18.5 ns at phi = 0.5 and 0.6), and the benchmark's 28.64 ns at phi = 0.8 (more
    neighbours a disk: the rate rises with phi)."""
    out = {RATE_BROWNIAN_PHI: RATE_BROWNIAN_NS}
    for path in sorted((pieces / "soft_green_kubo").glob("*_full_brownian_gk_*.json")):
        for r in json.loads(path.read_text())["points"]:
            if r.get("cpu_time_s"):
                out[r["phi"]] = r["cpu_time_s"] / (r["steps"] * 1000) * 1e9
    return dict(sorted(out.items()))


def rate_at(rates: dict[float, float], phi: float) -> float:
    """The rate at phi, log-linear in phi between the tabulated ones (the end values beyond them)."""
    xs = sorted(rates)
    return math.exp(float(np.interp(phi, xs, [math.log(rates[x]) for x in xs])))


def _kind(system: str) -> str:
    """The rate's system: brownian, analogue or rigid (sizes label theirs brownian_N800, ...)."""
    return next(k for k in ("brownian", "analogue", "rigid") if system.startswith(k))


def costs(records: dict, n, rest_rates: dict[float, float] | None = None,
          rate_analogue_ns: float | None = None) -> dict:
    """Per group of points: the full mode's measured hours and longest point, the paper's
    estimated hours and longest point, the points counted, and the soft points' k_n over the rule.

    ``n``: the disks of every point, or n(sweep key, point key). A hard-disk point counts once over
    its dt ladder (the sweeps <family>_lowpe_hd<i>), priced by its coarsest dt's strain and its
    finest dt's P. A point at rest (Pe = 0: the Green-Kubo, zero-shear and gaps runs) is priced as
    the soft run of the same time at k_n = 1e4 P, at ``rest_rates`` (phi -> ns per particle-step,
    rest_rate_ns; log-linear in phi, rate_at) for Brownian disks and at the analogue's soft rate for
    the analogue; one with P <= 0 (the
    analogue's relaxed packings) has no k_n by the rule and goes unpriced (group "unpriced").
    ``rate_analogue_ns``: the analogue's soft rate (default: from ``records``, analogue_rate_ns)."""
    n_of = n if callable(n) else (lambda key, point: n)
    rate_a = rate_analogue_ns if rate_analogue_ns is not None else analogue_rate_ns(records, n_of(*ANALOGUE_RATE_POINT))
    rate = {"brownian": RATE_BROWNIAN_NS, "rigid": RATE_ATHERMAL_NS, "analogue": rate_a}
    groups = {}

    def add(group, ours_s, paper_s, note, kn_over_rule=None):
        g = groups.setdefault(group, {"points": 0, "ours_hours": 0.0, "ours_longest_hours": 0.0,
                                      "paper_hours": 0.0, "paper_longest_hours": 0.0, "paper_from": note,
                                      "kn_over_rule": []})
        g["points"] += 1
        g["ours_hours"] += ours_s / 3600
        g["ours_longest_hours"] = max(g["ours_longest_hours"], ours_s / 3600)
        g["paper_hours"] += paper_s / 3600
        g["paper_longest_hours"] = max(g["paper_longest_hours"], paper_s / 3600)
        if kn_over_rule is not None:
            g["kn_over_rule"].append(round(kn_over_rule, 3))

    def paper_seconds(key, r, strain, P):
        return paper_steps(strain, P, r["phi"], r["Pe"]) * n_of(key, r["key"]) * rate[_kind(r["system"])] * 1e-9

    def at_rest(key, r):
        kind = _kind(r["system"])
        if not (math.isfinite(r["P"]) and r["P"] > 0):
            add("unpriced", r.get("wall_time_s", math.nan), 0.0, "P <= 0 at rest: no k_n = 1e4 P")
            return
        if kind == "brownian" and rest_rates:
            ns = rate_at(rest_rates, r["phi"])
            note = "harmonic k_n = 1e4 P0, the soft rates at rest (soft_green_kubo) and the benchmark's, log-linear in phi"
        else:
            ns = rate[kind]
            note = f"k_n = 1e4 P0, {ns:.4g} ns/particle-step"
        steps = r["steps"] * r["dt"] / (DT_FRACTION * zeta(r["phi"]) / (KN_OVER_P * r["P"]))
        group = "Green-Kubo (Pe = 0)" if key.startswith("brownian_gk_") else f"{key} {kind}"
        add(group, r.get("wall_time_s", math.nan), steps * n_of(key, r["key"]) * ns * 1e-9, note)

    hard = sorted(k for k in records if "_lowpe_hd" in k)
    by_point = {}
    for key in hard:
        family = key.split("_lowpe_hd")[0]
        for r in records[key]["points"]:
            by_point.setdefault((family, r["system"], r["phi"], r["Pe"]), {})[key] = (r, key)
    for (family, system, phi, pe), runs in sorted(by_point.items()):
        ours = sum(r["wall_time_s"] for r, _ in runs.values())
        first, first_key = runs[min(runs)]
        finest, _ = runs[max(runs)]
        group = f"{system} Pe <= 1" if family == "brownian_pair" else f"{family} Pe <= 1"
        add(group, ours, paper_seconds(first_key, first, first["steps"] * first["dt"] * pe, finest["P"]),
            f"harmonic k_n = 1e4 P, {rate[_kind(system)]} ns/particle-step")
    for key, rec in records.items():
        if "_lowpe_hd" in key:
            continue
        for r in rec["points"]:
            if r["Pe"] == 0:
                at_rest(key, r)
                continue
            ours = r.get("wall_time_s", math.nan)
            strain = r["steps"] * r["dt"] * r["Pe"]
            if key == "rigid_pressure":  # not a run of the paper
                add(key, ours, ours, "as run (walls under P: no paper counterpart)")
                continue
            kind = _kind(r["system"])
            group = {"analogue_pair_lowpe": "analogue Pe <= 1", "brownian_pair_highpe": "brownian Pe > 1",
                     "analogue_pair_highpe": "analogue Pe > 1"}.get(key, key)
            potential = "generalized entropic" if kind == "analogue" else "harmonic"
            soft = r.get("kn") is not None and math.isfinite(r["kn"])
            add(group, ours, paper_seconds(key, r, strain, r["P"]),
                f"{potential} k_n = 1e4 P, {rate[kind]:.4g} ns/particle-step",
                r["kn"] / (KN_OVER_P * r["P"]) if soft else None)
    priced = {k: g for k, g in groups.items() if k != "unpriced"}
    return {"n": n if not callable(n) else "per point", "rate_brownian_ns": RATE_BROWNIAN_NS,
            "rate_athermal_ns": RATE_ATHERMAL_NS, "rate_analogue_ns": rate_a, "groups": groups,
            "total": {k: sum(g[k] for g in groups.values()) for k in ("points", "ours_hours", "paper_hours")},
            "longest": {"ours_hours": max((g["ours_longest_hours"] for g in groups.values()), default=0.0),
                        "paper_hours": max((g["paper_longest_hours"] for g in priced.values()), default=0.0)},
            "unpriced": groups.get("unpriced", {}).get("points", 0)}


def figures(pieces: Path) -> dict:
    """Per paper figure (and all, each sweep once): costs() over the records of its full-mode
    sweeps done so far, whichever recipe's record holds the most points (figure_costs.records),
    each point's N from the recipe (Fig. 6's sizes run 800 and 1800)."""
    import importlib.util

    from rheosim.scene.sweep import expand
    from rheosim.sweeps import recipe_runner

    spec = importlib.util.spec_from_file_location("figure_costs", Path(__file__).with_name("figure_costs.py"))
    fc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fc)
    recs = fc.records(pieces)
    sweeps = {f: recipe_runner.get(f).sweeps("full") for f in fc.FIGURES}
    n_by = {(k, p.key): p.scene["system"]["n"] for sw in sweeps.values() for k, s in sw.items() for p in expand(s)}

    def n_of(key, point):
        if (key, point) not in n_by:
            sys.exit(f"{key}: the record's point {point} is not a point of the recipe's full mode "
                     "(the recipe changed since: rerun figure_piece.py summary for this sweep)")
        return n_by[(key, point)]
    rest = rest_rate_ns(pieces)
    rate_a = analogue_rate_ns(recs, n_of(*ANALOGUE_RATE_POINT))
    out = {f: costs({k: recs[k] for k in sw if k in recs}, n_of, rest, rate_a) for f, sw in sweeps.items()}
    every = sorted({k for sw in sweeps.values() for k in sw})  # sorted: the same JSON every run
    out["all"] = costs({k: recs[k] for k in every if k in recs}, n_of, rest, rate_a)
    for f, keys in list(sweeps.items()) + [("all", every)]:
        out[f]["not_started"] = sorted(k for k in keys if k not in recs)
    return out


def figures_markdown(res: dict) -> str:
    rows = ["| figure | points done (a hard-disk point once over its dt) | full mode: hours | its longest point [h] | paper's settings: hours | its longest point [h] | unpriced (P ≤ 0 at rest) | sweeps not started |",
            "|---|---|---|---|---|---|---|---|"]
    for f, r in res.items():
        t, lg = r["total"], r["longest"]
        left = ", ".join(f"`{k}`" for k in r.get("not_started", [])) or "none"
        rows.append(f"| {f} | {t['points']} | {t['ours_hours']:.1f} | {lg['ours_hours']:.2f} | "
                    f"{t['paper_hours']:.0f} | {lg['paper_hours']:.1f} | {r['unpriced']} | {left} |")
    return "\n".join(rows)


def markdown(res: dict) -> str:
    rows = ["| points | count | full mode: hours | its longest point [h] | paper's settings: hours | its longest point [h] | paper's run | full mode's k_n / (10⁴ P) |",
            "|---|---|---|---|---|---|---|---|"]
    for name, g in res["groups"].items():
        kn = g["kn_over_rule"]
        spread = f"{min(kn):.2f}–{max(kn):.2f}" if kn else "no k_n"
        rows.append(f"| {name} | {g['points']} | {g['ours_hours']:.2f} | {g['ours_longest_hours']:.2f} | "
                    f"{g['paper_hours']:.1f} | {g['paper_longest_hours']:.1f} | {g['paper_from']} | {spread} |")
    t, lg = res["total"], res["longest"]
    rows.append(f"| all | {t['points']} | **{t['ours_hours']:.1f}** | {lg['ours_hours']:.2f} | "
                f"**{t['paper_hours']:.0f}** | {lg['paper_hours']:.1f} | | |")
    return "\n".join(rows)


def _emit(res: dict, text: str, json_out: Path | None) -> int:
    """Print ``text`` (the table or the JSON), and write the JSON to ``json_out`` whole, then renamed."""
    from rheosim.results.outputs import replace_atomically
    print(text)
    if json_out:
        body = json.dumps(res, indent=1) + "\n"
        replace_atomically(lambda tmp: tmp.write_text(body), json_out)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", default="fig4")
    ap.add_argument("--pieces", type=Path, default=DOCS / "figure_pieces")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--figures", action="store_true",
                    help="every figure's sweeps done so far, from all recipes' records (not only --recipe's)")
    args = ap.parse_args(argv)
    if args.figures:
        res = figures(args.pieces)
        return _emit(res, figures_markdown(res) if args.markdown else json.dumps(res, indent=1), args.json)
    records = load(args.pieces, args.recipe)
    if not records:
        sys.exit(f"{args.pieces}: no {args.recipe}_full_*.json records")
    from rheosim.recipes import shared  # N of the recipe's full mode (the records' points)
    res = costs(records, shared.PARAMS["full"].n)
    res["records"] = {k: f"{v['points_done']}/{v['points_total']}" for k, v in sorted(records.items())}
    return _emit(res, markdown(res) if args.markdown else json.dumps(res, indent=1), args.json)


if __name__ == "__main__":
    raise SystemExit(main())
