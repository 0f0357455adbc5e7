"""Bit-for-bit pins of every built-in combination (integrator x boundary x noise x observers, the
adaptive integrator, moving walls and the gap check included): a refactor of the composer must
leave positions, samples and summaries exactly as they were (values in tests/golden/loops.json,
recorded from the main before the composer was split into slots).

Each case is a small scene (24 disks) run for a fixed number of steps in several chunks; its
fingerprint is the SHA-256 of the final positions, of every observer's samples and of the
Dataset's summary values (the means, and apart from them their error bars, which change when the
estimator does: the blocking envelope of issue 10 was such a change). Adaptive cases also pin
their accepted and rejected attempts, and every adaptive case but the ``_loose`` one (whose
tolerance never binds, so that it must equal Heun bit for bit) takes rejected steps. A case
that stops (``_trips``: the gap check fires) pins the stop instead: its message, the step it
stopped at and the last good state kept. Cases pin ``system.sizes = "independent"``, the size
sampling they were recorded with.

Record with ``python tests/record_golden.py`` (see there): it refuses under CI and on a tree
that differs from a commit, and prints which keys of which case changed. The test itself
never records.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest

HARM = {"kind": "harmonic", "kn": 2000.0}
GEN = {"kind": "generalized_entropic", "kn": 2000.0, "eps_c": 0.1}
LE = {"kind": "lees_edwards"}
WALLS = {"kind": "walls"}
PWALLS = {"kind": "pressure_walls", "pressure": 20.0}
OBS_ALL = [{"kind": "stress", "every": 3}, {"kind": "contacts", "every": 7},
           {"kind": "velocity_profile", "every": 5, "bins": 4}, {"kind": "trajectory", "every": 50}]
OBS_STRESS = [{"kind": "stress", "every": 2}]


def _case(pots, noise, boundary, integrator, observers, *, phi=0.75, gap="auto", drag="uniform", pe=1.0,
          chunk=None):
    out = {"potentials": pots, "noise": noise, "boundary": boundary, "integrator": integrator,
           "observers": observers, "phi": phi, "gap": gap, "drag": drag, "Pe": pe}
    if chunk is not None:
        out["chunk"] = chunk
    return out


EM = {"kind": "euler_maruyama"}
LM = {"kind": "leimkuhler_matthews"}
HEUN = {"kind": "heun"}
AD = {"kind": "adaptive_heun", "tolerance": 1e-3}
AD_TIGHT = dict(AD, tolerance=1e-5)  # binds on the athermal analogue (815 rejections in 240 steps)
HARD = {"kind": "hard_core"}
HM = {"kind": "heyes_melrose", "dt": 1e-3}
GAP_DT = 1e-5  # the gap check (run.max_gap_closure) on the analogue: a step that keeps it quiet
GAP_TRIP_DT = 2e-5  # ... and one that trips it (Euler-Maruyama, f = 0.5: stops at step 57)
GAP_RETRY_DT = 1e-4  # adaptive, walls, f = 0.9: 23 rejections, all from the gap check (0 with it off)

CASES = {
    "em_le_harm_noise_all": _case([HARM], True, LE, EM, OBS_ALL),
    "em_le_gen_athermal": _case([GEN], False, LE, EM, OBS_ALL),
    "em_le_harm_noise_none": _case([HARM], True, LE, EM, []),
    "em_le_harm_noise_persize": _case([HARM], True, LE, EM, OBS_STRESS, drag="per_size"),
    "lm_le_harm_noise": _case([HARM], True, LE, LM, OBS_ALL),
    "lm_walls_harm_noise": _case([HARM], True, WALLS, LM, OBS_ALL),
    "lm_le_gen_athermal": _case([GEN], False, LE, LM, OBS_STRESS),
    "heun_le_harm_noise": _case([HARM], True, LE, HEUN, OBS_ALL),
    "heun_le_gen_athermal_none": _case([GEN], False, LE, HEUN, []),
    "heun_walls_harm_noise": _case([HARM], True, WALLS, HEUN, OBS_ALL),
    "em_walls_gen_athermal": _case([GEN], False, WALLS, EM, OBS_ALL),
    "em_pwalls_harm_noise": _case([HARM], True, PWALLS, EM, OBS_ALL + [{"kind": "wall_gap", "every": 4}]),
    "heun_pwalls_harm_noise": _case([HARM], True, PWALLS, HEUN, OBS_STRESS + [{"kind": "wall_gap", "every": 4}]),
    "lm_pwalls_gen_athermal": _case([GEN], False, PWALLS, LM, OBS_STRESS + [{"kind": "wall_gap", "every": 4}]),
    "adaptive_le_harm_noise": _case([HARM], True, LE, AD, OBS_ALL),
    "adaptive_le_gen_athermal": _case([GEN], False, LE, AD_TIGHT, OBS_STRESS),
    "adaptive_le_gen_athermal_loose": _case([GEN], False, LE, AD, OBS_STRESS),
    "adaptive_walls_harm_noise": _case([HARM], True, WALLS, AD, OBS_ALL),
    "em_le_gen_athermal_gap": _case([GEN], False, LE, dict(EM, dt=GAP_DT), OBS_ALL, gap=1.0),
    "heun_le_gen_athermal_gap": _case([GEN], False, LE, dict(HEUN, dt=GAP_DT), OBS_STRESS, gap=1.0),
    "heun_walls_gen_athermal_gap_none": _case([GEN], False, WALLS, dict(HEUN, dt=GAP_DT), [], gap=1.0),
    "lm_le_gen_athermal_gap": _case([GEN], False, LE, dict(LM, dt=GAP_DT), OBS_STRESS, gap=1.0),
    "adaptive_le_gen_athermal_gap": _case([GEN], False, LE, dict(AD, dt=GAP_DT), OBS_ALL, gap=0.9),
    "adaptive_walls_gen_athermal_gap": _case([GEN], False, WALLS, dict(AD, dt=GAP_RETRY_DT), OBS_STRESS, gap=0.9),
    "em_le_gen_athermal_gap_trips": _case([GEN], False, LE, dict(EM, dt=GAP_TRIP_DT), OBS_STRESS, gap=0.5, chunk=20),
    "em_le_harm_gen_two_pots": _case([HARM, dict(GEN, kn=500.0)], True, LE, EM, OBS_STRESS),
    # hard disks: the collision step's sweeps (many in the first steps from the soft packing's overlaps)
    "hm_le_hard_noise_all": _case([HARD], True, LE, HM, OBS_ALL, phi=0.78),
    "hm_walls_hard_noise": _case([HARD], True, WALLS, HM, OBS_STRESS),
    "hm_le_hard_noise_dense": _case([HARD], True, LE, dict(HM, dt=2.5e-4), OBS_STRESS, phi=0.82, drag="per_size"),
}

STEPS = 240
CHUNK = 70


def scene(case: dict) -> dict:
    """The scene dict of a case."""
    system = {"n": 24, "phi": case["phi"], "kT": 1.0, "seed": 11, "drag": case["drag"], "sizes": "independent"}
    system["Pe"] = case["Pe"]
    d = {"system": system, "potentials": case["potentials"], "boundary": case["boundary"],
         "integrator": case["integrator"], "observers": case["observers"],
         "run": {"steps": STEPS, "chunk": case.get("chunk", CHUNK), "max_gap_closure": case["gap"]}}
    if case["noise"]:
        d["noise"] = {"kind": "brownian"}
    return d


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:32]


def fingerprint(case: dict) -> dict:
    """Hashes of a case's final positions, samples and summary after STEPS steps."""
    import rheosim
    from rheosim.runtime.simulation import SimulationError

    sim = rheosim.Simulation(scene(case))
    try:
        sim.run(steps=STEPS)
    except SimulationError as err:  # a case that trips a stop pins the stop and the state kept
        return {"stop_message": str(err), "stop_step": repr(err.step), "kept_step": repr(err.state.step),
                "positions": _digest(err.state.positions), "sim_positions": _digest(sim.state.positions)}
    out = {"positions": _digest(sim.state.positions), "box": _digest(sim.loop_box)}
    stats = sim.integrator_stats
    if "accepted" in stats:
        out["attempts"] = f"accepted={stats['accepted']},rejected={stats['rejected']}"
    if "collision_pushes" in stats:  # a hard-core integrator's collision step: its pushes and sweeps
        out["collisions"] = (f"pushes={stats['collision_pushes']},sweeps_per_step={stats['collision_sweeps_per_step']!r},"
                             f"max_sweeps={stats['collision_max_sweeps']},rebuilds={stats['collision_list_rebuilds']}")
    for name, s in sorted(sim.samples.items()):
        out[f"samples.{name}"] = _digest(s.steps, s.values)
    ds = rheosim.results_dataset(sim)
    summary = sorted(v for v in ds.data_vars if ds[v].ndim <= 2 and "sample" not in ds[v].dims
                     and ds[v].dtype.kind == "f" and not v.endswith("_seconds") and v != "steps_per_second")
    # the *_sys estimates are a function of the means and the package's stiffness table
    # (tests/test_stiffness_systematics.py), not of the trajectory: not pinned here
    means = [v for v in summary if not v.endswith(("_err", "_sys"))]
    out["summary"] = _digest(*[ds[v].values for v in means])
    out["summary_names"] = ",".join(means)
    out["summary_errors"] = _digest(*[ds[v].values for v in summary if v.endswith("_err")])
    out["first_position"] = repr(float(sim.state.positions[0, 0]))
    return out




