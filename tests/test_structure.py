"""Trajectory observer and structure analysis: non-affine MSD, Lees-Edwards unwrapping, cage
time, g(h). Each test checks physics that a wrong implementation would fail."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rheosim.analysis.structure import (TrajectoryError, cage_time, first_peak, gap_distribution, local_slope,
                                        long_time_diffusion, msd, nonaffine_displacements, time_averaged_positions,
                                        trajectory_arrays, wrap_positions)
from rheosim.results.io import open_results, results_dataset, write_dataset
from rheosim.plugins.boundaries.lees_edwards import le_wrap
from rheosim.runtime.simulation import Simulation


def _free_scene(shear_rate: float) -> dict:
    """200 Brownian disks at phi = 0.002: a disk meets another about 0.3 times in the run, so
    they diffuse freely (D_long/D_0 = 1 - O(phi)); a soft contact keeps encounters harmless."""
    return {"system": {"n": 200, "phi": 0.002, "kT": 1.0, "shear_rate": shear_rate, "seed": 3, "aspect": 0.2},
            "potentials": [{"kind": "harmonic", "kn": 50.0}], "noise": {"kind": "brownian"},
            "integrator": {"kind": "euler_maruyama", "dt": 0.01},
            "observers": [{"kind": "trajectory", "every": 10}, {"kind": "stress", "every": 100}],
            "run": {"steps": 20_000, "max_overlap": 0.9}}


@pytest.fixture(scope="module")
def free_runs():
    return {gd: Simulation(_free_scene(gd)).run_scene() for gd in (0.0, 0.5)}


@pytest.mark.parametrize("shear_rate", [0.0, 0.5])
def test_free_brownian_nonaffine_msd_is_4Dt(free_runs, shear_rate):
    sim = free_runs[shear_rate]
    a = trajectory_arrays(sim)
    D = 1.0 / sim.zeta  # kT / zeta
    if shear_rate > 0:  # the run crossed y = +-Ly/2 and wrapped the offset many times
        assert a["strains"][-1] == pytest.approx(shear_rate * a["times"][-1], rel=1e-9)
        assert (np.abs(np.diff(a["positions"][:, :, 1], axis=0)) > a["Ly"] / 2).sum() > 100
        assert np.ptp(a["offsets"]) > 0.9 * a["Lx"]
    u = nonaffine_displacements(a["positions"], a["times"], a["Lx"], a["Ly"], a["shear_rate"], a["offsets"])
    res = msd(u, a["times"], max_lag=400)
    for k in (0, 9, 99):  # lags 0.1, 1, 10
        ratio = res.msd[k] / (4 * D * res.lags[k])
        assert abs(ratio - 1) < 4 * res.stderr[k] / (4 * D * res.lags[k]) + 0.005, (res.lags[k], ratio)
    sel = slice(9, 200)  # D from a fit through the origin over lags 1..20
    d_fit = np.sum(res.msd[sel] * res.lags[sel]) / np.sum(res.lags[sel] ** 2) / 4
    assert d_fit == pytest.approx(D, rel=0.04)
    t, alpha = local_slope(res.lags, res.msd)
    assert np.all(np.abs(alpha - 1) < 0.1)  # diffusive throughout: no cage
    with pytest.raises(ValueError, match="no inflection"):
        cage_time(res.lags, res.msd)
    if shear_rate > 0:
        # without the affine subtraction the "MSD" is dominated by the flow (grows as t^2 and faster)
        raw = msd(nonaffine_displacements(a["positions"], a["times"], a["Lx"], a["Ly"], 0.0, a["offsets"]),
                  a["times"], max_lag=400)
        assert raw.msd[99] > 100 * res.msd[99]
        # and without the offsets the y-crossings are jumps of the offset: refused, not averaged
        with pytest.raises(TrajectoryError, match="too far apart"):
            nonaffine_displacements(a["positions"], a["times"], a["Lx"], a["Ly"], a["shear_rate"], None)


@pytest.mark.parametrize("shear_rate", [0.0, 0.5])
def test_long_time_diffusion_of_free_disks_is_kT_over_zeta(free_runs, shear_rate):
    """D_L of the nearly free disks (sheared: of their non-affine motion) is D_0 = kT/zeta within
    3 of its errors, and the error is small enough to mean something (< 5 %)."""
    sim = free_runs[shear_rate]
    a = trajectory_arrays(sim)
    u = nonaffine_displacements(a["positions"], a["times"], a["Lx"], a["Ly"], a["shear_rate"], a["offsets"])
    d, err = long_time_diffusion(u, a["times"])
    d0 = 1.0 / sim.zeta
    assert err < 0.05 * d0
    assert abs(d - d0) < 3 * err, (d, err, d0)
    with pytest.raises(TrajectoryError, match="segments"):
        long_time_diffusion(u[:50], a["times"][:50])


def _le_wrap_by_hand(X, Y, Lx, Ly, S):
    """The Lees-Edwards image rule written independently: n_y cells up, x shifted by -n_y S."""
    ny = np.floor((Y + Ly / 2) / Ly)
    x = X - ny * S
    return (x + Lx / 2) % Lx - Lx / 2, Y - ny * Ly


def test_unwrapping_across_the_sheared_y_boundary_is_exact():
    rng = np.random.default_rng(11)
    Lx, Ly, gd, dt, frames, n = 6.0, 5.0, 0.7, 0.1, 2000, 4
    # the rule above is the simulation's own for one crossing
    for X, Y, S in [(1.0, 2.6, 2.2), (-2.9, -2.7, -1.3), (2.95, 2.55, 2.9)]:
        assert np.allclose(_le_wrap_by_hand(np.array(X), np.array(Y), Lx, Ly, S), le_wrap.py_func(X, Y, Lx, Ly, S))
    # true paths: y piecewise linear between frames (so the trapezoid is exact), non-affine xi in x
    dY = rng.normal(0.0, 0.25, (frames - 1, n))
    xi = rng.normal(0.0, 0.15, (frames - 1, n))
    Y = np.vstack([rng.uniform(-2, 2, n), dY]).cumsum(axis=0)
    X = np.zeros_like(Y)
    X[0] = rng.uniform(-3, 3, n)
    for k in range(frames - 1):
        X[k + 1] = X[k] + gd * dt * 0.5 * (Y[k] + Y[k + 1]) + xi[k]
    t = dt * np.arange(frames)
    S = 0.3 + gd * Ly * t  # continuous offset of the image above
    x, y = _le_wrap_by_hand(X, Y, Lx, Ly, S[:, None])
    offsets = (S + Lx / 2) % Lx - Lx / 2  # as the simulation keeps it
    assert np.abs(np.diff(np.floor((Y + Ly / 2) / Ly), axis=0)).sum() > 50  # many crossings, both ways
    u = nonaffine_displacements(np.stack([x, y], -1), t, Lx, Ly, gd, offsets)
    assert np.allclose(u[:, :, 0], np.vstack([np.zeros(n), xi]).cumsum(0), atol=1e-9)
    assert np.allclose(u[:, :, 1], Y - Y[0], atol=1e-9)
    assert np.abs(np.diff(u, axis=0)).max() < 1.25  # continuous: no jump of Ly or of the offset
    # the wrap helper applies the same rule many cells away, with the wrapped offset
    back = wrap_positions(np.stack([X[-1], Y[-1]], -1), Lx, Ly, offsets[-1])
    assert np.allclose(back, np.stack([x[-1], y[-1]], -1), atol=1e-9)
    # a step of more than a quarter of the cell is refused with the reason
    jump = np.stack([x, y], -1)[:3].copy()
    jump[2, 0, 1] = (jump[1, 0, 1] + 0.4 * Ly + Ly / 2) % Ly - Ly / 2
    with pytest.raises(TrajectoryError, match="too far apart"):
        nonaffine_displacements(jump, t[:3], Lx, Ly, gd, offsets[:3])


def _triangular(a=1.1, nx=10, ny=11):
    """A triangular lattice of unit disks (gap a - 1) in a Lees-Edwards cell: with an odd number
    of rows the image above must be shifted by a/2 (mod a) to continue the lattice."""
    Lx, Ly = nx * a, ny * a * math.sqrt(3) / 2
    i, r = np.meshgrid(np.arange(nx), np.arange(ny))
    pos = np.stack([(i + 0.5 * (r % 2)) * a, r * a * math.sqrt(3) / 2], -1).reshape(-1, 2)
    return wrap_positions(pos - [Lx / 2 - 0.1, Ly / 2 - 0.2], Lx, Ly, 0.0, periodic_y=False), Lx, Ly


def test_gap_distribution_of_a_triangular_lattice():
    pos, Lx, Ly = _triangular()
    diam = np.ones(len(pos))
    edges = np.arange(-0.045, 0.5, 0.01)  # 0.1 is a bin centre
    off = 0.55 + 3 * 1.1 - Lx  # a/2 modulo a, wrapped into [-Lx/2, Lx/2)
    h, g = gap_distribution(pos, diam, Lx, Ly, off, bins=edges)
    assert first_peak(h, g) == pytest.approx(0.1, abs=0.005)
    dh = np.diff(edges)
    assert np.sum(g * dh) == pytest.approx(6.0, rel=1e-12)  # six neighbours, all at gap 0.1
    assert np.sum((g * dh)[np.abs(h - 0.1) < 0.005]) == pytest.approx(6.0, rel=1e-12)
    # the wrong offset breaks the lattice across y = +-Ly/2: the check has teeth
    h0, g0 = gap_distribution(pos, diam, Lx, Ly, 0.0, bins=edges)
    assert np.sum((g0 * dh)[np.abs(h0 - 0.1) < 0.005]) < 5.9
    # several configurations (with their offsets) average; a shear of one lattice spacing is
    # the same lattice
    h2, g2 = gap_distribution(np.stack([pos, pos]), diam, Lx, Ly, [off, off + 1.1], bins=edges)
    assert np.allclose(g2, g)
    # the sign of the offset: B's image above, at (x_B + offset, y_B + Ly), touches A with gap 0.1
    L, off2 = 10.0, 2.7
    pair = np.array([[0.0, L / 2 - 0.3], [-off2, -L / 2 + 0.3]])
    hp, gp = gap_distribution(pair, [0.5, 0.5], L, L, off2, bins=edges)
    assert first_peak(hp, gp) == pytest.approx(0.1, abs=0.005) and np.sum(gp * dh) == pytest.approx(1.0)


def test_pair_normalisation_is_one_for_uncorrelated_disks():
    rng = np.random.default_rng(5)
    n, L = 3000, math.sqrt(3000.0)
    pos = rng.uniform(-L / 2, L / 2, (n, 2))
    diam = rng.uniform(0.005, 0.015, n)
    h, g = gap_distribution(pos, diam, L, L, 7.3, bins=25, h_range=(0.5, 3.0), normalization="pair")
    assert np.mean(g) == pytest.approx(1.0, abs=0.02)
    h, gd = gap_distribution(pos, diam, L, L, 7.3, bins=25, h_range=(0.5, 3.0))
    # per disk: the number of neighbours in the annulus, rho pi (r2^2 - r1^2)
    assert np.sum(gd * 0.1) == pytest.approx(math.pi * (3.01**2 - 0.51**2), rel=0.03)


@pytest.mark.parametrize("a, tau1, b", [(0.05, 0.05, 1e-3), (0.05, 0.05, 1e-4), (1.0, 1.0, 0.01), (0.02, 0.2, 2e-3)])
def test_cage_time_of_a_synthetic_plateau(a, tau1, b):
    t = 0.005 * np.arange(1, 40_001)  # lags as an MSD has them: multiples of the frame interval
    m = a * (1 - np.exp(-t / tau1)) + b * t
    fine = np.geomspace(1e-3, 300, 200_001)  # exact inflection of ln M(ln t): the minimum of t M'/M
    slope = fine * (a / tau1 * np.exp(-fine / tau1) + b) / (a * (1 - np.exp(-fine / tau1)) + b * fine)
    exact = fine[np.argmin(slope)]
    assert cage_time(t, m) == pytest.approx(exact, rel=0.10)


def test_cage_time_says_why_there_is_none():
    t = 0.005 * np.arange(1, 40_001)
    with pytest.raises(ValueError, match="no inflection"):
        cage_time(t, 4 * 0.1 * t)  # free diffusion
    m = 0.05 * (1 - np.exp(-t / 0.05)) + 1e-3 * t
    with pytest.raises(ValueError, match="Run longer"):
        cage_time(t[t < 0.3], m[t < 0.3])  # the plateau is not left within the data


def test_dense_brownian_is_caged_and_gaps_peak_near_contact():
    """phi = 0.8, 200 Brownian rigid disks (k_n = 1e4 kT/d^2), unsheared (the paper's g(h))."""
    spec = {"system": {"n": 200, "phi": 0.8, "kT": 1.0, "Pe": 0.0, "seed": 5},
            "potentials": [{"kind": "harmonic", "kn": 1e4}], "noise": {"kind": "brownian"},
            "observers": [{"kind": "trajectory", "every": 20}, {"kind": "stress", "every": 100}],  # the MSD run's loop
            "run": {"steps": 400_000, "equilibration_steps": 2000}}
    sim = Simulation(spec).run_scene()
    a = trajectory_arrays(sim)
    u = nonaffine_displacements(a["positions"], a["times"], a["Lx"], a["Ly"], a["shear_rate"], a["offsets"])
    res = msd(u, a["times"], max_lag=len(a["times"]) // 4, remove_drift=True)
    D0 = 1.0 / sim.zeta
    t, alpha = local_slope(res.lags, res.msd)
    assert alpha.min() < 0.7  # sub-diffusive
    assert res.msd[-1] < 0.5 * 4 * D0 * res.lags[-1]  # far slower than free diffusion
    tc = cage_time(res.lags, res.msd)
    # tc scatters from 2 to 15 over seeds 5-8 at N = 200, so no band on its value; what is checked
    # is what it is: the inflection of ln MSD(ln t), where the local slope is at its minimum
    assert res.lags[0] < tc < res.lags[-1]
    assert np.interp(np.log(tc), np.log(t), alpha) < alpha.min() + 0.05, (tc, alpha.min())
    assert np.interp(tc, res.lags, res.msd) < 0.1  # caged: rms excursion ~ 0.1 d
    avg = time_averaged_positions(a["positions"], a["times"], a["Lx"], a["Ly"], tc, a["shear_rate"],
                                  a["offsets"])
    assert avg.positions.shape[0] >= 3
    h, g = gap_distribution(avg.positions, a["diameters"], a["Lx"], a["Ly"], avg.offsets, bins=110,
                            h_range=(-0.05, 0.5))
    peak = first_peak(h, g)
    assert 0.0 < peak < 0.1
    dh = h[1] - h[0]
    assert 3.0 < np.sum(g[h < 0.1]) * dh < 6.0  # a first shell of 3 to 6 neighbours
    # the averaged configuration has its gaps open: far less weight at overlap than instantaneously
    hi, gi = gap_distribution(a["positions"][::200], a["diameters"], a["Lx"], a["Ly"], a["offsets"][::200],
                              bins=110, h_range=(-0.05, 0.5))
    assert np.sum(g[h < 0]) < 0.3 * np.sum(gi[hi < 0])
    assert g.max() > gi.max()  # and the sharp peak of the paper's Fig. 6c


def test_results_hold_the_trajectory_not_summaries(free_runs, tmp_path):
    sim = free_runs[0.5]
    ds = results_dataset(sim)
    n, frames = sim.state.n_mobile, len(sim.samples["trajectory"].steps)
    assert ds["positions"].dims == ("phi", "Pe", "frame", "disk", "xy")
    assert ds["positions"].shape == (1, 1, frames, n, 2)
    assert not [v for v in ds.data_vars if v.startswith("trajectory_")]  # no 2N summaries
    assert "tau" in ds  # the other observers are untouched
    path = write_dataset(ds, tmp_path / "run.zarr")
    back = trajectory_arrays(open_results(path))
    direct = trajectory_arrays(sim)
    for key in ("positions", "times", "offsets", "strains", "diameters"):
        np.testing.assert_array_equal(back[key], direct[key])
    assert back["shear_rate"] == direct["shear_rate"] and back["Lx"] == direct["Lx"]
    # the frames are start-of-step samples: frame k is step 10 k
    np.testing.assert_allclose(back["times"], 10 * sim.dt * np.arange(frames))


def test_series_only_observer_without_a_layout_keeps_its_raw_table():
    from types import SimpleNamespace
    from typing import ClassVar, Literal

    from rheosim.core.components import Observer

    class Probe(Observer):
        kind: Literal["probe"] = "probe"
        summary: ClassVar[bool] = False

        def values(self, ctx):
            return ["a", "b"]

    smp = SimpleNamespace(names=["a", "b"], steps=np.array([0, 5]), values=np.arange(4.0).reshape(2, 2))
    data, coords = Probe().dataset_variables(smp.steps, smp.values, SimpleNamespace(dt=0.1, context=None))
    assert data["probe_values"][0] == ("phi", "Pe", "probe_sample", "probe_column")
    np.testing.assert_array_equal(data["probe_values"][1][0, 0], smp.values)
    np.testing.assert_allclose(coords["probe_time"][1], [0.0, 0.5])


def test_the_peak_error_matches_the_scatter_of_independent_samples():
    """Noisy g(h) of a Gaussian peak at h0 = 0.05 d (width 0.01 d; noise 30 % per bin and
    configuration): the bootstrap error over 20 configurations
    agrees with the spread of the peak over independent sets of 20 (within 25 %), and one
    configuration gives no error at all."""
    from rheosim.analysis.structure import first_peak_with_error

    rng = np.random.default_rng(5)
    h = np.linspace(0.0, 0.2, 41)  # bins of 0.005 d, two per standard deviation of the peak
    shape = np.exp(-0.5 * ((h - 0.05) / 0.01) ** 2)

    def sample(n):
        return shape[None, :] * (1 + 0.3 * rng.standard_normal((n, h.size)))

    peaks, errs = [], []
    for _ in range(60):
        p, e = first_peak_with_error(h, sample(20), n_boot=200, seed=int(rng.integers(1 << 30)))
        peaks.append(p)
        errs.append(e)
    assert abs(np.mean(peaks) - 0.05) < 0.005
    assert np.median(errs) == pytest.approx(np.std(peaks, ddof=1), rel=0.25)
    p1, e1 = first_peak_with_error(h, sample(1))
    assert np.isfinite(p1) and np.isnan(e1)
