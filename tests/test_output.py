"""Run output: the Dataset on zarr, the CLI, snapshots, and blow-ups that keep the last good state."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from rheosim.results.io import open_results, results_dataset, spec_of, write_dataset
from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.core.state import State

SCENE = """
[system]
n = 64
phi = 0.78
kT = 1.0
Pe = 0.05
seed = 4
[[potentials]]
kind = "generalized_entropic"
kn = 1e3
eps_c = 0.1
[[observers]]
kind = "stress"
every = 10
[[observers]]
kind = "contacts"
every = 50
[run]
equilibration_strain = 0.02
strain = 0.2
"""


def test_cli_run_writes_labelled_dataset(tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    out = tmp_path / "run.zarr"
    proc = subprocess.run([sys.executable, "-m", "rheosim.cli.main", "run", str(scene), "--out", str(out),
                           "--no-progress"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "mu" in proc.stdout and "ns/particle-step" in proc.stdout
    ds = open_results(out)
    for name in ("tau", "P", "N1", "mu", "J", "eta"):
        assert ds[name].dims == ("phi", "Pe")
        assert ds[f"{name}_err"].shape == (1, 1)
        assert "units" in ds[name].attrs and "long_name" in ds[name].attrs
    assert ds.Pe.item() == pytest.approx(0.05)
    assert ds.phi.item() == pytest.approx(0.78, abs=1e-12)
    P, tau = ds.P.item(), ds.tau.item()
    assert P > 0 and tau > 0
    # mu, J and eta are what their definitions say
    gdot = ds.attrs["shear_rate"]
    assert ds.mu.item() == pytest.approx(tau / P, rel=1e-12)
    assert ds.J.item() == pytest.approx(gdot / P, rel=1e-12)
    assert ds.eta.item() == pytest.approx(tau / gdot, rel=1e-12)
    assert 0 < ds.tau_err.item() < abs(tau)
    assert ds.tau_series.dims == ("phi", "Pe", "sample")
    assert np.all(np.diff(ds.strain.values) > 0)
    spec = spec_of(ds)
    assert spec["system"]["seed"] == 4 and spec["potentials"][0]["kind"] == "generalized_entropic"
    for key in ("rheosim_version", "seed", "wall_time_s", "steps_per_second", "steps", "dt"):
        assert key in ds.attrs
    assert ds.attrs["system"] == "analogue"


def test_unsheared_scene_gives_nan_with_reason(make_scene):
    spec = make_scene([{"kind": "harmonic", "kn": 1e4}], n=64, phi=0.75, Pe=0.0, noise=True,
                      observers=[{"kind": "stress", "every": 5}], steps=500)
    sim = Simulation(spec).run_scene()
    ds = results_dataset(sim)
    assert ds.P.item() > 0  # thermal collisions push
    for name in ("mu", "J", "eta"):
        assert math.isnan(ds[name].item()) and "unsheared" in ds[name].attrs["note"]
    assert math.isinf(ds.Pe.item()) is False and ds.Pe.item() == 0.0


def test_write_is_atomic_and_overwrites(tmp_path, make_scene):
    spec = make_scene([{"kind": "harmonic", "kn": 1e4}], n=32, phi=0.7, Pe=0.1, noise=True,
                      observers=[{"kind": "stress", "every": 5}], steps=200)
    ds = results_dataset(Simulation(spec).run_scene())
    out = tmp_path / "a.zarr"
    write_dataset(ds, out)
    write_dataset(ds, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.zarr"]
    np.testing.assert_array_equal(open_results(out).tau_series.values, ds.tau_series.values)


def test_snapshot_roundtrip_continues_identically(tmp_path, make_scene):
    spec = make_scene([{"kind": "harmonic", "kn": 1e4}], n=80, phi=0.8, Pe=0.3, noise=True, steps=10)
    a = Simulation(spec).run(steps=300)
    a.save_snapshot(tmp_path / "s.npz")
    b = Simulation(spec, state=State.load(tmp_path / "s.npz"))
    assert b.state.step == 300 and b.state.strain == a.state.strain
    a.run(steps=200)
    b.run(steps=200)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert State.load_spec_json(tmp_path / "s.npz")["system"]["seed"] == 7


def test_blow_up_stops_with_remedy_and_keeps_last_good_state(make_scene):
    """Soft contacts at a huge shear rate: overlaps grow past the bound; the run stops cleanly."""
    spec = make_scene([{"kind": "harmonic", "kn": 1e3}], n=100, phi=0.82, kT=1.0, Pe=2.0, steps=10,
                      chunk=500, max_overlap=0.15)
    sim = Simulation(spec)
    with pytest.raises(SimulationError) as err:
        sim.run(steps=20_000)
    msg = str(err.value)
    assert "max_overlap" in msg and "raise k_n" in msg
    good = err.value.state
    assert good.step % 500 == 0 and good.step < err.value.step
    assert np.all(np.isfinite(good.positions))
    # the last good state is a valid start
    again = Simulation(spec, state=good)
    assert np.isfinite(again.stress()).all()


def test_cli_run_refuses_a_bad_time_step_with_exit_code_2(tmp_path):
    """A refusal raised while the Simulation is built (not by the spec parser) is a clean exit 2."""
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    scene = tmp_path / "bad.toml"
    scene.write_text('[system]\nn = 20\nphi = 0.7\nPe = 0.1\n[[potentials]]\nkind = "harmonic"\nkn = 1000.0\n'
                     '[integrator]\nkind = "euler_maruyama"\ndt = 0.1\n[run]\nsteps = 10\n')
    res = CliRunner().invoke(app, ["run", str(scene), "--out", str(tmp_path / "o.zarr")])
    assert res.exit_code == 2 and "max_dt_stiffness" in res.output and "largest stable dt" in res.output
    assert not (tmp_path / "o.zarr").exists()
