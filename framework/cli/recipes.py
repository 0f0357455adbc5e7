"""``rheosim recipe``: the figure recipes of the paper as commands (one per figure, plus ``list``)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from rheosim.cli.common import _refuse, console

# --- figure recipes (rheosim recipe ...) ------------------------------------------------------
recipe_app = typer.Typer(no_args_is_help=True, add_completion=False,
                         help="Figure recipes of the paper: a figure's sweeps, fits, table and PNG "
                              "(docs/figures.md).")


@recipe_app.command("list")
def recipe_list():
    """Every figure recipe, with what it draws and its points per mode."""
    from rheosim.sweeps.recipe_runner import available

    table = Table()
    for col in ("recipe", "what it draws", "points full / quick / smoke"):
        table.add_column(col)
    for name, rec in available().items():
        counts = " / ".join(str(rec.n_points(m)) for m in ("full", "quick", "smoke"))
        table.add_row(name, escape(rec.title), counts)
    console.print(table)


def _recipe_names() -> list[str]:
    """Recipe module names, without importing them (keeps `rheosim --help` fast)."""
    import importlib.util
    import pkgutil
    import re

    try:
        spec = importlib.util.find_spec("rheosim.recipes")
    except ModuleNotFoundError:
        return []
    if spec is None or not spec.submodule_search_locations:
        return []
    return sorted((m.name for m in pkgutil.iter_modules(spec.submodule_search_locations)
                   if re.fullmatch(r"fig\d+", m.name)),
                  key=lambda n: (len(n), n))


def _run_recipe_cli(name, quick, smoke, out, workers, scheduler, progress, retry_failed, overwrite=False, **options):
    from rheosim.results.inputs import InputError, check_store, check_text_file
    from rheosim.results.outputs import OutputError, prepare_store
    from rheosim.sweeps.recipe_runner import RecipeError, output_paths, run_recipe
    from rheosim.results.store import StoreError

    if quick and smoke:
        console.print("[red]give at most one of --quick and --smoke[/red]")
        raise typer.Exit(2)
    mode = "quick" if quick else "smoke" if smoke else "full"
    store = Path(out if out is not None else f"{name}.zarr")
    try:
        inputs = [check_text_file(c, "CSV file") for c in options.get("csv") or []]
        if options.get("source"):  # read only; it may be the --out store itself (resumed, same mode)
            check_store(options["source"], ("recipe",), "recipe --from")
        png, txt = output_paths(name, store)
        prepare_store(store, inputs=inputs, overwrite=overwrite, kind="recipe", mode=mode,
                      companions={"picture": png, "table": txt})
    except (InputError, OutputError) as err:
        _refuse(err)
    try:
        report = run_recipe(name, out, mode, workers=workers, scheduler=scheduler, progress=progress,
                            retry_failed=retry_failed, **options)
    except (RecipeError, StoreError) as err:
        console.print(f"[red]{escape(str(err))}[/red]")
        raise typer.Exit(2)
    sys.stdout.write(report.table.rstrip() + "\n")
    console.print(f"{name} ({mode}): {report.total} points, {report.ran} run now, {report.done_before} done before, "
                  f"{len(report.failed)} failed; {report.wall_time_s:.1f} s")
    console.print(f"store {report.store} (data: group {report.data_group!r}); table {report.txt}; picture {report.png}")
    for key, msg in report.failed:
        console.print(f"  [red]failed[/red] {escape(key)}: {escape(msg.splitlines()[0] if msg else '')}")
    raise typer.Exit(1 if report.failed else 0)


RECIPE_OVERWRITE_HELP = ("replace an existing --out (and its picture and table) that is not a recipe store "
                         "of this mode (one of this mode is always resumed)")


def _recipe_command(name: str):
    help_text = (f"Run the figure recipe {name}: its sweeps into --out (resumed if it exists), its fits, "
                 f"the table {name}.txt and the picture {name}.png next to the store. Default: full mode "
                 "(the paper's parameters; a cluster job); --quick: minutes; --smoke: seconds.")

    def command(quick: bool = typer.Option(False, "--quick", help="small N, short runs (each figure < 15 min on 2 cores)"),
                smoke: bool = typer.Option(False, "--smoke", help="tiny N, two points, seconds (a software check)"),
                out: Optional[Path] = typer.Option(None, "--out", "-o", help=f"store (default {name}.zarr)"),
                workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1, help="local processes (default: all cores)"),
                scheduler: Optional[str] = typer.Option(None, help="dask scheduler address, e.g. tcp://host:8786"),
                progress: bool = typer.Option(True, help="show a progress bar"),
                retry_failed: bool = typer.Option(False, "--retry-failed", help="rerun points recorded as failed"),
                overwrite: bool = typer.Option(False, "--overwrite", help=RECIPE_OVERWRITE_HELP)):
        _run_recipe_cli(name, quick, smoke, out, workers, scheduler, progress, retry_failed, overwrite)

    def command_fig1(quick: bool = typer.Option(False, "--quick", help="small N, short runs"),
                     smoke: bool = typer.Option(False, "--smoke", help="tiny N, two points, seconds"),
                     out: Optional[Path] = typer.Option(None, "--out", "-o", help=f"store (default {name}.zarr)"),
                     workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1, help="local processes"),
                     scheduler: Optional[str] = typer.Option(None, help="dask scheduler address"),
                     progress: bool = typer.Option(True, help="show a progress bar"),
                     retry_failed: bool = typer.Option(False, "--retry-failed", help="rerun points recorded as failed"),
                     csv: Optional[list[Path]] = typer.Option(None, "--csv", help="CSV of (phi, eta_s/eta_f) or "
                                                                "(Pe, eta_s/eta_f) to overlay; repeatable"),
                     source: Optional[Path] = typer.Option(None, "--from", help="read the sweeps from this recipe "
                                                                   "store (e.g. fig3.zarr) instead of running them"),
                     overwrite: bool = typer.Option(False, "--overwrite", help=RECIPE_OVERWRITE_HELP)):
        _run_recipe_cli(name, quick, smoke, out, workers, scheduler, progress, retry_failed, overwrite,
                        csv=[str(c) for c in csv] if csv else None, source=str(source) if source else None)

    fn = command_fig1 if name == "fig1" else command
    recipe_app.command(name, help=help_text)(fn)


for _name in _recipe_names():
    _recipe_command(_name)


