"""The composition contract: run_chunk's arguments are declared by the components and bound by
name, fragments are checked for undeclared names when the source is generated, a compile error
names its component, observers' needs meet the boundary's provides, [stiffness] is honoured by
every caller and recorded, and the framework names no built-in component."""
from __future__ import annotations

import json
import math
import re
import sys
import textwrap
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
import rheosim
from rheosim.core.components import Observer
from rheosim.compose import CompileError, FragmentError, compose
from rheosim.plugins.boundaries.lees_edwards import LeesEdwards
from rheosim.plugins.integrators.adaptive_heun import AdaptiveHeun
from rheosim.plugins.integrators.euler_maruyama import EulerMaruyama
from rheosim.plugins.noise.brownian import Brownian
from rheosim.plugins.observers.stress import Stress
from rheosim.plugins.potentials.harmonic import Harmonic
from rheosim.scene.specs import SpecError

FRAMEWORK = Path(rheosim.__file__).parent


def test_arguments_are_declared_per_component_and_bound_by_name():
    comp = compose([Harmonic(), Harmonic(kn=10.0)], Brownian(), LeesEdwards(), AdaptiveHeun(), [Stress()],
                   gap_check=True)
    owners = {a.name: a.owner for a in comp.args}
    assert owners["P0"] == owners["P1"] == "potential 'harmonic'"
    assert owners["Q0"] == owners["buf0"] == "observer 'stress'"
    assert all(owners[a] == "framework: sub-stepping loop" for a in ("ad_par", "ad_f", "ad_i", "st_t", "st_w"))
    assert owners["max_closure"] == "framework: gap check"
    # the compiled function's signature is exactly the declared list
    signature = re.search(r"def run_chunk\(([^)]*)\)", comp.source).group(1)
    assert [a.strip() for a in signature.split(",")] == list(comp.arg_names)
    with pytest.raises(KeyError, match=r"P1 \(potential 'harmonic'\)"):
        comp.call({a: None for a in comp.arg_names if a != "P1"})


def test_each_spliced_fragment_names_its_component(make_scene):
    sim = rheosim.Simulation(make_scene([{"kind": "harmonic"}], n=8, noise=True,
                                        observers=[{"kind": "stress"}, {"kind": "velocity_profile"}]))
    src = sim.composition.source
    for header in ("# observer 'stress': pair_code", "# observer 'stress': finish_code",
                   "# observer 'velocity_profile': particle_code", "# integrator 'euler_maruyama': displacement",
                   "# boundary 'lees_edwards': image_next", "# boundary 'lees_edwards': box_advance"):
        assert header in src, header


class _Typo(Observer):
    kind: Literal["contract_typo"] = "contract_typo"
    n_accumulators = 1
    pair_code = "{acc0} += fx * dxx"
    finish_code = "{buf}[{row}, 0] = {acc0}"

    def values(self, ctx):
        return ["a"]


def test_a_fragment_reading_an_undeclared_name_is_refused_before_compiling():
    with pytest.raises(FragmentError, match=r"observer 'contract_typo': its pair_code fragment reads 'dxx'"):
        compose([Harmonic()], None, LeesEdwards(), EulerMaruyama(), [_Typo()])


class _FieldTypo(_Typo):
    kind: Literal["contract_field_typo"] = "contract_field_typo"
    pair_code = "{acc0} += fx"
    finish_code = "{bufff}[{row}, 0] = {acc0}"


def test_a_template_field_typo_names_the_component_the_slot_and_the_field():
    with pytest.raises(FragmentError, match=r"observer 'contract_field_typo': its finish_code fragment uses the "
                                            r"field \{bufff\}, which is not one of its fields \(\{acc0\}, \{buf\}"):
        compose([Harmonic()], None, LeesEdwards(), EulerMaruyama(), [_FieldTypo()])


