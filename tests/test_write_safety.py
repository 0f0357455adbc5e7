"""Outputs are written beside and renamed into place: --overwrite replaces without leftovers,
a kill -9 at the rename leaves the old output whole, and a write that fails after the checks
lands in a fallback store that the message names (exit 4)."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from rheosim.results import outputs
from rheosim.cli.main import app
from rheosim.results.io import open_results, write_dataset
from rheosim.results.store import SweepStore
from rheosim.scene.sweep import parse_sweep

SCENE = """[system]
n = 16
phi = 0.7
kT = 1.0
Pe = 0.05
seed = 4
[[potentials]]
kind = "harmonic"
kn = 1e3
[[observers]]
kind = "stress"
every = 10
[run]
steps = 200
"""


def _ds(value: float) -> xr.Dataset:
    return xr.Dataset({"tau": ("sample", np.full(1000, value))}, attrs={"spec": "{}"})


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_overwrite_leaves_nothing_hidden(tmp_path):
    out = tmp_path / "a.zarr"
    (tmp_path / "a.zarr").write_text("a file in the way\n")
    write_dataset(_ds(1.0), out)   # a file replaced by a store (the file was left hidden before)
    write_dataset(_ds(2.0), out)   # a store replaced by a store
    assert _names(tmp_path) == ["a.zarr"]
    assert open_results(out).tau.values[0] == 2.0


def test_kill_9_at_the_rename_leaves_the_old_store_whole(tmp_path):
    out = tmp_path / "a.zarr"
    write_dataset(_ds(1.0), out)
    code = textwrap.dedent(f"""
        import os, signal, numpy as np, xarray as xr
        from rheosim.results.io import write_dataset
        os.replace = lambda *a: os.kill(os.getpid(), signal.SIGKILL)   # die the moment the new store is whole
        write_dataset(xr.Dataset({{"tau": ("sample", np.full(1000, 2.0))}}), {str(out)!r})
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode == -9, proc.stderr.decode()
    assert open_results(out).tau.values[0] == 1.0  # the old results, whole
    left = [n for n in _names(tmp_path) if n != "a.zarr"]
    assert len(left) == 1 and left[0].startswith(".a.zarr.") and left[0].endswith(".tmp")  # hidden


def test_a_failed_write_leaves_the_target_untouched(tmp_path):
    out = tmp_path / "a.zarr"
    write_dataset(_ds(1.0), out)

    def half_then_fail(tmp):
        _ds(2.0).to_zarr(tmp, consolidated=False)
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        outputs.replace_atomically(half_then_fail, out)
    assert _names(tmp_path) == ["a.zarr"] and open_results(out).tau.values[0] == 1.0


def test_save_falls_back_to_the_current_folder_when_the_write_fails(tmp_path, monkeypatch):
    gone = tmp_path / "gone"
    gone.mkdir()
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    outputs.check_output(gone / "a.zarr")  # fine now...
    gone.rmdir()                           # ...and then the folder becomes a file
    gone.write_text("in the way\n")
    where, problem = outputs.save(lambda tmp: _ds(3.0).to_zarr(tmp, consolidated=False), gone / "a.zarr")
    assert where.parent == here and where.name.startswith("rheosim_unsaved_") and where.name.endswith("_a.zarr")
    assert str(gone / "a.zarr") in problem and str(where) in problem
    assert open_results(where).tau.values[0] == 3.0


def test_cli_run_saves_elsewhere_and_says_so(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(SCENE)
    (tmp_path / "out").mkdir()
    real = outputs.replace_atomically

    def failing(write, path):
        if path.name == "run.zarr":
            raise OSError(28, "No space left on device")
        return real(write, path)

    monkeypatch.setattr(outputs, "replace_atomically", failing)
    res = CliRunner().invoke(app, ["run", "s.toml", "-o", "out/run.zarr", "--no-progress"], env={"COLUMNS": "300"})
    assert res.exit_code == outputs.EXIT_SAVED_ELSEWHERE == 4, res.output
    saved = [p for p in tmp_path.iterdir() if p.name.startswith("rheosim_unsaved_")]
    assert len(saved) == 1 and not (tmp_path / "out" / "run.zarr").exists()
    flat = "".join(res.output.split())  # the console may wrap a long path (pytest-xdist's are longer)
    assert "".join("could not write out/run.zarr (No space left on device)".split()) in flat and str(saved[0]) in flat
    ds = open_results(saved[0])
    assert ds.attrs["steps"] == 200 and np.isfinite(ds.tau.item())


def test_cli_run_overwrite_replaces(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(SCENE)
    (tmp_path / "run.zarr").write_text("old\n")
    res = CliRunner().invoke(app, ["run", "s.toml", "-o", "run.zarr", "--no-progress"])
    assert res.exit_code == 2 and (tmp_path / "run.zarr").read_text() == "old\n"
    res = CliRunner().invoke(app, ["run", "s.toml", "-o", "run.zarr", "--no-progress", "--overwrite"])
    assert res.exit_code == 0, res.output
    assert _names(tmp_path) == ["run.zarr", "s.toml"] and open_results(tmp_path / "run.zarr").attrs["steps"] == 200


def test_sweep_resumes_its_own_store_and_replaces_another_only_when_told(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = {"system": {"n": 16, "phi": 0.7, "kT": 1.0, "Pe": 0.05, "seed": 4},
            "potentials": [{"kind": "harmonic", "kn": 1000.0}], "run": {"steps": 200}}
    other = parse_sweep({"name": "other", "base": base, "grid": {"system.seed": [1, 2, 3]}})
    SweepStore.create_or_open(tmp_path / "sw.zarr", other)
    (tmp_path / "sw.toml").write_text('name = "mine"\n[base]\nsystem = { n = 16, phi = 0.7, kT = 1.0, Pe = 0.05, '
                                      'seed = 4 }\npotentials = [ { kind = "harmonic", kn = 1000.0 } ]\n'
                                      'run = { steps = 200 }\n[grid]\n"system.seed" = [4]\n')
    args = ["sweep", "sw.toml", "-o", "sw.zarr", "-j", "1", "--no-progress"]
    res = CliRunner().invoke(app, args, env={"COLUMNS": "300"})
    assert res.exit_code == 2 and "--overwrite" in res.output
    assert SweepStore.open(tmp_path / "sw.zarr").sweep.name == "other"
    res = CliRunner().invoke(app, args + ["--overwrite"])
    assert res.exit_code == 0, res.output
    st = SweepStore.open(tmp_path / "sw.zarr")
    assert st.sweep.name == "mine" and [s.state for s in st.statuses()] == ["done"]
    res = CliRunner().invoke(app, args)  # its own store: resumed, nothing to run
    assert res.exit_code == 0 and "ran 0 points" in res.output and "(1 were done before)" in res.output
