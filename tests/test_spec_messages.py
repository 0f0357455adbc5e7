"""Exact refusal messages: the findings of a user's test (issue 10), sweeps, and another sweep's store."""
from __future__ import annotations

import copy
import json
import math

import pytest
import xarray as xr

from rheosim.core.registry import register
from rheosim.scene.specs import SpecError, parse_scene
from rheosim.results.store import StoreError, SweepStore, check_store_sweep
from rheosim.scene.sweep import parse_sweep

BASE = {"system": {"n": 50, "phi": 0.7, "kT": 1.0, "Pe": 0.1},
        "potentials": [{"kind": "harmonic", "kn": 1e4}],
        "run": {"strain": 0.1}}


def refusal(**sections) -> str:
    data = copy.deepcopy(BASE)
    for name, value in sections.items():
        if isinstance(value, dict) and isinstance(data.get(name), dict):
            data[name].update(value)
        else:
            data[name] = value
    with pytest.raises(SpecError) as err:
        parse_scene(data)
    return str(err.value)


@pytest.mark.parametrize("sections, line", [
    ({"system": {"phi": math.nan}}, "system.phi: must be a finite number, got nan"),
    ({"potentials": [{"kind": "harmonic", "kn": math.nan}]}, "potentials[0].kn: must be a finite number, got nan"),
    ({"system": {"Pe": None, "shear_rate": math.nan}}, "system.shear_rate: must be a finite number, got nan"),
    ({"system": {"Pe": None, "shear_rate": math.inf}}, "system.shear_rate: must be a finite number, got inf"),
    ({"system": {"kT": -math.inf}}, "system.kT: must be a finite number, got -inf"),
    ({"system": {"phi": "0.7"}}, "system.phi: expected a number, got the string '0.7' (write numbers without quotes)"),
    ({"system": {"phi": True}}, "system.phi: expected a number, got the boolean true"),
    ({"system": {"n": 50.0}}, "system.n: expected an integer, got 50.0"),
    ({"system": {"phii": 0.7}}, "system.phii: unknown field; did you mean 'phi'?"),
    ({"systme": {}}, "systme: unknown field; did you mean 'system'?"),
    ({"potentials": [{"kind": "harmonic", "kN": 1e4}]}, "potentials[0].kN: unknown field; did you mean 'kn'?"),
    ({"potentials": [{"kind": "harmonc"}]}, "potentials[0].kind: unknown kind 'harmonc'; did you mean 'harmonic'?"),
    ({"observers": [{"kind": "stres"}]}, "observers[0].kind: unknown kind 'stres'; did you mean 'stress'?"),
    ({"noise": {"kind": "browian"}}, "noise.kind: expected 'brownian', got the string 'browian'; did you mean 'brownian'?"),
    ({"system": {"drag": "unifrom"}},
     "system.drag: expected 'uniform' or 'per_size' or a number, got the string 'unifrom'; did you mean 'uniform'?"),
    ({"run": {"strain": 0.1, "max_gap_closure": 3}}, "run.max_gap_closure: must be less than or equal to 1, got 3"),
    ({"boundary": {"kind": "pressure_walls"}}, "boundary.pressure: required field missing"),
    ({"potentials": [{"kidn": "harmonic"}]},
     "potentials[0].kind: missing; give one of harmonic, entropic_log, generalized_entropic, hard_core, hookean_bond ('kidn': a misspelling of 'kind'?)"),
    ({"system": {"phi": 0.95}}, "system.phi: must be less than 0.9, got 0.95"),
    ({"system": {"Pe": 0.0}}, "run.strain needs a non-zero shear (system.Pe = 0); give run.steps for an unsheared scene"),
])
def test_refusal_names_the_field_and_says_what_is_wrong(sections, line):
    msg = refusal(**sections)
    assert msg.startswith("invalid scene spec:\n") and f"\n  {line}" in msg, msg


@pytest.mark.parametrize("d_min, d_max, words", [
    (0.5, 20, "system.d_max: 20 mean diameters is not a polydispersity: diameters are in units of their mean d, "
              "drawn uniformly in [d_min, d_max] (SPEC.md: [0.5, 1.5]); keep 0.2 <= d_min <= 1.0 <= d_max <= 1.8"),
    (0.05, 1.5, "system.d_min: 0.05 mean diameters is not a polydispersity"),
    (0.8, 1.0, "system.d_min, system.d_max: the mean diameter (d_min + d_max)/2 = 0.9 should be 1, the length unit; "
               "give d_min + d_max = 2 (d_min = 1 for d_max = 1, or d_max = 1.2 for d_min = 0.8)"),
])
def test_diameters_stay_around_the_mean_diameter_unit(d_min, d_max, words):
    assert words in refusal(system={"d_min": d_min, "d_max": d_max})


