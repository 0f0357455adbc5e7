"""The ``rheosim`` command line: run, validate, schema, loop, plugins, sweep, status, fit, converge, recipe,
export, carry.

Exit codes: 0 done, 1 some sweep points failed, 2 refused before anything ran (a bad scene, a
bad input path, an output that exists or cannot be written: the message says what to do),
3 the run blew up, 4 the results were saved to a fallback path (named) instead of --out, 5 a
component's kernel or fragment did not compile (named, with its file and line; --debug: Numba's report).
Input and output checks live in :mod:`rheosim.results.inputs` and :mod:`rheosim.results.outputs`."""
from __future__ import annotations

import json
import math
import signal
import sys
from importlib import resources
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from rheosim.cli.common import OVERWRITE_HELP, _refuse, console

EXIT_COMPILE = 5  # a loop that does not compile: the component, its file and line named

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Overdamped simulations of sheared dense suspensions (Brownian and athermal analogue).")
def _load(scene: Optional[Path]):
    from rheosim.results.inputs import InputError, check_text_file
    from rheosim.scene.specs import SpecError, load_scene, parse_scene

    try:
        if scene is None:
            import tomllib

            text = resources.files("rheosim").joinpath("default_scene.toml").read_text()
            return parse_scene(tomllib.loads(text))
        return load_scene(check_text_file(scene))
    except (SpecError, InputError) as err:
        _refuse(err)


@app.command()
def run(scene: Optional[Path] = typer.Argument(None, help="scene TOML file (default: the embedded scene)"),
        out: Path = typer.Option(Path("rheosim_run.zarr"), "--out", "-o",
                                 help="zarr store to write (new, or --overwrite)"),
        overwrite: bool = typer.Option(False, "--overwrite", help=OVERWRITE_HELP),
        progress: bool = typer.Option(True, help="show a progress bar"),
        resume: Optional[Path] = typer.Option(None, "--resume", help="go on from a checkpoint this scene wrote "
                                              "(run.checkpoint_every: <out>.resume.npz); the result is the "
                                              "uninterrupted run's bit for bit"),
        debug: bool = typer.Option(False, "--debug", help="with a loop that does not compile, print Numba's whole report")):
    """Run a scene (equilibration, then production) and write its Dataset to zarr."""
    from rheosim.runtime.interrupts import stop_on_signals
    from rheosim.results.outputs import OutputError, check_output

    spec = _load(scene)
    try:
        check_output(out, inputs=[scene] + ([resume] if resume else []), overwrite=overwrite)
    except OutputError as err:
        _refuse(err)
    checkpoint = _checkpoint_target(spec, out, resume)
    spec = spec.model_copy(update={"run": spec.run.model_copy(update={"progress": progress})})
    with stop_on_signals() as flag:  # from here a signal stops the run at a chunk's end, its results kept
        console.print(f"running {scene or 'the default scene'} -> {out} (Ctrl-C or SIGTERM: stop at the end of a chunk, "
                      "keeping the state and the results so far)", highlight=False)
        _run_and_save(spec, out, flag, resume, checkpoint, debug)


def _checkpoint_target(spec, out: Path, resume: Optional[Path]) -> Optional[Path]:
    """Where run.checkpoint_every writes (<out>.resume.npz), refused if that file holds another run's
    checkpoint; and a --resume file checked against the scene. None without checkpoints."""
    from rheosim.runtime.checkpoint import read_meta
    from rheosim.results.inputs import InputError
    from rheosim.scene.specs import parse_scene

    def same(a: str, b: str) -> bool:  # the scene as given; run.progress is the command line's
        da, db = (parse_scene(json.loads(x)).model_dump(mode="json") for x in (a, b))
        for d in (da, db):
            d["run"].pop("progress", None)
        return da == db

    if resume is not None:
        try:
            meta = read_meta(resume)
        except (OSError, ValueError, KeyError) as err:
            _refuse(InputError(f"--resume {resume}: not a readable rheosim run checkpoint ({err})"))
        from rheosim.scene.specs import scene_json

        if not same(meta["scene"], scene_json(spec)):
            _refuse(InputError(f"--resume {resume}: the checkpoint was written by another scene; give the scene "
                               "file that wrote it"))
    if spec.run.checkpoint_every is None:
        if resume is not None:
            _refuse(InputError(f"--resume {resume}: the scene has no run.checkpoint_every"))
        return None
    target = out.with_suffix(".resume.npz")
    if target.exists() and (resume is None or target.resolve() != resume.resolve()):
        _refuse(InputError(f"{target} exists: a checkpoint of an earlier run to {out}. Go on from it with --resume "
                           f"{target}, or move it away"))
    return target


