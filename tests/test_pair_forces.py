"""Two- and three-particle checks: analytic forces, Newton's third law, stress formula and signs."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rheosim.plugins.potentials.entropic_math import generalized_entropic_force
from rheosim.runtime.simulation import Simulation

KN = 1.0e4
POTENTIALS = {
    "harmonic": ({"kind": "harmonic", "kn": KN}, lambda r, dij: KN * max(dij - r, 0.0)),
    "entropic_log": ({"kind": "entropic_log", "eps_c": 0.2},
                     lambda r, dij: 1.0 / (r - dij) if r - dij < 0.2 else 0.0),
    "entropic_log_generalized_limit": ({"kind": "entropic_log", "eps_c": 0.2, "form": "generalized_limit"},
                                       lambda r, dij: 1.0 / (r - dij) - 1.0 / r if r - dij < 0.2 else 0.0),
    "generalized_entropic": ({"kind": "generalized_entropic", "kn": KN, "eps_c": 0.2},
                             lambda r, dij: generalized_entropic_force(r, dij, 1.0, KN) if r - dij < 0.2 else 0.0),
}


DT = {"kind": "euler_maruyama", "dt": 1e-6}


def _pair(make_scene, make_snapshot, pot, gap, direction, strain=0.0, across=False):
    """Two disks at gap ``gap`` along ``direction``; ``across``: disk 1 lies beyond y = L/2 and is
    stored through the Lees-Edwards boundary (down by L, back by the offset)."""
    L = 10.0
    d = np.array([1.2, 0.8])
    dij = d.mean()
    r = dij + gap
    u = np.asarray(direction, float) / np.hypot(*direction)
    p0 = np.array([0.3, L / 2 - 0.3 if across else 0.2])
    p1 = p0 + r * u
    if across:
        offset = (strain * L + L / 2) % L - L / 2
        p1 = np.array([(p1[0] - offset + L / 2) % L - L / 2, p1[1] - L])
    state = make_snapshot(np.array([p0, p1]), d, L=L, strain=strain)
    return Simulation(make_scene([pot], integrator=DT), state=state), r, dij, u


@pytest.mark.parametrize("name", POTENTIALS)
@pytest.mark.parametrize("gap", [-0.05, -0.001, 0.002, 0.05, 0.15, 0.25])
def test_two_particle_force_analytic_and_opposite(make_scene, make_snapshot, name, gap):
    pot, exact = POTENTIALS[name]
    if name.startswith("entropic_log") and gap <= 0:
        pytest.skip("the pure log force is undefined in overlap")
    sim, r, dij, u = _pair(make_scene, make_snapshot, pot, gap, (1.0, 0.37))
    f = sim.forces()
    expected = exact(r, dij)
    # disk 1 sits at r0 + r u: a repulsion pushes disk 0 along -u
    np.testing.assert_allclose(f[0], -expected * u, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(f[0], -f[1])
    if expected > 0:
        assert np.dot(f[1], u) > 0


@pytest.mark.parametrize("name", POTENTIALS)
@pytest.mark.parametrize("strain", [0.0, 0.3, 0.5, 2.7])
def test_two_particle_force_across_lees_edwards_boundary(make_scene, make_snapshot, name, strain):
    """A pair straddling the sheared boundary feels exactly the bulk force, at any strain."""
    pot, exact = POTENTIALS[name]
    sim, r, dij, u = _pair(make_scene, make_snapshot, pot, 0.01, (0.4, 1.0), strain=strain, across=True)
    f = sim.forces()
    np.testing.assert_allclose(f[0], -exact(r, dij) * u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(f[1], exact(r, dij) * u, rtol=1e-9, atol=1e-9)


def test_stress_of_two_and_three_disks(make_scene, make_snapshot):
    """S_ab = (1/A) sum F_ij^a r_ij^b; contacts along the compressive axis give tau > 0, P > 0."""
    L = 6.0
    d = np.array([1.0, 1.0, 1.0])
    overlap = 0.01
    r = 1.0 - overlap
    # disk 1 to the upper left of disk 0 along (-1, 1): the compressive axis of u_x = gdot y
    pos = np.array([[0.0, 0.0], [-r / math.sqrt(2), r / math.sqrt(2)], [2.5, 2.5]])
    sim = Simulation(make_scene([{"kind": "harmonic", "kn": KN}], n=3, integrator=DT),
                     state=make_snapshot(pos, d, L=L))
    S = sim.stress()
    f = KN * overlap
    rij = pos[0] - pos[1]
    Fij = f * rij / np.linalg.norm(rij)  # force on 0 from 1, repulsive: along r_0 - r_1
    expected = np.outer(Fij, rij) / L**2
    np.testing.assert_allclose(S, expected, rtol=1e-12)
    tau, P = -S[0, 1], S[1, 1]
    assert tau > 0 and P > 0
    np.testing.assert_allclose(P, f * r / 2 / L**2, rtol=1e-12)
    np.testing.assert_allclose(tau, f * r / 2 / L**2, rtol=1e-12)
    # a third disk touching disk 0 along x adds only to S_xx
    pos3 = pos.copy()
    pos3[2] = [r, 0.0]
    S3 = Simulation(sim.spec, state=make_snapshot(pos3, d, L=L)).stress()
    np.testing.assert_allclose(S3 - S, [[f * r / L**2, 0.0], [0.0, 0.0]], atol=1e-12)
    N1 = S3[0, 0] - S3[1, 1]
    assert N1 > 0


def test_wall_band_stress_counts_the_part_of_each_bond_inside_the_band(make_scene, make_snapshot):
    """Walls average the stress over |y| < b/2: a bond crossing the band edge counts by the
    fraction of its length inside (Irving-Kirkwood slab average)."""
    from rheosim.core.state import State

    L, band_fraction = 8.0, 0.25  # band |y| < 1.0
    overlap = 0.02
    r = 1.0 - overlap
    u = np.array([0.6, 0.8])
    spec = make_scene([{"kind": "harmonic", "kn": KN}], n=2, shear_rate=0.0, integrator=DT,
                      boundary={"kind": "walls", "band_fraction": band_fraction})
    for y0, inside in [(-0.3, 1.0), (0.6, (1.0 - 0.6) / (r * 0.8)), (1.5, 0.0)]:
        pos = np.array([[0.0, y0], [0.0, y0]]) + np.array([[0.0, 0.0], r * u])
        st = State(positions=pos, diameters=[1.0, 1.0], Lx=L, Ly=L)
        S = Simulation(spec, state=st).stress()
        F = KN * overlap * (-u)  # on disk 0 from disk 1
        want = inside * np.outer(F, pos[0] - pos[1]) / (L * band_fraction * L)
        np.testing.assert_allclose(S, want, rtol=1e-12, atol=1e-15)
