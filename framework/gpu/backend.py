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
One system of ``LARGE_MIN_N`` disks or more runs on the large path instead (:func:`make_loop`,
:mod:`.large`: many blocks per step, a device cell list).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from rheosim.core.capabilities import features, refusal
from rheosim.compose.plan import Plan
from rheosim.scene.specs import SpecError
from rheosim.gpu.kernel_parts import device_namespace, observer_fragments, simulated
from rheosim.gpu.source import kernel_source

_KERNELS: dict[str, object] = {}


def unsupported(spec, gap_check: bool) -> str | None:
    """Why the CUDA backend cannot run this scene (None if it can)."""
    return refusal("cuda", features(spec.integrator, spec.boundary, spec.observers, gap_check=gap_check,
                                    sort=spec.run.sort, potentials=spec.potentials))


# One system of this many disks or more runs on the large path (rheosim.gpu.large: many blocks,
# a device cell list) instead of one thread block: from here a block of 128 threads holds 32+
# disks per thread, uses one of the GPU's ~100 multiprocessors, and its all-pairs rebuild tests
# N^2/128 >= 1.3e5 pairs per thread (a choice from these counts; the crossover is not measured).
LARGE_MIN_N = 4096


def make_loop(sim):
    """The GPU loop of a Simulation: :class:`GpuLoop` (one block) below ``LARGE_MIN_N`` disks, the
    large path (:class:`~rheosim.gpu.large.LargeLoop`) from there on; a scene the large path cannot
    run is refused, naming the field."""
    if sim.state.diameters.shape[0] < LARGE_MIN_N:
        return GpuLoop(sim)
    from rheosim.gpu.large import LargeLoop, large_unsupported

    why = large_unsupported(sim.spec)
    if why:
        raise SpecError(f'run.backend = "cuda": {why}')
    return LargeLoop(sim)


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
        self.source = kernel_source(plan, observer_fragments(spec, "[s]"), len(spec.potentials))
        ns = device_namespace(spec)
        # one compiled kernel per generated source and the device functions it calls
        self.key = (self.source, tuple(sorted((k, id(v)) for k, v in ns.items() if k not in ("cuda", "math", "np"))))
        if self.key not in _KERNELS:
            exec(compile(self.source, "<rheosim.gpu chunk_kernel>", "exec"), ns)
            _KERNELS[self.key] = cuda.jit(ns["chunk_kernel"])
        self.kernel = _KERNELS[self.key]
        self.n = sim.state.diameters.shape[0]
        n = self.n
        self.threads = _threads(n)
        density = n / (sim.state.Lx * sim.state.Ly)
        self.maxnb = int(2.0 * density * math.pi * sim.r_list ** 2) + 16
        self._nbr = cuda.device_array((1, n, self.maxnb), dtype=np.int32)
        self._nnb = cuda.device_array((1, n), dtype=np.int32)

    def call(self, values: dict):
        """Run ``values['nsteps']`` steps on the device; same arguments and result as run_chunk."""
        return self.call_many([values])[0]

    def call_many(self, many: list[dict]) -> list[tuple[int, int]]:
        """One launch for several systems of this scene (the same components and N; their own
        state, seeds, shear rates, potentials' parameters, step counts), one block each: an
        ensemble. Returns each one's (status, done)."""
        from numba import cuda

        n, S = self.n, len(many)
        first = many[0]
        for v in many:
            if v["pos"].shape != first["pos"].shape:
                raise ValueError(f"an ensemble's systems have the same N: {v['pos'].shape[0]} != {first['pos'].shape[0]}")
            if (v["max_step"], v["min_ratio"]) != (first["max_step"], first["min_ratio"]):
                raise ValueError("an ensemble's systems share run.max_step and run.max_overlap")
        if self._nbr.shape[0] != S:  # (another ensemble size: the lists are rebuilt)
            self._nbr = cuda.device_array((S, n, self.maxnb), dtype=np.int32)
            self._nnb = cuda.device_array((S, n), dtype=np.int32)
            for v in many:
                v["nl"][0] = 1
        d = cuda.to_device

        def stack(name, dtype=np.float64):
            return d(np.stack([np.asarray(v[name], dtype=dtype) for v in many]))

        def scalars(name, dtype=np.float64):
            return d(np.array([v[name] for v in many], dtype=dtype))

        n_obs = len(self.spec.observers)
        ctl = d(np.array([[int(v["nl"][0]), 0, 0, 0] for v in many], dtype=np.float64))
        rows = d(np.stack([np.asarray(v["rows"], dtype=np.int64) for v in many]))
        pos, box, delta, ref_y = stack("pos"), stack("box"), stack("delta"), stack("ref_y")
        def padded(name):  # systems of other lengths have other numbers of samples: the longest
            arrs = [np.asarray(v[name], dtype=np.float64) for v in many]
            out = np.zeros((S, max(a.shape[0] for a in arrs), arrs[0].shape[1]))
            for q, a in enumerate(arrs):
                out[q, :a.shape[0]] = a
            return d(out)

        bufs = [padded(f"buf{k}") for k in range(n_obs)]
        # (0 steps for every system: compiles the kernel, changes nothing)
        args = [scalars("nsteps", np.int64), scalars("step0", np.int64), scalars("record", np.int64), pos, stack("diam"), stack("iz_all"), stack("sz"),
                box, cuda.device_array((S, n, 2)), self._nbr, self._nnb, delta, ref_y, ctl,
                cuda.device_array((S, self.threads, 4)), d(np.asarray(first["every"], dtype=np.int64)), rows,
                scalars("gdot"), scalars("dt"), scalars("skin"), scalars("r_list"), scalars("reach"),
                float(first["max_step"]), float(first["min_ratio"]), scalars("noise_key", np.uint64),
                scalars("noise_amp")]
        args += [d(np.stack([np.asarray(v[f"P{k}"], dtype=np.float64).ravel() for v in many]))
                 for k in range(len(self.spec.potentials))]
        args += bufs
        args += [d(np.stack([np.asarray(v[f"Q{k}"], dtype=np.float64).ravel() if np.size(v[f"Q{k}"]) else np.zeros(1)
                             for v in many])) for k in range(n_obs)]
        with warnings.catch_warnings():
            # the simulator runs the uint64 arithmetic of the counter-based noise in numpy scalars
            warnings.filterwarnings("ignore", "overflow encountered", RuntimeWarning)
            self.kernel[S, self.threads](*args)
        out_ctl = ctl.copy_to_host()
        host = {"pos": pos.copy_to_host(), "box": box.copy_to_host(), "delta": delta.copy_to_host(),
                "ref_y": ref_y.copy_to_host(), "rows": rows.copy_to_host()}
        host_bufs = [b.copy_to_host() for b in bufs]
        results = []
        grow = 0
        for q, v in enumerate(many):
            for name, arr in host.items():
                v[name][:] = arr[q]
            for k, b in enumerate(host_bufs):
                v[f"buf{k}"][:] = b[q, :v[f"buf{k}"].shape[0]]
            status, done = int(out_ctl[q, 1]), int(out_ctl[q, 2])
            v["nl"][0] = int(out_ctl[q, 0])
            if status == 1:  # a disk has more neighbours than the list holds: a larger list, rebuilt next chunk
                grow = max(grow, int(out_ctl[q, 3]))
                v["nl"][1] = int(out_ctl[q, 3]) * n
            results.append((status, done))
        if grow:  # a new list for every system: each rebuilds it at its next step
            self.maxnb = int(grow * 1.25) + 8
            self._nbr = cuda.device_array((S, n, self.maxnb), dtype=np.int32)
            for v in many:
                v["nl"][0] = 1
        return results
