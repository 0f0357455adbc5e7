"""The multithreaded CPU loop (run.loop = "parallel"): the same positions and samples, bit for bit,
on one thread and on two; within rounding of the serial loop; refusals name the field."""
from __future__ import annotations

import os

import numba
import numpy as np
import pytest

import rheosim
from rheosim.scene.specs import SpecError

TWO = numba.config.NUMBA_NUM_THREADS >= 2


def scene(loop, threads=None, *, boundary="lees_edwards", integrator="euler_maruyama", sort="none", **run):
    return {"system": {"n": 2200, "phi": 0.8, "kT": 1.0, "Pe": 1.0, "seed": 3},  # 3 move blocks
            "potentials": [{"kind": "harmonic", "kn": 1e4}], "noise": {"kind": "brownian"},
            "boundary": {"kind": boundary}, "integrator": {"kind": integrator},
            "observers": [{"kind": "stress", "every": 40}, {"kind": "contacts", "every": 30}],
            "run": {"steps": 300, "chunk": 130, "loop": loop, "threads": threads, "sort": sort, **run}}


CASES = {"le_em": {}, "walls_lm": {"boundary": "walls", "integrator": "leimkuhler_matthews"},
         "le_em_sorted": {"sort": "cell"},
         # sorted by 'auto' (the parallel loop's default), walls: strips of consecutive disks but the
         # two with the wall disks (stored after the mobile ones)
         "walls_em_auto": {"boundary": "walls", "sort": "auto"}}


# CI runs one of the four (the sorted bulk, also the chunking test's scene there); RHEOSIM_FULL=1 all
SHORT = ("le_em_sorted",)
# steps of the thread-count and chunking runs: 120 in CI (one chunk, against chunks of 37 in the
# chunking test), 300 with RHEOSIM_FULL=1 (the parallel loop's threads contend with the other test
# workers for the cores, so its steps cost more there than their count says)
STEPS = 300 if os.environ.get("RHEOSIM_FULL") == "1" else 120


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_parallel_loop_is_the_same_for_every_thread_count(case):
    if not TWO:
        pytest.skip("Numba has one thread here")
    if case not in SHORT and os.environ.get("RHEOSIM_FULL") != "1":
        pytest.skip("long form: set RHEOSIM_FULL=1 (CI runs le_em_sorted)")
    one = rheosim.Simulation(scene("parallel", 1, **CASES[case])).run(steps=STEPS)
    two = rheosim.Simulation(scene("parallel", 2, **CASES[case])).run(steps=STEPS)
    assert one.parallel and two.parallel
    assert np.array_equal(one.state.positions, two.state.positions)
    for name in ("stress", "contacts"):
        assert np.array_equal(one.samples[name].values, two.samples[name].values)
    # and the serial loop's, to rounding (a half list summed pair by pair against per-disk sums)
    serial = rheosim.Simulation(scene("serial", **CASES[case])).run(steps=STEPS)
    assert np.abs(serial.state.positions - one.state.positions).max() < 1e-10
    s, p = serial.samples["stress"].values, one.samples["stress"].values
    assert np.abs(s - p).max() < 1e-10 * np.abs(s).max()


@pytest.mark.parametrize("change, message", [
    ({"integrator": "heun"}, "integrator 'heun': the parallel loop runs one-stage"),
    ({"boundary": "pressure_walls"}, None),
])
def test_a_scene_the_parallel_loop_cannot_run_is_refused(change, message):
    spec = scene("parallel", **change)
    if change.get("boundary") == "pressure_walls":
        spec["boundary"] = {"kind": "pressure_walls", "pressure": 10.0}
        message = "boundary 'pressure_walls': the parallel loop does not move walls in y"
    with pytest.raises(SpecError, match='run.loop = "parallel": ' + message):
        rheosim.Simulation(spec)


def test_particle_observers_and_too_many_threads_are_refused():
    spec = scene("parallel")
    spec["observers"] = [{"kind": "velocity_profile"}]
    with pytest.raises(SpecError, match="observer 'velocity_profile': the parallel loop runs observers without"):
        rheosim.Simulation(spec)
    with pytest.raises(SpecError, match=r"run.threads = 999: Numba has \d+ threads here"):
        rheosim.Simulation(scene("parallel", 999))


def test_auto_is_serial_below_its_threshold_and_for_scenes_it_cannot_run():
    from rheosim.compose.parallel import PARALLEL_AUTO_MIN_N

    spec = scene("auto")
    assert spec["system"]["n"] < PARALLEL_AUTO_MIN_N
    assert not rheosim.Simulation(spec).parallel
    assert not rheosim.Simulation(scene("serial")).parallel


