"""The near list (rheosim.compose.near): the non-sampling steps of the fixed one-stage loops read a
short list inside the Verlet list, and give the same forces, so the same trajectory, bit for bit.

The trajectory check runs each scene twice from one state: with the stress sampled every 100
steps (the near list's pass on 99 steps of 100) and sampled every step (the observers' pass on
every step, which reads the whole Verlet list and no near list). Any pair the near list missed
would change the positions. The athermal scenes are sheared at Pe = 10, so that the shear alone
wears the near list out every few dozen steps; the Brownian one at Pe = 0.1, where the noise does
(its near lists last less than NEAR_MIN_LIFE, so the loop also drops them and takes the Verlet
list's pass). A refresh 20 times too late fails all three.
"""
from __future__ import annotations

import numpy as np
import pytest

import rheosim
from rheosim.compose import build
from rheosim.neighbours import build_pairs, pair_owners
from rheosim.registry import components
from rheosim.specs import parse_scene


def _scene(noise: bool, every: int, boundary=None, n=300, pe=0.1):
    d = {"system": {"n": n, "phi": 0.8, "kT": 1.0, "Pe": pe, "seed": 7},
         "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "integrator": {"kind": "euler_maruyama"},
         "observers": [{"kind": "stress", "every": every}], "run": {"steps": 1, "chunk": 700}}
    if noise:
        d["noise"] = {"kind": "brownian"}
    if boundary is not None:
        d["boundary"] = boundary
    return d


@pytest.mark.parametrize("noise,boundary,pe", [(False, None, 10.0), (True, None, 0.1), (False, {"kind": "walls"}, 10.0)],
                         ids=["athermal_le_fast", "brownian_le", "athermal_walls_fast"])
def test_near_list_keeps_the_trajectory_bit_for_bit(noise, boundary, pe):
    sparse = rheosim.Simulation(_scene(noise, 100, boundary, pe=pe))
    assert "forces_near(" in sparse.composition.source
    start = sparse.state.copy()
    dense = rheosim.Simulation(_scene(noise, 1, boundary, pe=pe), state=start)
    sparse.run(steps=3000)
    dense.run(steps=3000)
    assert np.array_equal(sparse.state.positions, dense.state.positions)
    # the same stress at the common sampling steps
    s_sparse = sparse.samples["stress"].values
    s_dense = dense.samples["stress"].values[::100]
    assert np.array_equal(s_sparse, s_dense)


def test_near_pass_equals_the_verlet_pass():
    """On one state: forces_near on a fresh near list gives forces_fast's forces and rmin exactly,
    and the near list holds exactly the listed pairs within d_ij + reach + s2, in list order."""
    sim = rheosim.Simulation(_scene(True, 100))
    sim.run(steps=400)
    mod = sim.composition.module
    st = sim.state
    pos, diam = st.positions, st.diameters
    n = diam.size
    Lx, Ly, off = st.Lx, st.Ly, float(sim._box[2])
    start = np.zeros(n + 1, dtype=np.int64)
    nbr = np.zeros(40 * n, dtype=np.int64)
    npairs = build_pairs(pos, diam, Lx, Ly, off, True, sim.reach + sim.spec.run.skin, start, nbr)
    owner = np.empty(npairs, dtype=np.int64)
    pair_owners(start, n, owner)
    p0 = sim.potential_params[0]
    f_fast = np.zeros((n, 2))
    r_fast = mod.forces_fast(pos, diam, owner, nbr, npairs, np.empty(npairs, dtype=np.int64), np.empty((npairs, 4)),
                             f_fast, Lx, Ly, off, sim.reach, p0)
    ni, nj = np.empty(npairs, dtype=np.int64), np.empty(npairs, dtype=np.int64)
    ndij, nrc2, nkeep = np.empty(npairs), np.empty(npairs), np.empty(npairs)
    rowx, rowy = np.zeros(n), np.zeros(n)
    s2 = mod.NEAR_FRACTION * sim.spec.run.skin
    m, dmax = mod.near_refresh(pos, diam, owner, nbr, npairs, Lx, Ly, off, sim.reach, s2, np.zeros((n, 2)),
                               np.zeros((n, 2)), ni, nj, ndij, nrc2, nkeep, rowx, rowy)
    f_near = np.zeros((n, 2))
    bufs = [np.empty(npairs) for _ in range(4)]
    r_near = mod.forces_near(pos, ni, nj, ndij, nrc2, nkeep, m, rowx, rowy, *bufs, f_near, Lx, Ly, off, p0)
    assert np.array_equal(f_near, f_fast) and r_near == r_fast
    assert dmax == 0.0
    # the near list against a direct minimum-image distance of every listed pair
    i, j = owner[:npairs], nbr[:npairs]
    d = pos[i] - pos[j]
    up, dn = d[:, 1] > 0.5 * Ly, d[:, 1] < -0.5 * Ly
    d[up] -= (off, Ly)
    d[dn] += (off, Ly)
    d[:, 0] -= Lx * np.round(d[:, 0] / Lx)
    near = np.hypot(d[:, 0], d[:, 1]) < 0.5 * (diam[i] + diam[j]) + sim.reach + s2
    assert 0 < m < npairs
    assert np.array_equal(ni[:m], i[near]) and np.array_equal(nj[:m], j[near])
    # a row's last pair restarts the running sum
    assert np.array_equal(nkeep[:m] == 0.0, np.append(ni[1:m] != ni[:m - 1], True))


def _components(integrator="euler_maruyama", boundary="lees_edwards"):
    bnd = {"kind": boundary, **({"pressure": 20.0} if boundary == "pressure_walls" else {})}
    spec = parse_scene({"system": {"n": 16, "kT": 1.0, "Pe": 1.0}, "integrator": {"kind": integrator}, "boundary": bnd,
                        "noise": {"kind": "brownian"}, "potentials": [{"kind": "harmonic"}], "run": {"steps": 1}})
    return list(spec.potentials), spec.noise, spec.boundary, spec.integrator, [components("observer")["stress"]()]


@pytest.mark.parametrize("integrator,boundary,kw,used", [
    ("euler_maruyama", "lees_edwards", {}, True),
    ("leimkuhler_matthews", "walls", {}, True),
    ("euler_maruyama", "lees_edwards", {"sort": "cell"}, True),
    ("heun", "lees_edwards", {}, False),  # two passes a step: the second at r* (not covered)
    ("adaptive_heun", "lees_edwards", {}, False),
    ("euler_maruyama", "pressure_walls", {}, False),  # the gap Ly moves
    ("euler_maruyama", "lees_edwards", {"gap_check": True}, False),
    ("euler_maruyama", "lees_edwards", {"parallel": True}, False),
])
def test_near_list_only_where_it_is_covered(integrator, boundary, kw, used):
    source = build(*_components(integrator, boundary), **kw)[0]
    assert ("forces_near(" in source) is used
