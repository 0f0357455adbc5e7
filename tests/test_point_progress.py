"""A running sweep point's progress file (rheosim.results.point_progress): what it says is the run's
own count (strain = steps gamma_dot dt, the plan of the scene), rheosim status shows it beside the
running point, it goes with the claim, and the run is the same with it as without."""
from __future__ import annotations

import json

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
    sim.on_chunk = PointProgress(store.progress_path(key), scene, wall_before_s=60.0, every_s=0.0)
    inner = sim.on_chunk
    sim.on_chunk = lambda s: (inner(s), seen.append(read_progress(store.progress_path(key))))
    sim.run_scene()
    assert len(seen) >= 3  # one write a chunk (every_s = 0)
    last = seen[-1]
    assert last["scene_steps"] == sim.scene_steps_done and last["step"] == sim.state.step
    assert np.isclose(last["strain_run"], sim.scene_steps_done * sim.gamma_dot * sim.dt)
    assert last["planned"] == {"equilibration_strain": 0.2, "strain": 1.0, "equilibration_steps": 0, "max_strain": 3.0}
    assert last["wall_s"] >= 60.0  # the time before a resumed checkpoint counts
    assert [p["scene_steps"] for p in seen] == sorted(p["scene_steps"] for p in seen)
    text = store.point_status(key).message
    assert store.point_status(key).state == "running"
    assert f"strain {last['strain_run']:.3g} run (0.2 + 1 ... 3 planned)" in text and "min" in text, text
    store.release(key)
    assert not store.progress_path(key).exists() and store.point_status(key).state == "pending"
    # the same run without a progress file: the same trajectory, bit for bit
    plain = rheosim.Simulation(scene)
    plain.run_scene()
    assert np.array_equal(plain.state.positions, sim.state.positions)


def test_an_unsheared_run_counts_steps():
    base = json.loads(json.dumps(BASE))
    base["system"]["Pe"] = 0.0
    base["run"] = {"equilibration_steps": 100, "steps": 900, "chunk": 300}
    del base["precision"]
    scene = parse_scene(base)
    p = {"scene_steps": 600, "strain_run": 0.0, "planned": {"equilibration_steps": 100, "steps": 900,
                                                            "equilibration_strain": 0.0},
         "wall_s": 120.0, "updated": 1000.0}
    assert progress_text(p, now=1030.0) == "step 600 of 1,000, 2 min, updated 30 s ago"
    from rheosim.results.point_progress import planned
    assert planned(scene) == {"equilibration_strain": 0.0, "equilibration_steps": 100, "steps": 900}
