"""The composed loop is cached across processes and recompiled when any kernel source changes,
including a module the kernel itself imports (which Numba's own cache does not track)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

KERNEL = '''
from typing import Literal
from numba import njit
from rheosim.core.components import Potential
from rheosim.core.registry import register
from toy_cache_helper import scale


@njit
def toy_force(r, dij, p):
    overlap = dij - r
    return scale() * p[0] * overlap if overlap > 0.0 else 0.0


@register
class ToyCache(Potential):
    """Harmonic contact times a factor from a helper module."""
    kind: Literal["toy_cache"] = "toy_cache"
    kernel = toy_force
    def parameters(self, ctx):
        return (1000.0,)
    def reach(self, ctx):
        return 0.0
    def stiffness(self, ctx):
        return 3000.0
'''

RUN = '''
import json, time
import toy_cache_kernel
from rheosim.runtime.simulation import Simulation
from rheosim.core.state import State
spec = {"system": {"n": 2, "phi": 0.1, "Pe": 0.0}, "potentials": [{"kind": "toy_cache"}],
        "observers": [], "run": {"steps": 5}}
st = State(positions=[[0.0, 0.0], [0.9, 0.0]], diameters=[1.0, 1.0], Lx=10.0, Ly=10.0)
t0 = time.perf_counter()
sim = Simulation(spec, state=st)
sim.run(steps=5)
start = time.perf_counter() - t0
disp = sim.composition.run_chunk
print(json.dumps({"key": sim.composition.key, "x1": float(sim.positions[1, 0]),
                  "hits": sum(disp.stats.cache_hits.values()), "misses": sum(disp.stats.cache_misses.values()),
                  "start_s": start}))
'''


def _run(tmp_path, cache):
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "RHEOSIM_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", RUN], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_loop_cached_across_processes_and_invalidated_by_source_edits(tmp_path):
    (tmp_path / "toy_cache_kernel.py").write_text(textwrap.dedent(KERNEL))
    helper = tmp_path / "toy_cache_helper.py"
    helper.write_text("from numba import njit\n\n@njit\ndef scale():\n    return 1.0\n")
    cache = tmp_path / "kernels"
    cold = _run(tmp_path, cache)
    warm = _run(tmp_path, cache)
    assert cold["misses"] >= 1 and cold["hits"] == 0
    assert warm["hits"] >= 1 and warm["misses"] == 0, warm
    assert warm["key"] == cold["key"] and warm["x1"] == cold["x1"]
    # construction to first steps from the cache: a fraction of the cold compile (a ratio, not
    # seconds, so that a loaded machine does not fail it; measured about 0.5 s against 4-6 s)
    assert warm["start_s"] < cold["start_s"] / 3, (warm, cold)
    # an edit two imports away from the loop: a new key, a fresh compile, the new physics
    helper.write_text("from numba import njit\n\n@njit\ndef scale():\n    return 2.0\n")
    edited = _run(tmp_path, cache)
    assert edited["key"] != cold["key"] and edited["misses"] >= 1
    # twice the force moves disk 1 further from disk 0
    assert edited["x1"] > cold["x1"] > 0.9


BARRIER = '''
import os, sys, time, pathlib
here = pathlib.Path(os.environ["BARRIER_DIR"])
(here / f"ready_{os.getpid()}").touch()
while len(list(here.glob("ready_*"))) < 2:   # both processes imported rheosim: start together
    time.sleep(0.01)
'''


def test_two_processes_starting_one_loop_compile_it_once(tmp_path):
    """Sweep workers (or test workers) that start the same scene at the same moment: one compiles
    the loop under the cache's lock, the other waits and loads it (a cache hit, not a second
    compile), and both run the same trajectory."""
    (tmp_path / "toy_cache_kernel.py").write_text(textwrap.dedent(KERNEL))
    (tmp_path / "toy_cache_helper.py").write_text("from numba import njit\n\n@njit\ndef scale():\n    return 1.0\n")
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "RHEOSIM_CACHE_DIR": str(tmp_path / "kernels"),
           "BARRIER_DIR": str(barrier)}
    code = RUN.replace("t0 = time.perf_counter()", BARRIER + "t0 = time.perf_counter()")
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    runs = [json.loads(o[0].strip().splitlines()[-1]) for o in outs]
    assert sorted(r["misses"] for r in runs) == [0, 1], runs
    assert sorted(r["hits"] for r in runs) == [0, 1], runs
    assert runs[0]["key"] == runs[1]["key"] and runs[0]["x1"] == runs[1]["x1"]


def test_a_lock_that_cannot_be_made_still_compiles(tmp_path):
    """A cache folder the process may not write (here: one that does not exist) has no lock file:
    the loop compiles unlocked and runs."""
    from numba import njit

    from rheosim.compose.cache import compiled_once

    @njit
    def twice(x):
        return 2.0 * x

    compiled_once(twice, [1.5], tmp_path / "absent" / "loop_x.py")
    assert len(twice.signatures) == 1 and twice(1.5) == 3.0
    assert not (tmp_path / "absent").exists()
