"""The pair-force passes of the loop module: ``forces`` (with the observers' pair code and, with
the gap check, its bookkeeping) and ``forces_fast`` (the pairs in range only, no observers)."""
from __future__ import annotations

import textwrap

from rheosim.compose.gap_check import GAP_HISTORY_DETAIL, GAP_HISTORY_FAST, GAP_HISTORY_PAIR
from rheosim.core.loop_pieces import ROW_START, ROW_SUMS_START, ZERO_FORCES, gather_pair, pair_force, pair_geometry, pair_separation
from rheosim.core.source_text import indent

# the extra arguments of the force passes that carry the gap check's state
GAP_ARGS_OF = {"forward": ["sel", "scratch"], "history": ["r2hist", "keep", "gap_diag"]}


def forces_source(plan, obs, name: str, mode: str | None) -> str:
    """The pass with the observers' pair code; ``mode``: that of the gap check, or None."""
    acc_init = "\n".join(f"{a} = 0.0" for a in obs.all_accs)
    acc_ret = ", ".join(["rmin"] + obs.all_accs)
    args = GAP_ARGS_OF.get(mode, [])
    forces_args = ", ".join(["pos", "diam", "start", "nbr", "force", "Lx", "Ly", "off", "band_half",
                             "reach"] + args + plan.pot_args + obs.samp_args)
    # with the gap check, the observer pass also does the fast pass's part of it: it lists the
    # pairs in range (forward: sel, scratch, m), or compares each pair with its distance at the
    # previous step and records the new one (history: the largest closure qc, its pair in gap_diag)
    gap_list = ""
    if mode == "history":
        acc_init = (acc_init + "\nqc = 0.0").strip("\n")
        acc_ret += ", qc"
        gap_list = GAP_HISTORY_PAIR
    elif mode == "forward":
        acc_init = (acc_init + "\nm = 0").strip("\n")
        acc_ret += ", m"
        gap_list = gather_pair("m", f"np.int64(r2 < {plan.range2})")
    gap_block = "\n" + indent(gap_list, 3) if mode else ""
    return f"""
@njit(cache=True, error_model="numpy")
def {name}({forces_args}):
    n = pos.shape[0]
{indent(ZERO_FORCES, 1)}
    rmin = math.inf
{indent(acc_init, 1)}
    for i in range(n):
{indent(ROW_SUMS_START, 2)}
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            # branch-free: every listed pair is evaluated, kernels return 0 out of range
            # (a data-dependent skip costs more in mispredictions than it saves)
{indent(pair_geometry(plan.mi, "pos[j, 0]", "pos[j, 1]", "diam[j]"), 3)}{gap_block}
{indent(pair_force(plan.force_expr), 3)}
            fxi += fx
            fyi += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
{indent(obs.pair_obs, 3)}
        force[i, 0] += fxi
        force[i, 1] += fyi{bond_loop(plan, obs.bond_obs)}
    return ({acc_ret},)
"""


def bond_loop(plan, bond_obs: str) -> str:
    """The bonds of a bonded potential (Potential.bonded): mobile disks 2k and 2k + 1, through the
    boundary's minimum image, Newton's third law, and the observers' code for bonds (``bond_obs``:
    those with Observer.bond_pairs, on sample steps); '' without bonds."""
    if not plan.bond_expr:
        return ""
    body = f"""
i = 2 * b
j = i + 1
yi = pos[i, 1]
dx, dy = {plan.mi}(pos[i, 0] - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
dij = 0.5 * (diam[i] + diam[j])
r = math.sqrt(dx * dx + dy * dy)
{pair_force(plan.bond_expr)}
force[i, 0] += fx
force[i, 1] += fy
force[j, 0] -= fx
force[j, 1] -= fy"""
    if bond_obs:
        body += "\n" + bond_obs
    return ("\n    # bonds: disks 2k and 2k + 1 (Potential.bonded)\n    for b in range(n_mobile // 2):\n"
            + indent(body, 2))


def pair_sum(force_expr: str, after_rmin: str = "") -> str:
    """Pass 2 of the fast force passes, for the selected pair ``t`` (its i and j in ``sel``, its dx, dy,
    d_ij, r^2 in ``scratch``): the smallest r/d_ij, the force, the owner's row sum (added to the
    owner's total when the owner changes, at ``cur``/``cu``) and the partner's share (Newton's
    third law); ``after_rmin``: code run after the r/d_ij update (the gap history's)."""
    extra = "\n" + textwrap.dedent(after_rmin).strip("\n") if after_rmin.strip() else ""
    return f"""
i = sel[t, 0]
ju = np.uint64(sel[t, 1])
if i != cur:
    force[cu, 0] += fxi
    force[cu, 1] += fyi
    fxi = 0.0
    fyi = 0.0
    cur = i
    cu = np.uint64(i)
dx = scratch[t, 0]
dy = scratch[t, 1]
dij = scratch[t, 2]
r = math.sqrt(scratch[t, 3])
if r < rmin * dij:
    rmin = r / dij{indent(extra, 1) and chr(10) + indent(extra, 1)}
{indent(pair_force(force_expr), 0)}
fxi += fx
fyi += fy
force[ju, 0] -= fx
force[ju, 1] -= fy"""


