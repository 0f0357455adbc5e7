"""Property-based fuzzing of the scene and sweep specs (hypothesis).

Valid specs (the embedded default scene, docs/examples, a walls scene, a Brownian adaptive one,
a pressure-walls one; the example sweep and one with variants and ranges) are mutated: wrong
types, NaN and +-inf, out-of-range numbers, missing and extra keys, strings for numbers, nested
garbage, lists and tables where scalars go. Each must end valid (and then round-trip through its
JSON) or refused with SpecError whose message names the mutated field or one of its parents -
never another exception. Validation only: nothing is compiled or run.

CI runs a fixed, derandomized set (3,400 examples, about 20 s on 2 cores); RHEOSIM_FULL=1 runs ten times more.
"""
from __future__ import annotations

import copy
import json
import math
import os
import re
import tomllib
from importlib.resources import files
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rheosim.scene.spec_errors import path_text
from rheosim.scene.specs import SpecError, parse_scene, scene_json
from rheosim.scene.sweep import SweepSpec, parse_sweep

FULL = os.environ.get("RHEOSIM_FULL") == "1"
EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
FUZZ = settings(max_examples=25000 if FULL else 2500, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
FUZZ_SWEEP = settings(FUZZ, max_examples=5000 if FULL else 500)

WALLS = {"system": {"n": 100, "phi": 0.78, "kT": 0.0, "shear_rate": 0.01, "seed": 2, "d_min": 0.6,
                    "d_max": 1.4, "aspect": 2.0, "drag": "per_size"},
         "potentials": [{"kind": "harmonic", "kn": 1e4}],
         "boundary": {"kind": "walls", "band_fraction": 0.5, "wall_layer": 1.5},
         "integrator": {"kind": "heun", "dt_fraction": 0.05},
         "observers": [{"kind": "stress", "every": 10}, {"kind": "velocity_profile", "every": 50, "bins": 8}],
         "run": {"strain": 1.0, "equilibration_strain": 0.5, "skin": 0.3, "max_gap_closure": "off"}}
BROWNIAN = {"system": {"n": 64, "phi": 0.7, "kT": 1.0, "Pe": 1.0, "seed": 3, "drag": 2.5},
            "potentials": [{"kind": "harmonic", "kn": 1e4}, {"kind": "entropic_log", "eps_c": 0.05}],
            "noise": {"kind": "brownian"},
            "integrator": {"kind": "adaptive_heun", "dt": 1e-4, "tolerance": 1e-3, "dt_min": 1e-12},
            "observers": [{"kind": "stress", "every": 5}, {"kind": "contacts", "every": 50},
                          {"kind": "trajectory", "every": 1000}],
            "run": {"steps": 2000, "equilibration_steps": 100, "max_gap_closure": 0.5},
            "precision": {"observable": "P", "rel_error": 0.05, "max_strain": 10.0}}
PRESSURE = {"system": {"n": 80, "phi": 0.75, "kT": 1.0, "Pe": 0.1},
            "potentials": [{"kind": "generalized_entropic", "kn": 1e4, "eps_c": 0.1}],
            "boundary": {"kind": "pressure_walls", "pressure": 0.1},
            "observers": [{"kind": "stress"}, {"kind": "wall_gap", "every": 20}],
            "run": {"strain": 2.0},
            "stiffness": {"kn_over_P": 1e4, "tolerance": 0.1, "max_iterations": 3}}


def _scenes() -> dict[str, dict]:
    out = {"default": tomllib.loads((files("rheosim") / "default_scene.toml").read_text())}
    for path in sorted(EXAMPLES.glob("accuracy_*.toml")):
        out[path.stem] = tomllib.loads(path.read_text())
    out.update(walls=WALLS, brownian=BROWNIAN, pressure_walls=PRESSURE)
    return out


def _sweeps() -> dict[str, dict]:
    variants = {"name": "variants",
                "base": {"system": {"n": 50, "phi": 0.7, "kT": 1.0, "seed": 1},
                         "potentials": [{"kind": "generalized_entropic", "kn": 1e4, "eps_c": 0.1}],
                         "run": {"strain": 1.0}},
                "systems": {"analogue": {},
                            "brownian": {"set": {"noise": {"kind": "brownian"},
                                                 "potentials": [{"kind": "harmonic", "kn": 1e4}]}},
                            "cold": {"set": {"system.kT": 0.5}, "remove": ["noise"]}},
                "grid": {"system.Pe": {"logspace": [-2, 0], "num": 2}, "potentials.0.kn": [1e3, 1e4]},
                "names": {"potentials.0.kn": "k_n"}, "retry_failed": True}
    return {"pe_scan": tomllib.loads((EXAMPLES / "pe_scan.toml").read_text()), "variants": variants}


SCENES = _scenes()
SWEEPS = _sweeps()


def test_the_base_specs_are_valid():
    for name, scene in SCENES.items():
        spec = parse_scene(scene)
        assert parse_scene(json.loads(scene_json(spec))) == spec, name
    for name, sweep in SWEEPS.items():
        assert isinstance(parse_sweep(sweep), SweepSpec), name


# ------------------------------------------------------------------------------ mutations
def nodes(tree, prefix=()):
    """Every (path, value) of a nested dict/list, the root included."""
    yield prefix, tree
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from nodes(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from nodes(v, prefix + (i,))


def get(tree, path):
    for p in path:
        tree = tree[p]
    return tree


def misspell(name: str, how: int) -> str:
    """A near miss of ``name``: a doubled, dropped, swapped or re-cased letter."""
    i = how % max(1, len(name))
    variants = [name[:i + 1] + name[i:], name[:i] + name[i + 1:] if len(name) > 3 else name + name[-1],
                name[:i] + name[i:i + 2][::-1] + name[i + 2:] if len(name) > 3 else name + "_",
                name.swapcase()]
    return variants[how % len(variants)]


SCALARS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0, -1, 0.0, -0.0, 1e300, -1e300, 1e-300, 2**63, True, False,
                     None, "", "0.7", "nan", "inf", "1e4", "uniform", "harmonic", "brownian"]),
    st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
