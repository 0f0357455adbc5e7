"""The command line's exit codes for runs that stop and sweeps and recipes with failed points
(docs/user-guide.md): 3 with the last good state written, 1 with the failed points named. Each
case is a real blow-up (an overlap beyond run.max_overlap), typed as a user would."""
from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import pytest

import numpy as np
from typer.testing import CliRunner

import rheosim
from rheosim.cli.main import app

# soft contacts, a tight overlap bound: the overlap exceeds 3 % at step 143 (chunks of 50 steps)
SCENE = """[system]
n = 40
phi = 0.80
kT = 1.0
Pe = 1.0
seed = 2
[[potentials]]
kind = "harmonic"
kn = 3000.0
[[observers]]
kind = "stress"
every = 10
[run]
strain = 0.2
chunk = 50
max_overlap = 0.03
"""
SWEEP = """name = "exit-code-sweep"
[base]
system = { n = 40, phi = 0.80, kT = 1.0, Pe = 1.0, seed = 2 }
potentials = [ { kind = "harmonic", kn = 3000.0 } ]
observers = [ { kind = "stress", every = 10 } ]
run = { strain = 0.2, chunk = 50, max_overlap = 0.03 }
[grid]
"potentials.0.kn" = [3000.0, 30000.0]
[names]
"potentials.0.kn" = "stiffness"
"""


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "rheosim", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def test_run_that_stops_exits_3_with_the_last_good_state(tmp_path):
    (tmp_path / "scene.toml").write_text(SCENE)
    res = _cli("run", "scene.toml", "-o", "out.zarr", cwd=tmp_path)
    text = " ".join((res.stdout + res.stderr).split())
    assert res.returncode == 3, text
    assert "Traceback" not in text
    assert "stopped at step 143" in text and "run.max_overlap = 0.03" in text and "raise k_n" in text
    snap = tmp_path / "out.last_good.npz"
    assert snap.exists() and "out.last_good.npz" in text
    assert not (tmp_path / "out.zarr").exists()  # no Dataset of a run that did not finish
    good = rheosim.State.load(snap)
    assert good.step == 100 and good.positions.shape == (40, 2) and np.all(np.isfinite(good.positions))
    # the documented recovery: stiffer contacts from the good state run on
    spec = {"system": {"n": 40, "phi": 0.80, "kT": 1.0, "Pe": 1.0, "seed": 2},
            "potentials": [{"kind": "harmonic", "kn": 3.0e4}], "run": {"steps": 200, "max_overlap": 0.03}}
    sim = rheosim.Simulation(spec, state=good).run(steps=200)
    assert sim.state.step == 300


def test_sweep_with_a_failed_point_exits_1_and_keeps_the_other(tmp_path):
    (tmp_path / "sweep.toml").write_text(SWEEP)
    res = _cli("sweep", "sweep.toml", "--out", "sw.zarr", "-j", "1", cwd=tmp_path)
    text = " ".join((res.stdout + res.stderr).split())
    assert res.returncode == 1, text
    assert "1 failed" in text and "stiffness=3000" in text and "stopped at step 143" in text
    status = _cli("status", "sw.zarr", cwd=tmp_path)
    assert status.returncode == 0 and "1 done" in status.stdout and "1 failed" in status.stdout
    # rerun: the done point is kept and the failed one not retried without --retry-failed; the store
    # still holds a failed point, so the exit is still 1 and the point is named
    again = _cli("sweep", "sweep.toml", "--out", "sw.zarr", "-j", "1", cwd=tmp_path)
    text = " ".join((again.stdout + again.stderr).split())
    assert again.returncode == 1, text
    assert "ran 0 points" in text and "(1 were done before)" in text
    assert "1 points failed in an earlier run" in text and "stiffness=3000" in text


