"""The CUDA chunk loop behind ``run.backend = "cuda"``, with the contract of the CPU composition:
``GpuLoop.call(values)`` takes the arguments of ``run_chunk`` by name, advances the state in place
and returns ``(status, done)``, so the Simulation's chunking, sampling and blow-up handling are
the same for both backends.

What it runs (the rest is refused before anything runs, naming the field): one-stage fixed-step
integrators (``euler_maruyama``, ``leimkuhler_matthews``), a boundary without walls
(``lees_edwards``), any potentials, the Brownian noise or none, and observers made of pair and
finish fragments (``stress``, ``contacts``); no gap check. Each chunk copies the state to the
device and back (16 N bytes each way); the neighbour list stays on the device between chunks
(built there, all pairs in O(N^2 / threads), when the skin criterion asks for it).
"""
from __future__ import annotations

import math
import os
import textwrap
import warnings

import numpy as np

from ..compose.plan import Plan
from ..compose.text import fill
from ..neighbours import sigma_min
from ..specs import SpecError
from .device import device_function
from .source import kernel_source

SUPPORTED = "one-stage fixed-step integrators (euler_maruyama, leimkuhler_matthews), lees_edwards, stress and contacts"


def simulated() -> bool:
    """True under the CUDA simulator (NUMBA_ENABLE_CUDASIM=1)."""
    return os.environ.get("NUMBA_ENABLE_CUDASIM", "0") == "1"


def unsupported(spec, gap_check: bool) -> str | None:
    """Why the CUDA backend cannot run this scene (None if it can)."""
    integ = spec.integrator
    if integ.adaptive or integ.force_evaluations != 1:
        return f"integrator {integ.kind!r}: the CUDA backend runs one-stage fixed-step integrators only"
    if spec.boundary.walls():
        return f"boundary {spec.boundary.kind!r}: the CUDA backend runs boundaries without walls (lees_edwards)"
    if gap_check:
        return "the gap check (run.max_gap_closure) is not on the CUDA backend: set it 'off' or use an integrator step small enough"
    for obs in spec.observers:
        if obs.particle_code.strip() or obs.kernels or not obs.keeps_rows or obs.needs:
            return f"observer {obs.kind!r}: the CUDA backend runs observers of pair and finish fragments only (stress, contacts)"
    return None


def check_available() -> None:
    """Refuse the backend when numba's CUDA support or a GPU is missing."""
    try:
        from numba import cuda
    except ImportError:  # pragma: no cover - numba always ships numba.cuda or numba-cuda
        raise SpecError('run.backend = "cuda" needs numba-cuda: pip install "rheosim[cuda]"') from None
    if not simulated() and not cuda.is_available():
        raise SpecError('run.backend = "cuda": no CUDA GPU is available here (numba.cuda.is_available() is False); '
                        'use backend = "cpu", or NUMBA_ENABLE_CUDASIM=1 for the (slow) CUDA simulator')


def _threads(n: int) -> int:
    """Threads per block: a warp multiple up to 128 (8 under the simulator, one Python thread each)."""
    if simulated():
        return min(8, n)
    return min(128, 32 * max(1, math.ceil(n / 32)))


