"""Runs that go on until an observable reaches a target relative error, or say they could not."""
from __future__ import annotations

import math

import pytest

from rheosim import Simulation, results_dataset
from rheosim.scene.specs import SpecError, parse_scene

SCENE = {"system": {"n": 60, "phi": 0.75, "kT": 1.0, "Pe": 1.0, "seed": 4},
         "potentials": [{"kind": "harmonic", "kn": 1000.0}], "noise": {"kind": "brownian"},
         "observers": [{"kind": "stress", "every": 10}],
         "run": {"strain": 0.5, "equilibration_strain": 0.2}}


def test_runs_until_the_target_is_reached_and_the_error_scales_as_one_over_root_time():
    spec = parse_scene({**SCENE, "precision": {"observable": "P", "rel_error": 0.01, "max_strain": 400.0,
                                                "check_strain": 0.5}})
    sim = Simulation(spec).run_scene()
    out = sim.precision
    assert out.reached and out.rel_error <= 0.01 and out.method.startswith(("blocking", "autocorrelation"))
    strain = sim.recorded_steps * sim.dt * sim.gamma_dot
    assert 0.5 < strain < 400
    # the same scene run for a quarter of that strain has about twice the error (1/sqrt(T))
    short = Simulation(parse_scene({**SCENE, "run": {**SCENE["run"], "strain": strain / 4}})).run_scene()
    from rheosim.scene.precision import estimate

    m, e, n_short, _ = estimate(short, "P")
    m_full, e_full, n_full, _ = estimate(sim, "P")
    ratio = (e / abs(m)) / (e_full / abs(m_full))
    # each error bar is itself uncertain by about 1/sqrt(2 (n_eff - 1)) (relative); the bound is 3
    # of the ratio's combined standard errors, and it must be tight enough to tell 2 from 1
    spread = ratio * math.hypot(1 / math.sqrt(2 * (n_short - 1)), 1 / math.sqrt(2 * (n_full - 1)))
    assert 3 * spread < 1.0, (ratio, spread, n_short, n_full)
    assert abs(ratio - 2.0) < 3 * spread, (ratio, spread, n_short, n_full)
    ds = results_dataset(sim)
    assert ds.attrs["precision_reached"] == 1 and "relative error" in ds.attrs["precision_message"]
    assert float(ds.P_err.values.ravel()[0]) / float(ds.P.values.ravel()[0]) == pytest.approx(out.rel_error, rel=1e-9)


def test_a_budget_too_small_says_so():
    spec = parse_scene({**SCENE, "precision": {"observable": "mu", "rel_error": 1e-4, "max_strain": 1.0,
                                                "check_strain": 0.25}})
    sim = Simulation(spec).run_scene()
    out = sim.precision
    assert not out.reached and "budget" in out.message and "max_strain" in out.message
    assert sim.recorded_steps * sim.dt * sim.gamma_dot == pytest.approx(1.0, rel=0.01)
    assert math.isfinite(out.mean) and out.rel_error > 1e-4


@pytest.mark.parametrize("change, words", [
    ({"observable": "speed", "rel_error": 0.1, "max_strain": 1.0}, "precision.observable"),
    ({"rel_error": 0.1}, "budget"),
    ({"rel_error": 1.5, "max_strain": 1.0}, "precision.rel_error"),
])
def test_bad_precision_rule_is_refused(change, words):
    with pytest.raises(SpecError, match=words.replace(".", r"\.")):
        parse_scene({**SCENE, "precision": change})


def test_precision_needs_the_stress_observer():
    with pytest.raises(SpecError, match="stress observer"):
        parse_scene({**SCENE, "observers": [{"kind": "contacts"}],
                     "precision": {"rel_error": 0.1, "max_strain": 1.0}})
