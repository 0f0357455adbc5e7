"""One large system on the GPU (``run.backend = "cuda"`` from ``LARGE_MIN_N`` disks on, see
:func:`rheosim.gpu.backend.make_loop`): the chunk loop as a host loop over steps, each step a few
launches over all disks with many blocks, with the contract of :class:`~rheosim.gpu.backend.GpuLoop`
(``call(values)`` advances the state in place and returns ``(status, done)``).

Per chunk the per-disk arrays are copied to the device (positions, diameters, drags, list
displacements: 64 N bytes) and the state back (40 N bytes), as the one-block path does; the list,
the cell list and the scratch stay on the device. A rebuild (when the skin
criterion asks, seen by the host once per window of ``window`` queued steps) is the kernels of
:mod:`.cells`, which first reorder the disks on the device by cell (``sort``; ``ids`` holds the
permanent id at each working index, the noise is keyed by it and the state returns to the host in
id order); a row longer than the list's width grows the list and rebuilds it at once. Each step
is the kernels of :mod:`.large_source`. Nothing sums floats in an order that depends on the block
size or the threads' timing, so a run is the same bit for bit for every block size.
"""
from __future__ import annotations

import math
import warnings

import numba
import numpy as np

from rheosim.core.capabilities import features, refusal
from rheosim.compose.plan import Plan
from rheosim.scene.specs import SpecError
from rheosim.gpu.kernel_parts import device_namespace, observer_fragments, simulated
from rheosim.gpu.simulator_shared import thread_safe_shared_arrays
from rheosim.gpu.cells import cell_namespace, grid_of
from rheosim.gpu.large_source import MAX_THREADS, SAMPLE_CHUNK, combine_rules, large_source

_KERNELS: dict[tuple, dict] = {}
_CELLS: dict[type, dict] = {}  # boundary class -> its cell-list kernels


def large_unsupported(spec) -> str | None:
    """Why the large path cannot run this scene beyond what backend.unsupported refuses (None if it can)."""
    why = refusal("cuda_large", features(boundary=spec.boundary))
    if why:
        return why
    for (names, code, _), obs in zip(observer_fragments(spec), spec.observers):
        if code.strip() and combine_rules(names, code) is None:
            return (f"observer {obs.kind!r}: the large path combines the disks' partial accumulators, so each must "
                    "only be summed ({acc} += ...) or maximized (if v > {acc}: {acc} = v) in pair_code")
    return None