def _run_and_save(spec, out: Path, flag, resume: Optional[Path] = None, checkpoint: Optional[Path] = None,
                  debug: bool = False) -> None:
    """Build (or resume), run and save the scene (the body of ``run``); ``flag``: the signals' StopFlag;
    ``checkpoint``: where run.checkpoint_every writes (removed once the Dataset is saved)."""
    from rheosim.runtime.interrupts import Interrupted
    from rheosim.results.io import results_dataset, save_dataset
    from rheosim.results.outputs import EXIT_SAVED_ELSEWHERE, unique_sibling
    from rheosim.compose.errors import CompileError, short_message
    from rheosim.runtime.calibration import calibrated_simulation
    from rheosim.runtime.simulation import Simulation, SimulationError
    from rheosim.scene.specs import SpecError

    try:
        if resume is not None:
            sim = Simulation.resume(resume)
            sim.spec = sim.spec.model_copy(update={"run": sim.spec.run.model_copy(update={"progress": spec.run.progress})})
            console.print(f"resuming from {resume} at step {sim.state.step}", highlight=False)
        else:
            sim = calibrated_simulation(spec)  # refusals (time step, packing above jamming) come before anything runs
    except (SpecError, ValueError) as err:
        console.print(f"[red]{escape(str(err))}[/red]")
        raise typer.Exit(2)
    sim.stop_flag = flag
    sim.checkpoint_to = checkpoint
    try:
        sim.run_scene()
    except SpecError as err:  # refused after the first chunk: run.max_wall_days
        console.print(f"[red]{escape(str(err))}[/red]")
        raise typer.Exit(2)
    except CompileError as err:  # a plugin's kernel or fragment: named, without a traceback
        console.print(f"[red]{escape(str(err) if debug else short_message(err))}[/red]"
                      + ("" if debug else "\n(--debug prints Numba's whole report)"))
        raise typer.Exit(EXIT_COMPILE)
    except SimulationError as err:
        snap = unique_sibling(out.with_suffix(".last_good.npz"))
        from rheosim.scene.specs import scene_json

        err.state.save(snap, scene_json(spec))
        console.print(f"[red]{escape(str(err))}[/red]\nlast good state written to {snap}")
        raise typer.Exit(3)
    except Interrupted as stop:
        _save_interrupted(sim, spec, out, stop, checkpoint)
    ds = results_dataset(sim)
    where, problem = save_dataset(ds, out)
    if checkpoint is not None and not problem:
        checkpoint.unlink(missing_ok=True)  # the run is whole: its checkpoint has served
    table = Table(title=f"rheosim: {ds.attrs['system']} at phi = {sim.phi:.3f}, Pe = {float(ds.Pe[0]):.3g}")
    table.add_column("quantity")
    table.add_column("mean", justify="right")
    table.add_column("std. error", justify="right")
    table.add_column("stiffness bias (est.)", justify="right")  # *_sys: rheosim.analysis.stiffness_systematics
    known = ("tau", "P", "mu", "J", "eta", "N1", "z", "max_overlap")
    # every summary with an error bar, a plugin observer's included: the known ones first
    others = [v for v in ds.data_vars if v not in known and f"{v}_err" in ds and ds[v].dims == ("phi", "Pe")]
    for name in known + tuple(others):
        if name in ds:
            v = float(ds[name].values.ravel()[0])
            e = float(ds[f"{name}_err"].values.ravel()[0])
            rel = f" ({100 * e / abs(v):.1f} %)" if v and math.isfinite(v) and math.isfinite(e) else ""
            flag = ds[name].attrs.get("error_warning") or ds[name].attrs.get("error_unconverged")
            rel += f" [not to be trusted: {flag}]" if flag else ""
            b = float(ds[f"{name}_sys"].values.ravel()[0]) if f"{name}_sys" in ds else math.nan
            bias = f"{b:.2g}" + (f" ({100 * b / abs(v):.1f} %)" if v and math.isfinite(v) else "") if math.isfinite(b) else "-"
            table.add_row(escape(f"{name} [{ds[name].attrs['units']}]"), f"{v:.5g}", escape(f"{e:.2g}{rel}"), bias)
    console.print(table)
    if "P_sys" in ds:
        console.print(f"stiffness bias: {escape(ds.P_sys.attrs.get('note', ''))}")
    console.print(f"{sim.steps_run} steps in {sim.wall_seconds:.1f} s ({sim.steps_per_second:,.0f} steps/s, "
                  f"{1e9 / (sim.steps_per_second * sim.state.n_mobile):.1f} ns/particle-step; compiling the "
                  f"loop took {sim.compile_seconds:.1f} s more); dataset: {where}")
    if problem:
        console.print(f"[red]{escape(problem)}[/red]")
        raise typer.Exit(EXIT_SAVED_ELSEWHERE)


