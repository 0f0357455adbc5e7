"""The gap check (run.max_gap_closure f): a step that closes a gap below (1 - f) of it, or opens it
beyond 1/(1 - f) of it (the mirror image in log g).

Two disks approach nearly head-on in a shear flow under the pure entropic_log force kT/h
(unbounded at contact, so "auto" turns the check on at 0.5). With a step too large for the
stiffness near contact, a step closes the gap by more than half and the run stops with the
check's message, naming the pair, the gaps and a dt that would keep that step under the
fraction; the state kept is the last good one. A small dt runs through the same approach. The
adaptive integrator retries such a step smaller instead of stopping. The check does not change
the arithmetic, and is compiled in only when asked for (and refused for contact-only forces).
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from rheosim.runtime.simulation import Simulation, SimulationError
from rheosim.scene.specs import SpecError
from rheosim.core.state import State

KT, EPS_C, GDOT, L = 1e-3, 0.1, 1.0, 10.0
LOG = [{"kind": "entropic_log", "eps_c": EPS_C}]
START = np.array([[-0.65, 0.1], [0.65, -0.1]])  # relative speed 0.2 d/time along x, gap 0.32 d


def _pair(make_scene, dt, integrator="euler_maruyama", chunk=10, state=None, observers=None, **run):
    integ = {"kind": integrator, "dt": dt}
    spec = make_scene(LOG, n=2, kT=KT, shear_rate=GDOT, integrator=integ, chunk=chunk,
                      observers=[{"kind": "stress", "every": 2}] if observers is None else observers, **run)
    return Simulation(spec, state=state if state is not None else State(START.copy(), np.ones(2), L, L))


def _gap(positions):
    d = positions[0] - positions[1]
    d -= L * np.round(d / L)
    return float(np.hypot(*d) - 1.0)


def test_a_too_large_step_is_stopped_naming_the_pair_and_a_safe_dt(make_scene):
    """dt = 0.01: the gap shrinks by 0.002 d per step until, near contact, a step changes it by
    more than half (here the bounce: the force kT/h throws the pair open to twice its gap)."""
    sim = _pair(make_scene, 0.01)
    assert sim.max_gap_closure == 0.5 and "forces_fast_gap(" in sim.composition.source
    with pytest.raises(SimulationError) as err:
        sim.run(steps=300)
    msg = str(err.value)
    m = re.search(r"stopped at step (\d+): a step (?:closed|opened) the gap of the pair \(0, 1\) from (\S+) d to "
                  r"(\S+) d, by (\d+)% of (?:it|the new gap): more than run.max_gap_closure = 0.5; the largest dt "
                  r"that keeps the change "
                  r"under that fraction is about (\S+) \(now dt = 0.01; change ~ dt for a drift\): lower "
                  r"integrator.dt", msg)
    assert m, msg
    bad, g0, g1, pct, dt_ok = int(m[1]), float(m[2]), float(m[3]), int(m[4]), float(m[5])
    # near contact the step first overshoots: the pair bounces open by a factor 2 (or closes by half)
    assert 0 < min(g0, g1) and max(g0, g1) < 0.01 and pct >= 50 and dt_ok < 0.01
    assert 1 - min(g0, g1) / max(g0, g1) > 0.5
    assert err.value.step == bad
    # the last good state: the start of the chunk holding the bad step (chunks of 10 steps),
    # exactly where an uninterrupted run stands then, with the gap still open
    kept = err.value.state
    assert kept.step == bad - bad % 10 and sim.state.step == kept.step
    ref = _pair(make_scene, 0.01).run(steps=kept.step)
    np.testing.assert_array_equal(kept.positions, ref.positions)
    assert _gap(kept.positions) > 0


def test_the_named_dt_brackets_the_closure_of_that_step(make_scene):
    """In chunks of one step the state kept is the one the bad step started from; one Euler step
    from it with 0.9 of the named dt stays under the fraction, 1.1 of it does not (fraction 0.3:
    the step that breaks it closes 38 %, so the named dt, 0.0079, is well below the dt used)."""
    with pytest.raises(SimulationError) as err:
        _pair(make_scene, 0.01, chunk=1, max_gap_closure=0.3).run(steps=300)
    kept = err.value.state
    assert kept.step == err.value.step
    dt_ok = float(re.search(r"is about (\S+) \(now", str(err.value))[1])
    assert dt_ok < 0.009
    _pair(make_scene, 0.9 * dt_ok, chunk=1, state=kept.copy(), max_gap_closure=0.3).run(steps=1)
    with pytest.raises(SimulationError, match="closed the gap of the pair"):
        _pair(make_scene, 1.1 * dt_ok, chunk=1, state=kept.copy(), max_gap_closure=0.3).run(steps=1)


def test_a_small_step_runs_through_the_same_approach(make_scene):
    sim = _pair(make_scene, 1e-4)
    gaps = []
    for _ in range(30):
        sim.run(steps=1000)
        gaps.append(_gap(sim.positions))
    assert min(gaps) < 2e-3  # the pair came close: the force kT/h balanced the flow there
    assert np.abs(sim.samples["stress"].values).max() > 0  # and the force acted
    # the check reads the positions only: the same run without it, bitwise
    off = _pair(make_scene, 1e-4, max_gap_closure="off")
    assert "gap_scan" not in off.composition.source
    off.run(steps=30_000)
    np.testing.assert_array_equal(off.positions, sim.positions)
    np.testing.assert_array_equal(off.samples["stress"].values, sim.samples["stress"].values)


# a pair side by side along x (no relative flow) at a tiny gap: the force kT/h pushes it open
H_OPEN = 1e-4


def _side_by_side(h):
    return State(np.array([[-0.5 - h / 2, 0.0], [0.5 + h / 2, 0.0]]), np.ones(2), L, L)


@pytest.mark.parametrize("h0", [H_OPEN, 1e-5], ids=["in-range", "thrown-beyond-eps_c"])
@pytest.mark.parametrize("observers", [[], None], ids=["fast-pass", "observer-pass"])
def test_a_step_that_throws_a_pair_open_is_stopped_too(make_scene, observers, h0):
    """One Euler step opens the gap by dt 2 kT/(zeta h); at dt = 0.01 that is ~ 200 times the gap
    (the exact motion, h^2 = h0^2 + 4 kT t/zeta, only doubles it after 3 zeta h0^2/(4 kT)). The check
    is the mirror image of the closing one (g' > g/(1 - f)); from h0 = 1e-5 the pair lands beyond the
    force's range eps_c, and is caught all the same."""
    sim = _pair(make_scene, 0.01, state=_side_by_side(h0), observers=observers)
    with pytest.raises(SimulationError) as err:
        sim.run(steps=10)
    m = re.search(r"a step opened the gap of the pair \(0, 1\) from (\S+) d to (\S+) d, by (\d+)% of the new "
                  r"gap: more than run.max_gap_closure = 0.5; the largest dt that keeps the change under that "
                  r"fraction is about (\S+) \(now", str(err.value))
    assert m, str(err.value)
    g0, g1, dt_ok = float(m[1]), float(m[2]), float(m[4])
    assert g0 == pytest.approx(h0, rel=1e-3) and g1 > 100 * g0 and (g1 > EPS_C) == (h0 < H_OPEN)
    # one Euler step moves the gap linearly in dt: the named dt opens it to 2 h0 exactly
    zeta = sim.zeta
    assert dt_ok == pytest.approx(zeta * h0 ** 2 / (2 * KT), rel=1e-3)
    assert err.value.state.step == 0


def test_the_named_opening_dt_brackets_the_doubling(make_scene):
    state = _side_by_side(H_OPEN)
    with pytest.raises(SimulationError) as err:
        _pair(make_scene, 0.01, chunk=1, state=state.copy(), observers=[]).run(steps=1)
    dt_ok = float(re.search(r"is about (\S+) \(now", str(err.value))[1])
    sim = _pair(make_scene, 0.9 * dt_ok, chunk=1, state=state.copy(), observers=[])
    sim.run(steps=1)
    assert H_OPEN < _gap(sim.positions) < 2 * H_OPEN
    with pytest.raises(SimulationError, match="opened the gap of the pair"):
        _pair(make_scene, 1.1 * dt_ok, chunk=1, state=state.copy(), observers=[]).run(steps=1)


def test_the_adaptive_integrator_follows_the_opening_pair(make_scene):
    """Same start under adaptive_heun: sub-steps shrink to the opening time scale and the gap
    follows the exact sqrt(h0^2 + 4 kT t/zeta) (the pair sits on the x axis: no flow between them)."""
    sim = _pair(make_scene, 0.01, integrator="adaptive_heun", state=_side_by_side(H_OPEN),
                observers=[])
    sim.run(steps=5)
    t = 5 * 0.01
    exact = np.sqrt(H_OPEN ** 2 + 4 * KT * t / sim.zeta)
    assert _gap(sim.positions) == pytest.approx(exact, rel=0.02)
    assert sim.integrator_stats["min_dt"] < 1e-4


@pytest.mark.parametrize("observers", [[], [{"kind": "stress", "every": 1}]], ids=["no-observer", "stress"])
def test_heun_in_a_wall_cell_is_stopped_too(make_scene, observers):
    """The two-stage loop (its second force pass leaves the check alone) between glued walls;
    with the stress sampled, that second pass is the observer pass without the gap bookkeeping
    (forces_plain), and the check is the same."""
    xs = np.arange(-L / 2, L / 2, 1.0)
    walls = np.concatenate([np.column_stack([xs, np.full(xs.size, L / 2 + 0.5)]),
                            np.column_stack([xs, np.full(xs.size, -L / 2 - 0.5)])])
    state = State(np.vstack([START, walls]), np.ones(2 + 2 * xs.size), L, L,
                  wall=np.concatenate([[0, 0], np.ones(xs.size), -np.ones(xs.size)]).astype(np.int8))
    spec = make_scene(LOG, n=2, kT=KT, shear_rate=GDOT, boundary={"kind": "walls"}, observers=observers,
                      integrator={"kind": "heun", "dt": 0.01}, max_gap_closure=0.05)
    sim = Simulation(spec, state=state)
    assert ("forces_plain(" in sim.composition.source) == bool(observers)
    with pytest.raises(SimulationError, match=r"pair \(0, 1\) .* more than run.max_gap_closure = 0.05"):
        sim.run(steps=300)


def test_the_adaptive_integrator_retries_instead_of_stopping(make_scene):
    loose = _pair(make_scene, 0.01, integrator="adaptive_heun", observers=[])
    loose.run(steps=300)
    assert loose.integrator_stats["rejected"] == 0  # at 0.5 no step of this approach is refused
    tight = _pair(make_scene, 0.01, integrator="adaptive_heun", observers=[], max_gap_closure=0.05)
    tight.run(steps=300)
    st = tight.integrator_stats
    assert st["rejected"] > 0 and st["min_dt"] < 0.01, st  # steps refused for their closure, retried
    assert _gap(tight.positions) > 0
    with pytest.raises(SimulationError, match="more than run.max_gap_closure = 0.05"):
        _pair(make_scene, 0.01, observers=[], max_gap_closure=0.05).run(steps=300)


def test_the_check_is_compiled_only_when_it_applies(make_scene):
    def sim(pots, **run):
        return Simulation(make_scene(pots, n=20, phi=0.5, kT=1.0, shear_rate=0.1, observers=[],
                                     integrator={"kind": "euler_maruyama", "dt": 1e-4}, **run))

    generalized = [{"kind": "generalized_entropic", "eps_c": 0.1}]
    assert sim([{"kind": "harmonic"}]).max_gap_closure is None          # auto: bounded forces
    assert sim(generalized).max_gap_closure is None
    assert "gap_scan" not in sim(generalized).composition.source
    assert sim(LOG).max_gap_closure == 0.5                                # auto: unbounded at contact
    assert sim(generalized, max_gap_closure=0.3).max_gap_closure == 0.3
    assert sim(LOG, max_gap_closure="off").max_gap_closure is None
    assert sim(LOG, max_gap_closure=None).max_gap_closure is None
    with pytest.raises(SpecError, match="act only in overlap"):
        sim([{"kind": "harmonic"}], max_gap_closure=0.5)
    with pytest.raises(SpecError, match="max_gap_closure"):
        sim(LOG, max_gap_closure=1.5)
