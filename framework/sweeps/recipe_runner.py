"""Figure recipes: find them, run their sweeps into one store, fit, plot and tabulate.

A recipe is a module of the package ``rheosim.recipes`` (the folder ``recipes/``) named after
the paper's figure (``fig1`` ... ``fig6``). It defines

* ``TITLE``: one line, what the figure shows;
* ``MODES``: ``{"full": ..., "quick": ..., "smoke": ...}``, the parameters of each mode;
* ``sweeps(mode) -> dict[key, SweepSpec]``: the sweeps the figure needs;
* ``analyse(inputs, mode, **options) -> xarray.Dataset``: the data the figure plots, fitted
  numbers included (``inputs`` is a :class:`RecipeInputs`);
* ``table(data) -> str``: the fitted numbers with their uncertainties, as text;
* ``plot(data, png)``: the figure.

:func:`run_recipe` runs every sweep into one store (resumable: a second call runs only the
points that are missing, which is :func:`rheosim.sweeps.runner.run_sweep`'s behaviour), then
analyses, writes and plots. Layout of the store ``figN.zarr``::

    figN.zarr/             root group; attrs: recipe mode, one record per recipe run into it
      sweeps/<key>/        one sweep store per sweep (``rheosim status figN.zarr/sweeps/<key>``)
      figures/<name>/      the Dataset the figure plots (``xr.open_zarr(store, group="figures/figN")``)
    figN.png, figN.txt     next to the store (``<store stem>_<name>`` when the stem is not the name)

Several recipes may share one store (same mode): a sweep is stored under its key, so two
figures that need the same sweep (fig 2, 4 and 5 share the Brownian and analogue Pe scans)
run it once. A store made in another mode is refused.
"""
from __future__ import annotations

import importlib
import json
import pkgutil
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import xarray as xr
import zarr

from rheosim.results.io import with_object_strings, write_dataset
from rheosim.results.store import SweepStore, check_store_sweep
from rheosim.scene.sweep import SweepSpec
from rheosim.sweeps.runner import SweepReport, run_sweep

MODES = ("full", "quick", "smoke")
PACKAGE = "rheosim.recipes"


class RecipeError(RuntimeError):
    """A recipe cannot run as asked (unknown name or mode, a store of another mode, missing data)."""


@dataclass(frozen=True)
class Recipe:
    """One figure recipe (a module of ``rheosim.recipes``)."""

    name: str
    module: ModuleType

    @property
    def title(self) -> str:
        return self.module.TITLE

    def sweeps(self, mode: str) -> dict[str, SweepSpec]:
        _check_mode(mode)
        return dict(self.module.sweeps(mode))

    def n_points(self, mode: str) -> int:
        total = 0
        for sw in self.sweeps(mode).values():
            n = 1
            for values in sw.axes().values():
                n *= len(values)
            total += n
        return total


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise RecipeError(f"unknown mode {mode!r}: choose one of {', '.join(MODES)}")


def available() -> dict[str, Recipe]:
    """Every recipe of ``rheosim.recipes``, by name (fig1, fig2, ...), in order."""
    pkg = importlib.import_module(PACKAGE)
    out = {}
    for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda m: (len(m.name), m.name)):
        if not info.name.startswith("fig"):
            continue
        mod = importlib.import_module(f"{PACKAGE}.{info.name}")
        if all(hasattr(mod, a) for a in ("TITLE", "MODES", "sweeps", "analyse", "table", "plot")):
            out[info.name] = Recipe(info.name, mod)
    return out


def get(name: str) -> Recipe:
    recipes = available()
    if name not in recipes:
        raise RecipeError(f"no recipe {name!r}; available: {', '.join(recipes)}")
    return recipes[name]


class RecipeInputs:
    """What a recipe's ``analyse`` reads: the sweeps' summary grids and their points' full runs."""

    def __init__(self, stores: dict[str, Path]):
        self._paths = stores
        self._cache: dict[str, xr.Dataset] = {}

    def keys(self):
        return list(self._paths)

    def store(self, key: str) -> SweepStore:
        return SweepStore.open(self._paths[key])

    def grid(self, key: str) -> xr.Dataset:
        """The summary grid of sweep ``key`` (in memory; failed or missing points are NaN)."""
        if key not in self._cache:
            ds = xr.open_zarr(self._paths[key], consolidated=False, chunks=None).load()
            status = ds.status
            ds = ds.where(status == 1)
            ds["status"] = status
            self._cache[key] = ds
        return self._cache[key]

    def run(self, key: str, coords: dict) -> xr.Dataset | None:
        """The full Dataset of one done point of sweep ``key`` (None if it is not done)."""
        st = self.store(key)
        for p in st.points:
            if all(_same(p.coords.get(k), v) for k, v in coords.items()):
                if st.point_status(p.key).state == "done":
                    return st.run_dataset(p.key)
                return None
        raise KeyError(f"sweep {key}: no point with {coords}")


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        try:
            return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(a)))
        except (TypeError, ValueError):
            return False
    return a == b


@dataclass
class RecipeReport:
    """What :func:`run_recipe` did and wrote."""

    name: str
    mode: str
    store: Path
    png: Path | None = None
    txt: Path | None = None
    data_group: str = ""
    table: str = ""
    sweeps: dict[str, SweepReport] = field(default_factory=dict)
    wall_time_s: float = 0.0
    analysis_time_s: float = 0.0

    @property
    def ran(self) -> int:
        return sum(r.ran for r in self.sweeps.values())

    @property
    def done_before(self) -> int:
        return sum(r.done_before for r in self.sweeps.values())

    @property
    def total(self) -> int:
        return sum(r.total for r in self.sweeps.values())

    @property
    def failed(self) -> list[tuple[str, str]]:
        """Points that failed now, or earlier and were not retried (their sweep's NaN)."""
        return [(f"{k}/{key}", msg) for k, r in self.sweeps.items() for key, msg in r.failed + r.failed_before]