def _save_interrupted(sim, spec, out: Path, stop, checkpoint: Optional[Path] = None) -> None:
    """A run stopped by a signal: its state as a checkpoint, and what it had recorded as a partial
    Dataset (attrs partial = 1, with the strain and steps reached); exits 128 + the signal."""
    from rheosim.results.io import results_dataset, save_dataset
    from rheosim.results.outputs import unique_sibling
    from rheosim.scene.specs import scene_json

    snap = unique_sibling(out.with_suffix(".checkpoint.npz"))
    sim.state.save(snap, scene_json(spec))
    said = [f"{escape(str(stop))}", f"state written to {snap}"]
    if sim.recorded_steps > 0:
        ds = results_dataset(sim)
        ds.attrs.update(partial=1, partial_reason=str(stop), strain_reached=float(sim.state.strain),
                        production_steps_reached=int(sim.recorded_steps))
        where, problem = save_dataset(ds, out)
        said.append(f"partial Dataset (production steps {sim.recorded_steps}, attrs partial = 1) written to {where}")
        if problem:
            said.append(escape(problem))
    else:
        said.append("no production recorded yet (stopped during the equilibration): no Dataset written")
    if checkpoint is not None and checkpoint.exists():
        from rheosim.runtime.checkpoint import read_meta

        said.append(f"the last checkpoint ({checkpoint}, step {read_meta(checkpoint)['step']}) resumes the run bit for "
                    f"bit: rheosim run SCENE --resume {checkpoint} -o NEW_OUT")
    console.print("[yellow]" + "\n".join(said) + "[/yellow]")
    raise typer.Exit(128 + int(stop.signum))


@app.command()
def validate(scene: Path = typer.Argument(..., help="scene TOML file")):
    """Validate a scene file; print the full spec with defaults, or the offending fields."""
    from rheosim.runtime.simulation import Simulation
    from rheosim.scene.specs import SpecError, scene_json

    spec = _load(scene)
    # every check run makes before it starts: the time step's bounds, the packing, the components'
    # needs and the fragment names of the generated loop (the [stiffness] calibration is not run:
    # the bounds are checked at the potentials' starting k_n)
    try:
        Simulation(spec.model_copy(update={"stiffness": None}))
    except (SpecError, ValueError) as err:
        _refuse(err)
    console.print_json(scene_json(spec))
    console.print("[green]valid[/green]: the spec, the time step's bounds" + (" (at the starting k_n: [stiffness] "
                  "calibrates it when the run starts)" if spec.stiffness is not None else "") + ", the packing "
                  "and the generated loop's fragment names were checked; the loop's compilation was not")