GOLDEN = Path(__file__).parent / "golden" / "loops.json"


def recorded() -> dict:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(CASES))
def test_bitwise_as_recorded(name):
    want = recorded().get(name)
    assert want is not None, f"no record for {name}: run python tests/record_golden.py {name}"
    got = fingerprint(CASES[name])
    changed = sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))
    assert not changed, f"{name}: {', '.join(changed)} differ from tests/golden/loops.json"


def test_records_match_cases():
    assert sorted(recorded()) == sorted(CASES)


@pytest.mark.parametrize("name", sorted(n for n in CASES if CASES[n]["integrator"]["kind"] == "adaptive_heun"))
def test_adaptive_cases_pin_rejections(name):
    """Every adaptive case takes rejected steps (its tolerance or the gap check binds), except the
    _loose one, whose tolerance never binds: that one must then equal Heun bit for bit."""
    attempts = dict(kv.split("=") for kv in recorded()[name]["attempts"].split(","))
    accepted, rejected = int(attempts["accepted"]), int(attempts["rejected"])
    if name.endswith("_loose"):
        assert rejected == 0 and accepted == STEPS
        assert recorded()[name]["positions"] == recorded()["heun_le_gen_athermal_none"]["positions"]
    else:
        assert rejected > 0 and accepted >= STEPS


