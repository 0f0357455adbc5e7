"""Run under NUMBA_ENABLE_CUDASIM=1 by tests/test_gpu_large.py: the large path of the CUDA backend
(rheosim.gpu.large, forced at tiny N by LARGE_MIN_N = 0) against the CPU loop and the CPU list
builder; prints one JSON line of measured results."""
import json
import sys

import numpy as np
import rheosim
from rheosim.gpu import backend
from rheosim.geometry.neighbours import build_pairs
from rheosim.runtime.simulation import SimulationError
from rheosim.scene.specs import SpecError

LARGE_MIN_N = backend.LARGE_MIN_N  # the real threshold, for the threshold case
backend.LARGE_MIN_N = 0  # every other cuda Simulation here takes the large path


OBSERVERS = [{"kind": "stress", "every": 5}, {"kind": "contacts", "every": 7}]


def scene(device, *, n=64, steps=200, chunk=70, pe=5.0, integ="euler_maruyama", dt=None, kn=1e3, noise=True,
          pots=None, observers=OBSERVERS):
    d = {"system": {"n": n, "phi": 0.7, "kT": 1.0, "Pe": pe, "seed": 3},
         "potentials": pots or [{"kind": "harmonic", "kn": kn}], "integrator": {"kind": integ},
         "observers": observers, "run": {"steps": steps, "chunk": chunk, "backend": device}}
    if noise:
        d["noise"] = {"kind": "brownian"}
    if dt is not None:
        d["integrator"]["dt"] = dt
        d["run"]["max_dt_stiffness"] = 2.0
    return d


def device_pairs(sim, pos, offset):
    """The pairs (i < j) and rows (by permanent id) of the device list built from ``pos`` at this offset."""
    box = sim.loop_box.copy()
    box[2] = offset
    return sim.gpu_loop.build_at({"pos": pos, "diam": sim.state.diameters, "iz_all": sim._iz, "sz": sim._sz, "box": box})


def cpu_pairs(sim, pos, offset):
    st = sim.state
    start = np.zeros(st.diameters.shape[0] + 1, dtype=np.int64)
    nbr = np.zeros(100_000, dtype=np.int64)
    count = build_pairs(pos, st.diameters, st.Lx, st.Ly, offset, True, sim.reach + sim.spec.run.skin, start, nbr)
    return {(i, int(nbr[k])) for i in range(len(start) - 1) for k in range(start[i], start[i + 1])}, count


def lists():
    """(i) The device cell list against the CPU build on sheared states (offsets on both sides)."""
    cpu = rheosim.Simulation(scene("cpu", n=150, steps=120))
    sim = rheosim.Simulation(scene("cuda", n=150, steps=120))
    out = {"cells": [sim.gpu_loop.ncx, sim.gpu_loop.ncy], "same": [], "pairs": [], "rows_equal": None}
    rows = []
    for steps in (0, 60, 60):
        cpu.run(steps=steps, record=False)
        pos, off = cpu.state.positions.copy(), float(cpu.loop_box[2])
        want, count = cpu_pairs(cpu, pos, off)
        got, row = device_pairs(sim, pos, off)
        out["same"].append(got == want)
        out["pairs"].append([len(got), count, round(off, 3)])
        rows.append(row)
    sim.gpu_loop.threads, sim.gpu_loop.max_blocks = 3, 7  # another grid: the same rows, in the same order
    out["rows_equal"] = device_pairs(sim, pos, off)[1] == rows[-1]
    from numba import cuda

    out["sorted"] = sim.gpu_loop.sort
    sim.gpu_loop.maxnb = 2  # rows too narrow for the list: widened and built again
    sim.gpu_loop.d_nbr = cuda.device_array((2, sim.gpu_loop.n), dtype=np.int32)
    got, row = device_pairs(sim, pos, off)
    out["grown"] = [sim.gpu_loop.maxnb, max(len(r) for r in row), got == want and row == rows[-1]]
    out["rows_without_repeats"] = all(len(r) == len(set(r)) for r in rows[-1])
    return out


def threshold():
    """At the real threshold (LARGE_MIN_N disks) the large path is taken by default, one disk fewer
    runs in one block, and the large path's device list holds exactly the CPU builder's pairs.
    (A step there costs about 21 s in the simulator, a list build 8 s: so the runs above are of 64
    disks with the threshold lowered, and only the list is checked at the real size.)"""
    backend.LARGE_MIN_N = LARGE_MIN_N
    try:
        cpu = rheosim.Simulation(scene("cpu", n=LARGE_MIN_N, steps=10))
        at = rheosim.Simulation(scene("cuda", n=LARGE_MIN_N, steps=10))
        below = rheosim.Simulation(scene("cuda", n=LARGE_MIN_N - 1, steps=10))
    finally:
        backend.LARGE_MIN_N = 0
    pos, off = cpu.state.positions.copy(), float(cpu.loop_box[2])
    want, count = cpu_pairs(cpu, pos, off)
    got, _ = device_pairs(at, pos, off)
    return {"n": LARGE_MIN_N, "paths": [type(at.gpu_loop).__name__, type(below.gpu_loop).__name__],
            "same": got == want, "pairs": [len(got), count]}