@app.command()
def schema():
    """JSON schema of the scene spec, with every registered component."""
    from rheosim.scene.specs import scene_schema

    sys.stdout.write(json.dumps(scene_schema(), indent=2) + "\n")


@app.command()
def loop(scene: Optional[Path] = typer.Argument(None, help="scene TOML file (default: the embedded scene)"),
         args: bool = typer.Option(False, "--args", help="list run_chunk's arguments and who declared each")):
    """Print the generated loop module of a scene (each spliced block names its component)."""
    from rheosim.runtime.simulation import Simulation
    from rheosim.scene.specs import SpecError

    spec = _load(scene)
    try:  # the loop's structure does not depend on k_n: no [stiffness] calibration runs here
        sim = Simulation(spec.model_copy(update={"stiffness": None}))
    except (SpecError, ValueError) as err:
        _refuse(err)
    comp = sim.composition
    if args:
        for a in comp.args:
            sys.stdout.write(f"{a.name:<14} {a.owner}\n")
        return
    sys.stdout.write(f"# {comp.path}\n{comp.source}\n")


@app.command()
def plugins():
    """Registered components by kind, and where each comes from."""
    from rheosim.core.registry import KINDS, components, load_plugins, origin

    eps = load_plugins()
    for kind in KINDS:
        console.print(f"[bold]{kind}[/bold]")
        for name, cls in sorted(components(kind).items()):
            doc = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
            console.print(f"  {name:<22} {origin(kind, name):<45} {escape(doc)}", soft_wrap=True,
                          highlight=False)
    if eps:
        console.print(f"entry points loaded: {', '.join(eps)}")
    from rheosim.core.registry import failed_plugins

    for name, why in failed_plugins().items():
        console.print(f"[red]entry point {escape(name)} failed to load[/red] ({escape(why)}): its components are "
                      "not registered; scenes that name them are refused", soft_wrap=True, highlight=False)


def _sweep_interrupted(report, signum: int, out: Path) -> None:
    """A sweep stopped by a signal: what finished, what was in flight, how to go on; exits 128 + signal."""
    name = signal.Signals(signum).name
    console.print(f"[red]stopped by {name}[/red] after {report.wall_time_s:.1f} s: {report.done_at_stop} of "
                  f"{report.total} points are done and committed; {len(report.in_flight)} were running and were "
                  "stopped:")
    for key in report.in_flight:
        console.print(f"  in flight {escape(key)}")
    console.print(f"the same command reruns them (from their checkpoint where run.checkpoint_every is set), "
                  f"into {escape(str(out))}")
    raise typer.Exit(128 + int(signum))


