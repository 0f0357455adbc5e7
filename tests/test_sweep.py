"""Sweeps: specs, one store with a region per point, resume after SIGKILL, concurrency, executors."""
from __future__ import annotations

import collections
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from rheosim.scene.specs import SpecError
from rheosim.results.store import StoreError, SweepStore
from rheosim.scene.sweep import expand, parse_sweep
from rheosim.sweeps.runner import run_sweep

BASE = {
    "system": {"n": 40, "phi": 0.7, "kT": 1.0, "Pe": 0.5, "seed": 3},
    "potentials": [{"kind": "harmonic", "kn": 1000.0}],
    "observers": [{"kind": "stress", "every": 10}],
    "run": {"strain": 0.1, "chunk": 500},
}


def small_sweep(**extra) -> dict:
    return {"name": "test", "base": BASE,
            "systems": {"rigid": {}, "brownian": {"set": {"noise": {"kind": "brownian"}}}},
            "grid": {"system.phi": [0.7, 0.75], "system.Pe": [0.5, 2.0]}, **extra}


def test_expand_builds_every_point_in_grid_order():
    sw = parse_sweep(small_sweep())
    pts = expand(sw)
    assert len(pts) == 8 and len({p.key for p in pts}) == 8
    assert list(sw.axes()) == ["system", "phi", "Pe"]
    p = pts[5]  # brownian, phi 0.7, Pe 2.0
    assert p.coords == {"system": "brownian", "phi": 0.7, "Pe": 2.0} and p.index == (1, 0, 1)
    assert p.scene["noise"] == {"kind": "brownian"} and p.scene["system"]["Pe"] == 2.0
    assert "noise" not in pts[0].scene  # the variant does not leak into the base


def test_ranges_lists_names_and_removal():
    sw = parse_sweep({"base": {**BASE, "noise": {"kind": "brownian"}},
                      "systems": {"athermal": {"remove": ["noise"]}},
                      "grid": {"system.Pe": {"logspace": [-2, 0], "num": 3}, "potentials.0.kn": [100.0, 200.0]},
                      "names": {"potentials.0.kn": "stiffness"}})
    axes = sw.axes()
    assert axes["Pe"] == pytest.approx([0.01, 0.1, 1.0]) and axes["stiffness"] == [100.0, 200.0]
    pts = expand(sw)
    assert all("noise" not in p.scene for p in pts)
    assert pts[-1].scene["potentials"][0]["kn"] == 200.0


@pytest.mark.parametrize("bad, field", [
    ({"grid": {"system.phi": [0.7, 1.2]}}, "system.phi"),
    ({"grid": {"system.phi": []}}, "grid.system.phi"),
    ({"grid": {"system.phi": [0.7, 0.7]}}, "repeated"),
    ({"grid": {"system.seed": [1], "potentials.0.seed": [2]}}, "collide"),
    ({"grid": {"system.Pe": {"logspace": [-2, 0]}}}, "num"),
    ({"systems": {"x": {"set": {"noise": {"kind": "nope"}}}}}, "noise"),
    ({"colour": "red"}, "colour"),
])
def test_bad_sweep_is_refused_naming_the_field(bad, field):
    d = {"base": BASE, **bad}
    with pytest.raises(SpecError) as err:
        parse_sweep(d)
    assert field in str(err.value)


def _values(path):
    ds = xr.open_zarr(path, consolidated=False).load()
    return ds


def test_local_processes_serial_and_dask_give_the_same_numbers(tmp_path):
    """A 2 x 2 (x 2 systems) sweep: the same seeds give the same numbers, bit for bit, whoever runs them."""
    distributed = pytest.importorskip("distributed")
    sw = parse_sweep(small_sweep())
    serial = run_sweep(sw, tmp_path / "serial.zarr", workers=1)
    assert serial.ran == 8 and not serial.failed
    pool = run_sweep(sw, tmp_path / "pool.zarr", workers=2)
    assert pool.ran == 8
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dsk = run_sweep(sw, tmp_path / "dask.zarr", scheduler=cluster)
    assert dsk.ran == 8
    a, b, c = (_values(tmp_path / f"{k}.zarr") for k in ("serial", "pool", "dask"))
    assert (a.status == 1).all()
    for name in ("tau", "P", "mu", "eta", "tau_err"):
        assert np.isfinite(a[name]).all()
        np.testing.assert_array_equal(a[name].values, b[name].values)
        np.testing.assert_array_equal(a[name].values, c[name].values)
    # the workers wrote their own regions: the per-point runs record their (different) pids
    pids = {SweepStore.open(tmp_path / "dask.zarr").run_dataset(p.key).attrs["pid"] for p in expand(sw)}
    assert os.getpid() not in pids
    # the summary region equals the point's own full dataset
    st = SweepStore.open(tmp_path / "pool.zarr")
    p = expand(sw)[6]
    run = st.run_dataset(p.key)
    assert float(run.tau.values.ravel()[0]) == float(b.tau.values[p.index])
    assert "tau_series" in run and run.attrs["status"] == "done" and "spec" in run.attrs


