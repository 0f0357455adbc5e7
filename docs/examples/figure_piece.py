"""Run some of a figure recipe's sweeps at its full scale, and commit what they measured.

    python docs/examples/figure_piece.py run --recipe fig4 --sweep rigid [--mode full]
                                             [--store runs/fig4_full.zarr] [--workers 1]
    python docs/examples/figure_piece.py summary --recipe fig4 --sweep rigid [--mode full]
                                             [--store runs/fig4_full.zarr] [--out docs/figure_pieces]
    python docs/examples/figure_piece.py pack    --recipe fig4 --sweep rigid [--carry docs/figure_pieces/carry]
    python docs/examples/figure_piece.py restore --recipe fig4 --sweep rigid [--carry docs/figure_pieces/carry]
                                             [--from-record]
    python docs/examples/figure_piece.py verify  --recipe fig4 --sweep rigid [--point KEY]
    python docs/examples/figure_piece.py figure  --recipe fig4 [--txt T] [--png P]

A full figure costs tens of core-hours; a working period has a few. ``run`` runs the named
sweeps of the recipe (``recipe.sweeps(mode)[key]``) into the recipe's own store layout
(``<store>/sweeps/<key>``), so that ``rheosim recipe <fig> --out <store>`` later resumes them and
runs only what is missing. Each point is written atomically when it ends: a run stopped by a
time limit (``timeout 2h python ...``) loses only the points in flight.

``summary`` writes, per sweep, ``<out>/<recipe>_<mode>_<key>.json``: per done point the
coordinates, tau, P, mu, J, eta with their statistical errors and stiffness systematic
estimates, k_n, dt, steps, wall and CPU time; and the sweep's cost in core-hours (wall time per
point, so it grows when other work shares the cores) and its longest point, and the CPU hours of
the points that record CPU time; ``--png`` draws mu against J. On a fresh machine these records are what survives.

``pack`` writes ``<carry>/<recipe>_<mode>_<key>.carry.zip`` (``rheosim carry pack``: the done
points without their time series, their final states, and the checkpoints of points still
running), tens of KiB per point; ``restore`` unpacks it into ``<store>/sweeps/<key>`` on a fresh
machine, so that ``run`` goes on from there: a continued point from its carried predecessor, a
point killed mid-run from its carried checkpoint (``run.checkpoint_every``), bit for bit.
``restore --from-record`` takes, where a sweep has no carry file, its summary record's points
(summary only: no series, no final state), and where the carry is older than the record, the
record's points that the carry lacks; ``verify`` reruns one of them afresh and compares its
numbers with the record bit for bit, which shows the record is what today's code computes.
``figure`` runs the recipe's analysis (fits, table, PNG) on the points done so far.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

# the summaries a record keeps per point (with _err and _sys where a point has them): the sheared
# ones, and a Green-Kubo point's (a replica's correlator is not kept: its carry file has it)
QUANTITIES = ("tau", "P", "mu", "J", "eta", "eta_gk", "G_inf", "t_gk")
EXTRAS = ("kn", "steps", "dt", "wall_time_s", "cpu_time_s", "phi_actual", "precision_reached", "precision_rel_error",
          "start")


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
    from rheosim.results.store import StoreError, SweepStore
    from rheosim.results.store_carry import pack as pack_store, read_meta
    Path(args.carry).mkdir(parents=True, exist_ok=True)
    for key in _sweeps(args.recipe, args.mode, args.sweep):
        out = _carry_file(args, key)
        try:
            store = SweepStore.open(Path(args.store) / "sweeps" / key)
        except StoreError as err:
            sys.exit(f"{key}: {err}")
        if out.exists():  # renewed only by a store that holds all it carries (restored, then run on)
            meta = read_meta(out)
            statuses = {st.key: st.state for st in store.statuses()}
            lost = sorted(k for k in meta["points"] if statuses.get(k) not in ("done", "failed"))
            lost += sorted(k for k in meta.get("resume", []) if statuses.get(k) != "done"
                           and not store.resume_path(k, create=False).exists())
            if lost:
                sys.exit(f"{out}: carries {len(lost)} points or checkpoints the store lacks ({lost[0]}, ...): "
                         f"run `restore` before `run`, then pack")
        rep = pack_store(Path(args.store) / "sweeps" / key, out, overwrite=True)  # the carry is ours to renew
        print(f"{key}: {len(rep.done)} done, {len(rep.resume)} checkpoints -> {out} "
              f"({out.stat().st_size / 1024:.0f} KiB)", flush=True)


def _record_file(args, key: str) -> Path:
    return Path(args.records) / f"{args.recipe}_{args.mode}_{key}.json"


def _restore_record(args, key: str, spec) -> None:
    """Commit the points of a summary record (made before carry files) as summary-only points:
    tau, P, mu, J, eta (and eta_gk, G_inf, t_gk) with _err and _sys, and the bookkeeping the record
    kept; no series, no correlator (a Green-Kubo replica restored so is not pooled), no final
    state (a point continued from one of them starts afresh, and says so), the other summary
    variables NaN. `verify` reruns one of them to show the record is this code's result."""
    import xarray as xr
    from rheosim.results.store import SweepStore
    record = _record_file(args, key)
    rows = json.loads(record.read_text())["points"]
    store = SweepStore.create_or_open(Path(args.store) / "sweeps" / key, spec)
    names = [q + sfx for q in QUANTITIES for sfx in ("", "_err", "_sys")]
    added = 0
    for row in rows:
        if row["key"] not in store.by_key:
            sys.exit(f"{record}: point {row['key']} is not a point of the recipe's {key} now")
        if store.point_status(row["key"]).state == "done":
            continue
        ds = xr.Dataset({n: xr.DataArray(float(row[n])) for n in names if n in row})
        attrs = {k: row[k] for k in EXTRAS if k in row}
        attrs["carried_from"] = (f"summary record {record.name}: {', '.join(QUANTITIES)} and their errors only "
                                 "(no series, no correlator, no final state)")
        store.commit(store.by_key[row["key"]], ds, attrs)
        added += 1
    print(f"{key}: {added} points restored from the summary record {record} (summary only)", flush=True)


