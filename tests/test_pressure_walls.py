"""The imposed-pressure boundary (pressure_walls): walls free in y under a normal stress P.

Checks: mechanical equilibrium (in a static packing the stress in the central band equals the
wall traction P; under steady shear it does so on average), phi as an output (it rises when the
walls compress a loose start), agreement with the fixed-gap walls at the gap the pressure run
settles to (same P, hence the same J, and the same mu), and the refusals.
"""
from __future__ import annotations

import numpy as np
import pytest

from rheosim.core.statistics import mean_with_error
from rheosim.results.io import results_dataset
from rheosim.runtime.simulation import Simulation
from rheosim.scene.specs import SpecError
from rheosim.core.state import State

KN, P, N = 1e3, 1.0, 100  # k_n / P = 1e3
# the observer kinds of the rigid_pressure recipe, in its order (athermal runs), and of the golden
# em_pwalls_harm_noise case (Brownian): these runs are then loops CI compiles anyway
OBS_BAND = [{"kind": "stress", "every": 20}, {"kind": "contacts", "every": 20}, {"kind": "wall_gap", "every": 20},
            {"kind": "velocity_profile", "every": 20, "bins": 8}]
OBS_GOLDEN = [{"kind": "stress", "every": 20}, {"kind": "contacts", "every": 20},
              {"kind": "velocity_profile", "every": 20, "bins": 4}, {"kind": "trajectory", "every": 20_000},
              {"kind": "wall_gap", "every": 20}]


def _spec(shear_rate, boundary=None, observers=None, integrator=None):
    spec = {"system": {"n": N, "phi": 0.75, "kT": 0.0, "shear_rate": shear_rate, "seed": 3},
            "potentials": [{"kind": "harmonic", "kn": KN}],
            "boundary": boundary or {"kind": "pressure_walls", "pressure": P},
            "observers": observers if observers is not None else OBS_BAND,
            "run": {"steps": 1000}}
    if integrator:
        spec["integrator"] = integrator
    return spec


def _estimates(sim):
    S, G = sim.samples["stress"].values, sim.samples["wall_gap"].values
    return (mean_with_error(S[:, 2]), mean_with_error(-S[:, 1]), mean_with_error(G[:, 0]),
            mean_with_error(G[:, 1]))


def test_a_static_packing_under_the_walls_carries_the_imposed_stress():
    """Unsheared, athermal: the walls compress the loose start (phi 0.75) until the disks hold
    them; then the band's S_yy equals P (uniform stress, no body force) and so does the load."""
    sim = Simulation(_spec(0.0))
    phi0 = sim.state.phi
    sim.run(steps=400_000, record=False)
    sim.run(steps=100_000)
    syy, _, gap, load = _estimates(sim)
    assert syy.mean == pytest.approx(P, rel=3e-3), syy
    assert load.mean == pytest.approx(P, rel=3e-3), load
    assert sim.state.phi > phi0 + 0.03  # compressed: phi is an output
    ds = results_dataset(sim)
    assert float(ds["phi_measured"].squeeze()) == pytest.approx(sim.state.phi, abs=2e-3)
    assert ds.attrs["imposed_pressure"] == P
    assert ds["wall_gap_Ly"].attrs["units"] == "d" and ds["wall_gap_wall_load"].attrs["units"] == "E/d^2"
    # the velocity-profile bins follow the gap: their centres span the mean gap
    assert float(ds.y.max() - ds.y.min()) == pytest.approx(gap.mean * 7 / 8, rel=1e-9)


def test_sheared_at_imposed_pressure_agrees_with_fixed_walls_at_its_gap():
    """gamma_dot = 0.01 (J = 0.01): on average S_yy = P in the band. Fixed walls at the mean gap
    of that run (its last state, rescaled affinely to that gap) give the same P and mu."""
    gdot = 0.01
    sim = Simulation(_spec(gdot))
    sim.run(steps=300_000, record=False)
    sim.run(steps=300_000)
    syy, tau, gap, load = _estimates(sim)
    assert abs(syy.mean - P) < 3 * syy.stderr + 0.02 * P, syy
    assert abs(load.mean - P) < 3 * load.stderr + 0.01 * P, load
    # the same disks between walls held at the mean gap
    st = sim.state.copy()
    scale = gap.mean / st.Ly
    mob = st.wall == 0
    st.positions[mob, 1] *= scale
    st.positions[~mob, 1] += st.wall[~mob] * 0.5 * (gap.mean - st.Ly)
    st.area = st.area + st.Lx * (gap.mean - st.Ly)
    st.Ly = gap.mean
    # the same drag zeta as the pressure run (the default follows the packing's phi)
    fixed_spec = _spec(gdot, boundary={"kind": "walls"}, observers=[{"kind": "stress", "every": 20}])
    fixed_spec["system"]["drag"] = sim.zeta
    fixed = Simulation(fixed_spec, state=st)
    assert fixed.zeta == sim.zeta
    fixed.run(steps=100_000, record=False)
    fixed.run(steps=300_000)
    S = fixed.samples["stress"].values
    p_f, tau_f = mean_with_error(S[:, 2]), mean_with_error(-S[:, 1])
    assert abs(p_f.mean - P) < 3 * np.hypot(p_f.stderr, gap.stderr * 10) + 0.05 * P, (p_f, gap)
    mu, mu_f = tau.mean / syy.mean, tau_f.mean / p_f.mean
    err = np.hypot(mu * np.hypot(tau.stderr / tau.mean, syy.stderr / syy.mean),
                   mu_f * np.hypot(tau_f.stderr / tau_f.mean, p_f.stderr / p_f.mean))
    assert abs(mu - mu_f) < 3 * err + 0.02, (mu, mu_f, err)
    assert 0.2 < mu < 0.5  # a dense frictionless packing near J = 0.01


