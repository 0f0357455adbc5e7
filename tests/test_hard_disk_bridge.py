"""Brownian hard disks with the contacts made within a step (issue 19): heyes_melrose_bridge, the
Heyes-Melrose step whose first collision sweep reflects each pair's gap on its Brownian bridge
(the collision step's crossing rule, Integrator.crossing_code).

* Two disks in a periodic box: the contact pressure against the exact P_c A/kT = A/(A - pi d^2) - 1
  at one coarse dt and at half of it, where the plain step is about 11 % and 7.6 % low (its dt^1/2
  bias).
* Without noise the bridge is the plain step (a pair's lowest point is its lower end).
* Lees-Edwards: a pair crossing y = Ly/2 moves as the same pair in the bulk (the start of the step
  is read with the start's image offset).
* The pair exponential is symmetric in the pair, of mean and variance 1, independent of the uniforms.
* A crossing rule that sets no ``ov`` is refused, naming the component.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from rheosim.compose import FragmentError, compose
from rheosim.core.registry import components
from rheosim.core.rng import pair_exponential, seed_key, uniform_pair
from rheosim.core.statistics import mean_with_error
from rheosim.runtime.simulation import Simulation

# the classes through the registry, which loads the built-ins in their own order (importing a
# plugin module first would register it first, and the "give one of ..." lists follow that order)
HardCore = components("potential")["hard_core"]
Brownian = components("noise")["brownian"]
LeesEdwards = components("boundary")["lees_edwards"]
HeyesMelroseBridge = components("integrator")["heyes_melrose_bridge"]
Stress = components("observer")["stress"]

HARD = [{"kind": "hard_core"}]
BRIDGE = "heyes_melrose_bridge"


def _two_disk_pressure(make_scene, make_snapshot, kind: str, dt: float, t_run: float, L: float = 3.0):
    spec = make_scene(HARD, n=2, noise=True, integrator={"kind": kind, "dt": dt, "tolerance": 1e-9},
                      chunk=1_000_000, observers=[{"kind": "stress", "every": 1}])
    spec["system"]["drag"] = 1.0
    sim = Simulation(spec, state=make_snapshot([[0.0, 0.0], [1.5, 0.0]], [1.0, 1.0], L=L))
    sim.run(steps=int(t_run / dt))
    s = sim.samples["stress"].values
    x = 0.5 * (s[:, 0] + s[:, 2]) * L * L
    m = x.size // 5000  # blocks of 5000 steps: longer than the pair's decorrelation at these dt
    return mean_with_error(x[: m * 5000].reshape(m, 5000).mean(axis=1))


def test_two_disks_contact_pressure_is_exact_at_a_coarse_dt(make_scene, make_snapshot):
    """d = 1, drag 1, kT = 1 in a periodic 3 x 3 box: P_c A/kT = 0.5363 exactly. At dt = 2e-3 the
    relative step sqrt(2 D_rel dt) = 0.13 d; the plain step is then about 11 % low (its dt^1/2
    bias, resolved in test_hard_disks at 4e-3). The bridge is exact there within its error, and at
    dt = 1e-3 too (where the plain step is 7.6 % low: docs/validation.md)."""
    L = 3.0
    exact = L * L / (L * L - math.pi) - 1.0
    coarse = _two_disk_pressure(make_scene, make_snapshot, BRIDGE, 2e-3, 3000.0)
    fine = _two_disk_pressure(make_scene, make_snapshot, BRIDGE, 1e-3, 3000.0)
    for est in (coarse, fine):
        assert est.stderr < 0.015 * exact, est
        assert abs(est.mean - exact) < 3 * est.stderr + 0.003 * exact, (est, exact)
    # no dt^1/2 trend: the plain step's bias falls by about 3 % of P from 2e-3 to 1e-3
    assert abs(coarse.mean - fine.mean) < 3 * math.hypot(coarse.stderr, fine.stderr), (coarse, fine)


def test_without_noise_the_bridge_is_the_plain_step(make_scene):
    """kT = 0: the bridge of a pair is the straight line between its ends, whose lowest point is
    the lower end, so the first sweep removes the same overlaps as the plain one (a start inside
    the core counts as at contact): from a soft packing's overlaps, a dense athermal sheared packing
    follows the same path, bit for bit, and feels the same contact stress (the plain step's is read
    at the pair's end separation, the bridge's at contact)."""
    runs = {}
    for kind in ("heyes_melrose", BRIDGE):
        spec = make_scene(HARD, n=100, phi=0.8, kT=0.0, shear_rate=1.0, noise=False,
                          integrator={"kind": kind, "dt": 1e-3, "tolerance": 1e-9},
                          observers=[{"kind": "stress", "every": 10}])
        sim = Simulation(spec)
        sim.run(steps=100)
        runs[kind] = (sim.state.positions.copy(), sim.samples["stress"].values.copy(), sim.integrator_stats)
    (p0, s0, c0), (p1, s1, c1) = runs["heyes_melrose"], runs[BRIDGE]
    assert c0["collision_pushes"] > 1000, c0  # the packing's contacts were resolved
    np.testing.assert_array_equal(p1, p0)
    # the plain step reads a pushed pair's force at its end separation, which later pushes of the
    # step may open beyond contact: 1.6e-4 of the first step's stress (thousands of sweeps), 5e-7 after
    np.testing.assert_allclose(s1[:1], s0[:1], rtol=1e-3)
    np.testing.assert_allclose(s1[1:], s0[1:], rtol=1e-5, atol=1e-9 * np.abs(s0).max())


def test_a_pair_crossing_the_lees_edwards_boundary_moves_as_in_the_bulk(make_scene, make_snapshot, pair_path):
    """Translation in y is a symmetry of Lees-Edwards shear, noise and bridge included (both keyed by
    disk and step): a pair near contact that crosses y = Ly/2 has the relative path of the same pair
    in the middle of the cell. Reading the start of the step with the offset of its end would move a
    crossing pair's start gap by gdot dt Ly, and its bridge with it."""
    L = 10.0
    spec = make_scene(HARD, shear_rate=1.0, kT=1.0, noise=True, observers=[],
                      integrator={"kind": BRIDGE, "dt": 2e-3})
    spec["system"]["drag"] = 1.0
    rel = {}
    for name, y0 in (("crossing", 0.5 * L - 0.3), ("bulk", 0.0)):
        sim = Simulation(spec, state=make_snapshot([[0.2, y0], [0.0, y0 - 1.02]], [1.0, 1.0], L=L, strain=0.37))
        rel[name], wrapped = pair_path(sim, 200, y0)
        assert wrapped == (name == "crossing")
        assert sim.integrator_stats["collision_pushes"] > 10  # the pair touched, on the way
    np.testing.assert_allclose(rel["crossing"], rel["bulk"], atol=1e-9)


