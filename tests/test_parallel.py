"""The multithreaded CPU loop (run.loop = "parallel"): the same positions and samples, bit for bit,
on one thread and on two; within rounding of the serial loop; refusals name the field."""
from __future__ import annotations

import numba
import numpy as np
import pytest

import rheosim
from rheosim.specs import SpecError

TWO = numba.config.NUMBA_NUM_THREADS >= 2


def scene(loop, threads=None, *, boundary="lees_edwards", integrator="euler_maruyama", sort="none", **run):
    return {"system": {"n": 300, "phi": 0.8, "kT": 1.0, "Pe": 1.0, "seed": 3},
            "potentials": [{"kind": "harmonic", "kn": 1e4}], "noise": {"kind": "brownian"},
            "boundary": {"kind": boundary}, "integrator": {"kind": integrator},
            "observers": [{"kind": "stress", "every": 40}, {"kind": "contacts", "every": 30}],
            "run": {"steps": 300, "chunk": 130, "loop": loop, "threads": threads, "sort": sort, **run}}


CASES = {"le_em": {}, "walls_lm": {"boundary": "walls", "integrator": "leimkuhler_matthews"},
         "le_em_sorted": {"sort": "cell"}}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_parallel_loop_is_the_same_for_every_thread_count(case):
    if not TWO:
        pytest.skip("Numba has one thread here")
    one = rheosim.Simulation(scene("parallel", 1, **CASES[case])).run(steps=300)
    two = rheosim.Simulation(scene("parallel", 2, **CASES[case])).run(steps=300)
    assert one.parallel and two.parallel
    assert np.array_equal(one.state.positions, two.state.positions)
    for name in ("stress", "contacts"):
        assert np.array_equal(one.samples[name].values, two.samples[name].values)
    # and the serial loop's, to rounding (a half list summed pair by pair against per-disk sums)
    serial = rheosim.Simulation(scene("serial", **CASES[case])).run(steps=300)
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

    assert 300 < PARALLEL_AUTO_MIN_N
    assert not rheosim.Simulation(scene("auto")).parallel
    assert not rheosim.Simulation(scene("serial")).parallel
