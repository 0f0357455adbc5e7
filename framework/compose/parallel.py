"""The multithreaded CPU loop (``run.loop = "parallel"``): the same step as the serial loop, with
its per-step passes over the disks spread over threads (Numba ``prange``), race-free and without
reductions whose order could vary, so that the results are the same bit for bit for any number of
threads and any chunking.

* Forces: the serial loop's fused pass (each listed pair in range once, its force added to the
  owner's row sum and subtracted from the partner: Newton's third law), run strip by strip
  (``rheosim.geometry.strips``): horizontal strips of the list's heights, at least a list radius high, so
  that strips s and s + 3 touch disjoint disks; the strips of one colour (s mod 3) run on the
  threads at once, the three colours one after the other. The smallest r/d_ij per strip, then over
  the strips (a minimum: exact in any order).
* The move: the integrator's displacement by blocks of disks over threads, each block drawing its
  noise batch keyed by disk id (``batch_kernel_at``; a noise without one draws per disk) and
  returning its blow-up flag and largest distance from the list's reference, then the maximum
  over the blocks (the blocks do not change any result).

Sampling steps use the serial ``forces`` pass with the observers' pair code (it samples; the
choice depends only on the step, so it is the same for every thread count). The parallel loop
differs from the serial one by rounding only (its sums over the disks' pairs run strip by strip).
It runs one-stage fixed-step integrators, boundaries whose walls do not move in y, and observers
without particle fragments, without the gap check.
"""
from __future__ import annotations

import re

from rheosim.core.capabilities import features, refusal
from rheosim.core.loop_interface import Stop, set_status
from rheosim.core.loop_pieces import MOVE_IN_BOUNDS, gather_pair, record_displacement
from rheosim.compose.forces import pair_sum
from rheosim.core.source_text import indent

# run.loop = "auto": parallel from this many disks and threads on. Measured on 2 cores
# (docs/performance.md, benchmarks/bench_threads.py): 2 threads run about 1.4 times as fast as the
# serial loop Brownian and 1.06-1.23 athermal from 4000 disks on, and 0.7-0.8 times at 1000 (the
# per-step thread start-ups are then a large part of a step).
PARALLEL_AUTO_MIN_N = 4000
PARALLEL_AUTO_MIN_THREADS = 2


def parallel_unsupported(integrator, boundary, observers, gap_check: bool, potentials=()) -> str | None:
    """Why the parallel loop cannot run these components (None if it can)."""
    return refusal("parallel", features(integrator, boundary, observers, gap_check=gap_check, potentials=potentials))


def check_parallel(plan) -> None:
    """Refuse a scene the parallel loop does not run, naming the component."""
    why = parallel_unsupported(plan.integrator, plan.boundary, plan.observers, plan.gap_check, plan.potentials)
    if why:
        raise ValueError(why)


def parallel_forces_source(plan) -> str:
    """``forces_par``: the forces of the listed pairs in range, strip by strip over threads, each
    strip's pass a plain compiled function (``strip_forces``: a prange body compiles to slower
    code than a function it calls)."""
    pargs = ["pos", "diam", "owner", "nbr", "sbase", "spair", "kfirst", "sel", "scratch", "force", "Lx", "Ly",
             "off", "reach"] + plan.pot_args
    args = ["pos", "diam", "owner", "nbr", "nstrip", "sbase", "spair", "kfirst", "sel", "scratch", "rstrip", "force",
            "Lx", "Ly", "off", "reach"] + plan.pot_args

    body = f"""
ku = np.uint64(k)
i = owner[ku]
j = nbr[ku]
iu = np.uint64(i)
ju = np.uint64(j)
dx, dy = {plan.mi}(pos[iu, 0] - pos[ju, 0], pos[iu, 1] - pos[ju, 1], Lx, Ly, off)
dij = 0.5 * (diam[iu] + diam[ju])
t = np.uint64(base + m)
{gather_pair("t", f"np.int64(r2 < {plan.range2})")}""".strip(chr(10))
    return f"""
@njit(cache=True, error_model="numpy")
def strip_forces(s, {", ".join(pargs)}):
    base = sbase[s]
    m = 0
    k0 = kfirst[s]
    # pass 1, the strip's pairs in range in list order (branch-free compaction; unsigned indices: no
    # negative-index wraparound code): a strip of consecutive disks (a sorted loop) reads its pairs
    # as one range of the list, any other through spair
    if k0 >= 0:
        for k in range(k0, k0 + sbase[s + 1] - base):
{indent(body, 3)}
    else:
        for a in range(base, sbase[s + 1]):
            k = spair[np.uint64(a)]
{indent(body, 3)}
    # pass 2: their forces, summed as the serial loop does (row sums, Newton's third law)
    rmin = math.inf
    if m == 0:
        return rmin
    cur = sel[base, 0]  # the strip's first owner: no write outside the strip's disks
    cu = np.uint64(cur)
    fxi = 0.0
    fyi = 0.0
    for t0 in range(base, base + m):
        t = np.uint64(t0)
{indent(pair_sum(plan.force_expr), 2)}
    force[cu, 0] += fxi
    force[cu, 1] += fyi
    return rmin


@njit(cache=True, parallel=True, error_model="numpy")
def forces_par({", ".join(args)}):
    n = pos.shape[0]
    for i in prange(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
    # the strips of one colour (s mod 3) touch disjoint disks: one thread each, colour after colour
    for c in range(3):
        for q in prange((nstrip - c + 2) // 3):
            s = c + 3 * q
            rstrip[s] = strip_forces(s, {", ".join(pargs)})
    rmin = math.inf
    for s in range(nstrip):
        if rstrip[s] < rmin:
            rmin = rstrip[s]
    return rmin
"""


