"""The near list (rheosim.compose.near, run.near_list): compiled in only where it is asked for or
pays ('auto'), it gives the same forces as the Verlet list's pass, so the same trajectory, bit
for bit; off, the loop's text is the one without it.

The trajectory check runs each scene twice from one state, both with run.near_list = "on": the
stress sampled every 100 steps (the near list's pass on 99 steps of 100) and sampled every step
(the observers' pass on every step, which reads the whole Verlet list and no near list). Any pair
the near list missed would change the positions. Each cold compile of a near-list loop costs
~10 s, so the short form compiles one: athermal Lees-Edwards (the scenes 'auto' compiles it
for), run at Pe = 0.5 (the near lists last hundreds of steps: refreshed at chunk starts, list
rebuilds and by their bound) and at Pe = 10 (the shear alone wears each out in about 40 steps,
so the loop also drops short-lived ones for the Verlet list's pass and tries again). The long
form (RHEOSIM_FULL=1) adds Brownian walls (the wall disks' displacement record) at kT = 1 (the
noise wears the near lists out in fewer than NEAR_MIN_LIFE steps) and at kT = 1e-4 (they last).
A refresh 20 times too late (NEAR_TRIGGER = 20) fails every case.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

import rheosim
from rheosim.compose import build, generate_source
from rheosim.compose.near import NEAR_AUTO_MIN_N, near_mode
from rheosim.geometry.neighbours import build_pairs, pair_owners
from rheosim.core.registry import components
from rheosim.scene.specs import SpecError, parse_scene

NEAR_NAMES = ("forces_near", "near_refresh", "near_on", "NEAR_")
SLOW = [pytest.mark.slow, pytest.mark.skipif(os.environ.get("RHEOSIM_FULL") != "1", reason="long form: RHEOSIM_FULL=1")]


def _scene(noise: bool, every: int, boundary=None, n=300, near="on", **system):
    d = {"system": {"n": n, "phi": 0.8, "kT": 1.0, "Pe": 0.1, "seed": 7, **system},
         "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "integrator": {"kind": "euler_maruyama"},
         "observers": [{"kind": "stress", "every": every}], "run": {"steps": 1, "chunk": 700, "near_list": near}}
    if "shear_rate" in system:
        del d["system"]["Pe"]
    if noise:
        d["noise"] = {"kind": "brownian"}
    if boundary is not None:
        d["boundary"] = boundary
    return d


@pytest.mark.parametrize("noise,boundary,system", [
    (False, None, {"Pe": 0.5}),
    (False, None, {"Pe": 10.0}),  # the loop above, compiled once
    pytest.param(True, {"kind": "walls"}, {}, marks=SLOW),
    pytest.param(True, {"kind": "walls"}, {"kT": 1.0e-4, "shear_rate": 0.05}, marks=SLOW),
], ids=["athermal_le", "athermal_le_fast", "brownian_walls", "brownian_walls_cold"])
def test_near_list_keeps_the_trajectory_bit_for_bit(noise, boundary, system):
    sparse = rheosim.Simulation(_scene(noise, 100, boundary, **system))
    assert sparse.near_list and "forces_near(" in sparse.composition.source
    start = sparse.state.copy()
    dense = rheosim.Simulation(_scene(noise, 1, boundary, **system), state=start)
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
    sim = rheosim.Simulation(_scene(False, 100))  # the athermal Lees-Edwards loop above
    sim.run(steps=400)
    mod = sim.composition.module
    st = sim.state
    pos, diam = st.positions, st.diameters
    n = diam.size
    Lx, Ly, off = st.Lx, st.Ly, float(sim.loop_box[2])
    start = np.zeros(n + 1, dtype=np.int64)
    nbr = np.zeros(40 * n, dtype=np.int64)
    npairs = build_pairs(pos, diam, Lx, Ly, off, True, sim.reach + sim.spec.run.skin, start, nbr)
    owner = np.empty(npairs, dtype=np.int64)
    pair_owners(start, n, owner)
    p0 = sim.potential_params[0]
    f_fast = np.zeros((n, 2))
    r_fast = mod.forces_fast(pos, diam, start, nbr, np.empty((npairs, 2), dtype=np.int64), np.empty((npairs, 4)),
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


@pytest.mark.parametrize("integrator,boundary,kw,why", [
    ("euler_maruyama", "lees_edwards", {}, None),
    ("leimkuhler_matthews", "walls", {}, None),
    ("euler_maruyama", "lees_edwards", {"sort": "cell"}, None),
    ("heun", "lees_edwards", {}, "integrator 'heun' takes two force passes a step"),
    ("adaptive_heun", "lees_edwards", {}, "integrator 'adaptive_heun' is adaptive"),
    ("euler_maruyama", "pressure_walls", {}, "boundary 'pressure_walls' moves its walls in y"),
    ("euler_maruyama", "lees_edwards", {"gap_check": True}, r"the gap check \(run.max_gap_closure\) is on"),
    ("euler_maruyama", "lees_edwards", {"parallel": True}, r"the parallel loop \(run.loop\)"),
])
def test_near_list_only_where_it_is_covered(integrator, boundary, kw, why):
    """The composer emits the near list only when asked (near=True) and only into a loop it
    serves; asked for another, it refuses, saying why. Without it the text has none of it."""
    comps = _components(integrator, boundary)
    plain = build(*comps, **kw)[0]
    assert not any(name in plain for name in NEAR_NAMES)
    if why is None:
        assert "forces_near(" in build(*comps, near=True, **kw)[0]
    else:
        with pytest.raises(ValueError, match="the near list cannot be compiled into this loop: " + why):
            build(*comps, near=True, **kw)


@pytest.mark.parametrize("noise", [False, True], ids=["athermal", "brownian"])
def test_off_and_auto_small_scenes_have_the_loop_without_near_list(noise):
    """A small scene (the test suite's, the recipes' quick modes): 'auto' and 'off' compose the
    same text, the one generate_source gives by default (today's loop), with no near-list code."""
    sources = {}
    for mode in ("auto", "off"):
        sim = rheosim.Simulation(_scene(noise, 100, near=mode, n=300))  # composed, not compiled
        assert sim.near_list is False
        sources[mode] = sim.composition.source
    spec = parse_scene(_scene(noise, 100, near="off"))
    default = generate_source(list(spec.potentials), spec.noise, spec.boundary, spec.integrator, list(spec.observers))
    assert sources["auto"] == sources["off"] == default
    assert not any(name in default for name in NEAR_NAMES)


def test_near_mode_auto_rule_and_refusals():
    """'auto': athermal fixed one-stage CPU loops from NEAR_AUTO_MIN_N disks on; 'on' where the
    near list cannot serve is refused before the run, naming run.near_list and why."""
    def mode(near, n, noise=False, gap=False, parallel=False, **patch):
        d = _scene(noise, 100, near=near)
        for key, value in patch.items():
            d[key] = value
        return near_mode(parse_scene(d), n, gap, parallel)

    assert NEAR_AUTO_MIN_N >= 1000  # the tests' and quick recipes' scenes (N <= 300) never compile it
    assert mode("auto", NEAR_AUTO_MIN_N) is True
    assert mode("auto", NEAR_AUTO_MIN_N - 1) is False
    assert mode("auto", 10 ** 5, noise=True) is False  # Brownian: measured not to pay
    assert mode("auto", 10 ** 5, gap=True) is False
    assert mode("auto", 10 ** 5, parallel=True) is False
    assert mode("auto", 10 ** 5, integrator={"kind": "heun"}) is False
    assert mode("off", 10 ** 5) is False
    assert mode("on", 16, noise=True) is True
    refusals = [({"integrator": {"kind": "heun"}}, "integrator 'heun' takes two force passes a step"),
                ({"integrator": {"kind": "adaptive_heun"}}, "integrator 'adaptive_heun' is adaptive"),
                ({"boundary": {"kind": "pressure_walls", "pressure": 20.0}},
                 "boundary 'pressure_walls' moves its walls in y"),
                ({"gap": True}, r"the gap check \(run.max_gap_closure\) is on"),
                ({"parallel": True}, r"the parallel loop \(run.loop\) has a pass of its own")]
    for patch, why in refusals:
        with pytest.raises(SpecError, match=r'^run.near_list = "on": ' + why + r'.*; use "auto" or "off"$'):
            mode("on", 1000, **patch)


def test_on_refused_by_the_simulation_before_compiling():
    d = _scene(True, 100, n=16, phi=0.5)
    d["integrator"] = {"kind": "heun"}
    with pytest.raises(SpecError, match=r'^run.near_list = "on": integrator \'heun\' takes two force passes'):
        rheosim.Simulation(d)
    d["run"]["near_list"] = "sometimes"
    with pytest.raises(SpecError, match=r"run.near_list"):
        parse_scene(d)
