"""Periodic checkpoints and resuming (rheosim.runtime.checkpoint, run.checkpoint_every): a run stopped by a
real SIGTERM and resumed from its last checkpoint gives the uninterrupted run's Dataset bit for
bit; so does a Python resume in the sorted loop and with the two other fixed-step integrators; a
checkpoint of another scene, or one that would be written over, is refused."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

import rheosim
from rheosim.runtime.checkpoint import read_meta

SCENE = """[system]
n = 200
phi = 0.72
kT = 1.0
Pe = 1.0
seed = 5
[[potentials]]
kind = "harmonic"
kn = 3000.0
[noise]
kind = "brownian"
[[observers]]
kind = "stress"
every = 50
[run]
equilibration_strain = 0.5
strain = 150.0
chunk = 5000
checkpoint_every = 20000
"""


def _cli(*args, cwd, **kw):
    return subprocess.run([sys.executable, "-m", "rheosim", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600, **kw)


def _same(a: xr.Dataset, b: xr.Dataset) -> list[str]:
    """The variables that differ (NaN equal to NaN), bit for bit."""
    return [v for v in a.data_vars if not np.array_equal(a[v].values, b[v].values, equal_nan=True)]


def test_a_run_stopped_by_sigterm_resumes_bit_for_bit(tmp_path):
    (tmp_path / "scene.toml").write_text(SCENE)
    whole = _cli("run", "scene.toml", "-o", "a.zarr", "--no-progress", cwd=tmp_path)
    assert whole.returncode == 0, whole.stdout + whole.stderr
    assert not (tmp_path / "a.resume.npz").exists()  # removed once the Dataset is written
    proc = subprocess.Popen([sys.executable, "-m", "rheosim", "run", "scene.toml", "-o", "b.zarr", "--no-progress"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ckpt = tmp_path / "b.resume.npz"
    t0 = time.time()
    while not ckpt.exists() and proc.poll() is None and time.time() - t0 < 300:
        time.sleep(0.05)
    time.sleep(0.3)  # past the checkpoint: the resumed run redoes what followed it
    proc.send_signal(signal.SIGTERM)
    text = proc.communicate(timeout=300)[0]
    assert proc.returncode == 128 + signal.SIGTERM, text
    assert "--resume" in text and "b.resume.npz" in text, text
    step = read_meta(ckpt)["step"]
    assert step > 0 and step % 20000 == 0
    again = _cli("run", "scene.toml", "--resume", "b.resume.npz", "-o", "c.zarr", "--no-progress", cwd=tmp_path)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"resuming from b.resume.npz at step {step}" in " ".join(again.stdout.split())
    a, c = (xr.open_zarr(tmp_path / f"{x}.zarr", consolidated=False).load() for x in "ac")
    assert a.attrs["steps"] == c.attrs["steps"] and a.tau_series.size > 100
    assert _same(a, c) == []


def test_a_checkpoint_of_another_scene_or_one_in_the_way_is_refused(tmp_path):
    short = SCENE.replace("strain = 150.0", "strain = 1.0").replace("checkpoint_every = 20000", "checkpoint_every = 1000")
    (tmp_path / "scene.toml").write_text(short)
    (tmp_path / "other.toml").write_text(short.replace("seed = 5", "seed = 6"))
    sim = rheosim.Simulation(rheosim.load_scene(tmp_path / "scene.toml"))
    sim.checkpoint_to = tmp_path / "x.resume.npz"
    sim.run_scene()
    res = _cli("run", "other.toml", "--resume", "x.resume.npz", "-o", "y.zarr", cwd=tmp_path)
    assert res.returncode == 2 and "written by another scene" in " ".join(res.stdout.split()), res.stdout
    res = _cli("run", "scene.toml", "-o", "x.zarr", cwd=tmp_path)  # would write over x.resume.npz
    text = " ".join(res.stdout.split())
    assert res.returncode == 2 and "x.resume.npz exists" in text and "--resume" in text, text


@pytest.mark.parametrize("integrator, sort, precision", [("heun", "cell", False), ("leimkuhler_matthews", "none", False),
                                                         ("euler_maruyama", "none", True)])
def test_python_resume_is_bit_for_bit_in_other_loops(tmp_path, integrator, sort, precision):
    """Heun in the sorted loop, Leimkuhler-Matthews, and a run to a target error ([precision]: its
    checks fall after whole segments, so a resume inside one completes it first)."""
    import tomllib

    scene = tomllib.loads(SCENE.replace("strain = 150.0", "strain = 6.0"))
    scene["integrator"] = {"kind": integrator}
    scene["run"].update(sort=sort, checkpoint_every=3000, chunk=1000)
    # the golden cases' observer kinds in their order (tests/test_golden.py OBS_ALL): the unsorted runs
    # are the golden lm_le_harm_noise and em_le_harm_noise_all loops
    scene["observers"] = [{"kind": "stress", "every": 50}, {"kind": "contacts", "every": 70},
                          {"kind": "velocity_profile", "every": 50, "bins": 4}, {"kind": "trajectory", "every": 2000}]
    if precision:  # unreachable: the budget (6 more strains in segments of 1.3) is spent, with checks between
        scene["precision"] = {"observable": "tau", "rel_error": 1e-4, "max_strain": 12.0, "check_strain": 1.3}
    whole = rheosim.Simulation(scene)
    whole.run_scene()
    first = rheosim.Simulation(scene)
    first.checkpoint_to = tmp_path / "c.npz"
    first.run(steps=1)  # not in run_scene: no checkpoint is written outside it
    assert not (tmp_path / "c.npz").exists()
    first = rheosim.Simulation(scene)
    first.checkpoint_to = tmp_path / "c.npz"
    first.run_scene()  # its last checkpoint: the last multiple of 3000 steps
    assert (first.sort != "none") == (sort == "cell")
    sim = rheosim.Simulation.resume(tmp_path / "c.npz")
    assert 0 < sim.state.step < whole.state.step
    base, segment = whole.steps_for_strain(6.0), whole.steps_for_strain(1.3)
    if precision:  # resumed inside a segment of the precision phase, the case it must complete first
        assert sim.recorded_steps > base and (sim.recorded_steps - base) % segment != 0
    sim.run_scene()
    assert sim.state.step == whole.state.step
    assert np.array_equal(sim.state.positions, whole.state.positions)
    a, b = rheosim.results_dataset(whole), rheosim.results_dataset(sim)
    assert _same(a, b) == []
    if precision:
        assert whole.precision == sim.precision and not sim.precision.reached


SWEEP = """name = "checkpointed"
[base]
system = { n = 200, phi = 0.72, kT = 1.0, Pe = 1.0, seed = 5 }
potentials = [ { kind = "harmonic", kn = 3000.0 } ]
noise = { kind = "brownian" }
observers = [ { kind = "stress", every = 50 } ]
run = { equilibration_strain = 0.5, strain = 150.0, chunk = 5000, checkpoint_every = 20000 }
[grid]
"system.seed" = [5]
"""


@pytest.mark.slow
@pytest.mark.skipif(__import__("os").environ.get("RHEOSIM_FULL") != "1",
                    reason="long form (three sweeps, ~25 s): set RHEOSIM_FULL=1")
def test_a_sweep_killed_mid_point_resumes_the_point_bit_for_bit(tmp_path):
    """kill -9 of the sweep while its one point runs, then the same command: the point goes on
    from states/<key>.resume.npz (its provenance says from which step) and its Dataset is that of
    an uninterrupted sweep bit for bit; the checkpoint is removed when the point commits."""
    import os

    from rheosim.results.store import SweepStore

    (tmp_path / "s.toml").write_text(SWEEP)
    cmd = [sys.executable, "-m", "rheosim", "sweep", "s.toml", "--out", "{}", "-j", "1", "--no-progress"]
    whole = subprocess.run([c.format("a.zarr") for c in cmd], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert whole.returncode == 0, whole.stdout + whole.stderr
    proc = subprocess.Popen([c.format("b.zarr") for c in cmd], cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    states = tmp_path / "b.zarr" / "states"
    t0 = time.time()
    while proc.poll() is None and time.time() - t0 < 300 and not any(states.glob("*.resume.npz")):
        time.sleep(0.05)
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker, mid-point
    proc.wait()
    ckpt = next(states.glob("*.resume.npz"))
    again = subprocess.run([c.format("b.zarr") for c in cmd], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert not ckpt.exists()
    a, b = (SweepStore.open(tmp_path / f"{x}.zarr") for x in "ab")
    key = a.points[0].key
    ra, rb = a.run_dataset(key).load(), b.run_dataset(key).load()
    assert rb.attrs["resumed_from_step"] > 0 and rb.attrs["resumed_from_step"] % 20000 == 0
    assert _same(ra, rb) == []


def test_a_correlator_resumes_with_its_accumulated_state(tmp_path):
    """The stress_correlation observer keeps no rows: its multiple-tau correlator (sim.observer_params)
    is the state. A run resumed from a checkpoint goes on accumulating it, so C(t) and the Green-Kubo
    eta_B equal the uninterrupted run's bit for bit (a correlator restarted empty would hold only
    the products after the checkpoint: fewer pairs at every lag)."""
    import tomllib

    scene = tomllib.loads(SCENE)
    scene["system"].update(Pe=0.0, n=64)
    scene["observers"] = [{"kind": "stress_correlation", "every": 5}, {"kind": "stress", "every": 50}]
    scene["run"] = {"equilibration_steps": 2000, "steps": 12000, "chunk": 1000, "checkpoint_every": 5000}
    whole = rheosim.Simulation(scene)
    whole.run_scene()
    first = rheosim.Simulation(scene)
    first.checkpoint_to = tmp_path / "c.npz"
    first.run_scene()  # its last checkpoint: step 10000
    sim = rheosim.Simulation.resume(tmp_path / "c.npz")
    assert sim.state.step == 10000
    sim.run_scene()
    a, b = rheosim.results_dataset(whole), rheosim.results_dataset(sim)
    assert int(a.gk_pairs.values.ravel()[0]) == 12000 // 5  # every sample of the production paired at lag 0
    assert _same(a, b) == []


def test_a_checkpoint_without_the_correlator_is_refused(tmp_path):
    """A checkpoint that lacks an observer's state (written before it was kept) cannot resume a
    run whose observer accumulates one: refused, saying which observer, not resumed wrong. A sweep
    point holding one begins afresh instead, says so, and ends as the uninterrupted run."""
    import tomllib

    scene = tomllib.loads(SCENE)
    scene["system"].update(Pe=0.0, n=64)
    scene["observers"] = [{"kind": "stress_correlation", "every": 5}]
    scene["run"] = {"equilibration_steps": 0, "steps": 6000, "chunk": 1000, "checkpoint_every": 5000}
    first = rheosim.Simulation(scene)
    first.checkpoint_to = tmp_path / "c.npz"
    first.run_scene()
    with np.load(tmp_path / "c.npz") as f:
        kept = {k: f[k] for k in f.files if not k.startswith("observer_state_")}
    np.savez(tmp_path / "old.npz", **kept)
    with pytest.raises(ValueError, match="stress_correlation.*remove this checkpoint"):
        rheosim.Simulation.resume(tmp_path / "old.npz")

    from rheosim.results.store import SweepStore
    from rheosim.scene.sweep import parse_sweep
    from rheosim.sweeps.runner import run_sweep

    sweep = parse_sweep({"name": "gk", "base": scene, "grid": {"system.seed": [scene["system"]["seed"]]}})
    store = SweepStore.create_or_open(tmp_path / "s.zarr", sweep)
    key = store.points[0].key
    np.savez(store.resume_path(key), **kept)
    assert run_sweep(sweep, tmp_path / "s.zarr", workers=1).ran == 1
    ds = store.run_dataset(key)
    assert "remove this checkpoint" in ds.attrs["restarted"] and "resumed_from_step" not in ds.attrs
    whole = rheosim.Simulation(scene)
    whole.run_scene()
    assert _same(rheosim.results_dataset(whole), ds[list(rheosim.results_dataset(whole).data_vars)]) == []
