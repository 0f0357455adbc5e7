"""The CUDA backend (run.backend = "cuda") against the CPU loop, in the CUDA simulator
(NUMBA_ENABLE_CUDASIM=1, in a subprocess so that this process's Numba is untouched): the same
scene on both gives the same positions, offset and samples to rounding (measured: bit for bit for
harmonic contacts with Brownian noise, 1e-16 for the entropic analogue), a plugin's potential
whose kernel calls another njit function included; the kernel's results do
not depend on its block size; a blow-up stops both at the same step with the same message; and a
scene the backend cannot run is refused before anything runs, naming the field."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import rheosim
from rheosim.scene.specs import SpecError

CHECKS = Path(__file__).parent / "gpu_checks" / "compare.py"
FULL = os.environ.get("RHEOSIM_FULL") == "1"


@pytest.fixture(scope="module")
def measured():
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    steps = "1000" if FULL else "100"  # Euler-Maruyama steps (the simulator runs ~25 steps/s); CI: all cases shorter
    proc = subprocess.run([sys.executable, str(CHECKS), steps], capture_output=True, text=True, env=env,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", ["em", "lm", "entropic", "plugin"])
def test_cpu_and_gpu_agree_step_by_step(measured, case):
    r = measured[case]
    assert r["step"][0] == r["step"][1]
    assert r["pos"] <= 1e-10 and r["offset"] <= 1e-12, r
    assert r["stress_rows"][0] == r["stress_rows"][1] > 0 and r["contacts_rows"][0] == r["contacts_rows"][1] > 0
    assert r["stress"] <= 1e-10 and r["contacts"] <= 1e-10, r


def test_the_kernel_does_not_depend_on_its_block_size(measured):
    assert measured["threads_equal"]


def test_an_ensemble_in_one_launch_is_each_system_run_alone(measured):
    e = measured["ensemble"]
    assert all(e["errors"]) and all(e["equal"]) and e["steps"] == e["counts"] and len(set(e["counts"])) == 2, e


def test_a_sweep_on_the_gpu_runs_its_points_as_an_ensemble_and_stores_what_the_cpu_does(measured):
    r = measured["sweep"]
    assert r["ran"] == [4, 4] and r["status"] == [4, 4], r  # every point done (status 1)
    assert r["P"] <= 1e-10 and r["tau"] <= 1e-10, r


def test_a_blow_up_stops_both_backends_at_the_same_step(measured):
    cpu, gpu = measured["blowup"]
    assert cpu is not None and cpu == gpu


@pytest.mark.parametrize("change, field", [
    ({"integrator": {"kind": "heun"}}, "integrator 'heun'"),
    ({"boundary": {"kind": "walls"}}, "boundary 'walls'"),
    ({"observers": [{"kind": "trajectory"}]}, "observer 'trajectory'"),
    ({"run": {"steps": 10, "backend": "cuda", "sort": "cell"}}, "run.sort = 'cell'"),
])
def test_a_scene_the_backend_cannot_run_is_refused_first(change, field):
    spec = {"system": {"n": 12, "phi": 0.7, "kT": 1.0, "Pe": 1.0}, "potentials": [{"kind": "harmonic"}],
            "run": {"steps": 10, "backend": "cuda"}, **change}
    with pytest.raises(SpecError, match=f'run.backend = "cuda": {field}'):
        rheosim.Simulation(spec)


def test_without_a_gpu_the_backend_says_so():
    if os.environ.get("NUMBA_ENABLE_CUDASIM") == "1":
        pytest.skip("this process runs the simulator")
    from numba import cuda

    if cuda.is_available():
        pytest.skip("a GPU is present")
    spec = {"system": {"n": 12, "phi": 0.7, "kT": 1.0, "Pe": 1.0}, "potentials": [{"kind": "harmonic"}],
            "run": {"steps": 10, "backend": "cuda"}}
    with pytest.raises(SpecError, match="no CUDA GPU is available here"):
        rheosim.Simulation(spec)