class LargeLoop:
    """The kernels of one scene for one large system, and its device buffers."""

    large = True  # not an ensemble member (rheosim.runtime.gpu_ensemble, sweep_points)

    def __init__(self, sim, threads: int | None = None, window: int | None = None, max_blocks: int | None = None):
        from numba import cuda

        if simulated():
            thread_safe_shared_arrays()  # step_kernel's block partials are a shared array
        spec = sim.spec
        self.spec = spec
        plan = Plan(list(spec.potentials), spec.noise, spec.boundary, spec.integrator, list(spec.observers))
        frags = observer_fragments(spec)
        rules = [combine_rules(names, code) if code.strip() else ["sum"] * len(names) for names, code, _ in frags]
        self.n_acc = sum(len(names) for names, _, _ in frags)
        self.source = large_source(plan, frags, rules, len(spec.potentials))
        ns = device_namespace(spec) | {"f8": numba.float64}
        self.key = ("large", self.source, tuple(sorted((k, id(v)) for k, v in ns.items()
                                                      if k not in ("cuda", "math", "np"))))
        if self.key not in _KERNELS:
            exec(compile(self.source, "<rheosim.gpu large kernels>", "exec"), ns)
            names = ["step_kernel", "decide_kernel"] + (["sample_pairs", "sample_reduce", "sample_finish"]
                                                         if frags else [])
            _KERNELS[self.key] = {name: cuda.jit(ns[name]) for name in names}
        self.k = _KERNELS[self.key]
        if type(spec.boundary) not in _CELLS:
            _CELLS[type(spec.boundary)] = cell_namespace(spec.boundary)
        self.cl = _CELLS[type(spec.boundary)]
        st = sim.state
        self.n = n = st.diameters.shape[0]
        # threads per block, and at most this many blocks (the kernels loop over the disks with the
        # grid's stride, so any grid gives the same results; the simulator runs one Python thread each)
        self.threads = threads or (8 if simulated() else 128)
        self.max_blocks = max_blocks or (1 if simulated() else None)
        self.reduce_threads = self.threads if simulated() else 1024  # the one block of decide_kernel
        self.window = window or (1 if simulated() else 16)  # steps queued between reads of the control record
        self.sort = True  # reorder the disks by cell at each rebuild (results as unsorted, to rounding)
        self.extra = float(sim.reach + spec.run.skin)
        self.Lx = float(st.Lx)
        self.ncx, self.ncy, self.ymin, self.height = grid_of(st.positions, st.diameters, st.Lx, st.Ly, self.extra)
        if self.ncx < 3 or self.ncy < 3:
            raise SpecError(f'run.backend = "cuda": the large path needs at least 3 x 3 cells of the list '
                            f'(d_max + reach + skin = {st.diameters.max() + self.extra:.3g} d wide); this cell has '
                            f"{self.ncx} x {self.ncy}: fewer disks run on the one-block path")
        nc = self.ncx * self.ncy
        density = n / (st.Lx * st.Ly)
        self.maxnb = int(2.0 * density * math.pi * sim.r_list ** 2) + 16
        dev = cuda.device_array
        self.d_cell = dev(n, dtype=np.int64)
        self.d_cell2 = dev(n, dtype=np.int64)  # (the cells in the sorted order)
        self.ids = np.arange(n, dtype=np.int64)  # the disk at each working index (permanent id)
        self.d_cnt = cuda.to_device(np.zeros(nc, dtype=np.int64))
        self.d_cstart = dev(nc + 1, dtype=np.int64)
        self.d_slots = dev(n, dtype=np.int64)
        self.d_part = dev(1024, dtype=np.int64)
        self.d_need = cuda.to_device(np.zeros(1, dtype=np.int64))
        self.d_nbr = dev((self.maxnb, n), dtype=np.int32)  # column c of disk i at [c, i]: coalesced reads
        self.d_nnb = cuda.to_device(np.zeros(n, dtype=np.int32))
        self.d_red = dev((self._blocks(n), 3))  # the step's partials per block
        self.d_tred = dev((1024, 3))
        self.d_acc = [dev((max(1, m), max(1, self.n_acc))) for m in self._levels()]
        self.builds = 0

    def _levels(self) -> list[int]:
        """Lengths of the sample accumulators' arrays: n per-disk rows, then each reduction's."""
        sizes = [self.n]
        while sizes[-1] > 1:
            sizes.append(-(-sizes[-1] // SAMPLE_CHUNK))
        return sizes

    def _blocks(self, m: int) -> int:
        """Blocks of a launch over m items: one thread each, up to max_blocks."""
        b = max(1, -(-m // self.threads))
        return min(b, self.max_blocks) if self.max_blocks else b

    def rebuild(self, w: dict, cur: int, box, ctl, delta, ref_y) -> None:
        """Build the list on the device from the working arrays ``w`` (name: [current, spare]; the
        positions: ``w['pos'][cur]``); with ``sort``, first reorder them by cell (and swap)."""
        from numba import cuda

        n, tb, cl = self.n, self.threads, self.cl
        nc = self.ncx * self.ncy
        cl["cl_count"][self._blocks(n), tb](w["pos"][cur], self.d_cell, self.d_cnt, ctl, box, self.Lx, self.ymin,
                                            self.height, self.ncx, self.ncy)
        cl["cl_scan"][1, self.reduce_threads](self.d_cnt, self.d_cstart, self.d_part)
        cl["cl_fill"][self._blocks(n), tb](self.d_cell, self.d_cnt, self.d_cstart, self.d_slots)
        cl["cl_sort"][self._blocks(nc), tb](self.d_cstart, self.d_slots)
        if self.sort:
            pos = w["pos"]
            cl["cl_permute"][self._blocks(n), tb](self.d_slots, self.d_cell, self.d_cell2, pos[cur], pos[1 - cur],
                                                  *w["diam"], *w["iz"], *w["sz"], *w["ids"])
            pos[cur], pos[1 - cur] = pos[1 - cur], pos[cur]
            for name in ("diam", "iz", "sz", "ids"):
                w[name].reverse()
            self.d_cell, self.d_cell2 = self.d_cell2, self.d_cell
        while True:
            self.d_need.copy_to_device(np.zeros(1, dtype=np.int64))
            cl["cl_rows"][self._blocks(n), tb](w["pos"][cur], w["diam"][0], self.d_cell, self.d_cstart, self.d_slots,
                                               self.d_nbr, self.d_nnb, delta, ref_y, self.d_need, box, self.extra,
                                               self.ncx, self.ncy)
            need = int(self.d_need.copy_to_host()[0])
            if need <= self.maxnb:
                break
            self.maxnb = int(need * 1.25) + 8  # a longer row than the list holds: wider rows, built again
            self.d_nbr = cuda.device_array((self.maxnb, n), dtype=np.int32)
        self.builds += 1

    def _working(self, v: dict, ids: np.ndarray, cuda) -> dict:
        """The per-disk arrays on the device in the working order ``ids`` (name: [current, spare])."""
        d, dev, n = cuda.to_device, cuda.device_array, self.n

        def gather(name):
            return np.ascontiguousarray(np.asarray(v[name], dtype=np.float64)[ids])

        return {"pos": [d(gather("pos")), dev((n, 2))], "diam": [d(gather("diam")), dev(n)],
                "iz": [d(gather("iz_all")), dev(n)], "sz": [d(gather("sz")), dev(n)],
                "ids": [d(np.ascontiguousarray(ids, dtype=np.int64)), dev(n, dtype=np.int64)]}

    def build_at(self, v: dict) -> tuple[set, list]:
        """For tests: the list built from ``v`` (pos, diam, iz_all, sz, box; id order) as a set of
        pairs (i < j) of permanent ids and each id's row in order (as permanent ids)."""
        from numba import cuda

        d = cuda.to_device
        ids = np.arange(self.n, dtype=np.int64)
        w = self._working(v, ids, cuda)
        self.rebuild(w, 0, d(np.asarray(v["box"], dtype=np.float64)), d(np.zeros(4)), d(np.zeros((self.n, 2))),
                     d(np.zeros(self.n)))
        ids = w["ids"][0].copy_to_host()
        nbr, nnb = self.d_nbr.copy_to_host(), self.d_nnb.copy_to_host()
        rows = [[] for _ in range(self.n)]
        for i in range(self.n):
            rows[ids[i]] = [int(ids[j]) for j in nbr[:nnb[i], i]]
        return {(min(a, b), max(a, b)) for a, row in enumerate(rows) for b in row}, rows

    def call(self, values: dict):
        """Run ``values['nsteps']`` steps on the device; same arguments and result as run_chunk."""
        from numba import cuda

        with warnings.catch_warnings():
            # the simulator runs the uint64 arithmetic of the counter-based noise in numpy scalars
            warnings.filterwarnings("ignore", "overflow encountered", RuntimeWarning)
            return self._call(values, cuda)

    def _call(self, v: dict, cuda):
        nsteps, step0 = int(v["nsteps"]), int(v["step0"])
        n, tb, K = self.n, self.threads, self.k
        d = cuda.to_device
        ids = self.ids  # the working order of the disks on the device (the cells' order at the last sort)
        w = self._working(v, ids, cuda)
        bufs = w["pos"]
        box = d(v["box"])
        delta = d(np.ascontiguousarray(v["delta"][ids]))
        ref_y = d(np.ascontiguousarray(v["ref_y"][ids]))
        ctl = d(np.array([float(v["nl"][0]), 0.0, 0.0, 0.0]))
        pots = [d(np.asarray(v[f"P{k}"], dtype=np.float64).ravel()) for k in range(len(self.spec.potentials))]
        n_obs = len(self.spec.observers)
        qs = [d(np.asarray(v[f"Q{k}"], dtype=np.float64).ravel() if np.size(v[f"Q{k}"]) else np.zeros(1))
              for k in range(n_obs)]
        obufs = [d(np.asarray(v[f"buf{k}"], dtype=np.float64)) for k in range(n_obs)]
        rows = d(np.zeros(max(1, n_obs), dtype=np.int64))
        every = [int(e) for e in v["every"]]
        record = bool(v["record"])
        gdot, dt = float(v["gdot"]), float(v["dt"])
        skin, r_list = float(v["skin"]), float(v["r_list"])
        max_step, min_ratio = float(v["max_step"]), float(v["min_ratio"])
        key, amp = np.uint64(v["noise_key"]), float(v["noise_amp"])
        builds0 = self.builds
        nblocks = self._blocks(n)
        if tb > MAX_THREADS:
            raise ValueError(f"at most {MAX_THREADS} threads per block, not {tb}")
        if self.d_red.shape[0] < nblocks:
            self.d_red = cuda.device_array((nblocks, 3))

        def launch(k: int, step: int) -> None:  # step k of the chunk (k = -1: every kernel does nothing)
            pin, pout = bufs[k % 2], bufs[(k + 1) % 2]
            samp = [int(record and step % e == 0) for e in every]
            if (any(samp) or k < 0) and "sample_pairs" in K:
                self._sample(k, pin, w["diam"][0], box, ctl, rows, samp, pots, qs, obufs)
            K["step_kernel"][nblocks, tb](k, step0, pin, pout, w["diam"][0], w["iz"][0], w["sz"][0], w["ids"][0], box,
                                          ctl, self.d_nbr, self.d_nnb, delta, ref_y, self.d_red, gdot, dt, max_step,
                                          key, amp, *pots)
            K["decide_kernel"][1, self.reduce_threads](k, box, ctl, self.d_red, nblocks, self.d_tred, gdot, dt,
                                                       skin, r_list, min_ratio)

        if nsteps == 0:  # compiles every kernel (a list built on copies of the state, which stays as it is)
            self.rebuild(w, 0, box, ctl, delta, ref_y)
            self.builds = builds0
            launch(-1, step0)
            cuda.synchronize()
            v["nl"][0] = 1  # (that list is of the copies' order: the next chunk builds its own)
            return 0, 0
        done, status, rebuild = 0, 0, v["nl"][0] != 0
        v["nl"][0] = 1  # until the chunk ends: an interrupted chunk leaves the list to be rebuilt
        while done < nsteps and status == 0:
            if rebuild:
                self.rebuild(w, done % 2, box, ctl, delta, ref_y)
            for k in range(done, min(done + self.window, nsteps)):
                launch(k, step0 + k)
            host_ctl = ctl.copy_to_host()
            done, status, rebuild = int(host_ctl[2]), int(host_ctl[1]), host_ctl[0] != 0.0
        self.ids = ids = w["ids"][0].copy_to_host()  # the device's order now; the state goes back in id order
        v["pos"][ids] = bufs[done % 2].copy_to_host()
        v["box"][:] = box.copy_to_host()
        v["delta"][ids] = delta.copy_to_host()
        v["ref_y"][ids] = ref_y.copy_to_host()
        v["rows"][:] = rows.copy_to_host()[:n_obs]
        for k in range(n_obs):
            v[f"buf{k}"][:] = obufs[k].copy_to_host()
        v["nl"][0] = int(rebuild)
        v["nl"][2] += self.builds - builds0
        return status, done

    def _sample(self, k, pos, diam, box, ctl, rows, samp, pots, qs, obufs) -> None:
        """The observers' sample at step k: per-disk pair sums, combined in fixed chunks, finished."""
        K, tb, n = self.k, self.threads, self.n
        K["sample_pairs"][self._blocks(n), tb](k, pos, diam, box, ctl, self.d_nbr, self.d_nnb, self.d_acc[0],
                                               *samp, *pots, *qs)
        for a, b in zip(self.d_acc[:-1], self.d_acc[1:]):
            K["sample_reduce"][self._blocks(b.shape[0]), tb](a, b)
        K["sample_finish"][1, 1](k, box, ctl, self.d_acc[-1], rows, n, *samp, *obufs, *qs)