def test_the_pair_exponential_is_symmetric_unit_and_independent():
    key = seed_key(3)
    e = np.array([pair_exponential(key, s, 5, 9) for s in range(40_000)])
    assert all(pair_exponential(key, s, 9, 5) == e[s] for s in range(100))
    assert abs(e.mean() - 1.0) < 0.02 and abs(e.var() - 1.0) < 0.05, (e.mean(), e.var())
    other = np.array([pair_exponential(key, s, 5, 10) for s in range(40_000)])
    u = np.array([uniform_pair(key, s, (5 << 32) | 9)[0] for s in range(40_000)])
    assert abs(np.corrcoef(e, other)[0, 1]) < 0.02 and abs(np.corrcoef(e, u)[0, 1]) < 0.02


class _NoSeparation(HeyesMelroseBridge):
    crossing_code = "sep = h0 + h1"


def test_a_crossing_rule_that_sets_no_separation_is_refused():
    with pytest.raises(FragmentError, match="heyes_melrose_bridge.*crossing_code fragment must set ov"):
        compose([HardCore()], Brownian(), LeesEdwards(), _NoSeparation(dt=1e-3), [Stress()])


class _CrossingWithoutCollisions(HeyesMelroseBridge):
    collisions = False


def test_a_crossing_rule_without_a_collision_step_is_refused():
    with pytest.raises(ValueError, match="crossing_code is the first sweep's rule of a collision step"):
        compose([HardCore()], Brownian(), LeesEdwards(), _CrossingWithoutCollisions(dt=1e-3), [Stress()])


def test_only_the_steps_first_collision_call_crosses():
    """The collision step may rebuild the list inside a step and sweep again: that second call
    must not sample the pairs' bridges a second time (their pushes would count twice)."""
    from rheosim.compose.generate import generate_source

    src = generate_source([HardCore()], Brownian(), LeesEdwards(), HeyesMelroseBridge(dt=1e-3), [Stress()])
    calls = [line.strip() for line in src.splitlines() if "collide(" in line and "def collide" not in line]
    assert len(calls) == 2, calls
    assert "pos0, off, True, noise_key, step" in calls[0] and "pos0, off, False, noise_key, step" in calls[1]