def test_a_compile_error_names_the_plugin_the_file_and_the_line(tmp_path, make_scene):
    (tmp_path / "contract_bad_observer.py").write_text(textwrap.dedent('''
        from typing import Literal
        from rheosim.core.components import Observer
        from rheosim.core.registry import register

        @register
        class Bad(Observer):
            kind: Literal["contract_bad"] = "contract_bad"
            particle_code = "{buf}[{row}, 0] += (x, y)"

            def values(self, ctx):
                return ["a"]
        '''))
    sys.path.insert(0, str(tmp_path))
    try:
        import contract_bad_observer  # noqa: F401 (registers)

        sim = rheosim.Simulation(make_scene([{"kind": "harmonic"}], n=12, observers=[{"kind": "contract_bad"}]))
        with pytest.raises(CompileError) as info:
            sim.run(steps=2)
    finally:
        sys.path.remove(str(tmp_path))
    msg = str(info.value)
    assert "the particle_code fragment of observer 'contract_bad'" in msg, msg
    assert str(sim.composition.path) in msg and "rheosim loop" in msg
    line = int(re.search(r"at line (\d+) of", msg).group(1))
    assert "(x, y)" in sim.composition.source.split("\n")[line - 1]


def test_an_observer_needing_what_the_boundary_does_not_provide_is_refused(make_scene):
    spec = make_scene([{"kind": "harmonic"}], n=8, observers=[{"kind": "wall_gap"}])
    with pytest.raises(SpecError, match=r"wall_gap reads gap0, wall_load, which the boundary 'lees_edwards' "
                                        r"does not provide \(boundaries that do: pressure_walls\)"):
        rheosim.Simulation(spec)


def test_weak_orders_are_declared_by_the_integrators():
    from rheosim.validation.convergence import weak_order

    assert [weak_order(k) for k in ("euler_maruyama", "leimkuhler_matthews", "heun", "adaptive_heun")] == [1, 1, 2, 2]


STIFF_SCENE = """
[system]
n = 40
phi = 0.80
kT = 1.0
Pe = 1.0
seed = 2
[[potentials]]
kind = "harmonic"
kn = 1000.0
[stiffness]
kn_over_P = 1000.0
strain = 0.2
equilibration_strain = 0.1
tolerance = 0.3
max_iterations = 4
[run]
strain = 0.1
"""


