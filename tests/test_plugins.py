"""A toy third-party potential registered through the `rheosim.plugins` entry point."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

TOY = Path(__file__).parent / "toy_plugin" / "toy_rheosim_potential.py"


@pytest.fixture
def toy_site(tmp_path):
    """A site directory holding the toy module and a dist-info that declares its entry point,
    exactly what `pip install` of a plugin package leaves behind."""
    shutil.copy(TOY, tmp_path / TOY.name)
    info = tmp_path / "toy_rheosim_potential-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-rheosim-potential\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rheosim.plugins]\ntoy = toy_rheosim_potential:Cubic\n")
    return tmp_path


def _cli(args, site):
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = "import sys; from rheosim.cli.main import app; sys.argv = ['rheosim'] + sys.argv[1:]; app()"
    return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True,
                          timeout=300)


def test_entry_point_plugin_listed_in_plugins_and_schema(toy_site):
    out = _cli(["plugins"], toy_site)
    assert out.returncode == 0, out.stderr
    assert "toy_cubic" in out.stdout and "toy_rheosim_potential" in out.stdout
    out = _cli(["schema"], toy_site)
    assert out.returncode == 0, out.stderr
    schema = json.loads(out.stdout)
    assert "Cubic" in schema["$defs"]
    assert schema["$defs"]["Cubic"]["properties"]["k"]["exclusiveMinimum"] == 0


def test_entry_point_plugin_validates_and_runs(toy_site, tmp_path):
    scene = tmp_path / "toy.toml"
    scene.write_text("""
[system]
n = 2
phi = 0.1
kT = 1.0
Pe = 0.0
[[potentials]]
kind = "toy_cubic"
k = 1e5
[integrator]
kind = "euler_maruyama"
dt = 1e-6
[run]
steps = 10
""")
    bad = tmp_path / "bad.toml"
    bad.write_text(scene.read_text().replace("k = 1e5", "k = -1.0"))
    out = _cli(["validate", str(bad)], toy_site)
    assert out.returncode == 2 and "potentials[0].k: must be greater than 0, got -1.0" in out.stdout
    code = f"""
import numpy as np
from rheosim.scene.specs import load_scene
from rheosim.runtime.simulation import Simulation
from rheosim.core.state import State
spec = load_scene({str(scene)!r})
st = State(positions=[[0.0, 0.0], [0.95, 0.0]], diameters=[1.0, 1.0], Lx=10.0, Ly=10.0)
sim = Simulation(spec, state=st)
f = sim.forces()
assert abs(f[1, 0] - 1e5 * 0.05**2) < 1e-6 and np.array_equal(f[0], -f[1]), f
x0 = sim.positions[1, 0]
sim.run(steps=10)
assert sim.positions[1, 0] > x0  # pushed apart
print("ok", sim.composition.components["potentials"])
"""
    env = {**os.environ, "PYTHONPATH": str(toy_site)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "ok ['toy_cubic']" in out.stdout
