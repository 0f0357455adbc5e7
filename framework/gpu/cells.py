"""The neighbour list of one large system built on the device from a cell list (the large path of
``run.backend = "cuda"``, :mod:`.large`), in five or six kernels over all disks:

1. ``cl_count``: each disk's cell (the cells of :func:`rheosim.geometry.neighbours._cell_grid`, the CPU
   list's, binned as ``_bin_cells`` does) and the per-cell counts (integer atomics);
2. ``cl_scan``: the cells' offsets, a prefix sum of the counts (one block, integers: exact);
3. ``cl_fill``: each disk into a slot of its cell (an atomic decrement of the count, which leaves
   the counts at zero for the next build);
4. ``cl_sort``: each cell's slots sorted by disk index, so that the list does not depend on the
   order in which threads took their slots;
5. ``cl_permute`` (when the loop sorts): the per-disk arrays gathered in the cells' slot order
   (cell by cell, ascending index within a cell), the permanent ids with them, so that disks
   close in space are close in memory; the slots become the identity;
6. ``cl_rows``: each disk's full row (every j != i with r_ij < d_ij + extra, the CPU list's
   criterion, with the boundary's minimum image): the 3 x 3 cells around it, rows below to above
   (the rows across y = +-Ly/2 shifted by the boundary's image_shift: Lees-Edwards, the offset),
   cells left to right, ascending j within a cell; the longest row (an integer atomic maximum) says whether the rows were long enough.

The rows are a fixed function of the positions (and their order): no result depends on the block
size or the threads' timing.
"""
from __future__ import annotations

import math

from rheosim.geometry.neighbours import _cell_grid, _cell_x
from rheosim.core.loop_interface import box_loads, box_ref
from rheosim.gpu.device import device_function

CELL_SOURCE = '''
def cl_count(pos, cell, cnt, ctl, box, Lx, ymin, height, ncx, ncy):
    if cuda.grid(1) == 0:  # the list is being rebuilt: the rebuild request is served, the strain clock reset
        ctl[0] = 0.0
        BOX_STRAIN_BUILD = BOX_STRAIN
    for i in range(cuda.grid(1), pos.shape[0], cuda.gridsize(1)):
        cx = cell_x(pos[i, 0], Lx, ncx)
        cy = int((pos[i, 1] - ymin) / height * ncy)
        cy = min(max(cy, 0), ncy - 1)
        c = cy * ncx + cx
        cell[i] = c
        cuda.atomic.add(cnt, c, 1)


def cl_scan(cnt, cstart, part):
    t = cuda.threadIdx.x
    bs = cuda.blockDim.x
    nc = cnt.shape[0]
    per = (nc + bs - 1) // bs
    a = min(t * per, nc)
    b = min(a + per, nc)
    s = 0
    for c in range(a, b):
        s += cnt[c]
    part[t] = s
    cuda.syncthreads()
    if t == 0:
        run = 0
        for q in range(bs):
            v = part[q]
            part[q] = run
            run += v
        cstart[nc] = run
    cuda.syncthreads()
    run = part[t]
    for c in range(a, b):
        cstart[c] = run
        run += cnt[c]


def cl_fill(cell, cnt, cstart, slots):
    for i in range(cuda.grid(1), cell.shape[0], cuda.gridsize(1)):
        c = cell[i]
        m = cuda.atomic.sub(cnt, c, 1) - 1
        slots[cstart[c] + m] = i


def cl_sort(cstart, slots):
    for c in range(cuda.grid(1), cstart.shape[0] - 1, cuda.gridsize(1)):
        a = cstart[c]
        b = cstart[c + 1]
        for m in range(a + 1, b):
            v = slots[m]
            q = m - 1
            while q >= a and slots[q] > v:
                slots[q + 1] = slots[q]
                q -= 1
            slots[q + 1] = v


def cl_permute(slots, cell, cell2, pos, pos2, diam, diam2, iz, iz2, sz, sz2, ids, ids2):
    for m in range(cuda.grid(1), slots.shape[0], cuda.gridsize(1)):
        q = slots[m]
        cell2[m] = cell[q]
        pos2[m, 0] = pos[q, 0]
        pos2[m, 1] = pos[q, 1]
        diam2[m] = diam[q]
        iz2[m] = iz[q]
        sz2[m] = sz[q]
        ids2[m] = ids[q]
        slots[m] = m


def cl_rows(pos, diam, cell, cstart, slots, nbr, nnb, delta, ref_y, need, box, extra, ncx, ncy):
    BOX_LOADS
    shift = image_shift(Lx, Ly, off)
    maxnb = nbr.shape[0]
    for i in range(cuda.grid(1), pos.shape[0], cuda.gridsize(1)):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        cy = cell[i] // ncx
        cnt = 0
        for dcy in range(-1, 2):
            cy2 = cy + dcy
            xs = xi
            if cy2 < 0:
                cy2 += ncy
                xs = xi + shift
            elif cy2 >= ncy:
                cy2 -= ncy
                xs = xi - shift
            cxs = cell_x(xs, Lx, ncx)
            for dcx in range(-1, 2):
                cc = cy2 * ncx + (cxs + dcx) % ncx
                for m in range(cstart[cc], cstart[cc + 1]):
                    j = slots[m]
                    if j != i:
                        dx, dy = minimum_image(xi - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
                        rcut = 0.5 * (di + diam[j]) + extra
                        if dx * dx + dy * dy < rcut * rcut:
                            if cnt < maxnb:
                                nbr[cnt, i] = j
                            cnt += 1
        nnb[i] = cnt
        cuda.atomic.max(need, 0, cnt)
        delta[i, 0] = 0.0
        delta[i, 1] = 0.0
        ref_y[i] = yi
'''.replace("BOX_STRAIN_BUILD", box_ref("strain_build")).replace("BOX_STRAIN", box_ref("strain")).replace(
    "BOX_LOADS", box_loads("Lx", "Ly", "off").replace("\n", "\n    "))


def cell_namespace(boundary) -> dict:
    """The kernels of CELL_SOURCE for ``boundary``'s images (its minimum_image and image_shift),
    compiled (``cuda.jit``), by name."""
    from numba import cuda

    cls = type(boundary)
    ns = {"cuda": cuda, "math": math, "cell_x": device_function(_cell_x),
          "minimum_image": device_function(cls.minimum_image), "image_shift": device_function(cls.image_shift)}
    exec(compile(CELL_SOURCE, "<rheosim.gpu cells>", "exec"), ns)
    return {name: cuda.jit(ns[name]) for name in ("cl_count", "cl_scan", "cl_fill", "cl_sort", "cl_permute", "cl_rows")}


def grid_of(pos, diam, Lx: float, Ly: float, extra: float) -> tuple[int, int, float, float]:
    """(ncx, ncy, ymin, height) of the cells, those of the CPU list (a y-periodic cell)."""
    ncx, ncy, ymin, height = _cell_grid(pos, diam, Lx, Ly, True, extra)
    return int(ncx), int(ncy), float(ymin), float(height)
