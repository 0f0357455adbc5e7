"""The docs stay true: the spec reference matches the current schema, and the plugin guide's
worked example (a Hertzian contact) registers, validates and gives the analytic pair force."""
from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rheosim
from rheosim.core import registry
from rheosim.scene.specs import SpecError, parse_scene, scene_model

DOCS = Path(__file__).resolve().parents[1] / "docs"
MARK = "# plugin-guide-example"


def test_spec_reference_is_up_to_date():
    proc = subprocess.run([sys.executable, str(DOCS / "make_spec_reference.py"), "--check"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _example_blocks() -> dict[str, str]:
    """The python blocks of plugin-guide.md marked `# plugin-guide-example: <file name>`."""
    text = (DOCS / "plugin-guide.md").read_text()
    blocks = {}
    for code in re.findall(r"^```python\n(.*?)^```", text, re.S | re.M):
        for line in code.splitlines():
            if line.strip().startswith(MARK):
                name = line.strip()[len(MARK):].lstrip(":").strip()
                assert name.endswith(".py"), f"marker without a file name: {line!r}"
                blocks[name] = code
                break
    return blocks


def _scene(potential):
    return {"system": {"n": 2, "phi": 0.1, "Pe": 0.0}, "potentials": [potential], "run": {"steps": 1}}


@pytest.fixture
def guide_example(tmp_path, monkeypatch):
    """Write the guide's example files to a temporary directory, import the plugin module
    (registering 'hertz'), and undo the registration afterwards."""
    blocks = _example_blocks()
    assert set(blocks) == {"rheosim_hertz.py", "test_rheosim_hertz.py"}, sorted(blocks)
    for name, code in blocks.items():
        (tmp_path / name).write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("RHEOSIM_CACHE_DIR", str(tmp_path / "kernels"))
    parse_scene(_scene({"kind": "harmonic"}))  # the scene model is now built (and cached)
    plugin = importlib.import_module("rheosim_hertz")
    yield plugin
    registry._registry["potential"].pop("hertz", None)
    registry._origin.pop(("potential", "hertz"), None)
    for name in ("rheosim_hertz", "test_rheosim_hertz"):
        sys.modules.pop(name, None)
    scene_model.cache_clear()


def test_plugin_guide_example_gives_the_hertz_force(guide_example):
    # the guide's claim: registered after the first parse, the kind validates at once
    parse_scene(_scene({"kind": "hertz"}))
    with pytest.raises(SpecError, match=r"potentials\[0\]\.k: must be greater than 0, got -1\.0"):
        parse_scene(_scene({"kind": "hertz", "k": -1.0}))

    # the guide's own test, as written there
    guide_test = importlib.import_module("test_rheosim_hertz")
    tests = [f for name, f in vars(guide_test).items() if name.startswith("test_") and callable(f)]
    assert tests
    for test in tests:
        test()

    # and an independent check: unequal disks along an oblique direction, overlap 0.05
    k, d = 2.5e4, np.array([1.0, 1.4])
    dij, r = 1.2, 1.15
    u = np.array([-0.28, 0.96])  # unit vector from disk 0 to disk 1
    p0 = np.array([0.4, -0.3])
    state = rheosim.State(positions=[p0, p0 + r * u], diameters=d, Lx=8.0, Ly=8.0)
    sim = rheosim.Simulation(_scene({"kind": "hertz", "k": k}), state=state)
    assert sim.composition.components["potentials"] == ["hertz"]
    f = sim.forces()
    magnitude = k * (dij - r) ** 1.5
    np.testing.assert_allclose(f[0], -magnitude * u, rtol=1e-12)  # repulsive: 0 pushed away from 1
    np.testing.assert_array_equal(f[0], -f[1])                     # equal and opposite
    # the stress of the pair: S = F_01 (x) r_01 / A, with P = S_yy > 0
    S = sim.stress()
    np.testing.assert_allclose(S, np.outer(f[0], -r * u) / 64.0, rtol=1e-12)
    assert S[1, 1] > 0
    # zero beyond contact
    apart = rheosim.State(positions=[p0, p0 + 1.21 * u], diameters=d, Lx=8.0, Ly=8.0)
    assert np.all(rheosim.Simulation(sim.spec, state=apart).forces() == 0.0)


def _toml_scenes(name: str) -> list[dict]:
    """The TOML blocks of docs/<name> that are whole scenes (they have a [system] table)."""
    import tomllib

    blocks = re.findall(r"```toml\n(.*?)```", (DOCS / name).read_text(), re.S)
    return [tomllib.loads(b) for b in blocks if "[system]" in b]


def _flags(spec: dict) -> dict[str, str]:
    sim = rheosim.Simulation(spec)
    sim.run_scene()
    ds = rheosim.results_dataset(sim)
    assert sim.recorded_steps > 0
    return {v: ds[v].attrs["error_warning"] for v in ds.data_vars if ds[v].attrs.get("error_warning")}


def test_the_user_guides_scene_runs_clean_as_printed():
    """Issue 21: a scene written from the docs printed 'not to be trusted'. Now every error bar is trusted."""
    (scene,) = _toml_scenes("user-guide.md")
    assert _flags(scene) == {}


def test_the_plugin_guides_scene_runs_clean_as_printed(guide_example):
    (scene,) = _toml_scenes("plugin-guide.md")
    assert scene["potentials"][0]["kind"] == "hertz"
    assert _flags(scene) == {}


def test_plugin_guide_loop_interface_tables_are_generated():
    """The box-field and stop-code tables of the plugin guide are those of rheosim.core.loop_interface."""
    from rheosim.core.loop_interface import box_table, stop_table

    text = (DOCS / "plugin-guide.md").read_text()
    for name, table in (("box", box_table()), ("stops", stop_table())):
        m = re.search(rf"<!-- loop-interface:{name} -->\n(.*?)\n<!-- /loop-interface:{name} -->", text, re.S)
        assert m and m.group(1) == table, f"regenerate the {name} table from rheosim.core.loop_interface"


def test_plugin_guide_capability_table_is_generated():
    from rheosim.core.capabilities import table_markdown

    text = (DOCS / "plugin-guide.md").read_text()
    m = re.search(r"<!-- capabilities -->\n(.*?)\n<!-- /capabilities -->", text, re.S)
    assert m and m.group(1) == table_markdown(), "regenerate the capability table from rheosim.core.capabilities"