def test_free_walls_close_at_the_rate_of_their_equation():
    """No contact with the walls: dLy/dt = -2 P Lx / zeta_w exactly, each wall taking half."""
    L, p, zw, dt, steps = 10.0, 0.5, 200.0, 0.002, 500
    xs = np.arange(-L / 2, L / 2, 1.0)
    walls = np.concatenate([np.column_stack([xs, np.full(xs.size, L / 2)]),
                            np.column_stack([xs, np.full(xs.size, -L / 2)])])
    pos = np.vstack([[[-1.0, 0.0], [1.0, 0.0]], walls])
    wall = np.concatenate([[0, 0], np.ones(xs.size), -np.ones(xs.size)]).astype(np.int8)
    state = State(pos, np.ones(pos.shape[0]), L, L, wall=wall)
    spec = _spec(0.0, boundary={"kind": "pressure_walls", "pressure": p, "wall_drag": zw},
                 observers=[dict(o, every=10) for o in OBS_BAND],
                 integrator={"kind": "euler_maruyama", "dt": dt})
    spec["system"]["n"] = 2
    sim = Simulation(spec, state=state).run(steps=steps)
    shrink = 2 * p * L / zw * dt * steps
    assert sim.state.Ly == pytest.approx(L - shrink, rel=1e-12)
    np.testing.assert_allclose(sim.positions[2:2 + xs.size, 1], L / 2 - shrink / 2, rtol=1e-12)
    np.testing.assert_allclose(sim.positions[2 + xs.size:, 1], -L / 2 + shrink / 2, rtol=1e-12)
    gaps = sim.samples["wall_gap"].values[:, 0]
    np.testing.assert_allclose(gaps, L - 2 * p * L / zw * dt * sim.samples["wall_gap"].steps, rtol=1e-12)


def test_brownian_disks_push_the_walls_with_their_osmotic_pressure_too():
    """Unsheared Brownian disks at P = 2 kT/d^2: the walls carry the virial S_yy and the osmotic
    n kT (contact theorem), so S_yy + n kT averages to P while S_yy alone falls short by ~25 %."""
    P2 = 2.0
    spec = {"system": {"n": 100, "phi": 0.7, "kT": 1.0, "shear_rate": 0.0, "seed": 4},
            "potentials": [{"kind": "harmonic", "kn": 1e3 * P2}], "noise": {"kind": "brownian"},
            "boundary": {"kind": "pressure_walls", "pressure": P2},
            "observers": OBS_GOLDEN, "run": {"steps": 1000}}
    sim = Simulation(spec)
    sim.run(steps=300_000, record=False)
    sim.run(steps=600_000)
    syy = mean_with_error(sim.samples["stress"].values[:, 2])
    n_kT = sim.state.n_mobile / sim.state.area
    assert abs(syy.mean + n_kT - P2) < 3 * syy.stderr + 0.03 * P2, (syy, n_kT)
    assert P2 - syy.mean > 0.4 and P2 - syy.mean > 5 * syy.stderr


def test_what_the_moving_walls_do_not_support_is_refused():
    with pytest.raises(SpecError, match="adaptive integrator"):
        Simulation(_spec(0.01, integrator={"kind": "adaptive_heun"}))
    with pytest.raises(SpecError, match="wall_gap"):
        Simulation(_spec(0.01, boundary={"kind": "walls"}))
    with pytest.raises(SpecError, match="pressure"):
        Simulation(_spec(0.01, boundary={"kind": "pressure_walls", "pressure": -1.0}))
    with pytest.raises(SpecError, match="pressure"):
        Simulation(_spec(0.01, boundary={"kind": "pressure_walls"}))


def test_the_stiffness_rule_takes_the_imposed_pressure_without_a_run():
    from rheosim.runtime.calibration import calibrated_scene
    from rheosim.scene.specs import parse_scene

    spec = parse_scene({**_spec(0.01, boundary={"kind": "pressure_walls", "pressure": 2.5}),
                        "stiffness": {"kn_over_P": 1e4}})
    scene, record = calibrated_scene(spec)
    assert scene.potentials[0].kn == pytest.approx(2.5e4) and record["calibration_iterations"] == 0


def test_a_wall_too_light_for_the_time_step_is_refused():
    with pytest.raises(SpecError, match=r"wall_drag = 2 is too light .* > 1 .* raise it to at least"):
        Simulation(_spec(0.01, boundary={"kind": "pressure_walls", "pressure": P, "wall_drag": 2.0}))
