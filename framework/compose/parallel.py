"""The multithreaded CPU loop (``run.loop = "parallel"``): the same step as the serial loop, with
its two per-step passes over the disks spread over threads (Numba ``prange``), race-free and
without reductions whose order could vary, so that the results are the same bit for bit for any
number of threads.

* Forces: each listed pair's force is computed once into ``pf`` (parallel over pairs), then each
  disk gathers its own, in a fixed order: the pairs it owns (its list row), then those in which it
  is the partner (``tstart, tlist``: the list transposed at each rebuild), with the sign of
  Newton's third law; the smallest r/d_ij of each disk's own pairs, then over the disks.
* The move: the integrator's displacement per disk (parallel over disks, the noise drawn per disk
  from its counter), its blow-up flag and distance from the list's reference into per-disk
  arrays, then the maximum over them.

Sampling steps use the serial ``forces`` pass with the observers' pair code (it samples; the
choice depends only on the step, so it is the same for every thread count). The parallel loop
differs from the serial one (a half list summed pair by pair) by rounding only. It runs one-stage
fixed-step integrators, boundaries whose walls do not move in y, and observers without particle
fragments, without the gap check.
"""
from __future__ import annotations

from .text import indent



# run.loop = "auto": parallel from this many disks and threads on. Measured on 2 cores
# (docs/performance.md): the parallel loop scales 1.74-2.05 from 1 to 2 threads but costs 2.0-2.5
# times the serial loop on one, so 2 threads never beat the serial loop (0.81-0.92); 4 threads
# would (computed from those two measurements, not measured), from the N where the scaling holds.
PARALLEL_AUTO_MIN_N = 4000
PARALLEL_AUTO_MIN_THREADS = 4


def parallel_unsupported(integrator, boundary, observers, gap_check: bool) -> str | None:
    """Why the parallel loop cannot run these components (None if it can)."""
    if integrator.adaptive or integrator.force_evaluations != 1:
        return (f"integrator {integrator.kind!r}: the parallel loop runs one-stage fixed-step integrators "
                "(euler_maruyama, leimkuhler_matthews)")
    if boundary.moves_walls_y:
        return f"boundary {boundary.kind!r}: the parallel loop does not move walls in y"
    if gap_check:
        return "the gap check (run.max_gap_closure) is not in the parallel loop: set it 'off'"
    for obs in observers:
        if obs.particle_code.strip():
            return f"observer {obs.kind!r}: the parallel loop runs observers without a particle fragment"
    return None


def check_parallel(plan) -> None:
    """Refuse a scene the parallel loop does not run, naming the component."""
    why = parallel_unsupported(plan.integrator, plan.boundary, plan.observers, plan.gap_check)
    if why:
        raise ValueError(why)


def parallel_forces_source(plan) -> str:
    """``forces_par``: the forces of every listed pair, then each disk's sum, over threads."""
    args = ["pos", "diam", "owner", "nbr", "npairs", "start", "tstart", "tlist", "pf", "rdisk", "force", "Lx", "Ly",
            "off", "reach"] + plan.pot_args
    return f"""
@njit(cache=True, parallel=True, error_model="numpy")
def forces_par({", ".join(args)}):
    n = pos.shape[0]
    for k in prange(npairs):
        i = owner[k]
        j = nbr[k]
        dx, dy = {plan.mi}(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], Lx, Ly, off)
        dij = 0.5 * (diam[i] + diam[j])
        rc = dij + reach
        r2 = dx * dx + dy * dy
        if r2 < rc * rc * (1.0 + 1e-10):  # in range (beyond it the kernels' force is 0)
            r = math.sqrt(r2)
            f = {plan.force_expr}
            fr = f / r
            pf[k, 0] = fr * dx
            pf[k, 1] = fr * dy
            pf[k, 2] = r / dij
        else:
            pf[k, 0] = 0.0
            pf[k, 1] = 0.0
            pf[k, 2] = math.inf
    for i in prange(n):
        fx = 0.0
        fy = 0.0
        m = math.inf
        for k in range(start[i], start[i + 1]):
            fx += pf[k, 0]
            fy += pf[k, 1]
            if pf[k, 2] < m:
                m = pf[k, 2]
        for q in range(tstart[i], tstart[i + 1]):
            k = tlist[q]
            fx -= pf[k, 0]
            fy -= pf[k, 1]
        force[i, 0] = fx
        force[i, 1] = fy
        rdisk[i] = m
    rmin = math.inf
    for i in range(n):
        if rdisk[i] < rmin:
            rmin = rdisk[i]
    return rmin
"""


def parallel_move(disp: str, wrap: str) -> str:
    """The move of every mobile disk over threads (flags and distances into per-disk arrays)."""
    return f"""
for i in prange(n_mobile):
    x = pos[i, 0]
    y = pos[i, 1]
    fx = force[i, 0]
    fy = force[i, 1]
    iz = iz_all[i]
{indent(disp, 1)}
    bad[i] = 0 if (abs(ddx - gdot * y * dt) < max_step and abs(ddy) < max_step) else 1
    delta[i, 0] += ddx - gdot * ref_y[i] * dt
    delta[i, 1] += ddy
    d2a[i] = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
    x, y = {wrap}(x + ddx, y + ddy, Lx, Ly, off_next)
    pos[i, 0] = x
    pos[i, 1] = y
maxd2 = 0.0
for i in range(n_mobile):
    if bad[i] != 0:
        status = 2
    if d2a[i] > maxd2 or d2a[i] != d2a[i]:
        maxd2 = d2a[i]
if status != 0:
    break
"""