def test_a_monodisperse_and_a_wide_distribution_are_fine():
    for d_min, d_max in ((1.0, 1.0), (0.2, 1.8), (0.5, 1.5)):
        spec = parse_scene({**BASE, "system": {**BASE["system"], "d_min": d_min, "d_max": d_max}})
        assert (spec.system.d_min, spec.system.d_max) == (d_min, d_max)


def test_an_int_where_a_float_goes_is_fine():
    spec = parse_scene({**BASE, "system": {**BASE["system"], "Pe": 1}, "potentials": [{"kind": "harmonic", "kn": 10000}]})
    assert spec.system.Pe == 1.0 and spec.potentials[0].kn == 10000.0


def test_numpy_scalars_and_tuples_from_python_callers_are_fine():
    import numpy as np

    spec = parse_scene({**BASE, "system": {**BASE["system"], "n": np.int64(50), "phi": np.float64(0.7)},
                        "observers": ({"kind": "stress", "every": np.int32(5)},)})
    assert type(spec.system.n) is int and spec.system.n == 50 and spec.observers[0].every == 5
    assert "system.n: expected an integer, got the boolean true" in refusal(system={"n": np.bool_(True)})


def test_a_third_party_component_is_as_strict_as_a_built_in_one():
    from typing import Literal

    from pydantic import Field

    from rheosim.core.components import Potential
    from rheosim.core import registry
    from rheosim.scene.specs import scene_model

    @register
    class Strictest(Potential):
        kind: Literal["strict_test_potential"] = "strict_test_potential"
        stiffness_k: float = Field(1.0)  # no bounds: only the base class refuses NaN and strings

    try:
        for value, line in ((math.nan, "potentials[0].stiffness_k: must be a finite number, got nan"),
                            ("2", "potentials[0].stiffness_k: expected a number, got the string '2'"),
                            (False, "potentials[0].stiffness_k: expected a number, got the boolean false")):
            assert line in refusal(potentials=[{"kind": "strict_test_potential", "stiffness_k": value}])
        assert "potentials[0].stifness_k: unknown field; did you mean 'stiffness_k'?" in \
            refusal(potentials=[{"kind": "strict_test_potential", "stifness_k": 1.0}])
    finally:
        registry._registry["potential"].pop("strict_test_potential", None)
        registry._origin.pop(("potential", "strict_test_potential"), None)
        scene_model.cache_clear()


# ------------------------------------------------------------------------------ sweeps
SWEEP = {"name": "msg", "base": BASE,
         "systems": {"rigid": {}, "cold": {"set": {"system.kT": 0.5}}},
         "grid": {"system.phi": [0.7, 0.75]}}


def sweep_refusal(**changes) -> str:
    data = copy.deepcopy(SWEEP)
    data.update(changes)
    with pytest.raises(SpecError) as err:
        parse_sweep(data)
    return str(err.value)


def test_a_bad_point_names_the_sweep_field_it_came_from():
    msg = sweep_refusal(grid={"system.phi": [0.7, 0.95]})
    assert msg.startswith("sweep point system=rigid__phi=0.95: invalid scene spec:\n"), msg
    assert "  system.phi: must be less than 0.9, got 0.95  [from grid['system.phi']]" in msg
    msg = sweep_refusal(systems={"cold": {"set": {"system.kT": "0.5"}}})
    assert "system.kT: expected a number, got the string '0.5' (write numbers without quotes)  " \
           "[from systems.cold.set['system.kT']]" in msg
    msg = sweep_refusal(base={**BASE, "potentials": [{"kind": "harmonic", "kN": 1.0}]})
    assert "potentials[0].kN: unknown field; did you mean 'kn'?  [from base.potentials[0].kN]" in msg


def test_sweep_fields_are_strict_and_finite():
    assert "invalid sweep spec:\n  base.system.phi: must be a finite number, got nan" in \
        sweep_refusal(base={**BASE, "system": {**BASE["system"], "phi": math.nan}})
    assert "grid['system.phi'][1]: must be a finite number, got inf" in sweep_refusal(grid={"system.phi": [0.7, math.inf]})
    assert "grid['system.phi'].num: expected an integer, got the string '3'" in \
        sweep_refusal(grid={"system.phi": {"linspace": [0.7, 0.8], "num": "3"}})
    assert "retry_faild: unknown field; did you mean 'retry_failed'?" in sweep_refusal(retry_faild=True)
    assert "grid['system.phi'].linspace: expected a list, got the string '0.7, 0.8'" in \
        sweep_refusal(grid={"system.phi": {"linspace": "0.7, 0.8", "num": 3}})


