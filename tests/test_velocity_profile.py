"""The velocity profile with forces (replaces checks that held by construction): in a dense
sheared bulk under Lees-Edwards the measured profile u_x(y) = gdot y + <F_x>/zeta has the imposed
slope within its error (the flow is homogeneous: the binned mean force vanishes), and between
rough walls the bulk shears more slowly than the walls impose (wall slip), resolved and small."""
from __future__ import annotations

import numpy as np
import pytest

import rheosim
from rheosim.core.statistics import block_average


def _bulk_slope(boundary: str, noise: bool, strain: float = 20.0):
    """The bulk shear rate (central 70 % of 10 bins), per sample, block-averaged: (mean, error)."""
    spec = {"system": {"n": 150, "phi": 0.78, "kT": 1.0, "Pe": 1.0, "seed": 5},
            "potentials": [{"kind": "harmonic", "kn": 2000.0}], "boundary": {"kind": boundary},
            "observers": [{"kind": "velocity_profile", "bins": 10, "every": 10}],
            "run": {"equilibration_strain": 1.0, "strain": strain, "chunk": 20000}}
    if noise:
        spec["noise"] = {"kind": "brownian"}
    sim = rheosim.Simulation(spec)
    sim.run_scene()
    v = sim.samples["velocity_profile"].values
    nb = v.shape[1] // 2
    sums, counts = v[:, :nb], v[:, nb:]
    y = (np.arange(nb) + 0.5) / nb * sim.state.Ly - sim.state.Ly / 2
    good = np.abs(y) < 0.35 * sim.state.Ly
    per = sums / np.maximum(counts, 1)
    assert np.all(counts[:, good] > 0)
    slopes = np.array([np.polyfit(y[good], row[good], 1)[0] for row in per])
    est = block_average(slopes)
    # the Dataset's fit to the mean profile is the same number within its error
    ds = rheosim.results_dataset(sim)
    assert abs(float(ds.shear_rate_bulk.values.ravel()[0]) - est.mean) < 2 * est.stderr
    return sim.gamma_dot, est.mean, est.stderr


@pytest.mark.parametrize("noise", [True, False])
def test_dense_lees_edwards_bulk_shears_at_the_imposed_rate(noise):
    """Measured: Brownian 0.9988 +- 0.0036 gdot (20 strains); athermal 0.9947 +- 0.0035 (60 strains;
    at 20 it was 0.9871 +- 0.0046, -2.8 sigma: its slow modes make short runs' errors too small,
    so the athermal case runs 40)."""
    gdot, slope, err = _bulk_slope("lees_edwards", noise, strain=20.0 if noise else 40.0)
    assert err < 0.01 * gdot  # resolves a 3 % inhomogeneity
    assert abs(slope - gdot) < 3 * err, (slope, err)


def test_rough_walls_slip_measured():
    """Athermal, phi = 0.78 between glued rough walls: measured slip 2.8 +- 0.3 % (20 strains)."""
    gdot, slope, err = _bulk_slope("walls", False)
    slip, slip_err = 1 - slope / gdot, err / gdot
    assert slip > 3 * slip_err and slip < 0.1, (slip, slip_err)