def agreement(steps, sort=True, **kw):
    """(ii) Positions, offset and samples of the large path (disks sorted by cell on the device, or
    not) against the CPU serial loop."""
    a = rheosim.Simulation(scene("cpu", steps=steps, **kw)).run(steps=steps)
    b = rheosim.Simulation(scene("cuda", steps=steps, **kw))
    b.gpu_loop.sort = sort
    offsets = []
    for part in (steps // 2, steps - steps // 2):  # the offset at half-way, to see it wrap
        b.run(steps=part)
        offsets.append(float(b.loop_box[2]))
    scale = float(np.abs(a.state.positions).max())
    out = {"pos": float(np.abs(a.state.positions - b.state.positions).max() / scale),
           "offset": abs(float(a.loop_box[2] - b.loop_box[2])), "step": [a.state.step, b.state.step],
           "builds": [int(a._nl[2]), int(b._nl[2])], "strain": float(b.loop_box[3]), "offsets": offsets,
           "Lx": float(b.state.Lx), "Ly": float(b.state.Ly), "cells": [b.gpu_loop.ncx, b.gpu_loop.ncy],
           # the device's order of the disks: a permutation, other than the ids' own when sorted
           "order": [sorted(b.gpu_loop.ids.tolist()) == list(range(b.gpu_loop.n)),
                     bool((b.gpu_loop.ids != np.arange(b.gpu_loop.n)).any())]}
    for name in a.samples:
        va, vb = a.samples[name].values, b.samples[name].values
        out[name] = float(np.abs(va - vb).max() / np.abs(va).max()) if va.shape == vb.shape else -1.0
        out[name + "_rows"] = [len(va), len(vb)]
    return out


def grids(steps):
    """(iii) The same run on two grids (threads per block x blocks), bit for bit."""
    runs = []
    for threads, blocks, window in ((8, 1, 1), (3, 3, 3)):
        sim = rheosim.Simulation(scene("cuda", steps=steps, chunk=steps // 2 + 1))
        sim.gpu_loop.threads, sim.gpu_loop.max_blocks, sim.gpu_loop.reduce_threads, sim.gpu_loop.window = threads, blocks, threads, window
        runs.append(sim.run(steps=steps))
    a, b = runs
    return {"equal": bool(np.array_equal(a.state.positions, b.state.positions)
                          and np.array_equal(a.samples["stress"].values, b.samples["stress"].values)
                          and np.array_equal(a.samples["contacts"].values, b.samples["contacts"].values)),
            "builds": [int(a._nl[2]), int(b._nl[2])], "rows": len(a.samples["stress"].values)}


def blowup():
    """A blow-up stops the CPU loop and the large path at the same step with the same message."""
    stops = []
    for device in ("cpu", "cuda"):
        sim = rheosim.Simulation(scene(device, steps=50, dt=0.01, noise=False, kn=6e3, pe=1.0))
        try:
            sim.run(steps=50)
            stops.append(None)
        except SimulationError as err:
            stops.append([err.step, str(err).split(":")[1].strip()[:40]])
    return stops


def refusal():
    """Too few cells for the large path's 3 x 3 stencil: refused when the Simulation is made."""
    try:
        rheosim.Simulation(scene("cuda", n=12))
    except SpecError as err:
        return str(err)
    return None


def ensemble_refused():
    """A large-path system is not an ensemble member (it fills the GPU alone)."""
    from rheosim.runtime.gpu_ensemble import run_ensemble

    try:
        run_ensemble([rheosim.Simulation(scene("cuda", steps=10))], steps=10)
    except ValueError as err:
        return str(err)
    return None


def main():
    import time

    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    cases = {"lists": lists, "agreement": lambda: agreement(steps), "grids": lambda: grids(40), "blowup": blowup,
             "lm": lambda: agreement(40, integ="leimkuhler_matthews"),
             "athermal": lambda: agreement(40, sort=False, noise=False, observers=[],
                                           pots=[{"kind": "generalized_entropic", "kn": 1e3, "eps_c": 0.1}]),
             "refusal": refusal, "ensemble": ensemble_refused, "threshold": threshold}
    res, seconds = {}, {}
    for name, case in cases.items():
        t0 = time.perf_counter()
        res[name] = case()
        seconds[name] = round(time.perf_counter() - t0, 2)
    res["seconds"] = seconds
    print(json.dumps(res))


if __name__ == "__main__":
    sys.exit(main())
