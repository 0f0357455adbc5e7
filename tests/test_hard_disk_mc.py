"""The hard-disk Monte Carlo with virtual compressions (rheosim.validation.hard_disk_mc), the exact
reference of the hard-disk integrator's equation of state at phi >= 0.7: checked itself against
the exact two-disk pressure and against SHY where SHY is accurate (phi = 0.3)."""
from __future__ import annotations

import math

import numpy as np

from rheosim.analysis.equation_of_state import z_mixture
from rheosim.runtime.simulation import Simulation
from rheosim.validation.hard_disk_mc import mc_sweeps, sample_counts, smallest_ratio, virtual_pressure


def test_two_disks_pressure_is_exact():
    """Two disks (d = 1) in a periodic 3 x 3 box: Z - 1 = (A/(A - pi) - 1)/2 exactly."""
    L = 3.0
    xis = (2e-3, 4e-3, 6e-3, 8e-3, 1e-2)
    counts, acc, pos = sample_counts([[0.0, 0.0], [1.5, 0.0]], np.ones(2), L, 300_000, 1, 1.0, 5, xis=xis)
    vp = virtual_pressure(counts, 2, xis=xis)
    exact = (L * L / (L * L - math.pi) - 1.0) / 2.0
    assert abs(vp["Z"] - 1.0 - exact) < 3 * vp["Z_err"] and vp["Z_err"] < 0.02, (vp, exact)
    assert 0.5 < acc < 0.95 and smallest_ratio(pos, np.ones(2), L) >= 1.0


def test_moves_never_overlap_and_the_dilute_fluid_follows_shy():
    """From the soft packing with its overlaps removed (one athermal heyes_melrose step): no sweep
    makes an overlap, and Z at phi = 0.3 (N = 100) agrees with SHY (accurate to ~0.1 % there)."""
    spec = {"system": {"n": 100, "phi": 0.3, "kT": 0.0, "shear_rate": 0.0, "seed": 5, "drag": 1.0},
            "potentials": [{"kind": "hard_core"}], "integrator": {"kind": "heyes_melrose", "dt": 1e-3, "tolerance": 1e-12},
            "observers": [], "run": {"steps": 1, "progress": False}}
    sim = Simulation(spec).run(steps=1)
    st = sim.state
    d, L = st.diameters, st.Lx
    pos = st.positions.copy()
    mc_sweeps(pos, d, L, 500, 0.4, 1)
    counts, acc, pos = sample_counts(pos, d, L, 60_000, 1, 0.4, 100)
    assert smallest_ratio(pos, d, L) >= 1.0 - 1e-12
    vp = virtual_pressure(counts, 100)
    eta = math.pi * float(np.sum(d**2)) / (4 * L * L)
    shy = z_mixture(eta, float(d.mean()), float(np.mean(d**2)))
    assert abs(vp["Z"] - shy) < 3 * vp["Z_err"] and vp["Z_err"] < 0.05, (vp["Z"], vp["Z_err"], shy)
