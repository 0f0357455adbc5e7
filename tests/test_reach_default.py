"""The reach check runs by default (run.check_reach = "start"): a plugin potential whose force
reaches beyond its declared reach is caught before the first step, naming it, instead of running
with pairs silently missed; false turns it off."""
from __future__ import annotations

import pytest

import rheosim
from rheosim.simulation import SimulationError

TOY = '''
from typing import Literal

from numba import njit

from rheosim.components import Potential
from rheosim.registry import register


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
'''


@pytest.fixture(scope="module")
def toy(tmp_path_factory, toy_plugin_module):
    with toy_plugin_module(tmp_path_factory.mktemp("toy_reach"), "toy_rheosim_reach", TOY, [("potential", "toy_short_shoulder")]) as module:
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


def test_off_when_asked(toy):
    sim = rheosim.Simulation(_scene(check_reach=False))
    sim.run(steps=100)
    assert sim.state.step == 100
