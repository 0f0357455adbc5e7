"""The near list: a second, shorter pair list inside the Verlet list, used by the fixed one-stage
loops on the steps where no pair observer samples.

The Verlet list (skin ``run.skin``) holds every pair that may come within range before its next
rebuild; most of its pairs are well out of range. At a *refresh* the near list keeps, in the Verlet
list's order, the pairs within d_ij + reach + s2 (s2 = NEAR_FRACTION * skin), with each pair's
owner i, partner j, d_ij, its in-range threshold (Plan.range2: d_ij^2 or (d_ij + reach)^2 (1 + 1e-10)) and a factor that is
0 at the end of its owner's row, else 1. The pass of a step (``forces_near``) then reads only those
pairs, without a data-dependent branch of its own (the harmonic kernel, with its overlap test,
measured as fast there as the branch-free k_n max(d_ij - r, 0)), in three loops: the separations
(gathered), r and f / r (vectorized by the compiler: the square roots and divisions of every near
pair cost less than a branch per pair), and the sums in list order. An out-of-range pair gets the
force 0 and no say in rmin, and each row's running sum is stored at every pair (the last store is
the row's sum) and multiplied by that factor. So the force on every disk is the sum of the same
terms in the same order as in ``forces_fast`` (the pairs in range of the Verlet list, in list
order), bit for bit: the extra terms are zeros, and a sum that starts at +0.0 (or a restart at
-0.0) changes by adding a zero at most in the sign of a zero, which the force it is added to never
is.

Validity, as the Verlet list's own criterion: with e_i the displacement of disk i (relative to
the affine motion, the list's delta) since the refresh, h the strain since then and delta^1 the
deltas at the refresh, a pair out of the near list at the refresh is separated at least by
sigma_min(h) r - |e_i - e_j| - |h| |delta^1_i,y - delta^1_j,y|, so it stays out of range while
2 max|e| + 2 |h| max|delta^1| + r_near (1 - sigma_min(h)) < s2 (r_near = d_max + reach + s2).
The near list is refreshed at the first step after that fails (NEAR_TRIGGER of s2, a margin
for rounding), after every rebuild of the Verlet list and at the start of each chunk: the
refreshes change which pairs are read, never a result. A near list that lasts fewer than
NEAR_MIN_LIFE steps (Brownian scenes, where the noise wears it out in a few dozen) costs more in
refreshes than it saves: the loop then takes the Verlet list's pass for the next NEAR_SKIP rebuilds
of the Verlet list, then tries a near list again.

Compiled in only where ``run.near_list`` resolves on (:func:`near_mode`; ``build(near=True)``):
its two kernels add seconds to every cold compile, so 'auto' takes it only where it was measured
to pay (no noise, from NEAR_AUTO_MIN_N disks on). Without it the loop's text is exactly the one
the composer writes with no near list, so cached loops and the golden records are untouched.
"""
from __future__ import annotations

from rheosim.core.capabilities import features, refusal

from rheosim.core.loop_pieces import ZERO_FORCES
from rheosim.core.source_text import indent

NEAR_FRACTION = 1.0 / 3.0  # s2 / skin
NEAR_TRIGGER = 0.98  # refresh once the bound reaches this fraction of s2
NEAR_MIN_LIFE = 40  # steps: a near list that lasts less is dropped ...
NEAR_SKIP = 8  # ... for this many rebuilds of the Verlet list (then tried again)
# run.near_list = "auto" compiles the near list in from this many disks on, in scenes without
# noise (measured, docs/performance.md: below, and with Brownian noise, it does not pay for the
# seconds its two kernels add to a cold compile)
NEAR_AUTO_MIN_N = 1000

# the near list's per-pair arrays (capacity cap): allocated in run_chunk beside owner/sel/scratch,
# and grown with owner when a rebuild finds more pairs than the arrays hold
NEAR_GROW = """
near_i = np.empty(cap, dtype=np.int64)
near_j = np.empty(cap, dtype=np.int64)
""" + "\n".join(f"near_{name} = np.empty(cap)" for name in ("dij", "rc2", "keep", "bx", "by", "br", "bf"))

# all of the near list's state, allocated in run_chunk
NEAR_ALLOC = NEAR_GROW + """
near_rowx = np.zeros(n)
near_rowy = np.zeros(n)
dnear = np.zeros((n, 2))
near_s2 = NEAR_FRACTION * skin
near_r = r_list - skin + near_s2
near_stale = True
near_on = True
near_skip = 0
near_since = step0
m_near = 0
strain_near = strain
dnear_max = 0.0
maxe2 = 0.0
"""

