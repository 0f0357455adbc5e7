"""Lees-Edwards forces against an O(N^2) sum over explicit, unwrapped images."""
from __future__ import annotations

import numpy as np
import pytest

from rheosim.geometry.packing import periodic_packing
from rheosim.plugins.potentials.entropic_math import generalized_entropic_force
from rheosim.runtime.simulation import Simulation

KN = 1.0e3
EPS = 0.15


def _image_sum(pos, d, L, strain):
    """Force on each disk from every image of every disk: image (m, k) of j sits at
    r_j + (m L + k * strain * L, k L), the unwrapped Lees-Edwards lattice (no offset wrapping)."""
    n = len(d)
    f = np.zeros((n, 2))
    for i in range(n):
        for m in range(-5, 6):  # enough x images to undo a shift of up to 4 L
            for k in (-1, 0, 1):
                img = pos + np.array([m * L + k * strain * L, k * L])
                rij = pos[i] - img
                r = np.hypot(rij[:, 0], rij[:, 1])
                dij = 0.5 * (d[i] + d)
                for j in np.nonzero((r < dij + EPS) & (r > 0))[0]:
                    mag = KN * max(dij[j] - r[j], 0.0)
                    if r[j] - dij[j] < EPS:
                        mag += generalized_entropic_force(r[j], dij[j], 1.0, KN)
                    f[i] += mag * rij[j] / r[j]
    return f


@pytest.mark.parametrize("strain", [0.0, 0.3, 0.5, 2.7])
def test_lees_edwards_forces_equal_explicit_images(make_scene, make_snapshot, strain):
    pk = periodic_packing(60, 0.82, seed=3)
    # squeeze a little so that many pairs overlap and many straddle the boundaries
    pos = pk.positions * 0.985
    L = pk.Lx * 0.985
    spec = make_scene([{"kind": "harmonic", "kn": KN},
                       {"kind": "generalized_entropic", "kn": KN, "eps_c": EPS}],
                      n=60, integrator={"kind": "euler_maruyama", "dt": 1e-6})
    # store positions through the sheared boundary exactly as the simulation does
    state = make_snapshot(pos, pk.diameters, L=L, strain=strain)
    sim = Simulation(spec, state=state)
    got = sim.forces()
    want = _image_sum(pos, pk.diameters, L, strain)
    assert np.abs(want).max() > 10.0  # the configuration is really loaded
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    np.testing.assert_allclose(got.sum(axis=0), 0.0, atol=1e-9 * np.abs(want).max())


def test_forces_invariant_under_translation_and_relabelling(make_scene, make_snapshot):
    pk = periodic_packing(80, 0.84, seed=5)
    spec = make_scene([{"kind": "harmonic", "kn": KN}], n=80,
                      integrator={"kind": "euler_maruyama", "dt": 1e-6})
    strain = 0.37
    base = Simulation(spec, state=make_snapshot(pk.positions, pk.diameters, L=pk.Lx, strain=strain))
    f0, s0 = base.forces(), base.stress()
    L = pk.Lx
    offset = (strain * L + L / 2) % L - L / 2
    # translate by (a, b) and re-wrap through the sheared boundary
    a, b = 1.7, 2.9
    p = pk.positions + [a, b]
    up = p[:, 1] >= L / 2
    p[up, 1] -= L
    p[up, 0] -= offset
    p[:, 0] = (p[:, 0] + L / 2) % L - L / 2
    moved = Simulation(spec, state=make_snapshot(p, pk.diameters, L=L, strain=strain))
    np.testing.assert_allclose(moved.forces(), f0, atol=1e-9)
    np.testing.assert_allclose(moved.stress(), s0, rtol=1e-10)
    perm = np.random.default_rng(0).permutation(80)
    relab = Simulation(spec, state=make_snapshot(pk.positions[perm], pk.diameters[perm], L=L, strain=strain))
    np.testing.assert_allclose(relab.forces(), f0[perm], atol=1e-9)
    np.testing.assert_allclose(relab.stress(), s0, rtol=1e-10)


@pytest.mark.parametrize("integrator", ["euler_maruyama", "heun"])
def test_a_pair_crossing_the_boundary_moves_as_one_in_the_bulk(make_scene, make_snapshot, pair_path, integrator):
    """Translation in y is a symmetry of Lees-Edwards shear: the relative motion of a repelling
    pair that crosses y = Ly/2 equals that of the same pair in the middle of the cell. (Wrapping
    a crossing disk with the offset of the start of the step instead of t + dt would shift it
    by gdot dt Ly in x, here 0.05 d.)"""
    L = 10.0
    gdot = 1.0
    spec = make_scene([{"kind": "harmonic", "kn": 100.0}], shear_rate=gdot, kT=0.0, observers=[],
                      integrator={"kind": integrator, "dt": 0.005})
    rel = {}
    for name, y0 in (("crossing", 0.5 * L - 0.05), ("bulk", 0.0)):
        pos = [[0.3, y0], [0.0, y0 - 0.8]]  # overlapping: the upper disk is pushed up (across)
        sim = Simulation(spec, state=make_snapshot(pos, [1.0, 1.0], L=L, strain=0.37))
        rel[name], wrapped = pair_path(sim, 60, y0)
        assert wrapped == (name == "crossing")  # the upper disk did cross y = Ly/2
    np.testing.assert_allclose(rel["crossing"], rel["bulk"], atol=1e-9)
