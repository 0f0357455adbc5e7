"""Spatial sorting (run.sort): a sorted run is the unsorted run to rounding, with every output in
permanent-id order; it is independent of the chunking bit for bit; each disk's noise follows its
id; and the sorted storage order is local in space.

Horizon of the sorted-against-unsorted comparison: the two runs sum the pair forces in different
orders, so they differ by rounding from the first step, and chaos amplifies it. Measured on scenes
like these (300 disks, phi = 0.8, Pe = 0.1, k_n = 10^4, seed 3): the largest position difference is 0 to
1.1e-16 d at 200 steps, 3.6e-15 d at 1000 and 2.8e-14 d at 8000 steps (Lees-Edwards and walls alike),
so at 200 steps a bound of 1e-10 d holds with four orders of margin and still catches any fault of
the permutation (a disk given another's noise or drag moves by ~sqrt(2 kT dt/zeta) ~ 1e-3 d a step).
"""
from __future__ import annotations

import numpy as np
import pytest

import rheosim
from rheosim.compose import build
from rheosim.geometry.neighbours import build_pairs, build_pairs_half
from rheosim.core.registry import components
from rheosim.core.rng import normal_pair, normal_pairs, normal_pairs_at, seed_key
from rheosim.geometry.spatial_sort import SORT_AUTO_MIN_N, locality, sort_mode
from rheosim.scene.specs import SpecError, parse_scene

STEPS = 200
# the observer kinds of the golden cases, in their order (tests/test_golden.py OBS_ALL, sampled at
# other steps): the unsorted runs here are then the golden em_le_harm_noise_all and lm_walls_harm_noise
# loops, which CI compiles once
OBS_LE = [{"kind": "stress", "every": 10}, {"kind": "contacts", "every": 10},
          {"kind": "velocity_profile", "every": 20, "bins": 4}, {"kind": "trajectory", "every": 40}]


def _scene(sort, *, n=300, phi=0.8, boundary=None, integrator="euler_maruyama", observers=OBS_LE, chunk=10_000,
           Pe=0.1, every=1):
    d = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": Pe, "seed": 5},
         "potentials": [{"kind": "harmonic", "kn": 1.0e4}], "noise": {"kind": "brownian"},
         "integrator": {"kind": integrator}, "observers": observers,
         "run": {"steps": STEPS, "chunk": chunk, "sort": sort, "sort_every": every}}
    if boundary is not None:
        d["boundary"] = boundary
    return d


def _run(scene, steps=STEPS):
    sim = rheosim.Simulation(scene)
    start = sim.state.copy()
    sim.run(steps=steps)
    return sim, start


def _image_diff(a, b, Lx):
    d = a - b
    d[:, 0] -= Lx * np.round(d[:, 0] / Lx)  # a disk on the x edge may wrap on the other side
    return d