GARBAGE = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=3),
                                                        st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                       max_leaves=6)


@st.composite
def mutation(draw, trees: dict[str, dict]):
    """(name, mutated tree, mutated path) of one mutation of one of ``trees``."""
    name = draw(st.sampled_from(sorted(trees)))
    tree = copy.deepcopy(trees[name])
    paths = [p for p, _ in nodes(tree)]
    path = draw(st.sampled_from(paths))
    node = get(tree, path)
    ops = ["replace", "numeric", "string", "extra"] if path else ["extra"]
    if path and isinstance(get(tree, path[:-1]), dict):
        ops += ["delete", "rename"]
    op = draw(st.sampled_from(ops))
    parent = get(tree, path[:-1]) if path else None
    if op == "replace":
        parent[path[-1]] = draw(GARBAGE)
    elif op == "numeric":  # a number of the wrong size or kind where a value was
        parent[path[-1]] = draw(st.sampled_from([math.nan, math.inf, -math.inf, -1, 0, 10**9, -0.5, 1e12, 2.5, 0.999]))
    elif op == "string":  # the value, written as a string (or a list or table of it)
        wrap = draw(st.sampled_from(["str", "list", "dict"]))
        value = str(node) if wrap == "str" else ([node] if wrap == "list" else {"value": node})
        parent[path[-1]] = value
    elif op == "delete":
        del parent[path[-1]]
    elif op == "rename":
        new = misspell(str(path[-1]), draw(st.integers(0, 40)))
        if new in parent:
            new = new + "x"
        parent[new] = parent.pop(path[-1])
        path = path[:-1] + (new,)
    else:  # an extra key inside a table, or where a table is not
        target = node if isinstance(node, dict) else parent
        if target is None or not isinstance(target, dict):
            target, path = tree, ()
        elif target is not node:
            path = path[:-1]
        key = draw(st.one_of(st.sampled_from([misspell(str(k), 1) for k in target] or ["x"]), st.text(min_size=1, max_size=6)))
        if key in target:
            key += "_"
        target[key] = draw(GARBAGE)
        path = path + (key,)
    return name, tree, path


PATH_END = r"(?=$|[:.\[\s,;'])"
INTERNAL = re.compile(r"Input should|constrained-float|function-after|literal\[|\.(harmonic|generalized_entropic|"
                      r"entropic_log|lees_edwards|walls|pressure_walls|euler_maruyama|heun|adaptive_heun|"
                      r"leimkuhler_matthews|stress|contacts|velocity_profile|trajectory|wall_gap)\.")


def names_the_field(message: str, path: tuple) -> bool:
    """True if ``message`` names the field at ``path`` or one of its parents (as a whole path)."""
    for k in range(len(path), 0, -1):
        if re.search(re.escape(path_text(path[:k])) + PATH_END, message):
            return True
    return False


def check_refusal(err: SpecError, path: tuple) -> None:
    msg = str(err)
    assert names_the_field(msg, path), f"mutated {path_text(path)!r} but:\n{msg}"
    assert not INTERNAL.search(msg), f"pydantic's internals leak into:\n{msg}"


