"""A running sweep point's progress file (rheosim.results.point_progress): what it says is the run's
own count (steps of run_scene against the plan of equilibration, least production and the
[precision] budget), rheosim status shows it beside the running point, it goes with the claim,
and the run is the same with it as without."""
from __future__ import annotations

import json
import time

import numpy as np

import rheosim
from rheosim.results.point_progress import PointProgress, progress_text, read_progress
from rheosim.results.store import SweepStore
from rheosim.scene.specs import parse_scene
from rheosim.scene.sweep import parse_sweep

BASE = {"system": {"n": 64, "phi": 0.7, "kT": 1.0, "Pe": 2.0, "seed": 4},
        "potentials": [{"kind": "harmonic", "kn": 2000.0}], "noise": {"kind": "brownian"},
        "observers": [{"kind": "stress", "every": 20}],
        "run": {"equilibration_strain": 0.2, "strain": 1.0, "chunk": 300},
        "precision": {"observable": "tau", "rel_error": 1e-4, "max_strain": 3.0, "check_strain": 0.5}}


def test_the_progress_file_is_the_run_s_own_count_and_status_shows_it(tmp_path):
    store = SweepStore.create_or_open(tmp_path / "s.zarr", parse_sweep({"name": "p", "base": BASE,
                                                                       "grid": {"system.seed": [4]}}))
    key = store.points[0].key
    assert store.claim(key)
    scene = parse_scene(store.points[0].scene)
    seen = []
    sim = rheosim.Simulation(scene)
    writer = PointProgress(store.progress_path(key), started=time.perf_counter(), wall_before_s=60.0, every_s=0.0)
    sim.on_chunk = lambda s: (writer(s), seen.append(read_progress(store.progress_path(key))))
    sim.run_scene()
    assert len(seen) >= 3  # one write a chunk (every_s = 0)
    last = seen[-1]
    assert last["scene_steps"] == sim.scene_steps_done and last["step"] == sim.state.step
    assert np.isclose(last["strain_run"], sim.scene_steps_done * sim.gamma_dot * sim.dt)
    per = sim.steps_for_strain(1.0)
    plan = last["planned"]
    assert plan["equilibration_steps"] == sim.steps_for_strain(0.2)
    assert plan["least_steps"] == sim.steps_for_strain(0.2) + sim.steps_for_strain(1.0)
    assert abs(plan["most_steps"] - (sim.steps_for_strain(0.2) + 3 * per)) <= 1
    assert sim.scene_steps_done == plan["most_steps"]  # the unreachable target: the budget spent
    assert last["wall_s"] >= 60.0  # the time before a resumed checkpoint counts
    assert [p["scene_steps"] for p in seen] == sorted(p["scene_steps"] for p in seen)
    st = store.point_status(key)
    assert st.state == "running"
    assert "strain 3.2 of 1.2 (at most 3.2) run" in st.message and "min" in st.message, st.message
    store.release(key)
    assert not store.progress_path(key).exists() and store.point_status(key).state == "pending"
    # a claim taken over from a dead worker does not show the dead run's news
    store.progress_path(key).write_text(json.dumps(last))
    assert store.claim(key) and not store.progress_path(key).exists()
    store.release(key)
    # the same run without a progress file: the same trajectory, bit for bit
    plain = rheosim.Simulation(scene)
    plain.run_scene()
    assert np.array_equal(plain.state.positions, sim.state.positions)


def test_an_unsheared_run_counts_steps_and_bad_news_is_no_crash():
    base = json.loads(json.dumps(BASE))
    base["system"]["Pe"] = 0.0
    base["run"] = {"equilibration_steps": 100, "steps": 900, "chunk": 300}
    base["precision"] = {"observable": "tau", "rel_error": 0.01, "max_steps": 5000, "check_steps": 500}
    from rheosim.results.point_progress import planned
    plan = planned(rheosim.Simulation(parse_scene(base)))
    assert plan == {"equilibration_steps": 100, "least_steps": 1000, "most_steps": 5100, "steps_per_strain": None}
    p = {"scene_steps": 600, "planned": plan, "wall_s": 120.0, "updated": 1000.0}
    assert progress_text(p, now=1030.0) == "step 600 of 1,000 (at most 5,100), 2 min, updated 30 s ago"
    assert progress_text({"scene_steps": 5}) == "progress unreadable"
    assert progress_text([1, 2]) == "progress unreadable"
