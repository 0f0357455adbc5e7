"""Brownian hard disks (issue 19): the heyes_melrose integrator with the hard_core potential, and
the framework's collision step behind them (rheosim.compose.collisions).

* Without contacts the step is Euler-Maruyama's, bit for bit (free diffusion and the drift in
  shear are those of the tested integrator).
* The collision step conserves the centre of mass (equal drags: every push has its opposite) and
  leaves no overlap beyond its tolerance, counted in the Dataset.
* Two disks in a periodic box: the contact pressure against the exact P_c A/kT = A/(A - pi d^2) - 1,
  measured at three dt, extrapolated to dt -> 0 with the stated dt^1/2 law (checked by its chi^2).
* The equation of state at phi = 0.3 against the SHY mixture, dt -> 0 by the same law.
* A step it cannot resolve stops with the message; the scenes it cannot run are refused.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import rheosim
from rheosim.analysis.equation_of_state import z_mixture
from rheosim.core.statistics import mean_with_error
from rheosim.analysis.rigid_limit import fit_dt_limit
from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.scene.specs import SpecError

HARD = [{"kind": "hard_core"}]


def _observed(every: int) -> list[dict]:
    """Stress and contacts sampled every ``every`` steps: the observer kinds of the recipes' hard-disk
    sweeps, so that these Brownian Lees-Edwards runs are the one loop CI compiles for them too."""
    return [{"kind": "stress", "every": every}, {"kind": "contacts", "every": every}]


def hm(dt: float, kind: str = "heyes_melrose", **kw) -> dict:
    return {"kind": kind, "dt": dt, **kw}


# the plain step and the one with contacts within a step (tests/test_hard_disk_bridge.py): the
# collision step's guarantees hold for both
KINDS = pytest.mark.parametrize("kind", ["heyes_melrose", "heyes_melrose_bridge"])


def sqrt_dt_limit(dts, values, errors) -> tuple[float, float, float]:
    """(value at dt -> 0, its error, chi^2) of the weighted fit value = a + b dt^1/2."""
    fit = fit_dt_limit(dts, values, errors, "sqrt")
    return fit.q_inf, fit.q_inf_err, fit.chi2


def test_without_contacts_the_step_is_euler_maruyamas(make_scene, make_snapshot):
    """Tiny disks far apart never touch: positions equal euler_maruyama's bit for bit, sheared."""
    pos = [[0.0, 0.0], [2.5, 1.0], [-3.0, -2.0]]
    runs = []
    for pots, integ in ((HARD, hm(1e-3)), ([{"kind": "harmonic", "kn": 10.0}], {"kind": "euler_maruyama", "dt": 1e-3})):
        spec = make_scene(pots, n=3, noise=True, shear_rate=0.5, integrator=integ, observers=_observed(10))
        sim = Simulation(spec, state=make_snapshot(pos, np.full(3, 1e-3), L=8.0)).run(steps=2000)
        runs.append(sim)
    np.testing.assert_array_equal(runs[0].positions, runs[1].positions)
    assert runs[0].integrator_stats["collision_pushes"] == 0


def _pairs_overlap(state, periodic_y: bool = True) -> float:
    """The largest (d_ij - r)/d_ij over all pairs (two wall disks excepted), by brute force with the
    Lees-Edwards images (``periodic_y`` False: the walls' cell, periodic in x only)."""
    p, d = state.positions, state.diameters
    worst = -math.inf
    for i in range(len(d)):
        dx = p[i, 0] - p[:, 0]
        dy = p[i, 1] - p[:, 1]
        k = np.round(dy / state.Ly) if periodic_y else 0.0
        dx = dx - k * state.offset
        dy = dy - k * state.Ly
        dx -= state.Lx * np.round(dx / state.Lx)
        r = np.hypot(dx, dy)
        dij = 0.5 * (d[i] + d)
        ov = (dij - r) / dij
        ov[i] = -math.inf
        if state.wall[i] != 0:
            ov[state.wall != 0] = -math.inf  # the glued wall disks touch each other
        worst = max(worst, float(ov.max()))
    return worst