# at the start of a step, after a rebuild (which sets near_stale)
NEAR_REFRESH = """
if near_stale and near_on:
    m_near, dnear_max = near_refresh(pos, diam, owner, nbr, npairs, Lx, Ly, off, reach, near_s2, delta, dnear,
                                     near_i, near_j, near_dij, near_rc2, near_keep, near_rowx, near_rowy)
    strain_near = strain
    near_since = step
    near_stale = False
"""

# in the move of each mobile disk, once delta[i] is updated: its displacement since the refresh
# (while the near list is in use: the Brownian loops, which mostly drop it, skip the work)
NEAR_MOVE = """
if near_on:
    ex = delta[i, 0] - dnear[i, 0]
    ey = delta[i, 1] - dnear[i, 1]
    e2 = ex * ex + ey * ey
    if e2 > maxe2:
        maxe2 = e2
"""

# the wall disks (moved by the boundary's wall_motion), after it
NEAR_WALLS = """
for i in range(n_mobile if near_on else n, n):
    ex = delta[i, 0] - dnear[i, 0]
    ey = delta[i, 1] - dnear[i, 1]
    e2 = ex * ex + ey * ey
    if e2 > maxe2:
        maxe2 = e2
"""

# at the end of a step, when the Verlet list stays
NEAR_CHECK = """
elif near_on and (2.0 * math.sqrt(maxe2) + 2.0 * abs(strain - strain_near) * dnear_max
                  + near_r * (1.0 - sigma_min(strain - strain_near)) >= NEAR_TRIGGER * near_s2):
    near_stale = True
    # a near list this short-lived costs more in refreshes than it saves: the Verlet list's
    # pass (forces_fast) until the next rebuild
    if step + 1 - near_since < NEAR_MIN_LIFE:
        near_on = False
        near_skip = NEAR_SKIP"""

# at a rebuild of the Verlet list: the near list follows it (unless it is skipped)
NEAR_REBUILT = """
near_stale = True
near_on = near_skip == 0
near_skip = max(near_skip - 1, 0)
"""

NEAR_ARGS = ["pos", "near_i", "near_j", "near_dij", "near_rc2", "near_keep", "m_near", "near_rowx", "near_rowy",
             "near_bx", "near_by", "near_br", "near_bf", "force", "Lx", "Ly", "off"]


def near_refresh_source(plan) -> str:
    """``near_refresh``: the near list from the Verlet list at the present positions; returns
    (its length, max|delta|) and records delta in dnear."""
    return f"""
@njit(cache=True, error_model="numpy")
def near_refresh(pos, diam, owner, nbr, npairs, Lx, Ly, off, reach, s2, delta, dnear, near_i, near_j, near_dij,
                 near_rc2, near_keep, near_rowx, near_rowy):
    n = pos.shape[0]
    m = 0
    for k in range(npairs):
        iu = np.uint64(owner[k])
        ju = np.uint64(nbr[k])
        dx, dy = {plan.mi}(pos[iu, 0] - pos[ju, 0], pos[iu, 1] - pos[ju, 1], Lx, Ly, off)
        dij = 0.5 * (diam[iu] + diam[ju])
        rc = dij + reach
        r2 = dx * dx + dy * dy
        rs = rc + s2
        mu = np.uint64(m)
        near_i[mu] = iu
        near_j[mu] = ju
        near_dij[mu] = dij
        near_rc2[mu] = {plan.range2}
        m += np.int64(r2 < rs * rs * (1.0 + 1e-10))
    for t in range(m):
        near_keep[t] = 0.0 if t + 1 == m or near_i[t + 1] != near_i[t] else 1.0
    dmax2 = 0.0
    for i in range(n):
        near_rowx[i] = 0.0
        near_rowy[i] = 0.0
        dnear[i, 0] = delta[i, 0]
        dnear[i, 1] = delta[i, 1]
        d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
        if d2 > dmax2:
            dmax2 = d2
    return m, math.sqrt(dmax2)
"""