class GpuLoop:
    """The kernel for one scene and its device buffers (one system)."""

    def __init__(self, sim):
        from numba import cuda

        spec = sim.spec
        self.spec = spec
        plan = Plan(list(spec.potentials), spec.noise, spec.boundary, spec.integrator, list(spec.observers))
        obs_frag = []
        for k, obs in enumerate(spec.observers):
            names = [f"o{k}_a{m}" for m in range(obs.n_accumulators)]
            fields = {f"acc{m}": a for m, a in enumerate(names)} | {"buf": f"b{k}", "row": f"row{k}", "p": f"Q{k}[s]"}
            obs_frag.append((names, fill(textwrap.dedent(obs.pair_code), fields),
                             fill(textwrap.dedent(obs.finish_code), fields)))
        self.source = kernel_source(plan, obs_frag, len(spec.potentials))
        ns = {"cuda": cuda, "math": math, "np": np, "sigma_min": device_function(sigma_min),
              "bnd_minimum_image": device_function(spec.boundary.minimum_image),
              "bnd_wrap": device_function(spec.boundary.wrap)}
        for k, pot in enumerate(spec.potentials):
            ns[f"pot{k}"] = device_function(pot.kernel)
        if spec.noise is not None:
            ns["noise_kernel"] = device_function(spec.noise.kernel)
        exec(compile(self.source, "<rheosim.gpu chunk_kernel>", "exec"), ns)
        self.kernel = cuda.jit(ns["chunk_kernel"])
        self.n = sim.state.diameters.shape[0]
        n = self.n
        self.threads = _threads(n)
        density = n / (sim.state.Lx * sim.state.Ly)
        self.maxnb = int(2.0 * density * math.pi * sim._r_list ** 2) + 16
        self._nbr = cuda.device_array((1, n, self.maxnb), dtype=np.int32)
        self._nnb = cuda.device_array((1, n), dtype=np.int32)

    def call(self, values: dict):
        """Run ``values['nsteps']`` steps on the device; same arguments and result as run_chunk."""
        from numba import cuda

        n, nsteps = self.n, int(values["nsteps"])  # 0 steps: compiles the kernel, changes nothing
        nl = values["nl"]
        ctl = np.array([[int(nl[0]), 0, 0, 0]], dtype=np.float64)
        rows = np.asarray(values["rows"], dtype=np.int64)[None, :].copy()
        bufs = [np.asarray(values[f"buf{k}"])[None] for k in range(len(self.spec.observers))]
        d = cuda.to_device
        row = lambda a: np.asarray(a, dtype=np.float64)[None]  # noqa: E731
        pos = d(np.asarray(values["pos"])[None])
        box = d(np.asarray(values["box"])[None])
        delta = d(np.asarray(values["delta"])[None])
        ref_y = d(np.asarray(values["ref_y"])[None])
        dbufs = [d(b) for b in bufs]
        dctl, drows = d(ctl), d(rows)
        args = [nsteps, int(values["step0"]), bool(values["record"]), pos, d(row(values["diam"])),
                d(row(values["iz_all"])), d(row(values["sz"])), box, cuda.device_array((1, n, 2)), self._nbr,
                self._nnb, delta, ref_y, dctl, cuda.device_array((1, self.threads, 4)),
                d(np.asarray(values["every"], dtype=np.int64)), drows,
                d(np.array([values["gdot"]], float)), d(np.array([values["dt"]], float)),
                d(np.array([values["skin"]], float)), d(np.array([values["r_list"]], float)),
                d(np.array([values["reach"]], float)), float(values["max_step"]), float(values["min_ratio"]),
                d(np.array([values["noise_key"]], np.uint64)), d(np.array([values["noise_amp"]], float))]
        args += [d(np.asarray(values[f"P{k}"], dtype=np.float64).reshape(1, -1)) for k in range(len(self.spec.potentials))]
        args += dbufs
        qs = [d(np.asarray(values[f"Q{k}"], dtype=np.float64).reshape(1, -1) if np.size(values[f"Q{k}"])
                else np.zeros((1, 1))) for k in range(len(self.spec.observers))]
        with warnings.catch_warnings():
            # the simulator runs the uint64 arithmetic of the counter-based noise in numpy scalars
            warnings.filterwarnings("ignore", "overflow encountered", RuntimeWarning)
            self.kernel[1, self.threads](*args, *qs)
        ctl = dctl.copy_to_host()
        values["pos"][:] = pos.copy_to_host()[0]
        values["box"][:] = box.copy_to_host()[0]
        values["delta"][:] = delta.copy_to_host()[0]
        values["ref_y"][:] = ref_y.copy_to_host()[0]
        for k, b in enumerate(dbufs):
            values[f"buf{k}"][:] = b.copy_to_host()[0]
        values["rows"][:] = drows.copy_to_host()[0]
        status, done = int(ctl[0, 1]), int(ctl[0, 2])
        nl[0] = int(ctl[0, 0])
        if status == 1:  # a disk has more neighbours than the list holds: a larger list, rebuilt next chunk
            need = int(ctl[0, 3])
            self.maxnb = int(need * 1.25) + 8
            self._nbr = cuda.device_array((1, n, self.maxnb), dtype=np.int32)
            nl[1] = need * n
        return status, done