def test_restart_runs_nothing_and_store_is_labelled(tmp_path):
    sw = parse_sweep(small_sweep())
    out = tmp_path / "s.zarr"
    run_sweep(sw, out, workers=1)
    again = run_sweep(sw, out, workers=1)
    assert again.ran == 0 and again.done_before == 8
    ds = xr.open_zarr(out, consolidated=False)
    sel = ds.sel(system="brownian", phi=0.75, Pe=2.0)
    assert float(sel.status) == 1 and np.isfinite(float(sel.eta))
    assert ds.tau.attrs["units"] == "E/d^2" and json.loads(ds.attrs["sweep"])["name"] == "test"
    # eta = tau / gammadot with gammadot = Pe kT
    np.testing.assert_allclose(ds.eta.values, ds.tau.values / ds.Pe.values[None, None, :], rtol=1e-12)
    other = parse_sweep(small_sweep(name="other"))
    with pytest.raises(StoreError, match="another sweep"):
        run_sweep(other, out, workers=1)


def test_failed_point_is_recorded_and_the_rest_go_on(tmp_path):
    d = small_sweep()
    d["grid"] = {"run.max_overlap": [0.3, 1e-5]}  # dense soft contacts overlap more than 1e-5 at once
    d["base"] = {**BASE, "system": {**BASE["system"], "phi": 0.8, "Pe": 0.1}}
    sw = parse_sweep(d)
    out = tmp_path / "f.zarr"
    rep = run_sweep(sw, out, workers=1)
    assert rep.ran == 4 and len(rep.failed) == 2
    assert all("max_overlap" in msg for _, msg in rep.failed)
    st = SweepStore.open(out)
    states = {s.key: s.state for s in st.statuses()}
    assert sorted(collections.Counter(states.values()).items()) == [("done", 2), ("failed", 2)]
    ds = st.dataset().load()
    assert set(np.unique(ds.status.values)) == {1, 2}
    assert np.isnan(ds.tau.values[ds.status.values == 2]).all()
    failed = [s for s in st.statuses() if s.state == "failed"][0]
    last = st.run_dataset(failed.key)
    assert last.positions.shape == (40, 2) and "max_overlap" in last.attrs["message"]
    assert run_sweep(sw, out, workers=1).ran == 0  # failed points are not rerun by default ...
    assert run_sweep(sw, out, workers=1, retry_failed=True).ran == 2  # ... unless asked
    cli = subprocess.run([sys.executable, "-m", "rheosim", "status", str(out)], capture_output=True, text=True)
    assert "2 done" in cli.stdout and "2 failed" in cli.stdout and "max_overlap" in cli.stdout


SLOW_BASE = {**BASE, "system": {**BASE["system"], "n": 150}, "run": {"strain": 1.5, "chunk": 500}}


def _slow_sweep_file(tmp_path) -> Path:
    path = tmp_path / "slow.toml"
    path.write_text("""name = "slow"
[base]
system = { n = 150, phi = 0.7, kT = 1.0, Pe = 0.5, seed = 3 }
potentials = [ { kind = "harmonic", kn = 1000.0 } ]
observers = [ { kind = "stress", every = 10 } ]
run = { strain = 3.0, chunk = 500 }
[grid]
"system.phi" = [0.70, 0.72, 0.74]
"system.Pe" = [0.5, 1.0]
""")
    return path


def _sweep_cmd(sweep_file, out, workers):
    return [sys.executable, "-m", "rheosim", "sweep", str(sweep_file), "--out", str(out), "-j", str(workers),
            "--no-progress"]