def test_collisions_keep_the_centre_of_mass_and_leave_no_overlap(make_scene):
    """From the soft packing's overlaps, athermal and unsheared: the first step's collision step
    moves the disks apart without moving their centre of mass (equal drags); after a sheared
    Brownian run no pair overlaps by more than the tolerance, and the counts reach the Dataset."""
    spec = make_scene(HARD, n=120, phi=0.7, kT=0.0, shear_rate=0.0, integrator=hm(1e-4, tolerance=1e-10),
                      observers=[])
    spec["system"]["drag"] = 1.0
    sim = Simulation(spec)
    before = sim.state.positions.copy()
    assert _pairs_overlap(sim.state) > 1e-3  # the packing overlaps
    sim.run(steps=1)
    moved = sim.state.positions - before
    moved[:, 0] -= sim.state.Lx * np.round(moved[:, 0] / sim.state.Lx)
    moved[:, 1] -= sim.state.Ly * np.round(moved[:, 1] / sim.state.Ly)
    assert np.abs(moved).max() > 1e-3
    assert np.abs(moved.mean(axis=0)).max() < 1e-12
    assert _pairs_overlap(sim.state) <= 1e-10 * (1 + 1e-6)
    run = make_scene(HARD, n=120, phi=0.7, noise=True, Pe=1.0, integrator=hm(2e-5), steps=1000,
                     observers=_observed(10))
    sheared = Simulation(run).run_scene()
    assert _pairs_overlap(sheared.state) <= 1e-6 * (1 + 1e-6)
    ds = rheosim.results_dataset(sheared)
    assert ds.attrs["integrator_collision_pushes"] > 0
    assert ds.attrs["integrator_collision_max_sweeps"] >= 1
    assert float(ds.P.values.ravel()[0]) > 0  # the collisions carry a pressure


@KINDS
def test_no_overlap_passes_a_step_even_when_the_list_is_rebuilt_inside_it(make_scene, kind):
    """A skin (0.02 d) thinner than a step's moves (~0.045 d, drag 1): the skin criterion fails in
    most steps, and the collision step rebuilds the list at t + dt and sweeps again until it covers.
    After every step, checked over all pairs by brute force, no overlap is left beyond the
    tolerance (without the rebuilds the same run stops at step 110 on an overlap of 0.3 d_ij)."""
    spec = make_scene(HARD, n=80, phi=0.7, noise=True, Pe=1.0, integrator=hm(1e-3, kind), observers=_observed(10), skin=0.02,
                      chunk=1)
    spec["system"]["drag"] = 1.0
    sim = Simulation(spec)
    sim.run(steps=1)
    worst = []
    for _ in range(150):
        sim.run(steps=1)
        worst.append(_pairs_overlap(sim.state))
    assert max(worst) <= 1e-6 * (1 + 1e-6), max(worst)
    assert sim.integrator_stats["collision_list_rebuilds"] > 100, sim.integrator_stats
    assert sim.integrator_stats["collision_steps"] == 151


@KINDS
def test_between_the_rough_walls_no_disk_enters_a_wall_disk(make_scene, kind):
    """The wall disks do not move in the collision step (mobility 0): a mobile disk is parted from
    them alone, and none overlaps a wall disk after the run; the band's pressure is positive."""
    spec = make_scene(HARD, n=100, phi=0.7, noise=True, Pe=1.0, boundary={"kind": "walls"}, integrator=hm(5e-4, kind),
                      observers=[{"kind": "stress", "every": 10}], steps=2000)
    sim = Simulation(spec)
    walls = sim.state.positions[sim.state.wall != 0].copy()
    sim.run(steps=2000)
    assert _pairs_overlap(sim.state, periodic_y=False) <= 1e-6 * (1 + 1e-6)
    np.testing.assert_array_equal(sim.state.positions[sim.state.wall != 0][:, 1], walls[:, 1])  # walls move in x only
    assert float(rheosim.results_dataset(sim).P.values.ravel()[0]) > 0


def test_two_disks_contact_pressure_is_exact_at_dt_zero(make_scene, make_snapshot):
    """Two disks (d = 1, drag 1, kT = 1) in a periodic 3 x 3 box: Z(A) = A (A - pi d^2), so the
    particle-borne pressure is P_c A/kT = A/(A - pi) - 1 = 0.536. The collision step resolves
    contacts at the end of a step, so the estimate is biased as dt^1/2: three dt, fitted."""
    L = 3.0
    exact = L * L / (L * L - math.pi) - 1.0
    dts, values, errors = (4e-3, 1e-3, 2.5e-4), [], []
    for dt in dts:
        spec = make_scene(HARD, n=2, noise=True, integrator=hm(dt), chunk=1_000_000,
                          observers=_observed(1))
        spec["system"]["drag"] = 1.0
        sim = Simulation(spec, state=make_snapshot([[0.0, 0.0], [1.5, 0.0]], [1.0, 1.0], L=L))
        sim.run(steps=int(2000 / dt))
        s = sim.samples["stress"].values
        est = mean_with_error(0.5 * (s[:, 0] + s[:, 2]) * L * L)
        values.append(est.mean)
        errors.append(est.stderr)
    limit, err, chi2 = sqrt_dt_limit(dts, values, errors)
    assert chi2 < 9.0, (values, errors, chi2)                     # the dt^1/2 law holds (1 dof)
    assert exact - values[0] > 3 * errors[0], (values, exact)      # the bias at the largest dt is resolved
    assert abs(limit - exact) < 3 * err and err < 0.03, (limit, err, exact)