def test_rheosim_run_honours_the_stiffness_rule_and_records_it(tmp_path):
    from rheosim.cli.main import app
    from typer.testing import CliRunner

    scene = tmp_path / "stiff.toml"
    scene.write_text(STIFF_SCENE)
    out = tmp_path / "stiff.zarr"
    res = CliRunner().invoke(app, ["run", str(scene), "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    ds = rheosim.open_results(out)
    history = json.loads(ds.attrs["calibration_history"])
    kn = ds.attrs["kn_calibrated"]
    # the rule k_n = (k_n/P) P of the last calibration run, and the run used that k_n
    assert kn == pytest.approx(1000.0 * history[-1]["P"], rel=1e-12) and kn != 1000.0
    assert json.loads(ds.attrs["spec"])["potentials"][0]["kn"] == pytest.approx(kn, rel=1e-12)
    assert json.loads(ds.attrs["stiffness_rule"])["kn_over_P"] == 1000.0
    # and the production's own pressure agrees with the last calibration run's within their errors
    p, p_err = float(ds.P.values.ravel()[0]), float(ds.P_err.values.ravel()[0])
    assert abs(p - history[-1]["P"]) < 4.0 * math.hypot(p_err, history[-1]["P_err"]), (p, p_err, history[-1])


BUILT_IN = ("harmonic", "generalized_entropic", "entropic_log", "brownian", "lees_edwards", "pressure_walls",
            "euler_maruyama", "leimkuhler_matthews", "heun", "adaptive_heun", "contacts", "velocity_profile",
            "trajectory", "wall_gap")


def test_the_framework_names_no_built_in_component():
    """Outside the spec defaults (registry: the built-in modules and the default observer; specs:
    the default integrator and boundary), no module of the runtime core has a built-in component's
    name as a string value (docstrings and messages may mention them). "brownian" is also the system
    label of a scene with noise (Noise.family), so that default is allowed."""
    import ast

    allowed = {"registry.py", "specs.py"}
    found = []
    for path in FRAMEWORK.rglob("*.py"):
        parts = path.relative_to(FRAMEWORK).parts
        # the suites use built-ins; an installed wheel holds the plugins and recipes inside rheosim/
        if path.name in allowed or parts[0] in ("validation", "plugins", "recipes"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in BUILT_IN:
                found.append(f"{path.relative_to(FRAMEWORK)}:{node.lineno}: {node.value}")
    assert not [f for f in found if not f.endswith(": brownian")], found


def test_compilation_is_timed_apart_and_changes_no_state(make_scene):
    """Simulation.compile() is a zero-step call: the state after it and after a run is what a run
    without it gives, and run times (steps/s) leave the compilation out."""
    spec = make_scene([{"kind": "harmonic", "kn": 1000.0}], n=16, phi=0.7, noise=True, Pe=1.0,
                      observers=[{"kind": "stress", "every": 5}])
    a = rheosim.Simulation(spec)
    a.run(steps=50)
    b = rheosim.Simulation(spec)
    before = b.positions
    assert b.compile() >= 0.0 and np.array_equal(b.positions, before)
    b.run(steps=50)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.samples["stress"].values, b.samples["stress"].values)
    ds = rheosim.results_dataset(b)
    assert ds.attrs["compile_time_s"] == b.compile_seconds
    assert ds.attrs["steps_per_second"] == pytest.approx(50 / b.wall_seconds)


def test_progress_without_a_terminal_writes_log_lines():
    """A batch job's log (stdout not a terminal) gets periodic lines, not a bar."""
    import io

    from rheosim.runtime.progress import Progress

    out = io.StringIO()
    bar = Progress(300, 0.01, interval=0.0, stream=out)
    for _ in range(3):
        bar.update(100)
    bar.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("rheosim: step 300 of 300 (100 %), strain 3")


def test_a_full_gap_closure_is_refused_for_the_adaptive_integrator(make_scene):
    """max_gap_closure = 1 made adaptive_heun divide by zero (1 - f): refused before anything runs."""
    spec = make_scene([{"kind": "generalized_entropic", "kn": 1000.0, "eps_c": 0.1}], n=8, phi=0.5,
                      integrator={"kind": "adaptive_heun"}, max_gap_closure=1.0)
    with pytest.raises(SpecError, match=r"run.max_gap_closure = 1 .* fraction below 1"):
        rheosim.Simulation(spec)


UNDECLARED_WALLS = '''
from typing import Literal

from rheosim.core.components import Boundary
from rheosim.plugins.boundaries.walls import Walls, wall_minimum_image, wall_wrap
from rheosim.core.registry import register


@register
class SaysWalls(Boundary):
    kind: Literal["says_walls"] = "says_walls"
    periodic_y = False
    moves_image = False
    minimum_image = wall_minimum_image
    wrap = wall_wrap

    def walls(self) -> bool:
        return True


@register
class ThickWalls(Walls):
    kind: Literal["thick_walls"] = "thick_walls"
'''


def test_walled_boundaries_declare_their_fields_through_the_base_classes(tmp_path, toy_plugin_module):
    """The fields the framework reads from walled boundaries (wall_layer; pressure, wall_drag_value)
    are declared on WalledBoundary and ImposedStressWalls, which the built-ins derive from; a plugin
    that says walls() without deriving is refused, naming it; one that derives gets its wall_layer."""
    from rheosim.core.components import ImposedStressWalls, WalledBoundary
    from rheosim.plugins.boundaries.pressure_walls import PressureWalls
    from rheosim.plugins.boundaries.walls import Walls

    assert "wall_layer" in WalledBoundary.model_fields and "pressure" in ImposedStressWalls.model_fields
    assert issubclass(Walls, WalledBoundary) and issubclass(PressureWalls, ImposedStressWalls)
    assert "wall_layer" not in Walls.__dict__.get("__annotations__", {})  # inherited, not redeclared
    with toy_plugin_module(tmp_path, "undeclared_walls", UNDECLARED_WALLS,
                           [("boundary", "says_walls"), ("boundary", "thick_walls")]):
        scene = {"system": {"n": 30, "phi": 0.6, "kT": 1.0, "Pe": 1.0, "seed": 1},
                 "potentials": [{"kind": "harmonic", "kn": 1000.0}], "run": {"steps": 1}}
        with pytest.raises(SpecError, match="says_walls.*does not derive from rheosim.core.components.WalledBoundary"):
            rheosim.Simulation({**scene, "boundary": {"kind": "says_walls"}})
        rows = {}
        for layer in (1.5, 3.0):
            sim = rheosim.Simulation({**scene, "boundary": {"kind": "thick_walls", "wall_layer": layer}})
            wall_y = np.abs(sim.state.positions[sim.state.wall != 0, 1])
            assert wall_y.min() >= 0.5 * sim.state.Ly - 1e-9 and wall_y.max() <= 0.5 * sim.state.Ly + layer
            rows[layer] = len(np.unique(np.round(wall_y - wall_y.min(), 6)))
        assert rows == {1.5: 1, 3.0: 2}  # the plugin's wall_layer builds the packing's wall rows