def output_paths(name: str, out: Path) -> tuple[Path, Path]:
    """(png, txt) next to the store: ``fig4.png`` for ``fig4.zarr``, else ``<stem>_fig4.png``."""
    stem = out.name[:-5] if out.name.endswith(".zarr") else out.name
    base = stem if stem == name else f"{stem}_{name}"
    return out.parent / f"{base}.png", out.parent / f"{base}.txt"


def _root(out: Path, mode: str) -> zarr.Group:
    """Open (or create) the recipe store's root group; refuse a store of another mode."""
    if out.exists() and not (out / "zarr.json").exists():
        raise RecipeError(f"{out}: exists and is not a zarr store; choose another --out")
    root = zarr.open_group(out, mode="a")
    have = root.attrs.get("recipe_mode")
    if have is None:
        if "sweep" in root.attrs:
            raise RecipeError(f"{out}: is a sweep store (made by `rheosim sweep`), not a recipe store")
        root.attrs.update({"recipe_mode": mode, "Conventions": "CF-1.10",
                           "note": "rheosim figure recipes: sweeps/<key> sweep stores, figures/<name> plotted data"})
    elif have != mode:
        raise RecipeError(f"{out}: holds {have!r}-mode results, this is a {mode!r} run; write to another --out")
    root.require_group("sweeps")
    root.require_group("figures")
    return root


def run_recipe(name: str, out: str | Path | None = None, mode: str = "full", *, workers: int | None = None,
               scheduler=None, progress: bool = False, plot: bool = True, retry_failed: bool = False,
               **options) -> RecipeReport:
    """Run recipe ``name`` in ``mode`` into the store ``out`` (default ``<name>.zarr``).

    Each sweep runs with :func:`run_sweep` (``workers`` local processes, or a dask ``scheduler``),
    resuming what the store already holds (points recorded as failed are rerun only with
    ``retry_failed``); then the recipe's ``analyse`` builds the figure's
    Dataset (written to the group ``figures/<name>``), its ``table`` the fitted numbers (written
    to ``<name>.txt``) and its ``plot`` the PNG. ``options`` go to ``analyse`` (fig 1: ``csv``,
    ``source``). Failed points are reported and left NaN in the figure.
    """
    t0 = time.perf_counter()
    recipe = get(name)
    _check_mode(mode)
    out = Path(out if out is not None else f"{name}.zarr")
    sweeps = recipe.sweeps(mode)
    source = options.get("source")
    src_root = Path(source) if source else out
    for key, sw in sweeps.items():  # refuse a mismatched store before running anything
        try:
            check_store_sweep(src_root / "sweeps" / key, sw)
        except Exception as err:  # SpecError from check_store_sweep
            raise RecipeError(f"{src_root}: sweep {key}: {err}") from None
    root = _root(out, mode)
    report = RecipeReport(name=name, mode=mode, store=out)
    paths = {}
    if source:  # read the sweeps from another recipe store, run nothing
        src = Path(source)
        if zarr.open_group(src, mode="r").attrs.get("recipe_mode") != mode:
            raise RecipeError(f"--from {src}: not a {mode!r}-mode recipe store")
        for key, sw in sweeps.items():
            path = src / "sweeps" / key
            if not (path / "zarr.json").exists():
                raise RecipeError(f"--from {src}: has no sweep {key!r}; run a recipe that makes it "
                                  f"(or leave out --from to run it here)")
            st = SweepStore.open(path)
            statuses = st.statuses()
            report.sweeps[key] = SweepReport(total=len(statuses), done_before=sum(s.state == "done" for s in statuses),
                                             failed_before=[(s.key, s.message) for s in statuses
                                                            if s.state == "failed"])
            paths[key] = path
    else:
        for key, sw in sweeps.items():
            path = out / "sweeps" / key
            report.sweeps[key] = run_sweep(sw, path, workers=workers, scheduler=scheduler, progress=progress,
                                           retry_failed=retry_failed or None)
            paths[key] = path
    t1 = time.perf_counter()
    data = recipe.module.analyse(RecipeInputs(paths), mode, **{k: v for k, v in options.items() if v is not None})
    data.attrs.update({"recipe": name, "recipe_mode": mode, "recipe_title": recipe.title,
                       "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                       "sweeps": json.dumps({k: str(p) for k, p in paths.items()})})
    group = f"figures/{name}"
    write_dataset(with_object_strings(data), out / group)
    report.data_group = group
    report.table = recipe.module.table(data)
    png, txt = output_paths(name, out)
    header = (f"{name} ({mode} mode): {recipe.title}\nstore {out}, data group {group!r}; "
              f"{report.total} points ({report.ran} run now, {report.done_before} done before"
              + (f", {len(report.failed)} failed" if report.failed else "") + ")\n")
    txt.write_text(header + report.table.rstrip() + "\n")
    report.txt = txt
    if plot:
        recipe.module.plot(data, png)
        report.png = png
    report.analysis_time_s = time.perf_counter() - t1
    report.wall_time_s = time.perf_counter() - t0
    runs = json.loads(root.attrs.get("recipe_runs", "[]"))
    runs.append({"recipe": name, "mode": mode, "time": data.attrs["created"], "host": socket.gethostname(),
                 "points_run": report.ran, "points_done_before": report.done_before,
                 "wall_time_s": round(report.wall_time_s, 2)})
    root.attrs["recipe_runs"] = json.dumps(runs)
    return report


__all__ = ["MODES", "Recipe", "RecipeError", "RecipeInputs", "RecipeReport", "available", "get",
           "output_paths", "run_recipe"]