def _listed_state(n=400, offset=3.7, periodic=True, sort=False):
    """A packing at phi = 0.8 (sorted as the loop sorts it, if ``sort``) and its half pair list
    (list radius r_list) at a Lees-Edwards offset."""
    from rheosim.geometry.neighbours import build_pairs
    from rheosim.geometry.spatial_sort import spatial_order

    spec = scene("serial")
    spec["system"]["n"] = n
    st = rheosim.Simulation(spec).state
    pos, diam = st.positions.copy(), st.diameters.copy()
    if not periodic:  # a band 0.8 of the cell high, as between walls
        keep = np.abs(pos[:, 1]) < 0.4 * st.Ly
        pos, diam = pos[keep], diam[keep]
    extra = 0.3
    r_list = float(diam.max()) + extra
    if sort:
        perm = spatial_order(pos, pos.shape[0], st.Lx, st.Ly, periodic, r_list, False)
        pos, diam = pos[perm], diam[perm]
    start = np.zeros(pos.shape[0] + 1, dtype=np.int64)
    nbr = np.zeros(40 * pos.shape[0], dtype=np.int64)
    count = build_pairs(pos, diam, st.Lx, st.Ly, offset, periodic, extra, start, nbr)
    return pos, st.Ly, start, nbr[:count], r_list


@pytest.mark.parametrize("periodic", [True, False])
def test_strips_of_one_colour_share_no_disk(periodic):
    """The race-freedom of the parallel force pass: the disks of a listed pair lie in one strip or
    adjacent ones (across y = +-Ly/2 when periodic), so strips s and s + 3 touch disjoint disks."""
    from rheosim.geometry.strips import build_strips

    pos, Ly, start, nbr, r_list = _listed_state(periodic=periodic)
    n = pos.shape[0]
    ns, sbase, spair, kfirst, _ = build_strips(pos[:, 1].copy(), n, start, nbr, Ly, periodic, r_list)
    assert ns >= 6 and (ns % 3 == 0 or not periodic)
    # every listed pair once, each strip's pairs in list order
    assert np.array_equal(np.sort(spair), np.arange(start[n]))
    owner = np.repeat(np.arange(n), np.diff(start))
    touched = [set() for _ in range(ns)]
    for s in range(ns):
        ks = spair[sbase[s]:sbase[s + 1]]
        assert np.all(np.diff(ks) > 0)
        touched[s] = set(owner[ks]) | set(nbr[ks])
    for s in range(ns):
        for t in range(s + 1, ns):
            if s % 3 == t % 3:
                assert not touched[s] & touched[t], (s, t)
    # unsorted disks: each strip's pairs are scattered over the list
    assert np.all(kfirst == -1)
    # a list radius below the true one would break the disjointness: the pass then runs as one strip
    ns1, sbase1, spair1, kfirst1, _ = build_strips(pos[:, 1].copy(), n, start, nbr, Ly, periodic, 0.2 * r_list)
    assert ns1 == 1 and np.array_equal(spair1, np.arange(start[n])) and kfirst1[0] == 0


def test_strips_stay_disjoint_with_wall_disks_beyond_the_mobile_band():
    """Between walls the strips' rows span the mobile disks' band; the wall disks, stored after the
    mobile ones and lying beyond it, are clamped into the first and last strips, whose pairs with
    them stay within adjacent strips: strips of one colour still touch disjoint disks."""
    from rheosim.geometry.neighbours import build_pairs
    from rheosim.geometry.strips import build_strips

    pos, Ly, start, nbr, r_list = _listed_state(periodic=False)
    n_mobile = pos.shape[0]
    top, bottom = pos[:, 1].max(), pos[:, 1].min()
    xs = np.arange(-20.0, 20.0, 0.9)
    walls = np.vstack([np.column_stack([xs, np.full(xs.size, top + 0.6)]),
                       np.column_stack([xs + 0.45, np.full(xs.size, bottom - 0.6)])])
    allpos = np.vstack([pos, walls])
    diam = np.ones(allpos.shape[0])
    start = np.zeros(allpos.shape[0] + 1, dtype=np.int64)
    nbr = np.zeros(40 * allpos.shape[0], dtype=np.int64)
    Lx = 2 * float(np.abs(allpos[:, 0]).max()) + 2.0
    count = build_pairs(allpos, diam, Lx, Ly, 0.0, False, 0.3, start, nbr)
    n = allpos.shape[0]
    ns, sbase, spair, kfirst, _ = build_strips(allpos[:, 1].copy(), n_mobile, start, nbr[:count], Ly, False, 1.3)
    assert ns >= 6
    owner = np.repeat(np.arange(n), np.diff(start))
    touched = [set(owner[spair[sbase[s]:sbase[s + 1]]]) | set(nbr[spair[sbase[s]:sbase[s + 1]]]) for s in range(ns)]
    walls_seen = set(range(n_mobile, n)) & set(owner[:count]) | set(range(n_mobile, n)) & set(nbr[:count])
    assert walls_seen and walls_seen <= touched[0] | touched[ns - 1]  # the wall disks' pairs are listed
    for s in range(ns):
        for t in range(s + 3, ns, 3):
            assert not touched[s] & touched[t], (s, t)