def restore(args) -> None:
    from rheosim.results.store_carry import read_meta, unpack
    for key, spec in _sweeps(args.recipe, args.mode, args.sweep).items():
        carry = _carry_file(args, key)
        if not carry.exists() and args.from_record and _record_file(args, key).exists():
            _restore_record(args, key, spec)
            continue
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
        if args.from_record and _record_file(args, key).exists():
            _restore_record(args, key, spec)   # points the record has and the (older) carry lacks


def verify(args) -> None:
    """Rerun one point of a summary record afresh (default: the record's cheapest point that started
    fresh) and compare its tau, P, mu, J, eta and errors with the record, bit for bit."""
    import tempfile
    from rheosim.results.store import SweepStore
    from rheosim.sweeps.point import run_point
    for key, spec in _sweeps(args.recipe, args.mode, args.sweep).items():
        rows = {r["key"]: r for r in json.loads(_record_file(args, key).read_text())["points"]}
        fresh = [r for r in rows.values() if r.get("start", "fresh") == "fresh"]
        if args.point is not None and args.point not in {r["key"] for r in fresh}:
            sys.exit(f"{key}: {args.point!r} is not a point of the record that started fresh (a continued point "
                     f"needs its predecessor's final state); those are {sorted(r['key'] for r in fresh)}")
        if not fresh:
            sys.exit(f"{key}: the record has no point that started fresh, so none can be rerun alone")
        pick = args.point or min(fresh, key=lambda r: r.get("wall_time_s", math.inf))["key"]
        with tempfile.TemporaryDirectory(dir=args.tmp) as tmp:
            store = SweepStore.create_or_open(Path(tmp) / "verify.zarr", spec)
            res = run_point(str(store.path), store.by_key[pick])
            if res["state"] != "done":
                sys.exit(f"{key}: {pick} did not finish: {res['message']}")
            ds = store.run_dataset(pick)
            names = [q + sfx for q in QUANTITIES for sfx in ("", "_err", "_sys") if q + sfx in rows[pick]]
            differ = [n for n in names if _scalar(ds, n) != rows[pick][n]]
        verdict = "the same bits" if not differ else f"DIFFERENT in {differ}"
        print(f"{key}: {pick} rerun in {res['wall_time_s']:.0f} s: {len(names)} numbers against the record: {verdict}",
              flush=True)
        if differ:
            sys.exit(1)