def branch_fast_source(plan, name: str) -> str:
    """The pass over the pairs in range for scenes without noise: one pass over the listed pairs,
    each tested (r^2 against the range) and skipped when out of range. Without noise the contacts
    change slowly and the test is well predicted, which beats the two-pass gather below (measured:
    docs/performance.md); the same pairs are summed in the same order, so the forces are the same,
    bit for bit. Same arguments and result as :func:`fast_source`'s pass."""
    args = ["pos", "diam", "start", "nbr", "sel", "scratch", "force", "Lx", "Ly", "off",
            "reach"] + plan.pot_args
    return f"""
@njit(cache=True, error_model="numpy")
def {name}({", ".join(args)}):
    n = pos.shape[0]
{indent(ZERO_FORCES, 1)}
    # one pass: each listed pair tested, those in range summed (no noise: the test is well predicted)
    rmin = math.inf
    for i in range(n):
{indent(ROW_SUMS_START, 2)}
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            ju = np.uint64(j)  # unsigned indices: no negative-index wraparound code
{indent(pair_separation(plan.mi, "pos[ju, 0]", "pos[ju, 1]", "diam[ju]"), 3)}
            rc = dij + reach
            r2 = dx * dx + dy * dy
            if r2 < {plan.range2}:
                r = math.sqrt(r2)
                if r < rmin * dij:
                    rmin = r / dij
{indent(pair_force(plan.force_expr), 4)}
                fxi += fx
                fyi += fy
                force[ju, 0] -= fx
                force[ju, 1] -= fy
        force[i, 0] += fxi
        force[i, 1] += fyi{bond_loop(plan, "")}
    return rmin
"""


# Steps on which no pair observer samples use this path: no observer code, and the pairs
# beyond d_ij + reach (d_ij for contact-only potentials, Plan.range2; the kernels' contract:
# force 0 there; most of the skin's pairs) are
# dropped by a branch-free first pass, so the sqrt, the division and the kernels run only
# on pairs in range. Same forces, bitwise, as forces() (the sums run in the same order,
# only additions of +-0.0 are left out); rmin is taken over the pairs in range only.
def fast_source(plan, name: str, history: bool) -> str:
    """The pass over the pairs in range; ``history``: with the fixed-step gap check."""
    args = ["pos", "diam", "start", "nbr", "sel", "scratch", "force", "Lx", "Ly", "off",
            "reach"] + (["r2hist", "keep", "gap_diag"] if history else []) + plan.pot_args
    # history: the pair's r^2 at the previous step goes to scratch column 4, and a pair in
    # range then (with an open gap) stays listed, so that its opening is checked too
    hit = f"np.int64(r2 < {plan.range2})"
    h1 = "old = r2hist[k]\nscratch[mu, 4] = old\nr2hist[k] = r2\nrc2 = rc * rc * (1.0 + 1e-10)" if history else ""
    if history:
        hit = "np.int64(r2 < rc2) | (np.int64(old < rc2) & np.int64(old > dij * dij * GAP_FLOOR2))"
    h0 = "\n    qmin = math.inf\n    clo = 1.0 - keep\n    keep2 = keep * keep" if history else ""
    h2 = GAP_HISTORY_FAST if history else ""
    ret = "rmin, m" if plan.gap_mode == "forward" else "rmin"
    end = "\n" + indent(GAP_HISTORY_DETAIL, 1) if history else ""
    if history:
        ret = "rmin, qc"
    return f"""
@njit(cache=True, error_model="numpy")
def {name}({", ".join(args)}):
    n = pos.shape[0]
{indent(ZERO_FORCES, 1)}
    # pass 1: keep the pairs in range (store always, advance on a hit: no branch to mispredict),
    # row by row: disk i's coordinates are read once per row, not once per pair
    m = 0
    for i in range(n):
{indent(ROW_START, 2)}
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            ju = np.uint64(j)  # unsigned indices: no negative-index wraparound code
{indent(pair_separation(plan.mi, "pos[ju, 0]", "pos[ju, 1]", "diam[ju]"), 3)}
            mu = np.uint64(m)
{indent(gather_pair("mu", hit, h1), 3)}
    # pass 2: the pairs in range, in list order (force 0 for those listed beyond it)
    rmin = math.inf{h0}
    cur = 0
    cu = np.uint64(0)
    fxi = 0.0
    fyi = 0.0
    for t in range(m):
{indent(pair_sum(plan.force_expr, h2), 2)}
    force[cu, 0] += fxi
    force[cu, 1] += fyi{bond_loop(plan, "")}{end}
    return {ret}
"""
