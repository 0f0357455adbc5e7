"""The reach check runs by default (run.check_reach = "budget": on the start state, then again
whenever the run has spent 100 times a check's time): a plugin potential whose force reaches
beyond its declared reach is caught before the first step, naming it, instead of running with
pairs silently missed, and a violation that appears later is caught later; false turns it off."""
from __future__ import annotations

import numpy as np
import pytest

import rheosim
from rheosim.runtime.simulation import SimulationError

TOY = '''
from typing import Literal

from numba import njit

from rheosim.core.components import Potential
from rheosim.core.registry import register


@njit
def shoulder_force(r, dij, p):
    """A soft shoulder: repulsive 1 kT/d out to a gap of 0.5 d (its true range)."""
    if r < dij + 0.5:
        return p[0]
    return 0.0


@register
class ToyShortShoulder(Potential):
    """The shoulder, declaring a reach of 0 (wrong: its force acts out to a gap of 0.5 d)."""

    kind: Literal["toy_short_shoulder"] = "toy_short_shoulder"
    kernel = shoulder_force

    def parameters(self, ctx):
        return (1.0,)

    def reach(self, ctx):
        return 0.0

    def stiffness(self, ctx):
        return 10.0


@register
class ToyContactOnlyWithReach(Potential):
    """Declares contact_only (the fast passes then test r < d_ij alone) and a reach of 0.2 d: contradictory."""

    kind: Literal["toy_contact_with_reach"] = "toy_contact_with_reach"
    kernel = shoulder_force
    contact_only = True

    def parameters(self, ctx):
        return (1.0,)

    def reach(self, ctx):
        return 0.2

    def stiffness(self, ctx):
        return 10.0
'''


@pytest.fixture(scope="module")
def toy(tmp_path_factory, toy_plugin_module):
    with toy_plugin_module(tmp_path_factory.mktemp("toy_reach"), "toy_rheosim_reach", TOY, [("potential", "toy_short_shoulder"),
                                                                                                   ("potential", "toy_contact_with_reach")]) as module:
        yield module


def _scene(**run):
    return {"system": {"n": 60, "phi": 0.6, "kT": 1.0, "Pe": 1.0, "seed": 1},
            "potentials": [{"kind": "harmonic", "kn": 1000.0}, {"kind": "toy_short_shoulder"}],
            "run": {"steps": 100, **run}}


def test_an_underestimated_reach_is_caught_by_default(toy):
    sim = rheosim.Simulation(_scene())
    with pytest.raises(SimulationError, match=r"run.check_reach: potential 'toy_short_shoulder' \(potentials\[1\]\)"):
        sim.run(steps=100)
    assert sim.state.step == 0  # before the first step


def test_a_contact_only_potential_with_a_reach_is_refused_before_anything_runs(toy):
    """contact_only promises no force beyond contact, on which the fast passes drop every pair
    with r >= d_ij: a potential that also declares a reach would lose its force there unseen."""
    scene = {**_scene(), "potentials": [{"kind": "harmonic", "kn": 1000.0}, {"kind": "toy_contact_with_reach"}]}
    with pytest.raises(ValueError, match="'toy_contact_with_reach' declares contact_only .* reach\\(\\) is 0.2 d"):
        rheosim.Simulation(scene)


def test_off_when_asked(toy):
    sim = rheosim.Simulation(_scene(check_reach=False))
    sim.run(steps=100)
    assert sim.state.step == 100


def _lattice_scene(**run):
    """64 disks of d = 1 on a square lattice of spacing 2.4 (every gap 1.4 d: no pair in the
    shoulder's range at the start), Brownian, so that pairs wander into it later."""
    return {"system": {"n": 64, "phi": 0.136, "kT": 1.0, "Pe": 0.0, "seed": 2, "d_min": 1.0, "d_max": 1.0},
            "potentials": [{"kind": "harmonic", "kn": 1000.0}, {"kind": "toy_short_shoulder"}],
            "noise": {"kind": "brownian"}, "observers": [], "run": {"steps": 200_000, "chunk": 200, **run}}


def _lattice():
    from rheosim.core.state import State

    g = (np.arange(8) - 3.5) * 2.4
    x, y = np.meshgrid(g, g)
    return State(positions=np.c_[x.ravel(), y.ravel()], diameters=np.ones(64), Lx=19.2, Ly=19.2)


@pytest.mark.parametrize("mode", ["budget", "start"])
def test_a_violation_that_appears_later_is_caught_within_the_budget(toy, mode):
    """'budget' checks again once the run has spent 100 times a check's time: the pair that
    wanders into the undeclared range is caught after the start, and the checks cost at most 1 %
    of the run (plus the one check that may come last); 'start' alone misses it."""
    sim = rheosim.Simulation(_lattice_scene(check_reach=mode), state=_lattice())
    if mode == "start":
        sim.run(steps=20_000)
        assert sim.reach_checks == 1
        return
    # long enough for several budget checks however fast the loop is (200 000 steps took 0.28 s
    # here, less than 100 times the first check's 7 ms): the run stops at the first check after
    # the pair has wandered in, so its length costs nothing once the check catches it
    with pytest.raises(SimulationError, match="run.check_reach: potential 'toy_short_shoulder'"):
        sim.run(steps=5_000_000)
    assert 0 < sim.state.step < 5_000_000 and sim.reach_checks >= 2
    last = sim.reach_check_seconds / sim.reach_checks * 3  # one check, generously
    assert sim.reach_check_seconds <= 0.01 * sim.wall_seconds + last, (sim.reach_check_seconds, sim.wall_seconds)