@app.command()
def sweep(sweep_file: Path = typer.Argument(..., help="sweep TOML file (base scene, systems, grid)"),
          out: Path = typer.Option(..., "--out", "-o", help="zarr store (created, or resumed if it holds this sweep)"),
          overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing --out that holds something "
                                         "else (a store of this sweep is always resumed)"),
          workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1, help="local processes (default: all cores)"),
          scheduler: Optional[str] = typer.Option(None, help="dask scheduler address, e.g. tcp://host:8786"),
          retry_failed: bool = typer.Option(False, "--retry-failed", help="rerun points recorded as failed"),
          progress: bool = typer.Option(True, help="show a progress bar")):
    """Run every point of a sweep not yet in the store (a killed sweep resumes where it stopped)."""
    from rheosim.results.inputs import InputError, check_text_file
    from rheosim.results.outputs import OutputError, prepare_store
    from rheosim.scene.specs import SpecError
    from rheosim.results.store import StoreError, check_store_sweep
    from rheosim.scene.sweep import expand, load_sweep
    from rheosim.sweeps.runner import run_sweep

    try:
        spec = load_sweep(check_text_file(sweep_file, "sweep file"))
        prepare_store(out, inputs=[sweep_file], overwrite=overwrite, kind="sweep", digest=spec.digest())
        check_store_sweep(out, spec)
    except (SpecError, InputError, OutputError) as err:
        _refuse(err)
    n = len(expand(spec))
    console.print(f"sweep {spec.name!r}: {n} points on {dict((k, len(v)) for k, v in spec.axes().items())} -> {out}")
    from rheosim.runtime.interrupts import interrupt_on_signals
    from rheosim.sweeps.runner import SweepInterrupted

    try:
        with interrupt_on_signals() as flag:
            report = run_sweep(spec, out, workers=workers, scheduler=scheduler,
                               retry_failed=retry_failed or None, progress=progress)
    except StoreError as err:
        console.print(f"[red]{escape(str(err))}[/red]")
        raise typer.Exit(2)
    except SweepInterrupted as stop:
        _sweep_interrupted(stop.report, flag.signum or signal.SIGINT, out)
    console.print(f"ran {report.ran} points in {report.wall_time_s:.1f} s ({report.done_before} were done before); "
                  f"{len(report.failed)} failed, {len(report.skipped)} held by other processes")
    for key, msg in report.failed:
        console.print(f"  [red]failed[/red] {escape(key)}: {escape(msg.splitlines()[0] if msg else '')}")
    if report.failed_before:
        console.print(f"{len(report.failed_before)} points failed in an earlier run and were not retried "
                      "(--retry-failed reruns them):")
        for key, msg in report.failed_before:
            console.print(f"  [red]failed before[/red] {escape(key)}: {escape(msg.splitlines()[0] if msg else '')}")
    raise typer.Exit(1 if report.failed or report.failed_before else 0)


@app.command()
def status(store: Path = typer.Argument(..., help="sweep store"),
           all_points: bool = typer.Option(False, "--all", help="list every point, not only failed and running")):
    """Done / running / failed / pending points of a sweep store, with reasons."""
    from rheosim.results.inputs import InputError, check_store
    from rheosim.results.store import StoreError, SweepStore

    try:
        check_store(store, ("sweep",), "status")
        st = SweepStore.open(store)
    except (StoreError, InputError) as err:
        _refuse(err)
    rows = st.statuses()
    counts = {k: sum(r.state == k for r in rows) for k in ("done", "running", "failed", "pending")}
    console.print(f"{store}: sweep {st.sweep.name!r}, {len(rows)} points: " +
                  ", ".join(f"{v} {k}" for k, v in counts.items()))
    shown = [r for r in rows if all_points or r.state in ("failed", "running") or (r.state == "pending" and r.message)]
    lines = []
    for r in shown:
        where = f"{r.host}:{r.pid}" if r.host else ""
        detail = r.message.splitlines()[0] if r.message else (f"{r.wall_time_s:.1f} s" if r.state == "done" else "")
        lines.append((r.key, r.state, where, detail))
    # whole point names (they are what --point takes): a table only if the longest fits unbroken
    if lines and max(len(k) for k, *_ in lines) + 34 > console.width:
        for key, state, where, detail in lines:
            console.print(escape("  ".join(v for v in (key, state, where, detail) if v)), soft_wrap=True,
                          highlight=False)
    elif lines:
        table = Table()
        table.add_column("point", no_wrap=True)
        for col in ("status", "where", "detail"):
            table.add_column(col)
        for key, state, where, detail in lines:
            table.add_row(escape(key), state, where, escape(detail))
        console.print(table)


