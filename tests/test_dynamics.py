"""Dynamics: free diffusion, affine advection (Lees-Edwards and walls), reproducibility."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rheosim.runtime.simulation import Simulation
from rheosim.core.state import State

TINY = [{"kind": "harmonic", "kn": 1.0}]


def _dilute(n, L, rng, ymax=None):
    ymax = L / 2 if ymax is None else ymax
    pos = np.column_stack([rng.uniform(-L / 2, L / 2, n), rng.uniform(-ymax, ymax, n)])
    return pos, np.full(n, 1e-3)


def test_free_diffusion_msd(make_scene, make_snapshot):
    """Non-interacting Brownian disks: <dr^2> = 4 D t with D = kT/zeta, within its error."""
    n, L, dt, kT = 2000, 2000.0, 0.01, 1.3
    pos, d = _dilute(n, L, np.random.default_rng(1))
    spec = make_scene(TINY, n=n, kT=kT, noise=True, observers=[],
                      integrator={"kind": "euler_maruyama", "dt": dt})
    sim = Simulation(spec, state=make_snapshot(pos, d, L=L))
    zeta = 3 * math.pi / (1 - sim.phi)
    D = kT / zeta
    start = sim.positions
    for steps in (50, 150, 300):
        sim.run(steps=steps - sim.state.step)
        dr = sim.positions - start
        dr -= L * np.round(dr / L)  # the few disks that crossed the periodic edges
        t = steps * dt
        msd = np.mean(np.sum(dr**2, axis=1))
        # |dr|^2 / (2 D t) is chi-square with 2 degrees of freedom: std of the mean 4 D t / sqrt(n)
        assert abs(msd - 4 * D * t) < 4 * (4 * D * t) / math.sqrt(n), (steps, msd, 4 * D * t)
        for k in (0, 1):
            assert abs(np.mean(dr[:, k] ** 2) - 2 * D * t) < 4 * 2 * D * t * math.sqrt(2 / n)
        corr = np.mean(dr[:, 0] * dr[:, 1]) / (2 * D * t)
        assert abs(corr) < 4 / math.sqrt(n)


def test_lees_edwards_affine_advection(make_scene, make_snapshot):
    """Non-interacting Brownian disks under shear: <dx | y0> = gdot y0 t; the drift profile is gdot y."""
    n, L, dt = 4000, 40.0, 0.01
    pos, d = _dilute(n, L, np.random.default_rng(2))
    Pe = 0.05
    # the golden cases' observer kinds in their order (tests/test_golden.py OBS_ALL): the golden loop
    spec = make_scene(TINY, n=n, kT=1.0, Pe=Pe, noise=True,
                      observers=[{"kind": "stress", "every": 50}, {"kind": "contacts", "every": 50},
                                 {"kind": "velocity_profile", "bins": 10, "every": 5}, {"kind": "trajectory", "every": 1000}],
                      integrator={"kind": "euler_maruyama", "dt": dt})
    sim = Simulation(spec, state=make_snapshot(pos, d, L=L))
    gdot = Pe * 1.0
    sim.run(steps=100)
    t = 100 * dt
    dx = sim.positions[:, 0] - pos[:, 0]
    dx -= L * np.round(dx / L)
    bulk = np.abs(pos[:, 1]) < L / 4
    slope, _ = np.polyfit(pos[bulk, 1], dx[bulk], 1)
    zeta = 3 * math.pi / (1 - sim.phi)
    sd_slope = math.sqrt(2 * t / zeta) / (np.std(pos[bulk, 1]) * math.sqrt(bulk.sum()))
    assert abs(slope - gdot * t) < 4 * sd_slope
    # drift velocity profile over the whole cell, boundary crossings included
    prof = sim.samples["velocity_profile"].values
    sums, counts = prof[:, :10].sum(0), prof[:, 10:].sum(0)
    ybins = (np.arange(10) + 0.5) / 10 * L - L / 2
    assert counts.sum() == n * prof.shape[0]
    # without forces u_x = gdot y exactly: this checks the binning only (the profile with forces is
    # tests/test_velocity_profile.py); the binned mean of gdot y is gdot (mean y in the bin),
    # within half a bin width of the centre
    np.testing.assert_allclose(sums / counts, gdot * ybins, atol=gdot * L / 20)


def test_walls_move_and_bulk_follows_affine_drift(make_scene):
    """Glued wall disks move at +-V = +-gdot Ly/2; free disks between them drift at gdot y."""
    rng = np.random.default_rng(3)
    L, n = 20.0, 300
    pos, d = _dilute(n, L, rng, ymax=L / 2 - 1.5)
    xs = np.arange(-L / 2, L / 2, 0.8)
    wall_pos = np.concatenate([np.column_stack([xs, np.full(xs.size, L / 2 + 0.5)]),
                               np.column_stack([xs, np.full(xs.size, -L / 2 - 0.5)])])
    wall = np.concatenate([np.zeros(n), np.ones(xs.size), -np.ones(xs.size)]).astype(np.int8)
    state = State(positions=np.vstack([pos, wall_pos]), diameters=np.concatenate([d, np.ones(2 * xs.size)]),
                  Lx=L, Ly=L, wall=wall)
    gdot, dt, steps = 0.2, 0.01, 200
    spec = make_scene(TINY, n=n, kT=1.0, shear_rate=gdot, noise=True, boundary={"kind": "walls"},
                      observers=[{"kind": "velocity_profile", "bins": 8, "every": 10}],
                      integrator={"kind": "euler_maruyama", "dt": dt})
    sim = Simulation(spec, state=state)
    sim.run(steps=steps)
    moved = sim.positions[n:, 0] - wall_pos[:, 0]
    moved -= L * np.round(moved / L)
    V = gdot * L / 2
    np.testing.assert_allclose(moved, np.sign(wall[n:]) * V * steps * dt, atol=1e-9)
    np.testing.assert_array_equal(sim.positions[n:, 1], wall_pos[:, 1])
    prof = sim.samples["velocity_profile"].values
    sums, counts = prof[:, :8].sum(0), prof[:, 8:].sum(0)
    ok = counts > 0
    ybins = (np.arange(8) + 0.5) / 8 * L - L / 2
    np.testing.assert_allclose((sums / np.where(ok, counts, 1))[ok], gdot * ybins[ok], atol=gdot * L / 16)


def _dense(make_scene, noise, chunk):
    spec = make_scene([{"kind": "harmonic", "kn": 1e4}], n=120, phi=0.8, Pe=0.5, noise=noise,
                      observers=[{"kind": "stress", "every": 3}, {"kind": "contacts", "every": 11}],
                      steps=700, chunk=chunk)
    return Simulation(spec)


def test_athermal_scene_bitwise_reproducible(make_scene):
    a = _dense(make_scene, False, 1000).run(steps=700)
    b = _dense(make_scene, False, 1000).run(steps=700)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.samples["stress"].values, b.samples["stress"].values)


def test_brownian_scene_independent_of_chunk_size(make_scene):
    runs = [_dense(make_scene, True, c).run(steps=700) for c in (1, 7, 1000)]
    for other in runs[1:]:
        np.testing.assert_array_equal(runs[0].positions, other.positions)
        for kind in ("stress", "contacts"):
            np.testing.assert_array_equal(runs[0].samples[kind].values, other.samples[kind].values)
            np.testing.assert_array_equal(runs[0].samples[kind].steps, other.samples[kind].steps)
    assert runs[0].samples["stress"].steps.tolist() == list(range(0, 700, 3))
    # a different seed gives a different trajectory
    spec = runs[0].spec.model_copy(update={"system": runs[0].spec.system.model_copy(update={"seed": 8})})
    assert not np.array_equal(Simulation(spec).run(steps=700).positions, runs[0].positions)


def test_composition_contains_only_the_scene_components(make_scene):
    athermal = Simulation(make_scene([{"kind": "harmonic"}], n=50, phi=0.7, observers=[]))
    src = athermal.composition.source
    assert "noise_kernel" not in src and "noise_batch_kernel" not in src and "kicks" not in src
    assert "samp0" not in src and "buf0" not in src
    assert athermal.composition.components["noise"] == []
    brownian = Simulation(make_scene([{"kind": "harmonic"}], n=50, phi=0.7, noise=True,
                                     observers=[{"kind": "stress"}]))
    src = brownian.composition.source
    assert "noise_batch_kernel(" in src and "buf0" in src and "buf1" not in src
    assert "bnd_stress_weight" not in src  # Lees-Edwards averages over the whole cell
    assert brownian.composition.key != athermal.composition.key


def test_changing_the_shear_rate_mid_run_moves_the_walls_at_the_new_speed(make_scene):
    """sim.gamma_dot = ... between runs: the next run shears at the new rate, walls included."""
    spec = make_scene(TINY, n=60, kT=1.0, shear_rate=0.2, noise=False, boundary={"kind": "walls"},
                      integrator={"kind": "euler_maruyama", "dt": 0.002})
    sim = Simulation(spec)
    wall = sim.state.wall != 0
    x0 = sim.positions[wall, 0].copy()
    sim.run(steps=50)
    sim.gamma_dot = 0.6
    x1 = sim.positions[wall, 0].copy()
    sim.run(steps=50)
    Ly = sim.state.Ly
    for before, after, rate in ((x0, x1, 0.2), (x1, sim.positions[wall, 0], 0.6)):
        moved = after - before
        moved -= sim.state.Lx * np.round(moved / sim.state.Lx)
        np.testing.assert_allclose(np.abs(moved), rate * Ly / 2 * 50 * 0.002, rtol=1e-9)
    with pytest.raises(ValueError, match="gamma_dot must be"):
        sim.gamma_dot = -1.0
