"""Run under NUMBA_ENABLE_CUDASIM=1 by tests/test_gpu.py: the CUDA backend against the CPU loop on
tiny scenes; prints one JSON line of measured differences."""
import json
import sys

import math
from typing import Literal

import numpy as np
from numba import njit

import rheosim
from rheosim.core.components import Potential
from rheosim.core.registry import register
from rheosim.runtime.simulation import SimulationError


@njit
def _three_halves(h):
    return h * math.sqrt(h)


@njit
def hertz_force(r, dij, p):
    """A plugin's kernel that calls another njit function: both are compiled for the device."""
    overlap = dij - r
    if overlap > 0.0:
        return p[0] * _three_halves(overlap)
    return 0.0


@register
class GpuHertz(Potential):
    """Hertzian contact, registered in-process (as a plugin would be)."""

    kind: Literal["gpu_hertz"] = "gpu_hertz"
    kn: float = 1e3
    kernel = hertz_force

    def parameters(self, ctx):
        return (float(self.kn),)

    def reach(self, ctx):
        return 0.0

    def stiffness(self, ctx):
        return float(self.kn)


def scene(backend, *, pots=None, integ="euler_maruyama", noise=True, n=12, steps=200, chunk=70, dt=None):
    d = {"system": {"n": n, "phi": 0.7, "kT": 1.0, "Pe": 1.0, "seed": 3},
         "potentials": pots or [{"kind": "harmonic", "kn": 1e3}], "integrator": {"kind": integ},
         "observers": [{"kind": "stress", "every": 5}, {"kind": "contacts", "every": 7}],
         "run": {"steps": steps, "chunk": chunk, "backend": backend}}
    if dt is not None:
        d["integrator"]["dt"] = dt
        d["run"]["max_dt_stiffness"] = 2.0
    if noise:
        d["noise"] = {"kind": "brownian"}
    return d


def compare(steps, threads=None, **kw):
    a = rheosim.Simulation(scene("cpu", steps=steps, **kw)).run(steps=steps)
    b = rheosim.Simulation(scene("cuda", steps=steps, **kw))
    if threads:
        b.gpu_loop.threads = threads
    b.run(steps=steps)
    scale = float(np.abs(a.state.positions).max())
    out = {"pos": float(np.abs(a.state.positions - b.state.positions).max() / scale),
           "offset": abs(float(a.loop_box[2] - b.loop_box[2])), "step": [a.state.step, b.state.step]}
    for name in ("stress", "contacts"):
        va, vb = a.samples[name].values, b.samples[name].values
        out[name] = float(np.abs(va - vb).max() / np.abs(va).max()) if va.shape == vb.shape else -1.0
        out[name + "_rows"] = [len(va), len(vb)]
    return out, b


def main():
    import tempfile
    import time

    em_steps = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    short = em_steps < 1000  # the CI form: the other cases shorter too
    k = 60 if short else 150  # steps of the other agreement cases

    def threads_equal():
        runs = []
        for threads in (3, 8):
            sim = rheosim.Simulation(scene("cuda", steps=k))
            sim.gpu_loop.threads = threads
            runs.append(sim.run(steps=k))
        return bool(np.array_equal(runs[0].state.positions, runs[1].state.positions)
                    and np.array_equal(runs[0].samples["stress"].values, runs[1].samples["stress"].values))

    def blowup():
        stops = []
        for backend in ("cpu", "cuda"):
            sim = rheosim.Simulation(scene(backend, steps=50, dt=0.01, noise=False, pots=[{"kind": "harmonic", "kn": 6e3}]))
            try:
                sim.run(steps=50)
                stops.append(None)
            except SimulationError as err:
                stops.append([err.step, str(err).split(":")[1].strip()[:40]])
        return stops

    def sweep_case():
        with tempfile.TemporaryDirectory() as tmp:
            return sweep(tmp, 30 if short else 60)

    cases = {"em": lambda: compare(em_steps, chunk=em_steps // 3 + 1)[0],
             "lm": lambda: compare(k, integ="leimkuhler_matthews")[0],
             "entropic": lambda: compare(k, pots=[{"kind": "generalized_entropic", "kn": 1e3, "eps_c": 0.1}], noise=False)[0],
             "plugin": lambda: compare(k, pots=[{"kind": "gpu_hertz", "kn": 1e3}, {"kind": "harmonic", "kn": 1e2}])[0],
             "threads_equal": threads_equal, "blowup": blowup,
             "ensemble": lambda: ensemble((50, 50, 30) if short else (120, 120, 70)), "sweep": sweep_case}
    res, seconds = {}, {}
    for name, case in cases.items():
        t0 = time.perf_counter()
        res[name] = case()
        seconds[name] = round(time.perf_counter() - t0, 2)
    res["seconds"] = seconds
    print(json.dumps(res))


def ensemble(counts):
    """Three systems (other seeds and shear rates) in one launch, ``counts`` steps each, against
    each run alone."""
    from rheosim.runtime.gpu_ensemble import run_ensemble

    def spec(seed, pe):
        d = scene("cuda", steps=max(counts), chunk=max(counts) // 2 - 10)
        d["system"] = {**d["system"], "seed": seed, "Pe": pe}
        return d

    together = [rheosim.Simulation(spec(seed, pe)) for seed, pe in ((1, 1.0), (2, 1.0), (3, 2.0))]
    errors = run_ensemble(together, steps=list(counts))
    alone = [rheosim.Simulation(spec(seed, pe)).run(steps=c) for (seed, pe), c in zip(((1, 1.0), (2, 1.0), (3, 2.0)), counts)]
    return {"errors": [e is None for e in errors],
            "equal": [bool(np.array_equal(a.state.positions, b.state.positions)
                           and np.array_equal(a.samples["stress"].values, b.samples["stress"].values))
                      for a, b in zip(together, alone)],
            "steps": [s.state.step for s in together], "counts": list(counts)}


def sweep(tmp, steps):
    """A 4-point sweep (two Pe, two seeds) of ``steps`` steps with run.backend = "cuda" against the
    same on the CPU."""
    import xarray as xr

    from rheosim.scene.sweep import parse_sweep
    from rheosim.sweeps.runner import run_sweep

    out = {}
    for backend in ("cpu", "cuda"):
        base = scene(backend, steps=steps, chunk=25)
        sw = parse_sweep({"name": f"gpu_{backend}", "base": base,
                          "grid": {"system.Pe": [1.0, 2.0], "system.seed": [1, 2]}})
        report = run_sweep(sw, f"{tmp}/{backend}.zarr", workers=1)
        ds = xr.open_zarr(f"{tmp}/{backend}.zarr", consolidated=False).load()
        out[backend] = (report.ran, ds)
    a, b = out["cpu"][1], out["cuda"][1]
    return {"ran": [out["cpu"][0], out["cuda"][0]], "status": [int(a.status.sum()), int(b.status.sum())],
            "P": float(abs(a.P - b.P).max() / abs(a.P).max()), "tau": float(abs(a.tau - b.tau).max() / abs(a.tau).max())}


if __name__ == "__main__":
    sys.exit(main())