@app.command()
def fit(store: Path = typer.Argument(..., help="sweep store"),
        write: bool = typer.Option(True, help="store the fits in the group 'fits' of the store"),
        systematic: bool = typer.Option(False, help="weigh the points by statistical and stiffness systematic "
                                                    "errors in quadrature (the store's *_sys)")):
    """Herschel-Bulkley, viscosity-divergence and eps_c fits of a sweep store; printed and stored."""
    import xarray as xr

    from rheosim.analysis.sweep_fits import fit_dataset, format_fits
    from rheosim.results.inputs import InputError, check_store
    from rheosim.results.io import with_object_strings

    try:
        check_store(store, ("sweep",), "fit")
    except InputError as err:
        _refuse(err)
    ds = xr.open_zarr(store, consolidated=False, chunks=None).load()
    missing = [d for d in ("phi", "Pe") if d not in ds.dims]
    if missing:
        console.print(f"[red]{escape(str(store))}: the fits need a sweep over phi and Pe; this store's axes are "
                      f"{', '.join(map(str, ds.dims))} (missing {', '.join(missing)}). Sweep system.phi and system.Pe "
                      "(a single value each is enough for an axis), or fit with rheosim.analysis.fits in Python[/red]")
        raise typer.Exit(2)
    fits = fit_dataset(ds, systematic=systematic)
    sys.stdout.write(format_fits(fits) + "\n")
    if systematic:
        console.print(f"errors: {fits.attrs['errors']}")
    if write:
        try:
            with_object_strings(fits).to_zarr(store, group="fits", mode="w", consolidated=False)
        except OSError as err:
            _refuse(OSError(f"{store}: could not store the fits ({err.strerror or err}); they are printed above "
                            "(--no-write skips storing them)"))
        console.print(f"fits written to {store} (group 'fits'): xr.open_zarr({str(store)!r}, group='fits')")


@app.command()
def converge(scene: Path = typer.Argument(..., help="scene TOML file"),
             out: Path = typer.Option(..., "--out", "-o",
                                      help="zarr store of the runs (resumed if it holds this study)"),
             overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing --out (and picture) that "
                                            "holds something else (a store of this study is always resumed)"),
             integrators: str = typer.Option("euler_maruyama,leimkuhler_matthews,heun", help="comma-separated kinds"),
             dt_fractions: str = typer.Option("0.2,0.1,0.05,0.025", help="comma-separated dt/(zeta/k)"),
             n: Optional[str] = typer.Option(None, help="comma-separated system sizes (an extra axis)"),
             kn_over_p: Optional[str] = typer.Option(None, "--kn-over-p", help="comma-separated k_n/P: each run "
                                                     "calibrates k_n to k_n/P times its measured P, with the "
                                                     "scene's \\[stiffness] table or, without one, its defaults"),
             png: Optional[Path] = typer.Option(None, help="work-precision picture (default: <out>.png)"),
             workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1, help="local processes"),
             progress: bool = typer.Option(True, help="show a progress bar")):
    """Error against run time: runs the scene over integrators x dt (x N, k_n/P), fits the dt -> 0
    reference and writes the analysis Dataset (<out>/analysis) and a work-precision picture."""
    from rheosim.results.inputs import InputError, check_text_file
    from rheosim.results.io import with_object_strings
    from rheosim.results.outputs import OutputError, named, prepare_store
    from rheosim.scene.specs import SpecError, read_toml
    from rheosim.results.store import StoreError, check_store_sweep
    from rheosim.sweeps.runner import run_sweep
    from rheosim.validation.convergence import analyse, convergence_sweep, plot, summary

    def numbers(option: str, text: str, kind=float) -> list:
        try:
            return [kind(v) for v in text.split(",")]
        except ValueError:
            raise SpecError(f"--{option} {text!r}: give comma-separated numbers") from None

    try:
        extra = {}
        if n:
            extra["system.n"] = numbers("n", n, int)
        if kn_over_p:
            extra["stiffness.kn_over_P"] = numbers("kn-over-p", kn_over_p)
        scene_table = read_toml(check_text_file(scene))
        if kn_over_p and "stiffness" not in scene_table:
            from rheosim.scene.specs import StiffnessSpec
            d = {k: f.default for k, f in StiffnessSpec.model_fields.items() if k != "kn_over_P"}
            console.print("the scene has no \\[stiffness] table: each k_n/P is calibrated with its defaults ("
                          + ", ".join(f"{k} = {v}" for k, v in d.items()) + ")")
        sweep_spec = convergence_sweep(scene_table, integrators.split(","),
                                       numbers("dt-fractions", dt_fractions), extra, name=f"converge:{scene.name}")
        picture = png or named(out).with_suffix(".png")
        prepare_store(out, inputs=[scene], overwrite=overwrite, kind="sweep", digest=sweep_spec.digest(),
                      companions={"--png": picture})
        check_store_sweep(out, sweep_spec)
    except (SpecError, StoreError, InputError, OutputError) as err:
        _refuse(err)
    report = run_sweep(sweep_spec, out, workers=workers, progress=progress)
    console.print(f"ran {report.ran} runs in {report.wall_time_s:.1f} s ({report.done_before} done before), "
                  f"{len(report.failed)} failed")
    an = analyse(out)
    with_object_strings(an).to_zarr(out, group="analysis", mode="w", consolidated=False)
    sys.stdout.write(summary(an) + "\n")
    picture = plot(an, picture, title=scene.stem)
    console.print(f"analysis: xr.open_zarr({str(out)!r}, group='analysis'); picture: {picture}")