def test_recipe_with_failed_points_exits_1_naming_them(tmp_path, monkeypatch):
    """The recipe verb's exit code follows its report (the runner is replaced by one whose point failed)."""
    import rheosim.sweeps.recipe_runner as rr

    def fake(name, out, mode, **kw):
        return SimpleNamespace(table="point  tau\n", total=2, ran=2, done_before=0, wall_time_s=0.1,
                               failed=[("brownian__phi=0.73__Pe=0.3", "stopped at step 9: an overlap ...")],
                               store=str(out), data_group="data", txt="t.txt", png="p.png")

    monkeypatch.setattr(rr, "run_recipe", fake)
    res = CliRunner().invoke(app, ["recipe", "fig2", "--smoke", "-o", str(tmp_path / "r.zarr")])
    assert res.exit_code == 1, res.output
    assert "1 failed" in res.output and "brownian__phi=0.73__Pe=0.3" in res.output


def test_refusals_without_traceback(tmp_path):
    """`fit` on a store without phi and Pe axes: exit 2, a message, no traceback (the issue's negative
    worker count, `-j -3`, and every other option value are fuzzed in tests/test_cli_fuzz.py)."""
    (tmp_path / "seeds.toml").write_text("""name = "seeds"
[base]
system = { n = 16, phi = 0.7, kT = 1.0, Pe = 0.05, seed = 4 }
potentials = [ { kind = "harmonic", kn = 1000.0 } ]
run = { strain = 0.01 }
[grid]
"system.seed" = [4, 5]
""")
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(tmp_path / "seeds.toml"), "--out", str(tmp_path / "s.zarr"), "-j", "1",
                              "--no-progress"])
    assert res.exit_code == 0, res.output
    res = _cli("fit", "s.zarr", cwd=tmp_path)  # through the command line: the exit code a shell sees
    text = " ".join((res.stdout + res.stderr).split())
    assert res.returncode == 2 and "Traceback" not in text and "missing phi, Pe" in text, text