def figure(args) -> None:
    """The recipe's analysis (fits, table, PNG) on what the store holds now: sweeps not yet run are
    empty (their points NaN, as failed points are). The table's header counts the points per sweep."""
    from rheosim.results.store import StoreError, SweepStore
    from rheosim.sweeps import recipe_runner
    recipe = recipe_runner.get(args.recipe)
    paths, counts = {}, []
    for key, spec in recipe.sweeps(args.mode).items():
        path = Path(args.store) / "sweeps" / key
        try:
            store = SweepStore.create_or_open(path, spec)  # an empty template where the sweep has not run
        except StoreError as err:
            sys.exit(f"{key}: {err}")
        done = sum(st.state == "done" for st in store.statuses())
        counts.append(f"{key} {done}/{len(store.points)}")
        paths[key] = path
    data = recipe.module.analyse(recipe_runner.RecipeInputs(paths), args.mode)
    data.attrs["recipe_mode"] = args.mode
    head = (f"{args.recipe} ({args.mode} mode) from the points done so far: " + ", ".join(counts) + "\n")
    text = head + recipe.module.table(data).rstrip() + "\n"
    if args.txt:
        Path(args.txt).write_text(text)
    print(text, flush=True)
    if args.png:
        recipe.module.plot(data, args.png)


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
            for extra in EXTRAS:
                if extra in attrs:
                    row[extra] = attrs[extra]
            if attrs.get("wall_time_before_resume_s", 0.0) > 0 and attrs.get("cpu_time_before_resume_s") == 0.0:
                row.pop("cpu_time_s", None)  # resumed from a checkpoint that did not keep its CPU time: unknown
            rows.append(row)
        stem = out / f"{args.recipe}_{args.mode}_{key}"
        if stem.with_suffix(".json").exists():  # never a record with fewer points than it had
            had = {r["key"] for r in json.loads(stem.with_suffix(".json").read_text())["points"]}
            lost = sorted(had - {r["key"] for r in rows})
            if lost:
                sys.exit(f"{stem}.json: holds {len(lost)} points the store lacks ({lost[0]}, ...): "
                         "`restore --from-record` first, or write to another --out")
        walls = [r["wall_time_s"] for r in rows if "wall_time_s" in r]
        record = {"recipe": args.recipe, "mode": args.mode, "sweep": key,
                  "points_done": len(rows), "points_total": len(store.points),
                  "core_hours": round(sum(walls) / 3600.0, 3) if walls else None,
                  "longest_point_hours": round(max(walls) / 3600.0, 3) if walls else None,
                  # CPU time (load-independent core-hours) of the points that record it (since 2026-12-24)
                  "cpu_hours": round(sum(r["cpu_time_s"] for r in rows if "cpu_time_s" in r) / 3600.0, 3),
                  "cpu_points": sum("cpu_time_s" in r for r in rows),
                  "points": rows}
        tmp = stem.with_suffix(".json.tmp")  # written whole, then renamed: a kill leaves the old record
        tmp.write_text(json.dumps(record, indent=1, default=str) + "\n")
        tmp.replace(stem.with_suffix(".json"))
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
    for name in ("run", "summary", "pack", "restore", "verify", "figure"):
        p = sub.add_parser(name)
        p.add_argument("--recipe", required=True)
        if name == "figure":
            p.add_argument("--txt", default=None, help="write the table here")
            p.add_argument("--png", default=None, help="draw the figure here")
        else:
            p.add_argument("--sweep", action="append", required=True, help="a sweep key (repeatable)")
        p.add_argument("--mode", default="full")
        p.add_argument("--store", default=None, help="default runs/<recipe>_<mode>.zarr")
        if name == "run":
            p.add_argument("--workers", type=int, default=1)
        elif name in ("pack", "restore"):
            p.add_argument("--carry", default="docs/figure_pieces/carry", help="folder of the carry files")
            if name == "restore":
                p.add_argument("--from-record", action="store_true",
                               help="where no carry file exists, restore the summary record's points (summary only); "
                                    "after a carry older than the record, the record's points it lacks")
                p.add_argument("--records", default="docs/figure_pieces")
        elif name == "verify":
            p.add_argument("--records", default="docs/figure_pieces")
            p.add_argument("--point", default=None, help="a point key (default: the cheapest fresh start)")
            p.add_argument("--tmp", default=None, help="folder for the temporary store")
        elif name != "figure":
            p.add_argument("--out", default="docs/figure_pieces")
            p.add_argument("--png", default=None, help="mu against J of the sweep's points (when they have both)")
    args = ap.parse_args(argv)
    if args.store is None:
        args.store = f"runs/{args.recipe}_{args.mode}.zarr"
    {"run": run, "summary": summary, "pack": pack, "restore": restore, "verify": verify,
     "figure": figure}[args.command](args)


if __name__ == "__main__":
    main()