@pytest.mark.parametrize("periodic", [True, False])
def test_sorted_disks_make_strips_of_consecutive_disks(periodic):
    """Sorted as the loop's spatial sort sorts them (the same rows of cells), each strip's disks
    are consecutive and its pairs one range of the list, read without the indirection."""
    from rheosim.geometry.strips import build_strips

    pos, Ly, start, nbr, r_list = _listed_state(periodic=periodic, sort=True)
    n = pos.shape[0]
    ns, sbase, spair, kfirst, _ = build_strips(pos[:, 1].copy(), n, start, nbr, Ly, periodic, r_list)
    assert ns >= 6 and np.all(kfirst >= 0)
    assert np.array_equal(spair, np.arange(start[n]))
    assert np.array_equal(kfirst, spair[sbase[:-1]])


# the chunking test's scene: in CI the thread-count test's (its parallel loop is compiled once for
# both; a parallel loop costs about 30 s of a core to compile), with RHEOSIM_FULL=1 the walls with
# Leimkuhler-Matthews (whose parallel loop the thread-count test also runs there)
CHUNKING_CASE = "walls_lm" if os.environ.get("RHEOSIM_FULL") == "1" else SHORT[0]


def test_the_parallel_loop_is_independent_of_the_chunking():
    if not TWO:
        pytest.skip("Numba has one thread here")
    a = rheosim.Simulation(scene("parallel", 2, **CASES[CHUNKING_CASE])).run(steps=STEPS)
    spec = scene("parallel", 2, **CASES[CHUNKING_CASE])
    spec["run"]["chunk"] = 37
    b = rheosim.Simulation(spec).run(steps=STEPS)
    assert np.array_equal(a.state.positions, b.state.positions)
    assert np.array_equal(a.samples["stress"].values, b.samples["stress"].values)


def test_auto_threads_a_large_scene_but_a_sweep_worker_only_with_its_share(monkeypatch):
    """run.loop = 'auto': parallel from PARALLEL_AUTO_MIN_N disks on, serial below and with an
    explicit run.near_list = 'on'; a sweep's pool worker (RHEOSIM_WORKER_THREADS, set by run_sweep to
    cores // workers) keeps to its share, so two workers on 2 cores stay serial instead of
    oversubscribing them. The default stays 'serial' (the same bits on every machine)."""
    from rheosim.compose.parallel import PARALLEL_AUTO_MIN_N
    from rheosim.runtime.parallel_mode import WORKER_THREADS_ENV, parallel_mode
    from rheosim.scene.specs import parse_scene

    if not TWO:
        pytest.skip("Numba has one thread here")
    every = numba.config.NUMBA_NUM_THREADS
    spec = scene("auto")
    spec["run"]["threads"] = None
    parsed = parse_scene(spec)
    assert parallel_mode(parsed, PARALLEL_AUTO_MIN_N, False) == (True, every)
    assert parallel_mode(parsed, PARALLEL_AUTO_MIN_N - 1, False)[0] is False
    near_on = parse_scene({**spec, "run": {**spec["run"], "near_list": "on"}})
    assert parallel_mode(near_on, 10 ** 6, False)[0] is False
    monkeypatch.setenv(WORKER_THREADS_ENV, "1")
    assert parallel_mode(parsed, 10 ** 6, False) == (False, 1)
    explicit = parse_scene({**spec, "run": {**spec["run"], "loop": "parallel"}})
    assert parallel_mode(explicit, 10 ** 6, False) == (True, every)  # asked for: the user's choice
    default = dict(spec["run"])
    del default["loop"]
    assert parse_scene({**spec, "run": default}).run.loop == "serial"


@pytest.fixture(scope="module")
def toys(tmp_path_factory, toy_plugin_module):
    from image_toys import KINDS, TOYS

    with toy_plugin_module(tmp_path_factory.mktemp("toy_images"), "toy_images_boundaries", TOYS, KINDS) as mod:
        yield mod


def test_the_threaded_builders_take_the_shift_from_the_boundary(toys):
    """The parallel loop's list builders (rheosim.geometry.neighbours_par, both stencils), given the
    tilted toy cell's image_shift as the loop gives it (tests/image_toys.py, whose other modes
    tests/test_boundary_images.py checks), hold the O(N^2) reference pairs under the toy's own
    minimum image. Here, beside the parallel loop, so that the threaded builders compile once."""
    from image_toys import N, SKIN, reference, toy_state

    from rheosim.geometry.neighbours_par import build_pairs_half_par, build_pairs_par

    st = toy_state(toys, "toy_tilted")
    want = reference(toys.tilted_minimum_image, st, SKIN)
    shift = toys.tilted_shift(st.Lx, st.Ly, st.offset)
    for build in (build_pairs_par, build_pairs_half_par):
        start = np.zeros(N + 1, dtype=np.int64)
        nbr = np.zeros(64 * N, dtype=np.int64)
        count = build(st.positions, st.diameters, st.Lx, st.Ly, shift, True, SKIN, start, nbr)
        got = {(min(i, int(j)), max(i, int(j))) for i in range(N) for j in nbr[start[i]:start[i + 1]]}
        assert count == len(want) and got == want, build.__name__
