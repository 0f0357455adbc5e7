"""The gap-closure check (run.max_gap_closure, status 6): its templates for the adaptive loop
("forward": each attempt is tested before it is accepted) and for the fixed-step loops ("history":
each listed pair's distance is compared with the one it had at the previous step)."""
from __future__ import annotations

from rheosim.core.source_text import indent


# Gap check of the adaptive loop (forward, run.max_gap_closure = f): before an attempt is accepted,
# for each pair in range at the start of the sub-step (sel, scratch of the first force pass: dx,
# dy, d_ij, r^2) with a positive gap g, the gap after it is g' = |s + stepd_i - stepd_j + gdot dt
# dy e_x| - d_ij, exactly (stepd: each disk's displacement relative to the affine flow of its
# start-of-step y, so a pair across the Lees-Edwards boundary needs no image shift); a closure
# (g - g')/g > f or an opening (g' - g)/g' > f (qmin < 0; the two are mirror images in log g) makes
# the attempt count as an error (qc/f)^(2/exponent), so that it is
# retried smaller. Pairs that enter the range during the sub-step are not in this scan (the error
# estimate sees the force they gain at r*). qc: the largest closure; qg, qg2: its gaps.
GAP_FAST = """
qmin = math.inf
for qs in range(m_sel):
    qdij = scratch[qs, 2]
    qr2 = scratch[qs, 3]
    if qr2 > qdij * qdij * GAP_FLOOR2:
        qi = sel[qs, 0]
        qj = sel[qs, 1]
        qdy = scratch[qs, 1]
        qx = scratch[qs, 0] + stepd[qi, 0] - stepd[qj, 0] + gdot * dt * qdy
        qy = qdy + stepd[qi, 1] - stepd[qj, 1]
        qgap = math.sqrt(qr2) - qdij
        qb = qdij + keep * qgap
        qo = qdij + qgap / keep
        qd2 = qx * qx + qy * qy
        qv = min(qd2 - qb * qb, qo * qo - qd2)
        if qv < qmin:
            qmin = qv
"""
GAP_DETAIL = """
qc = 0.0
qt = 0
qg = 0.0
qg2 = 0.0
for qs in range(m_sel):
    qdij = scratch[qs, 2]
    qr = math.sqrt(scratch[qs, 3])
    if scratch[qs, 3] > qdij * qdij * GAP_FLOOR2:
        qi = sel[qs, 0]
        qj = sel[qs, 1]
        qdy = scratch[qs, 1]
        qx = scratch[qs, 0] + stepd[qi, 0] - stepd[qj, 0] + gdot * dt * qdy
        qy = qdy + stepd[qi, 1] - stepd[qj, 1]
        qnew = math.sqrt(qx * qx + qy * qy) - qdij
        qold = qr - qdij
        qf = (qold - qnew) / qold if qnew < qold else (qnew - qold) / qnew
        if qf > qc:
            qc = qf
            qt = qs
            qg = qr - qdij
            qg2 = qnew
"""


def gap_check_code(action: str) -> str:
    """The scan, and on a violation the detailed pass followed by ``action``."""
    return GAP_FAST + "if qmin < 0.0:\n" + indent(GAP_DETAIL + action, 1) + "\n"


# Gap check of the fixed-step integrators (history): r2hist[k] holds each listed pair's r^2 at
# the previous step. The first force pass of each step reads it (pass 1 carries it to the pairs in
# range now or then, scratch column 4) and stores the new one; a pair whose gap g was positive
# and in range before, or is in range now, and is now g' < (1 - f) g closed too much, g' > g/(1 - f)
# opened too much (the mirror image in log g: the force of a singular potential changes by the
# same factor either way). The change is c = 1 - min(g, g')/max(g, g'). The test costs one load and
# one store per listed pair and a few operations per pair in range, no root: g' < (1 - f) g with
# g' = r - d_ij and g = r_prev - d_ij is r - f d_ij < (1 - f) r_prev, g' > g/(1 - f) is
# r_prev < (1 - f) r + f d_ij, both compared as squares (qmin < 0: a violation); only then are
# the changes computed (the worst: qc, its pair and gaps in gap_diag).
# Every listed pair counts, so a pair that enters the range in one step is checked too. A step is
# thus checked at the force pass that follows it; before a list rebuild (which renumbers the
# pairs) and at the end of a chunk the same test runs over the whole list (gap_scan), so every
# step is checked within its own chunk. After a rebuild the new pairs start with r2hist = 0.
GAP_SCAN_ARGS = "pos, diam, start, nbr, Lx, Ly, off, reach, r2hist, keep, gap_diag"
GAP_HISTORY_PAIR = """
r2 = dx * dx + dy * dy
old = r2hist[k]
r2hist[k] = r2
rc = dij + reach
rc2 = rc * rc * (1.0 + 1e-10)
if (r2 < rc2 or old < rc2) and old > dij * dij * GAP_FLOOR2:
    gp = math.sqrt(old) - dij
    g = r - dij
    qf = (gp - g) / gp if g < gp else (g - gp) / g
    if qf > qc:
        qc = qf
        gap_diag[0] = qf
        gap_diag[1] = gp
        gap_diag[2] = r - dij
        gap_diag[3] = i
        gap_diag[4] = j
"""
GAP_HISTORY_FAST = """
qa = r - clo * dij
qb = keep * r + clo * dij
qv = min(qa * abs(qa) - keep2 * scratch[t, 4], scratch[t, 4] - qb * qb)
qmin = min(qmin, qv if scratch[t, 4] > dij * dij * GAP_FLOOR2 else math.inf)
"""
GAP_HISTORY_DETAIL = """
qc = 0.0
if qmin < 0.0:
    for t in range(m):
        dij = scratch[t, 2]
        gp = math.sqrt(scratch[t, 4]) - dij
        if scratch[t, 4] > dij * dij * GAP_FLOOR2:
            g = math.sqrt(scratch[t, 3]) - dij
            qf = (gp - g) / gp if g < gp else (g - gp) / g
            if qf > qc:
                qc = qf
                gap_diag[0] = qf
                gap_diag[1] = gp
                gap_diag[2] = g
                gap_diag[3] = sel[t, 0]
                gap_diag[4] = sel[t, 1]
"""


def gap_history_scan(mi: str) -> str:
    """gap_scan: the history test over the whole list (before a rebuild, at a chunk's end)."""
    return f"""
@njit(cache=True, error_model="numpy")
def gap_scan(pos, diam, start, nbr, Lx, Ly, off, reach, r2hist, keep, gap_diag):
    n = pos.shape[0]
    qc = 0.0
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy = {mi}(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1], Lx, Ly, off)
            dij = 0.5 * (diam[i] + diam[j])
            r = math.sqrt(dx * dx + dy * dy)
{indent(GAP_HISTORY_PAIR, 3)}
    return qc
"""