# the parallel move's blocks: at most MOVE_BLOCKS of at least MOVE_BLOCK_MIN disks (each draws its
# noise batch: fewer, larger batches cost less). The results do not depend on the blocks: the noise
# is keyed by disk, and the flags and distances are reduced by maxima.
MOVE_BLOCK_MIN = 1024
MOVE_BLOCKS = 64
MOVE_ALLOC = (f"nblock = max(1, min({MOVE_BLOCKS}, (n_mobile + {MOVE_BLOCK_MIN - 1}) // {MOVE_BLOCK_MIN}))\n"
              "bsize = (n_mobile + nblock - 1) // nblock\n"
              "bad = np.zeros(nblock, dtype=np.int64)\nbmax = np.zeros(nblock)")


# the loop's locals a move fragment may read besides run_chunk's arguments
MOVE_LOCALS = ["n", "Lx", "Ly", "off", "off_next", "strain", "V", "band_half", "strain_build", "step"]


def parallel_move(plan, disp: str, wrap: str, batch_block: str, kicks: list[str]) -> tuple[str, str]:
    """(move_block source, the move in the step): every mobile disk moved, by blocks over threads;
    each block (``move_block``, a plain compiled function: a prange body compiles to slower code)
    draws its noise batch and returns its blow-up flag and largest squared distance from the
    list's reference, then the step takes those of all blocks."""
    body = f"""
{batch_block}
bb = 0
mb = 0.0
for i in range(lo, hi):
    x = pos[i, 0]
    y = pos[i, 1]
    fx = force[i, 0]
    fy = force[i, 1]
    iz = iz_all[i]
{indent(disp, 1)}
    bb |= 0 if ({MOVE_IN_BOUNDS}) else 1
{indent(record_displacement(), 1)}
    d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
    if d2 > mb or d2 != d2:
        mb = d2
    x, y = {wrap}(x + ddx, y + ddy, Lx, Ly, off_next)
    pos[i, 0] = x
    pos[i, 1] = y
return bb, mb
"""
    # the block's arguments: the loop's names its fragments read
    available = [a.name for a in plan.args] + MOVE_LOCALS + kicks
    used = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", body))
    names = [a for a in dict.fromkeys(available) if a in used]
    args = ", ".join(["lo", "hi"] + names)
    call = ", ".join(["lo", "min(lo + bsize, n_mobile)"] + names)
    func = f"""
@njit(cache=True)
def move_block({args}):
{indent(body.strip(chr(10)), 1)}
"""
    step = f"""
for b in prange(nblock):
    lo = b * bsize
    bad[b], bmax[b] = move_block({call})
maxd2 = 0.0
for b in range(nblock):
    if bad[b] != 0:
        {set_status(Stop.BLOW_UP)}
    if bmax[b] > maxd2 or bmax[b] != bmax[b]:
        maxd2 = bmax[b]
if status != 0:
    break
"""
    return func, step