@FUZZ
@given(mutation(SCENES))
def test_mutated_scene_is_valid_or_refused_naming_the_field(case):
    name, scene, path = case
    try:
        spec = parse_scene(scene)
    except SpecError as err:
        check_refusal(err, path)
        return
    again = parse_scene(json.loads(scene_json(spec)))  # a spec that validates round-trips through its JSON
    assert again == spec and scene_json(again) == scene_json(spec)


@FUZZ_SWEEP
@given(mutation(SWEEPS))
def test_mutated_sweep_is_valid_or_refused_naming_the_field(case):
    name, sweep, path = case
    try:
        spec = parse_sweep(sweep)
    except SpecError as err:
        if path[:1] == ("grid",) and len(path) == 2 and not names_the_field(str(err), path):
            # a grid axis deleted or renamed: its value is missing from every point, which the
            # refusal names by its scene path (give system.Pe or system.shear_rate)
            path = tuple(int(p) if p.isdigit() else p for p in str(path[1]).split("."))
        check_refusal(err, path)  # a point's line says which sweep field gave it: [from base.system.Pe]
        return
    again = parse_sweep(json.loads(json.dumps(spec.model_dump(mode="json"))))
    assert again == spec and again.digest() == spec.digest()


# ------------------------------------------------------------------------------ every leaf, exactly
def _leaves():
    for name, scene in SCENES.items():
        for path, value in nodes(scene):
            if path and not isinstance(value, dict | list):
                yield name, path, value


NUMERIC_LEAVES = [(n, p, v) for n, p, v in _leaves() if isinstance(v, int | float) and not isinstance(v, bool)]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_every_number_refuses_nan_and_inf_with_its_own_message(bad):
    assert len(NUMERIC_LEAVES) > 100
    for name, path, _ in NUMERIC_LEAVES:
        scene = copy.deepcopy(SCENES[name])
        get(scene, path[:-1])[path[-1]] = bad
        with pytest.raises(SpecError) as err:
            parse_scene(scene)
        assert f"{path_text(path)}: must be a finite number, got {bad}" in str(err.value), (name, str(err.value))


def test_every_number_refuses_its_string_and_a_boolean():
    for name, path, value in NUMERIC_LEAVES:
        for bad, said in ((str(value), f"got the string {str(value)!r}"), (True, "got the boolean true")):
            scene = copy.deepcopy(SCENES[name])
            get(scene, path[:-1])[path[-1]] = bad
            with pytest.raises(SpecError) as err:
                parse_scene(scene)
            msg = str(err.value)
            assert re.search(re.escape(path_text(path)) + r": expected .*(a number|an integer)", msg), (name, msg)
            assert said in msg, (name, msg)


def test_every_misspelled_field_suggests_the_right_one():
    checked = 0
    for name, scene in SCENES.items():
        for path, node in nodes(scene):
            if not isinstance(node, dict):
                continue
            for key in node:
                if key == "kind":
                    continue
                bad = key + key[-1] if len(key) <= 3 else key[:1] + key[2:1:-1] + key[1:2] + key[3:]
                if bad in node:
                    continue
                mutated = copy.deepcopy(scene)
                target = get(mutated, path)
                target[bad] = target.pop(key)
                with pytest.raises(SpecError) as err:
                    parse_scene(mutated)
                want = f"{path_text(path + (bad,))}: unknown field; did you mean {key!r}?"
                assert want in str(err.value), str(err.value)
                checked += 1
    assert checked > 80


# ------------------------------------------------------------------------------ converge and recipes
@settings(FUZZ, max_examples=2000 if FULL else 200)
@given(mutation(SCENES))
def test_mutated_converge_scene_is_valid_or_refused_naming_the_field(case):
    """`rheosim converge` builds its sweep from a scene file (integrators x dt_fraction)."""
    from rheosim.validation.convergence import convergence_sweep

    name, scene, path = case
    try:
        spec = convergence_sweep(scene, ["euler_maruyama", "heun"], [0.1, 0.05])
    except SpecError as err:
        msg = str(err)
        assert names_the_field(msg, path) or names_the_field(msg, ("base",) + path), msg
        assert not INTERNAL.search(msg), msg
        return
    assert spec.axes()["integrator"] == ["euler_maruyama", "heun"]


def test_every_recipe_sweep_passes_the_strict_specs_and_round_trips():
    from rheosim.sweeps.recipe_runner import MODES, available

    count = 0
    for recipe in available().values():
        for mode in MODES:
            for key, sweep in recipe.sweeps(mode).items():
                again = parse_sweep(json.loads(json.dumps(sweep.model_dump(mode="json"))))
                assert again.digest() == sweep.digest(), (recipe.name, mode, key)
                count += 1
    assert count >= 10