def test_sigkill_mid_sweep_then_restart_completes_each_point_once(tmp_path):
    sweep_file = _slow_sweep_file(tmp_path)
    out = tmp_path / "k.zarr"
    proc = subprocess.Popen(_sweep_cmd(sweep_file, out, 2), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    opened = 0
    deadline = time.time() + 120
    try:
        while time.time() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"the sweep ended before it was killed: {proc.stdout.read().decode()}")
            if (out / "zarr.json").exists():
                xr.open_zarr(out, consolidated=False, chunks=None).load()  # opens cleanly at every moment
                opened += 1
                done = [k for k in os.listdir(out / "runs") if not k.startswith(".") and k != "zarr.json"]
                if 1 <= len(done) < 6:
                    break
            time.sleep(0.05)
        else:
            os.kill(proc.pid, signal.SIGKILL)
            pytest.fail(f"no point finished in time: {proc.stdout.read().decode()}")
    finally:
        os.kill(proc.pid, signal.SIGKILL)  # the sweep process only; its pool workers die with it
        proc.wait()
    st = SweepStore.open(out)
    for _ in range(100):  # the workers get SIGKILL with their parent; allow the kernel up to 10 s
        before = {s.key: s.state for s in st.statuses()}
        if "running" not in before.values():
            break
        time.sleep(0.1)
    assert "running" not in before.values()  # the claims of the dead workers are seen as abandoned
    n_done = sum(v == "done" for v in before.values())
    assert 1 <= n_done < 6 and opened >= 1
    res = subprocess.run(_sweep_cmd(sweep_file, out, 2), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"ran {6 - n_done} points" in res.stdout
    ds = xr.open_zarr(out, consolidated=False).load()
    assert (ds.status == 1).all() and np.isfinite(ds.tau).all()
    # the audit trail: every run group's commit is logged once; the restart committed exactly
    # the points that were not done, each once, and none of those done before the kill
    events = [e for e in st.events() if e["event"] == "commit"]
    tokens = {p.key: st.run_dataset(p.key).attrs["commit_token"] for p in st.points}
    for key, token in tokens.items():
        assert sum(e["token"] == token for e in events) == 1
    second = {e["pid"] for e in events if e["token"] == tokens[e["key"]] and before[e["key"]] != "done"}
    again = collections.Counter(e["key"] for e in events if e["pid"] in second)
    assert sorted(again) == sorted(k for k, v in before.items() if v != "done") and set(again.values()) == {1}


def test_sigterm_mid_sweep_names_the_points_in_flight_and_stops_its_workers(tmp_path):
    """SIGTERM to `rheosim sweep -j 2` (what `timeout` and batch schedulers send): the committed
    points stay, the two running ones are named as in flight, their workers stop (no claim is
    left running), and the exit code is 128 + 15."""
    sweep_file = _slow_sweep_file(tmp_path)
    out = tmp_path / "t.zarr"
    proc = subprocess.Popen(_sweep_cmd(sweep_file, out, 2), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True, text=True)
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            runs = out / "runs"
            if runs.exists() and any(not k.startswith(".") and k != "zarr.json" for k in os.listdir(runs)):
                # a point committed, and one running: both workers can end their first points within
                # one poll and be between points (none in flight) on a loaded machine
                try:
                    if any(s.state == "running" for s in SweepStore.open(out).statuses()):
                        break
                except Exception:  # noqa: BLE001 - the store is being written: look again
                    pass
            time.sleep(0.05)
        assert proc.poll() is None, proc.stdout.read()
        os.kill(proc.pid, signal.SIGTERM)
        text, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signal.SIGTERM, text
    said = " ".join(text.split())
    assert "stopped by SIGTERM" in said and "the same command reruns them" in said, text
    in_flight = [line.split("in flight ", 1)[1].strip() for line in text.splitlines() if "in flight " in line]
    st = SweepStore.open(out)
    for _ in range(100):
        states = {s.key: s.state for s in st.statuses()}
        if "running" not in states.values():
            break
        time.sleep(0.1)
    assert "running" not in states.values()
    done = {k for k, v in states.items() if v == "done"}
    assert 1 <= len(done) < 6 and 1 <= len(in_flight) <= 2 and not set(in_flight) & done, (in_flight, states)
    assert f"{len(done)} of 6 points are done and committed" in said


def test_two_concurrent_sweeps_share_one_store(tmp_path):
    sweep_file = _slow_sweep_file(tmp_path)
    out = tmp_path / "c.zarr"
    procs = [subprocess.Popen(_sweep_cmd(sweep_file, out, 1), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    st = SweepStore.open(out)
    events = [e for e in st.events() if e["event"] == "commit"]
    commits = collections.Counter(e["key"] for e in events)
    assert set(commits.values()) == {1} and len(commits) == 6
    assert len({e["pid"] for e in events}) == 2  # both took part
    ds = st.dataset().load()
    assert (ds.status == 1).all()
    # the same numbers as one process alone
    ref = run_sweep(st.sweep, tmp_path / "ref.zarr", workers=1)
    assert ref.ran == 6
    np.testing.assert_array_equal(ds.tau.values, xr.open_zarr(tmp_path / "ref.zarr", consolidated=False).tau.values)


def test_fit_command_stores_fits_in_the_store(tmp_path):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    sw = parse_sweep(small_sweep())
    out = tmp_path / "fit.zarr"
    run_sweep(sw, out, workers=1)
    res = CliRunner().invoke(app, ["fit", str(out)])
    assert res.exit_code == 0, res.output
    assert "system=rigid" in res.output and "hb" in res.output
    fits = xr.open_zarr(out, group="fits", consolidated=False).load()
    assert set(fits.system.values) == {"rigid", "brownian"}
    # every fit either succeeded with finite numbers or failed with a reason and NaN
    for s in fits.system.values:
        for f in fits.fit.values:
            status = str(fits.status.sel(system=s, fit=f).values)
            vals = fits.value.sel(system=s, fit=f).values
            if status == "ok":
                assert np.isfinite(vals).any()
            else:
                assert np.isnan(vals).all() and str(fits.message.sel(system=s, fit=f).values)
    # the summary grid is untouched by the fits group
    assert (xr.open_zarr(out, consolidated=False).status == 1).all()