def test_gap_retry_case_rejects_through_the_gap_check():
    """The walls gap case's rejections all come from the gap check: with it off, none."""
    case = dict(CASES["adaptive_walls_gen_athermal_gap"], gap="off")
    import rheosim

    sim = rheosim.Simulation(scene(case))
    sim.run(steps=STEPS)
    assert sim.integrator_stats["rejected"] == 0


def test_trip_case_stops_at_the_gap_check():
    rec = recorded()["em_le_gen_athermal_gap_trips"]
    assert "run.max_gap_closure = 0.5" in rec["stop_message"]
    step, kept = int(rec["stop_step"]), int(rec["kept_step"])
    chunk = CASES["em_le_gen_athermal_gap_trips"]["chunk"]
    assert 0 < kept < step < STEPS and kept % chunk == 0 and step - kept <= chunk
    assert rec["positions"] == rec["sim_positions"]  # the simulation keeps the last good state


def _recorder():
    import importlib.util

    spec = importlib.util.spec_from_file_location("record_golden", Path(__file__).parent / "record_golden.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_recording_refuses_under_ci_and_on_a_dirty_tree():
    rec = _recorder()

    assert "CI" in rec.refusal({"CI": "true"}, "")
    assert "differs from its commit" in rec.refusal({}, " M framework/runtime/simulation.py\n")
    assert "differs from its commit" in rec.refusal({}, "?? new_module.py\n")
    assert rec.refusal({}, f" M {rec.RECORD}\n") is None
    assert rec.refusal({"CI": "false"}, "") is None
    assert rec.changed_keys({"a": 1, "b": 2}, {"a": 1, "b": 3, "c": 4}) == ["b", "c"]


def test_recording_under_ci_exits_without_writing(tmp_path):
    import subprocess
    import sys

    before = GOLDEN.read_bytes()
    res = subprocess.run([sys.executable, str(Path(__file__).parent / "record_golden.py")],
                         env=dict(os.environ, CI="true"), capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "under CI" in res.stderr
    assert GOLDEN.read_bytes() == before