def test_equation_of_state_at_phi_0_3_against_shy(make_scene):
    """N = 100 polydisperse hard disks at phi = 0.3: Z = 1 + P_c A/(N kT) at dt = 4e-4, 1e-4 and
    2.5e-5 (zeta = 1, the Brownian time d^2 zeta/kT = 1), its dt^1/2 law checked by chi^2, and
    its limit against SHY's mixture Z."""
    dts, values, errors = (4e-4, 1e-4, 2.5e-5), [], []
    for dt in dts:
        spec = make_scene(HARD, n=100, phi=0.3, noise=True, integrator=hm(dt), chunk=100_000,
                          observers=_observed(10))
        spec["system"]["drag"] = 1.0
        sim = Simulation(spec)
        sim.run(steps=int(1.0 / dt), record=False)
        sim.run(steps=int(40.0 / dt))
        st = sim.state
        s = sim.samples["stress"].values
        est = mean_with_error(1.0 + 0.5 * (s[:, 0] + s[:, 2]) * st.Lx * st.Ly / st.n_mobile)
        values.append(est.mean)
        errors.append(est.stderr)
    d = st.diameters
    eta = math.pi * float(np.sum(d**2)) / (4 * st.Lx * st.Ly)
    shy = z_mixture(eta, float(d.mean()), float(np.mean(d**2)))
    limit, err, chi2 = sqrt_dt_limit(dts, values, errors)
    assert chi2 < 9.0 and shy - values[0] > 3 * errors[0], (values, errors, chi2, shy)
    assert abs(limit - shy) < 3 * err and err < 0.05, (values, errors, limit, err, shy)


def test_a_step_the_sweeps_cannot_resolve_stops_with_the_remedy(make_scene):
    spec = make_scene(HARD, n=120, phi=0.75, noise=True, integrator=hm(1e-3, max_sweeps=1), observers=_observed(10))
    sim = Simulation(spec)
    with pytest.raises(SimulationError, match="collision step left an overlap .* after integrator.max_sweeps = 1") as err:
        sim.run(steps=50)
    assert "lower integrator.dt" in str(err.value)
    assert err.value.state.step == 0


@pytest.mark.parametrize("change, match", [
    ({"integrator": {"kind": "euler_maruyama", "dt": 1e-4}}, "hard core, which only an integrator with a collision step"),
    ({"run": {"steps": 10, "sort": "cell"}}, "run.sort = 'cell' needs the disks in a fixed order"),
    ({"run": {"steps": 10, "near_list": "on"}}, "near_list"),
    ({"boundary": {"kind": "pressure_walls", "pressure": 10.0}}, "does not see the collisions"),
    ({"integrator": {"kind": "heyes_melrose"}}, "integrator.dt"),
])
def test_scenes_it_cannot_run_are_refused(make_scene, change, match):
    spec = make_scene(HARD, n=30, phi=0.5, noise=True, integrator=hm(1e-4), observers=[])
    spec.update(change)
    with pytest.raises((SpecError, ValueError), match=match):
        Simulation(spec)


def test_record_regression_long_time_diffusion_of_hard_disks_matches_the_soft_limit():
    """docs/validation_diffusion.json (docs/examples/make_validation_diffusion.py, 19 min of one
    core): the analysis of the fixed record, re-run: the hard disks' dt -> 0 limit and the soft
    contacts' k_n -> infinity limit of D_L/D_0 at phi = 0.5, and their agreement (a regression
    test of the analysis on the record, not a replication)."""
    import importlib.util
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    record = json.loads((root / "docs" / "validation_diffusion.json").read_text())
    spec = importlib.util.spec_from_file_location("make_validation_diffusion",
                                                  root / "docs" / "examples" / "make_validation_diffusion.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    again = mod.limits(record["runs"])
    for side in ("hard", "soft"):
        assert again[side]["limit"] == pytest.approx(record[side]["limit"], rel=1e-12)
    assert abs(again["deviation_sigma"]) < 2.0                  # agrees (the record: -1.0 sigma)
    assert again["hard"]["err"] < 0.03 * again["hard"]["limit"]  # resolved to 3 %
    soft = sorted((r for r in record["runs"] if r["kind"] == "soft"), key=lambda r: r["value"])
    assert soft[0]["D_over_D0"] > soft[1]["D_over_D0"]          # softer contacts diffuse faster
