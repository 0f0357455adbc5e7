"""Run some of a figure recipe's sweeps at its full scale, and commit what they measured.

    python docs/examples/figure_piece.py run --recipe fig4 --sweep rigid [--mode full]
                                             [--store runs/fig4_full.zarr] [--workers 1]
    python docs/examples/figure_piece.py summary --recipe fig4 --sweep rigid [--mode full]
                                             [--store runs/fig4_full.zarr] [--out docs/figure_pieces]
    python docs/examples/figure_piece.py pack    --recipe fig4 --sweep rigid [--carry docs/figure_pieces/carry]
    python docs/examples/figure_piece.py restore --recipe fig4 --sweep rigid [--carry docs/figure_pieces/carry]

A full figure costs tens of core-hours; a working period has a few. ``run`` runs the named
sweeps of the recipe (``recipe.sweeps(mode)[key]``) into the recipe's own store layout
(``<store>/sweeps/<key>``), so that ``rheosim recipe <fig> --out <store>`` later resumes them and
runs only what is missing. Each point is written atomically when it ends: a run stopped by a
time limit (``timeout 2h python ...``) loses only the points in flight.

``summary`` writes, per sweep, ``<out>/<recipe>_<mode>_<key>.json``: per done point the
coordinates, tau, P, mu, J, eta with their statistical errors and stiffness systematic
estimates, k_n, dt, steps and wall time; and the sweep's cost in core-hours and its longest
point; ``--png`` draws mu against J. On a fresh machine these records are what survives.

``pack`` writes ``<carry>/<recipe>_<mode>_<key>.carry.zip`` (``rheosim carry pack``: the done
points without their time series, their final states, and the checkpoints of points still
running), tens of KiB per point; ``restore`` unpacks it into ``<store>/sweeps/<key>`` on a fresh
machine, so that ``run`` goes on from there: a continued point from its carried predecessor, a
point killed mid-run from its carried checkpoint (``run.checkpoint_every``), bit for bit.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

QUANTITIES = ("tau", "P", "mu", "J", "eta")


def _sweeps(recipe: str, mode: str, keys: list[str]) -> dict:
    from rheosim.sweeps import recipe_runner
    sweeps = recipe_runner.get(recipe).sweeps(mode)
    unknown = [k for k in keys if k not in sweeps]
    if unknown:
        sys.exit(f"recipe {recipe} ({mode}) has no sweep {unknown}; it has {sorted(sweeps)}")
    return {k: sweeps[k] for k in keys}


def run(args) -> None:
    from rheosim.sweeps.runner import run_sweep
    for key, spec in _sweeps(args.recipe, args.mode, args.sweep).items():
        path = Path(args.store) / "sweeps" / key
        report = run_sweep(spec, path, workers=args.workers, progress=False)
        print(f"{key}: {report.ran} run now, {report.done_before} done before, "
              f"{len(report.failed)} failed", flush=True)


def _carry_file(args, key: str) -> Path:
    return Path(args.carry) / f"{args.recipe}_{args.mode}_{key}.carry.zip"


def pack(args) -> None:
    from rheosim.results.store import SweepStore
    from rheosim.results.store_carry import pack as pack_store, read_meta
    Path(args.carry).mkdir(parents=True, exist_ok=True)
    for key in _sweeps(args.recipe, args.mode, args.sweep):
        out = _carry_file(args, key)
        if out.exists():  # renewed only by a store that holds all it carries (restored, then run on)
            store = SweepStore.open(Path(args.store) / "sweeps" / key)
            done = {st.key for st in store.statuses() if st.state == "done"}
            lost = sorted(set(read_meta(out)["points"]) - done)
            if lost:
                sys.exit(f"{out}: carries {len(lost)} done points the store lacks ({lost[0]}, ...): "
                         f"run `restore` before `run`, then pack")
        rep = pack_store(Path(args.store) / "sweeps" / key, out, overwrite=True)  # the carry is ours to renew
        print(f"{key}: {len(rep.done)} done, {len(rep.resume)} checkpoints -> {out} "
              f"({out.stat().st_size / 1024:.0f} KiB)", flush=True)


def restore(args) -> None:
    from rheosim.results.store_carry import read_meta, unpack
    for key, spec in _sweeps(args.recipe, args.mode, args.sweep).items():
        carry = _carry_file(args, key)
        if not carry.exists():
            print(f"{key}: no carry file {carry}; nothing to restore", flush=True)
            continue
        theirs = read_meta(carry)["sweep_digest"]
        if theirs != spec.digest():
            sys.exit(f"{carry}: carries sweep digest {theirs}, but the recipe's {key} is now {spec.digest()}: "
                     "the recipe changed since it was packed; its points would not be this sweep's")
        rep = unpack(carry, Path(args.store) / "sweeps" / key)
        print(f"{key}: {len(rep.done)} done and {len(rep.resume)} checkpoints restored, {len(rep.kept)} kept",
              flush=True)


def _scalar(ds, name: str) -> float | None:
    if name not in ds:
        return None
    v = float(np.asarray(ds[name].values).ravel()[0])
    return None if math.isnan(v) else v


def summary(args) -> None:
    from rheosim.results.store import SweepStore
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for key in _sweeps(args.recipe, args.mode, args.sweep):
        store = SweepStore.open(Path(args.store) / "sweeps" / key)
        rows = []
        for point, status in zip(store.points, store.statuses()):
            if status.state != "done":
                continue
            ds = store.run_dataset(point.key)
            attrs = store._run_attrs(point.key) or {}
            row = {"key": point.key, **{k: v for k, v in point.coords.items()}}
            for q in QUANTITIES:
                for suffix in ("", "_err", "_sys"):
                    v = _scalar(ds, q + suffix)
                    if v is not None:
                        row[q + suffix] = v
            for extra in ("kn", "steps", "dt", "wall_time_s", "phi_actual", "precision_reached",
                          "precision_rel_error", "start"):
                if extra in attrs:
                    row[extra] = attrs[extra]
            rows.append(row)
        walls = [r["wall_time_s"] for r in rows if "wall_time_s" in r]
        record = {"recipe": args.recipe, "mode": args.mode, "sweep": key,
                  "points_done": len(rows), "points_total": len(store.points),
                  "core_hours": round(sum(walls) / 3600.0, 3) if walls else None,
                  "longest_point_hours": round(max(walls) / 3600.0, 3) if walls else None,
                  "points": rows}
        stem = out / f"{args.recipe}_{args.mode}_{key}"
        stem.with_suffix(".json").write_text(json.dumps(record, indent=1, default=str) + "\n")
        print(f"{key}: {len(rows)}/{len(store.points)} points, {record['core_hours']} core-hours, longest "
              f"{record['longest_point_hours']} h -> {stem}.json")
        if args.png and all("mu" in r and "J" in r for r in rows) and rows:
            _plot_mu_j(rows, f"{args.recipe} {args.mode}: {key} (N = {store.sweep.base['system']['n']})", args.png)


def _plot_mu_j(rows: list[dict], title: str, png: str) -> None:
    """mu against J (log J) with error bars, each point labelled by its phi."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.errorbar([r["J"] for r in rows], [r["mu"] for r in rows], xerr=[r.get("J_err", 0) for r in rows],
                yerr=[r.get("mu_err", 0) for r in rows], fmt="o", color="tab:green", ms=4, capsize=2)
    for r in rows:
        if "phi" in r:
            ax.annotate(f"{r['phi']:g}", (r["J"], r["mu"]), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("J = eta_f gamma_dot / P")
    ax.set_ylabel("mu = tau / P")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("run", "summary", "pack", "restore"):
        p = sub.add_parser(name)
        p.add_argument("--recipe", required=True)
        p.add_argument("--sweep", action="append", required=True, help="a sweep key (repeatable)")
        p.add_argument("--mode", default="full")
        p.add_argument("--store", default=None, help="default runs/<recipe>_<mode>.zarr")
        if name == "run":
            p.add_argument("--workers", type=int, default=1)
        elif name in ("pack", "restore"):
            p.add_argument("--carry", default="docs/figure_pieces/carry", help="folder of the carry files")
        else:
            p.add_argument("--out", default="docs/figure_pieces")
            p.add_argument("--png", default=None, help="mu against J of the sweep's points (when they have both)")
    args = ap.parse_args(argv)
    if args.store is None:
        args.store = f"runs/{args.recipe}_{args.mode}.zarr"
    {"run": run, "summary": summary, "pack": pack, "restore": restore}[args.command](args)


if __name__ == "__main__":
    main()