def test_default_scene_prints_no_flag(tmp_path):
    """`rheosim run` with no argument: every printed error bar is trusted (no 'not to be trusted')."""
    res = _cli("run", "--no-progress", cwd=tmp_path)
    text = " ".join((res.stdout + res.stderr).split())
    assert res.returncode == 0, text
    assert "not to be trusted" not in text and "tau [E/d^2]" in text


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_run_at_a_chunk_end_keeping_its_results(tmp_path, sig):
    """Ctrl-C or `timeout` during `rheosim run`: exit 128 + signal, a partial Dataset marked
    partial with the strain reached, and the state as a checkpoint."""
    import signal
    import time

    import xarray as xr

    scene = SCENE.replace("kn = 3000.0", "kn = 1.0e5").replace("strain = 0.2", "strain = 400.0") \
        .replace("max_overlap = 0.03", "max_overlap = 0.3").replace("chunk = 50", "chunk = 2000")
    (tmp_path / "scene.toml").write_text(scene)
    proc = subprocess.Popen([sys.executable, "-m", "rheosim", "run", "scene.toml", "-o", "out.zarr", "--no-progress"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    first = proc.stdout.readline()  # printed once the handlers are in place
    assert first.startswith("running scene.toml"), first
    time.sleep(0.5)
    proc.send_signal(getattr(signal, sig))
    text, _ = proc.communicate(timeout=300)
    text = first + text
    text = " ".join(text.split())
    assert proc.returncode == 128 + getattr(signal, sig), text
    assert "Traceback" not in text and f"stopped by {sig}" in text and "checkpoint.npz" in text
    snap = tmp_path / "out.checkpoint.npz"
    state = rheosim.State.load(snap)
    assert state.step > 0 and np.all(np.isfinite(state.positions))
    assert "partial Dataset" in text  # the scene has no equilibration: the production runs from the start
    ds = xr.open_zarr(tmp_path / "out.zarr", consolidated=False)
    assert ds.attrs["partial"] == 1 and 0 < ds.attrs["strain_reached"] < 401
    assert np.isfinite(float(ds.P.values.ravel()[0]))


def test_validate_refuses_what_run_refuses(tmp_path):
    """A time step far past the stability bound: `validate` refuses it (exit 2) as `run` does."""
    bad = SCENE.replace("[run]", "[integrator]\nkind = \"euler_maruyama\"\ndt = 0.5\n[run]").replace(
        "Pe = 1.0", "Pe = 0.001")
    (tmp_path / "bad.toml").write_text(bad)
    for verb in ("validate", "run"):
        res = _cli(verb, "bad.toml", *(["-o", "x.zarr"] if verb == "run" else []), cwd=tmp_path)
        text = " ".join((res.stdout + res.stderr).split())
        assert res.returncode == 2 and "max_dt_stiffness" in text and "Traceback" not in text, (verb, text)
    (tmp_path / "good.toml").write_text(SCENE)
    res = _cli("validate", "good.toml", cwd=tmp_path)
    assert res.returncode == 0 and "compilation was not" in " ".join(res.stdout.split())


def test_a_plugin_that_fails_to_import_fails_alone(tmp_path):
    """An entry point whose module raises on import: `plugins` lists it with its error, the other
    commands work, and a scene naming a kind it might provide is refused naming the plugin."""
    site = tmp_path / "site"
    dist = site / "broken_rheosim_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-rheosim-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[rheosim.plugins]\nbroken = broken_rheosim_mod\n")
    (site / "broken_rheosim_mod.py").write_text("import numpyy  # a typo\n")
    env = dict(__import__("os").environ, PYTHONPATH=str(site))
    (tmp_path / "good.toml").write_text(SCENE)
    (tmp_path / "needs.toml").write_text(SCENE.replace('kind = "harmonic"', 'kind = "toy_hertz"'))

    def cli(*args):
        res = subprocess.run([sys.executable, "-m", "rheosim", *args], cwd=tmp_path, capture_output=True,
                             text=True, timeout=300, env=env)
        return res.returncode, " ".join((res.stdout + res.stderr).split())

    code, text = cli("plugins")
    assert code == 0 and "entry point broken failed to load" in text and "No module named 'numpyy'" in text, text
    assert "harmonic" in text  # the built-ins are still listed
    code, text = cli("validate", "good.toml")
    assert code == 0 and "Traceback" not in text, text
    code, text = cli("validate", "needs.toml")
    assert code == 2 and "unknown kind 'toy_hertz'" in text and "broken (broken_rheosim_mod" in text, text


def test_run_table_shows_every_summary_without_false_flags(tmp_path):
    """Observers beyond stress and contacts (here the Green-Kubo correlator) get their means in
    `rheosim run`'s table; its method text ('green-kubo: ...') is not read as an unconverged flag."""
    (tmp_path / "gk.toml").write_text("""[system]
n = 40
phi = 0.6
kT = 1.0
Pe = 0.0
seed = 2
[[potentials]]
kind = "harmonic"
kn = 1000.0
[noise]
kind = "brownian"
[[observers]]
kind = "stress_correlation"
every = 5
[[observers]]
kind = "stress"
every = 5
[run]
steps = 20000
""")
    res = _cli("run", "gk.toml", "-o", "g.zarr", "--no-progress", cwd=tmp_path)
    rows = [line for line in res.stdout.splitlines() if "eta_gk" in line or "G_inf" in line]
    assert res.returncode == 0 and len(rows) == 2, res.stdout
    assert not any("not to be trusted" in r for r in rows), rows


LONG = """[system]
n = 40
phi = 0.60
kT = 1.0
Pe = 1.0
seed = 2
[[potentials]]
kind = "harmonic"
kn = 300.0
[run]
steps = 1000000000000000
chunk = 2000
"""


def test_a_run_estimated_beyond_max_wall_days_is_refused_after_its_first_chunk(tmp_path):
    """The issue's typo (steps = 1e15): exit 2 after one chunk, with the estimate and the field to change;
    nothing written. 1e15 steps of 40 disks at ~1e5-1e6 steps/s is about 30-300 years."""
    (tmp_path / "scene.toml").write_text(LONG)
    res = _cli("run", "scene.toml", "-o", "out.zarr", "--no-progress", cwd=tmp_path)
    text = " ".join((res.stdout + res.stderr).split())
    assert res.returncode == 2, text
    assert "Traceback" not in text and "run.max_wall_days = 30" in text and "days at the" in text, text
    assert not (tmp_path / "out.zarr").exists()


def test_the_bound_and_the_estimate_line_are_measured_not_guessed(tmp_path):
    """From Python: a bound of 1e-7 days (8.6 ms) refuses 2e5 steps after the first 2000 (the
    chunk's rate, extrapolated, says how long); the progress display prints one estimate line for a
    run estimated above a minute, in a batch log (no terminal) as on one."""
    import io

    from rheosim.runtime.progress import Progress
    from rheosim.scene.specs import SpecError

    scene = {"system": {"n": 40, "phi": 0.6, "kT": 1.0, "Pe": 1.0, "seed": 2},
             "potentials": [{"kind": "harmonic", "kn": 300.0}], "observers": [],
             "run": {"steps": 200_000, "chunk": 2000, "max_wall_days": 1e-7}}
    sim = rheosim.Simulation(scene)
    with pytest.raises(SpecError, match=r"run.max_wall_days: 200,000 steps would take about .* first chunk \(2,000"):
        sim.run(steps=200_000)
    assert sim.state.step == 2000  # one chunk run, the state kept there
    out = io.StringIO()
    bar = Progress(10 ** 9, 1e-4, stream=out)
    bar.estimate(59.0, 1e6)
    assert out.getvalue() == ""  # a short run says nothing
    bar.estimate(7200.0, 1.4e5)
    assert out.getvalue() == "rheosim: 1,000,000,000 steps: about 2 h at the 140,000 steps/s of the first chunk\n"


BAD_KERNEL = '''from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import Potential
from rheosim.core.registry import register


@njit
def bad_force(r, dij, p):
    if r < dij:
        return "oops" * r  # line 13: a string times a float does not compile
    return 0.0


@register
class BadPot(Potential):
    kind: Literal["bad_pot"] = "bad_pot"
    k: float = Field(1000.0, gt=0)
    kernel = bad_force

    def parameters(self, ctx):
        return (float(self.k),)

    def reach(self, ctx):
        return 0.0

    def stiffness(self, ctx):
        return float(self.k)
'''


def test_a_kernel_that_does_not_compile_names_its_plugin_file_and_line(tmp_path):
    """Exit 5, no traceback: the kernel, its plugin component, its file and line, and Numba's one-line
    reason; --debug adds Numba's whole report."""
    site = tmp_path / "site"
    dist = site / "bad_kernel_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: bad-kernel-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[rheosim.plugins]\nbad = bad_kernel_mod\n")
    (site / "bad_kernel_mod.py").write_text(BAD_KERNEL)
    (tmp_path / "bad.toml").write_text(SCENE.replace('kind = "harmonic"\nkn = 3000.0', 'kind = "bad_pot"'))
    env = dict(__import__("os").environ, PYTHONPATH=str(site), RHEOSIM_CACHE_DIR=str(tmp_path / "cache"))

    def cli(*args):
        res = subprocess.run([sys.executable, "-m", "rheosim", "run", "bad.toml", *args], cwd=tmp_path,
                             capture_output=True, text=True, timeout=300, env=env)
        return res.returncode, " ".join((res.stdout + res.stderr).split())

    code, text = cli("-o", "a.zarr")
    assert code == 5 and "Traceback" not in text, text
    assert "the kernel bad_force (Potential.kernel) of potential 'bad_pot'" in text, text
    assert "bad_kernel_mod.py, line 13) did not compile" in text and "mul(" in text, text
    assert "Numba's report" not in text and "--debug" in text
    code, text = cli("-o", "b.zarr", "--debug")
    assert code == 5 and "Numba's report" in text and "Traceback" not in text, text
