"""Run under NUMBA_ENABLE_CUDASIM=1 by tests/test_boundary_images.py: the toy boundaries of that test
on the CUDA backend. The large path's device cell list (forced at N = 150 by LARGE_MIN_N = 0)
against the O(N^2) reference under the tilted cell's own images; the one-block path (whose full
lists test every pair with the boundary's minimum image) against the CPU serial loop for both
toys; the large path refusing the y-shifted cell. Prints one JSON line."""
import importlib
import importlib.util
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # tests/image_toys.py, which the test module imports
spec = importlib.util.spec_from_file_location("boundary_images_test", HERE.parent / "test_boundary_images.py")
T = importlib.util.module_from_spec(spec)
spec.loader.exec_module(T)

import rheosim  # noqa: E402
from rheosim.gpu import backend  # noqa: E402
from rheosim.scene.specs import SpecError  # noqa: E402

tmp = Path(tempfile.mkdtemp())
(tmp / "toy_images_boundaries.py").write_text(T.TOYS)
sys.path.insert(0, str(tmp))
toys = importlib.import_module("toy_images_boundaries")
IMAGE = {"toy_tilted": toys.tilted_minimum_image, "toy_yshift": toys.yshift_minimum_image}


def scene(kind, device, steps):
    d = T._scene(kind)
    d["run"].update(steps=steps, backend=device, chunk=steps, max_overlap=0.6)
    d["integrator"] = {"kind": "euler_maruyama"}
    return d


def large_list():
    backend.LARGE_MIN_N = 0
    try:
        st = T.toy_state(toys, "toy_tilted")
        sim = rheosim.Simulation(scene("toy_tilted", "cuda", 1), state=st)
        box = sim.loop_box.copy()
        got, _ = sim.gpu_loop.build_at({"pos": st.positions, "diam": st.diameters, "iz_all": sim._iz, "sz": sim._sz,
                                    "box": box})
        want = T.reference(IMAGE["toy_tilted"], st, T.SKIN)
        return {"large": type(sim.gpu_loop).__name__, "same": got == want, "pairs": [len(got), len(want)]}
    finally:
        backend.LARGE_MIN_N = 4096


def one_block(kind, steps=20):
    """From a state with one overlapping pair across the toy's shifted edge (disks 2 and 3)."""
    st = T.toy_state(toys, kind)
    L = T.L
    if kind == "toy_yshift":
        st.positions[2] = [0.5 * L - 0.2, 0.3]
        st.positions[3] = toys.yshift_wrap(0.5 * L + 0.8, 0.3, L, L, 0.0)
    else:
        st.positions[2] = [0.3, 0.5 * L - 0.2]
        st.positions[3] = toys.tilted_wrap(0.3, 0.5 * L + 0.8, L, L, 0.0)
    gap0 = np.hypot(*IMAGE[kind](*(st.positions[2] - st.positions[3]), L, L, 0.0))
    gpu = rheosim.Simulation(scene(kind, "cuda", steps), state=st)
    cpu = rheosim.Simulation(scene(kind, "cpu", steps), state=st)
    gpu.run(steps=steps, record=False)
    cpu.run(steps=steps, record=False)
    moved = float(np.abs(cpu.state.positions - st.positions).max())
    gap = np.hypot(*IMAGE[kind](*(cpu.state.positions[2] - cpu.state.positions[3]), L, L, 0.0))
    return {"path": type(gpu.gpu_loop).__name__, "pos": float(np.abs(gpu.state.positions - cpu.state.positions).max()),
            "moved": moved, "pair_opened": [float(gap0), float(gap)]}


def large_refuses_yshift():
    backend.LARGE_MIN_N = 0
    try:
        rheosim.Simulation(scene("toy_yshift", "cuda", 1), state=T.toy_state(toys, "toy_yshift"))
        return "accepted"
    except SpecError as err:
        return str(err)
    finally:
        backend.LARGE_MIN_N = 4096


print(json.dumps({"large_list": large_list(), "one_block": {k: one_block(k) for k in IMAGE},
                  "large_refusal": large_refuses_yshift()}))