@app.command()
def export(run: Path = typer.Argument(..., metavar="RUN", help="a run's store (rheosim run), a sweep point "
                                                               "STORE/runs/KEY, or a sweep store with --point"),
           out: Path = typer.Option(..., "--out", "-o", help="file to write (new, or --overwrite)"),
           fmt: str = typer.Option("gsd", "--format", "-f", help="gsd (HOOMD schema; OVITO, VMD, freud, "
                                                                  "MDAnalysis) or xyz (extended XYZ; ASE, OVITO)"),
           point: Optional[str] = typer.Option(None, "--point", help="the point's key, when RUN is a sweep store"),
           overwrite: bool = typer.Option(False, "--overwrite", help=OVERWRITE_HELP)):
    """Write the trajectory observer's frames to a GSD or extended XYZ file, the Lees-Edwards
    shear as the box's tilt xy = offset/Ly (docs/exploring.md: opening it in OVITO)."""
    from rheosim.results.export import frames_of, open_run, writer
    from rheosim.results.inputs import InputError
    from rheosim.results.outputs import EXIT_SAVED_ELSEWHERE, OutputError, check_output, save

    try:
        write = writer(fmt)
        ds, label = open_run(run, point)
        frames = frames_of(ds, label)
        check_output(out, inputs=[run], overwrite=overwrite)
    except (InputError, OutputError) as err:
        _refuse(err)
    where, problem = save(lambda tmp: write(frames, tmp), out)
    n_frames, n = frames.positions.shape[:2]
    console.print(f"{n_frames} frames of {n} disks (steps {frames.steps[0]} to {frames.steps[-1]}) from "
                  f"{escape(label)} -> {escape(str(where))} ({fmt})")
    if problem:
        console.print(f"[red]{escape(problem)}[/red]")
        raise typer.Exit(EXIT_SAVED_ELSEWHERE)


# the figure recipes (rheosim recipe ...): framework/cli/recipes.py
from rheosim.cli.recipes import recipe_app  # noqa: E402

app.add_typer(recipe_app, name="recipe")

# moving a sweep store between machines (rheosim carry ...): framework/cli/carry.py
from rheosim.cli.carry import carry_app  # noqa: E402

app.add_typer(carry_app, name="carry")


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    app()