# (boundary, integrator, sort, sort_every, observers): Heun draws its noise before the rebuild and
# Leimkuhler-Matthews holds the next step's, so the sort must permute those batches as well
CASES = {
    "em_le_cell": (None, "euler_maruyama", "cell", 1, OBS_LE),
    "lm_walls_hilbert": ({"kind": "walls"}, "leimkuhler_matthews", "hilbert", 1, OBS_LE),
    "heun_pwalls_cell_every2": ({"kind": "pressure_walls", "pressure": 20.0}, "heun", "cell", 2,
                                [{"kind": "stress", "every": 10}, {"kind": "wall_gap", "every": 10}]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_sorted_is_unsorted_to_rounding_and_chunk_independent(name):
    boundary, integ, sort, every, obs = CASES[name]
    plain, start = _run(_scene("none", boundary=boundary, integrator=integ, observers=obs))
    srt, start_s = _run(_scene(sort, boundary=boundary, integrator=integ, observers=obs, every=every))
    assert srt.sort == sort and plain.sort == "none"
    assert not np.array_equal(srt.stored_ids, np.arange(srt.stored_ids.size))  # the loop did reorder the disks
    # the state is in id order: the diameters and wall flags as given, the positions the unsorted run's
    np.testing.assert_array_equal(srt.state.diameters, start_s.diameters)
    np.testing.assert_array_equal(srt.state.wall, start_s.wall)
    assert np.abs(_image_diff(srt.state.positions, plain.state.positions, plain.state.Lx)).max() <= 1e-10
    # moved well beyond the bound: the comparison would see a wrong permutation
    assert np.abs(_image_diff(srt.state.positions, start.positions, start.Lx)).max() > 1e-2
    for kind, s in plain.samples.items():
        np.testing.assert_array_equal(srt.samples[kind].steps, s.steps)
        np.testing.assert_allclose(srt.samples[kind].values, s.values, rtol=1e-9, atol=1e-10 * np.abs(s.values).max())
    # the chunking changes nothing, bit for bit (the working order, ids and kicks carried over)
    chunked, _ = _run(_scene(sort, boundary=boundary, integrator=integ, observers=obs, every=every, chunk=23))
    np.testing.assert_array_equal(chunked.state.positions, srt.state.positions)
    np.testing.assert_array_equal(chunked.loop_box, srt.loop_box)
    for kind, s in srt.samples.items():
        np.testing.assert_array_equal(chunked.samples[kind].values, s.values)


def test_trajectory_frames_in_id_order():
    plain, _ = _run(_scene("none"))
    srt, _ = _run(_scene("cell"))
    n = srt.state.n_mobile
    last = srt.samples["trajectory"].values[-1]
    # frame at step 160, 40 steps before the end: each disk's x, y under its id, as unsorted
    np.testing.assert_allclose(last[:2 * n], plain.samples["trajectory"].values[-1][:2 * n], atol=1e-10)
    ds = rheosim.results_dataset(srt)
    np.testing.assert_array_equal(ds["diameters"].values[0, 0], srt.state.diameters[:n])


def test_noise_follows_the_disk_id():
    """Free diffusion, one step: disk j moves by exactly amp * normal_pair(key, 0, j), wherever the sort
    stored it (the packing's order is random, so the first rebuild's sort moves nearly every disk)."""
    sim = rheosim.Simulation(_scene("cell", n=200, phi=0.05, Pe=0.0))
    start = sim.state.copy()
    free = np.all(sim.forces() == 0.0, axis=1)
    sim.run(steps=1)
    moved = np.flatnonzero(sim.stored_ids != np.arange(sim.stored_ids.size))
    assert moved.size > 150
    key = seed_key(5)
    want = np.array([normal_pair(key, 0, j) for j in range(200)]) * sim.noise_amp
    got = _image_diff(sim.state.positions, start.positions, start.Lx)
    assert free.sum() > 150
    np.testing.assert_allclose(got[free], want[free], rtol=0, atol=1e-13)


def test_scrambled_storage_gives_the_same_trajectory():
    """Start the loop from a random storage order (as a permuted ids array): the same physical run."""
    plain, _ = _run(_scene("cell"))
    sim = rheosim.Simulation(_scene("cell"))
    sim.stored_ids[:] = np.random.default_rng(0).permutation(sim.stored_ids.size)
    sim.run(steps=STEPS)
    assert np.abs(_image_diff(sim.state.positions, plain.state.positions, plain.state.Lx)).max() <= 1e-10


@pytest.mark.parametrize("name", ["em_le_cell", "lm_walls_hilbert"])
def test_sorted_order_is_local(name):
    """Mean |i - j| over the listed pairs: ~N/3 in the packing's random order, a few rows of cells
    sorted (measured at N = 3000: 1001 and 992 unsorted; 78 cell order, Lees-Edwards; 94 Hilbert
    order, walls)."""
    boundary, integ, sort, every, obs = CASES[name]
    n = 3000
    got = {}
    for s in ("none", sort):
        sim = rheosim.Simulation(_scene(s, n=n, boundary=boundary, integrator=integ, observers=obs))
        sim.run(steps=1)
        got[s] = locality(sim._start, sim._nbr)
    assert got["none"] > 0.25 * n
    assert got["none"] > 8 * got[sort]


def test_normal_pairs_at():
    key = seed_key(9)
    out, want = np.empty((2500, 2)), np.empty((2500, 2))
    normal_pairs(key, 17, 5, want)
    normal_pairs_at(key, 17, np.arange(2500, dtype=np.int64) + 5, out)
    np.testing.assert_array_equal(out, want)  # ids = arange: today's numbers, bit for bit
    ids = np.random.default_rng(1).permutation(2500)
    normal_pairs_at(key, 17, ids, out)
    np.testing.assert_array_equal(out, [normal_pair(key, 17, j) for j in ids])


def test_sort_mode_and_refusals():
    run = parse_scene(_scene("auto")).run
    assert sort_mode(run, SORT_AUTO_MIN_N - 1, False) == "none"
    assert sort_mode(run, SORT_AUTO_MIN_N, False) == "cell"
    assert sort_mode(run, 10 ** 6, True) == "none"  # auto leaves an adaptive scene unsorted
    assert sort_mode(run, 100, False, parallel=True) == "cell"  # the parallel loop sorts (its strips)
    with pytest.raises(SpecError, match=r"run.sort = 'cell' needs a fixed-step integrator"):
        rheosim.Simulation(_scene("cell", n=20, phi=0.5, integrator="adaptive_heun"))
    with pytest.raises(SpecError, match="sort"):
        parse_scene(_scene("morton"))


def test_unsorted_loop_has_no_sort_code():
    spec = parse_scene(_scene("none"))
    args = (list(spec.potentials), spec.noise, spec.boundary, spec.integrator, list(spec.observers))
    plain, plan = build(*args)
    assert "ids" not in plain and "spatial_order" not in plain and "ids" not in [a.name for a in plan.args]
    srt, plan = build(*args, sort="hilbert")
    owners = {a.name: a.owner for a in plan.args}
    assert owners["ids"] == owners["sort_every"] == "framework: spatial sort"
    assert "noise_batch_kernel(noise_key, step, noise_amp, sz, ids, kicks0)" in srt
    assert "permute_pairs(kicks0, perm)" in srt and "permute_rows(ids, perm)" in srt
    assert "count = build_pairs_half(" in srt and "build_pairs_half" not in plain
    # a noise without batch_kernel_at is drawn disk by disk, with the disk's id
    noise = components("noise")["brownian"]
    bare = type("Bare", (noise,), {"batch_kernel_at": None, "__module__": noise.__module__})
    src, _ = build(args[0], bare(), *args[2:], sort="cell")
    assert "noise_kernel(noise_key, step, ids[i], noise_amp * sz[i])" in src


def test_a_stop_keeps_the_last_good_state_in_id_order():
    """A blow-up stop (run.max_step exceeded by a noise kick) in a sorted run: the same step and the
    same last good state (the start of the failing chunk, in id order) as unsorted."""
    errs = {}
    for sort in ("none", "cell"):
        d = _scene(sort, chunk=20)
        d["run"]["max_step"] = 0.014  # about 4.4 sigma of one step's kick: crossed at step 325
        sim = rheosim.Simulation(d)
        with pytest.raises(rheosim.SimulationError) as err:
            sim.run(steps=1000)
        errs[sort] = (err.value, sim)
    plain, srt = errs["none"][0], errs["cell"][0]
    assert srt.step == plain.step and srt.step > 40
    assert srt.state.step == plain.state.step == 20 * (plain.step // 20)
    assert np.abs(_image_diff(srt.state.positions, plain.state.positions, plain.state.Lx)).max() <= 1e-10
    np.testing.assert_array_equal(errs["cell"][1].state.positions, srt.state.positions)


def _pair_set(builder, pos, diam, Lx, Ly, off, periodic):
    n = diam.size
    start, nbr = np.zeros(n + 1, dtype=np.int64), np.zeros(200 * n, dtype=np.int64)
    count = builder(pos, diam, Lx, Ly, off, periodic, 0.3, start, nbr)
    owner = np.repeat(np.arange(n), np.diff(start))
    pairs = {(min(a, b), max(a, b)) for a, b in zip(owner, nbr[:count])}
    assert count == start[n] == len(pairs)  # each pair once
    return pairs


def test_half_stencil_build_lists_the_same_pairs():
    """The sorted loops' list build (half the cell stencil) against build_pairs (the full one) on random
    states: Lees-Edwards at random offsets, and walls (not periodic in y); dense and dilute, small cells."""
    rng = np.random.default_rng(0)
    for trial in range(24):
        n = int(rng.integers(50, 800))
        Lx, Ly = rng.uniform(5.5, 30.0, 2)
        pos = np.column_stack([rng.uniform(-Lx / 2, Lx / 2, n), rng.uniform(-0.5 * Ly, 0.5 * Ly, n)])
        diam = rng.uniform(0.5, 1.5, n)
        periodic = trial % 3 != 0
        off = rng.uniform(-Lx / 2, Lx / 2) if periodic else 0.0
        want = _pair_set(build_pairs, pos, diam, Lx, Ly, off, periodic)
        assert len(want) > n / 2
        assert _pair_set(build_pairs_half, pos, diam, Lx, Ly, off, periodic) == want