def test_a_grid_path_through_a_value_is_refused_naming_the_axis():
    assert sweep_refusal(grid={"system.phi.x": [1, 2]}) == \
        "sweep point system=rigid__x=1: grid['system.phi.x']: system.phi is 0.7, not a table  [from base.system.phi]"
    assert sweep_refusal(grid={"potentials.3.kn": [1, 2]}, names={"potentials.3.kn": "k_n"}) == \
        "sweep point system=rigid__k_n=1: grid['potentials.3.kn']: no list element 3 in potentials  [from base.potentials]"


def test_an_axis_named_like_a_store_variable_is_refused_with_a_rename():
    # a sweep over potentials.0.kn is named kn by default, and every store keeps the stiffness
    # each point used (after calibration) as the variable kn
    msg = sweep_refusal(grid={"potentials.0.kn": [1e3, 1e4]})
    assert "grid.potentials.0.kn: its axis name 'kn' is also a variable every sweep store keeps " \
        "(contact stiffness used (after calibration, if any)); name the axis otherwise, " \
        "e.g. names = {\"potentials.0.kn\" = \"kn_axis\"}" in msg, msg
    assert "'status'" in sweep_refusal(grid={"system.phi": [0.7]}, names={"system.phi": "status"})
    assert parse_sweep({**copy.deepcopy(SWEEP), "grid": {"potentials.0.kn": [1e3, 1e4]},
                        "names": {"potentials.0.kn": "kn_axis"}}).axes()["kn_axis"] == [1e3, 1e4]
    assert sweep_refusal(base={**BASE, "run": {}}) == ("sweep point system=rigid__phi=0.7: invalid scene spec:\n"
                                                      "  give run.strain or run.steps  [from base.run.strain, base.run.steps]")


# ------------------------------------------------------------------------------ another sweep's store
def test_another_sweeps_store_is_refused_with_one_message(tmp_path):
    sweep = parse_sweep(SWEEP)
    other = parse_sweep({**SWEEP, "name": "other"})
    out = tmp_path / "s.zarr"
    SweepStore.create_or_open(out, sweep)  # the template only: nothing runs
    want = (f"--out {out}: holds another sweep, 'msg' (digest {sweep.digest()}), not this one ('other', digest "
            f"{other.digest()}): write to another --out, or, to resume 'msg', rerun the same sweep file that made it "
            "(the digest covers its name, base, systems, grid and names)")
    with pytest.raises(SpecError) as before:
        check_store_sweep(out, other)  # what the CLI asks before anything runs
    with pytest.raises(StoreError) as opening:
        SweepStore.create_or_open(out, other)  # what the runner asks
    assert str(before.value) == want == str(opening.value)
    check_store_sweep(out, sweep)  # the same sweep resumes
    assert SweepStore.create_or_open(out, sweep).sweep.digest() == sweep.digest()


def test_a_run_store_is_not_taken_for_a_sweep_store(tmp_path):
    out = tmp_path / "run.zarr"
    xr.Dataset({"tau": ((), 1.0)}).to_zarr(out, mode="w", consolidated=False)
    sweep = parse_sweep(SWEEP)
    want = f"--out {out}: is a zarr store but holds no sweep (a single run's output?); write the sweep 'msg' to another --out"
    with pytest.raises(SpecError) as before:
        check_store_sweep(out, sweep)
    with pytest.raises(StoreError) as opening:
        SweepStore.create_or_open(out, sweep)
    assert str(before.value) == want == str(opening.value)
    assert "digest None" not in want
    (tmp_path / "plain").mkdir()
    with pytest.raises(SpecError, match=r"exists and is not a zarr store; write the sweep 'msg' to another --out"):
        check_store_sweep(tmp_path / "plain", sweep)
    assert json.loads((out / "zarr.json").read_text())["node_type"] == "group"  # the user's store is untouched


def test_a_one_letter_unknown_field_is_named():
    """Found by the fuzz test: a top-level field 'u' was not named, since 'unknown field' starts with u."""
    from rheosim.scene.specs import SpecError, parse_scene

    with pytest.raises(SpecError, match=r"u: unknown field"):
        parse_scene({"system": {"n": 10, "phi": 0.5}, "potentials": [{"kind": "harmonic", "kn": 10.0}],
                     "run": {"steps": 1}, "u": 0})
