"""Bit-for-bit pins of every built-in combination (integrator x boundary x noise x observers, the
adaptive integrator, moving walls and the gap check included): a refactor of the composer must
leave positions, samples and summaries exactly as they were (values in tests/golden/loops.json,
recorded from the main before the composer was split into slots).

Each case is a small scene (24 disks) run for a fixed number of steps in several chunks; its
fingerprint is the SHA-256 of the final positions, of every observer's samples and of the
Dataset's summary values (the means, and apart from them their error bars, which change when the
estimator does: the blocking envelope of issue 10 was such a change). Cases pin
``system.sizes = "independent"``, the size sampling they were recorded with. Record with ``RHEOSIM_RECORD_GOLDEN=1 python -m pytest
tests/test_golden.py`` (only from a main whose results are the reference).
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


def _case(pots, noise, boundary, integrator, observers, *, phi=0.75, gap="auto", drag="uniform", pe=1.0):
    return {"potentials": pots, "noise": noise, "boundary": boundary, "integrator": integrator,
            "observers": observers, "phi": phi, "gap": gap, "drag": drag, "Pe": pe}


EM = {"kind": "euler_maruyama"}
LM = {"kind": "leimkuhler_matthews"}
HEUN = {"kind": "heun"}
AD = {"kind": "adaptive_heun", "tolerance": 1e-3}
GAP_DT = 1e-5  # the gap check (run.max_gap_closure) on the analogue: a step that keeps it quiet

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
    "adaptive_le_gen_athermal": _case([GEN], False, LE, AD, OBS_STRESS),
    "adaptive_walls_harm_noise": _case([HARM], True, WALLS, AD, OBS_ALL),
    "em_le_gen_athermal_gap": _case([GEN], False, LE, dict(EM, dt=GAP_DT), OBS_ALL, gap=1.0),
    "heun_le_gen_athermal_gap": _case([GEN], False, LE, dict(HEUN, dt=GAP_DT), OBS_STRESS, gap=1.0),
    "heun_walls_gen_athermal_gap_none": _case([GEN], False, WALLS, dict(HEUN, dt=GAP_DT), [], gap=1.0),
    "lm_le_gen_athermal_gap": _case([GEN], False, LE, dict(LM, dt=GAP_DT), OBS_STRESS, gap=1.0),
    "adaptive_le_gen_athermal_gap": _case([GEN], False, LE, dict(AD, dt=GAP_DT), OBS_ALL, gap=0.9),
    "adaptive_walls_gen_athermal_gap": _case([GEN], False, WALLS, dict(AD, dt=GAP_DT), OBS_STRESS, gap=0.9),
    "em_le_harm_gen_two_pots": _case([HARM, dict(GEN, kn=500.0)], True, LE, EM, OBS_STRESS),
}

STEPS = 240
CHUNK = 70


def scene(case: dict) -> dict:
    """The scene dict of a case."""
    system = {"n": 24, "phi": case["phi"], "kT": 1.0, "seed": 11, "drag": case["drag"], "sizes": "independent"}
    system["Pe"] = case["Pe"]
    d = {"system": system, "potentials": case["potentials"], "boundary": case["boundary"],
         "integrator": case["integrator"], "observers": case["observers"],
         "run": {"steps": STEPS, "chunk": CHUNK, "max_gap_closure": case["gap"]}}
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

    sim = rheosim.Simulation(scene(case))
    sim.run(steps=STEPS)
    out = {"positions": _digest(sim.state.positions), "box": _digest(sim._box)}
    for name, s in sorted(sim.samples.items()):
        out[f"samples.{name}"] = _digest(s.steps, s.values)
    ds = rheosim.results_dataset(sim)
    summary = sorted(v for v in ds.data_vars if ds[v].ndim <= 2 and "sample" not in ds[v].dims
                     and ds[v].dtype.kind == "f" and not v.endswith("_seconds") and v != "steps_per_second")
    means = [v for v in summary if not v.endswith("_err")]
    out["summary"] = _digest(*[ds[v].values for v in means])
    out["summary_names"] = ",".join(means)
    out["summary_errors"] = _digest(*[ds[v].values for v in summary if v.endswith("_err")])
    out["first_position"] = repr(float(sim.state.positions[0, 0]))
    return out




GOLDEN = Path(__file__).parent / "golden" / "loops.json"


@pytest.mark.parametrize("name", sorted(CASES))
def test_bitwise_as_recorded(name):
    got = fingerprint(CASES[name])
    if os.environ.get("RHEOSIM_RECORD_GOLDEN") == "1":
        data = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        data[name] = got
        GOLDEN.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        pytest.skip("recorded")
    want = json.loads(GOLDEN.read_text())[name]
    assert got == want
