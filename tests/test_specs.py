"""Bad specs are refused before anything compiles, with a message naming the field."""
from __future__ import annotations

import pytest

from rheosim.runtime.simulation import Simulation
from rheosim.scene.specs import SpecError, load_scene, parse_scene, scene_schema


def _base():
    return {"system": {"n": 50, "phi": 0.7, "Pe": 0.1},
            "potentials": [{"kind": "harmonic", "kn": 1e4}],
            "run": {"strain": 0.1}}


@pytest.mark.parametrize("patch, field, reason", [
    ({"system": {"n": 50, "phi": -0.1, "Pe": 0.1}}, "system.phi", "greater than 0"),
    ({"system": {"n": 50, "phi": 1.0, "Pe": 0.1}}, "system.phi", "less than 0.9"),
    ({"system": {"n": 50, "phi": 0.95, "Pe": 0.1}}, "system.phi", "less than 0.9"),
    ({"potentials": [{"kind": "lennard_jones"}]}, "potentials[0].kind", "lennard_jones"),
    ({"system": {"phi": 0.7, "Pe": 0.1, "nn": 3}}, "system.nn", "unknown field"),
    ({"potentials": [{"kind": "harmonic", "kn": -5.0}]}, "potentials[0].kn", "greater than 0"),
    ({"potentials": [{"kind": "generalized_entropic", "eps_c": 3.0}]}, "eps_c", "less than or equal to 1"),
    ({"system": {"n": 50, "phi": 0.7}}, "system", "give system.Pe"),
    ({"system": {"n": 50, "phi": 0.7, "Pe": 0.1, "kT": 0.0}}, "system", "kT > 0"),
    ({"run": {}}, "run.strain or run.steps", "give"),
    ({"boundary": {"kind": "walls", "band_fraction": 0.0}}, "boundary.band_fraction", "greater than 0"),
    ({"observers": [{"kind": "stress", "every": 0}]}, "observers[0].every", "greater than or equal to 1"),
])
def test_invalid_spec_names_the_field(patch, field, reason):
    data = {**_base(), **patch}
    with pytest.raises(SpecError) as err:
        parse_scene(data)
    msg = str(err.value)
    assert field in msg and reason in msg, msg


def test_missing_potentials_field_named():
    data = _base()
    del data["potentials"]
    with pytest.raises(SpecError, match=r"potentials: required field missing"):
        parse_scene(data)


def test_time_step_too_large_for_stiffness_refused_before_compiling():
    data = {**_base(), "integrator": {"kind": "euler_maruyama", "dt": 0.1}}
    with pytest.raises(SpecError, match=r"integrator.dt: dt = 0.1 is too large.*max_dt_stiffness.*largest stable dt is about 0.00"):
        Simulation(data)


def test_strain_per_step_too_large_refused():
    data = {**_base(), "system": {"n": 50, "phi": 0.7, "Pe": 100.0},
            "potentials": [{"kind": "harmonic", "kn": 100.0}]}
    with pytest.raises(SpecError, match=r"strain per step gamma_dot dt = .* exceeds 0.01"):
        Simulation(data)


def test_unbounded_potential_needs_explicit_dt():
    data = {**_base(), "potentials": [{"kind": "entropic_log", "eps_c": 0.1}]}
    with pytest.raises(SpecError, match="integrator.dt: potential 'entropic_log'"):
        Simulation(data)


def test_toml_and_python_objects_share_one_schema(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text("""
[system]
n = 50
phi = 0.7
Pe = 0.1
[[potentials]]
kind = "harmonic"
kn = 1e4
[run]
strain = 0.1
""")
    assert load_scene(path) == parse_scene(_base())
    schema = scene_schema()
    text = str(schema)
    for kind in ("harmonic", "generalized_entropic", "entropic_log", "brownian", "lees_edwards",
                 "walls", "euler_maruyama", "stress", "velocity_profile", "contacts"):
        assert kind in text
    bad = tmp_path / "bad.toml"
    bad.write_text("[system\n")
    with pytest.raises(SpecError, match="not valid TOML"):
        load_scene(bad)