def near_forces_source(plan) -> str:
    """``forces_near``: the pair forces of a non-sampling step from the near list; returns rmin
    (over the pairs in range, as forces_fast)."""
    args = ", ".join(NEAR_ARGS + plan.pot_args)
    return f"""
@njit(cache=True, error_model="numpy")
def forces_near({args}):
    n = pos.shape[0]
    # 1: each near pair's separation (the partners' positions gathered)
    for t in range(m_near):
        iu = np.uint64(near_i[t])
        ju = np.uint64(near_j[t])
        dx, dy = {plan.mi}(pos[iu, 0] - pos[ju, 0], pos[iu, 1] - pos[ju, 1], Lx, Ly, off)
        near_bx[t] = dx
        near_by[t] = dy
        near_br[t] = dx * dx + dy * dy
    # 2: r and f / r of every near pair, without a branch (the compiler vectorizes the square
    # roots and divisions): out of range f = 0, and r counts as inf for rmin
    for t in range(m_near):
        r2 = near_br[t]
        dij = near_dij[t]
        hit = r2 < near_rc2[t]
        r = math.sqrt(r2)
        f = {plan.force_expr}
        f = f if hit else 0.0
        near_bf[t] = f / r
        near_br[t] = r if hit else math.inf
    # 3: the sums, in list order; each row's running sum is written to near_rowx/y (its last
    # write is the row's sum, added once the partners' terms are in) and restarted at the row's
    # end (near_keep 0)
{indent(ZERO_FORCES, 1)}
    rmin = math.inf
    fxi = 0.0
    fyi = 0.0
    for t in range(m_near):
        iu = np.uint64(near_i[t])
        ju = np.uint64(near_j[t])
        r = near_br[t]
        dij = near_dij[t]
        if r < rmin * dij:
            rmin = r / dij
        fr = near_bf[t]
        fx = fr * near_bx[t]
        fy = fr * near_by[t]
        fxi += fx
        fyi += fy
        force[ju, 0] -= fx
        force[ju, 1] -= fy
        near_rowx[iu] = fxi
        near_rowy[iu] = fyi
        keep = near_keep[t]
        fxi *= keep
        fyi *= keep
    for i in range(n):
        force[i, 0] += near_rowx[i]
        force[i, 1] += near_rowy[i]
    return rmin
"""


def near_unsupported(integrator, boundary, gap_check: bool, parallel: bool, potentials=()) -> str | None:
    """Why a loop of these components cannot take its steps from the near list (None: it can).
    The near list serves the fixed one-stage loops, serial, without the gap check, with walls that
    do not move in y (its displacement bound covers those and no others)."""
    return refusal("near", features(integrator, boundary, gap_check=gap_check, parallel=parallel, potentials=potentials))


def check_near(plan) -> None:
    """Refuse a near list for a plan it cannot serve, naming why (the composer's own guard;
    run.near_list is checked before, by :func:`near_mode`)."""
    why = near_unsupported(plan.integrator, plan.boundary, plan.gap_check, plan.parallel, plan.potentials)
    if why:
        raise ValueError(f"the near list cannot be compiled into this loop: {why}")


def near_mode(spec, n: int, gap_check: bool, parallel: bool) -> bool:
    """run.near_list resolved for a scene of ``n`` disks: whether the loop gets the near list.
    'auto': on for a CPU loop the near list serves, without noise, from NEAR_AUTO_MIN_N disks on
    (where it was measured to pay, docs/performance.md); 'on' where it cannot serve is refused."""
    mode = spec.run.near_list
    if mode == "off":
        return False
    why = ("run.backend = 'cuda' (the near list is the CPU loop's)" if spec.run.backend != "cpu" else
           near_unsupported(spec.integrator, spec.boundary, gap_check, parallel, spec.potentials))
    if mode == "auto":
        return why is None and spec.noise is None and n >= NEAR_AUTO_MIN_N
    if why:
        from rheosim.scene.specs import SpecError

        raise SpecError(f'run.near_list = "on": {why}; use "auto" or "off"')
    return True


def near_call(plan) -> tuple[str, str]:
    """(function name, arguments) of the fast pass when the near list is used."""
    return "forces_near", ", ".join(NEAR_ARGS + plan.pot_args)


def near_pass(plan, fast_ret: str, call_fast: str) -> str:
    """The first pass of a non-sampling step: the near list's while it is in use, else the
    Verlet list's (``call_fast``: forces_fast's arguments)."""
    return (f"if near_on:\n    {fast_ret} = forces_near({near_call(plan)[1]})\n"
            f"else:\n    {fast_ret} = forces_fast({call_fast})")


def near_walls(plan) -> str:
    return indent(NEAR_WALLS, 0) if plan.boundary.walls() else ""


def near_header() -> list[str]:
    """The near list's constants, at the head of the loop module."""
    return ["", f"NEAR_FRACTION = {NEAR_FRACTION!r}", f"NEAR_TRIGGER = {NEAR_TRIGGER!r}",
            f"NEAR_MIN_LIFE = {NEAR_MIN_LIFE!r}", f"NEAR_SKIP = {NEAR_SKIP!r}"]
