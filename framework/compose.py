"""Compose a scene's components into one compiled chunk loop (generated source, disk-cached).

The composer writes a Python module whose ``run_chunk`` advances the state by many steps
inside Numba: neighbour-list rebuilds, the pair loop with every potential's kernel called in
straight line, the integrator's displacement (and, for a two-stage integrator, the predicted
positions, a second force pass there and the corrector), the noise draw, the box motion and
the observers' fragments. A component the scene lacks emits no code. An adaptive integrator
(``Integrator.adaptive``) gets its own loop (:func:`_adaptive_chunk`: sub-steps inside macro steps,
rejections, the noise stack), and the gap-closure check (``run.max_gap_closure``) is emitted only
when asked for; without them the loop of the fixed-step integrators is what it always was. The
module is named by a hash of its own text, of the source of every module it calls and of the
Numba version, so Numba's ``cache=True`` serves it across processes and an edit to any component
recompiles it.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import re
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import numba

from .components import Boundary, Integrator, Noise, Observer, Potential

_FIELD = re.compile(r"\{(\w+)\}")


def cache_dir() -> Path:
    """Where generated loops live: $RHEOSIM_CACHE_DIR, else ~/.cache/rheosim/kernels."""
    root = os.environ.get("RHEOSIM_CACHE_DIR")
    path = Path(root) if root else Path.home() / ".cache" / "rheosim" / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _fill(template: str, values: dict[str, str]) -> str:
    """Replace ``{name}`` fields; unknown names are an error naming the field."""

    def sub(match: re.Match) -> str:
        key = match.group(1)
        if key not in values:
            raise KeyError(f"unknown template field {{{key}}}; known: {sorted(values)}")
        return values[key]

    return _FIELD.sub(sub, template)


def _indent(code: str, level: int) -> str:
    code = textwrap.dedent(code).strip("\n")
    return textwrap.indent(code, "    " * level) if code else ""


def _kernel_ref(func) -> tuple[str, str]:
    py = getattr(func, "py_func", func)
    return py.__module__, py.__name__


def _step_plus(k: int, step: str = "step") -> str:
    return step if k == 0 else f"{step} + {k}"


def _check_integrator(integrator: Integrator) -> None:
    """Refuse an integrator whose class variables the composer cannot honour, naming the fault."""
    name = f"integrator {getattr(integrator, 'kind', type(integrator).__name__)!r}"
    if integrator.force_evaluations not in (1, 2):
        raise ValueError(f"{name}: force_evaluations must be 1 or 2, got {integrator.force_evaluations!r}")
    if not (isinstance(integrator.noise_steps, int) and integrator.noise_steps >= 1):
        raise ValueError(f"{name}: noise_steps must be an integer >= 1, got {integrator.noise_steps!r}")
    if (integrator.force_evaluations == 2) != bool(integrator.corrector.strip()):
        raise ValueError(f"{name}: a corrector fragment is needed exactly when force_evaluations == 2")
    for label, text in (("displacement", integrator.displacement), ("corrector", integrator.corrector)):
        if text.strip() and "{noise}" not in text:
            raise ValueError(f"{name}: {label} has no {{noise}} field (where the noise goes)")
    if getattr(integrator, "adaptive", False):
        if integrator.force_evaluations != 2 or integrator.noise_steps != 1:
            raise ValueError(f"{name}: an adaptive integrator needs force_evaluations == 2 (the embedded "
                             "pair: displacement the lower order, corrector the higher) and noise_steps == 1")
        missing = [a for a in ("tolerance", "dt_min", "dt_initial", "safety", "factor_min", "factor_max",
                               "error_exponent") if not hasattr(integrator, a)]
        if missing:
            raise ValueError(f"{name}: an adaptive integrator needs {', '.join(missing)}")


@dataclass
class Composition:
    """What was composed: the generated source, its hash, and the loaded module."""

    source: str
    key: str
    path: Path
    module: ModuleType
    components: dict[str, list[str]] = field(default_factory=dict)

    @property
    def run_chunk(self):
        return self.module.run_chunk

    @property
    def forces(self):
        return self.module.forces


# Gap check of the adaptive loop (forward, run.max_gap_closure = f): before an attempt is accepted,
# for each pair in range at the start of the sub-step (sel, scratch of the first force pass: dx,
# dy, d_ij, r^2) with a positive gap g, the gap after it is g' = |s + stepd_i - stepd_j + gdot dt
# dy e_x| - d_ij, exactly (stepd: each disk's displacement relative to the affine flow of its
# start-of-step y, so a pair across the Lees-Edwards boundary needs no image shift); a closure
# (g - g')/g > f or an opening (g' - g)/g' > f (qmin < 0; the two are mirror images in log g) makes
# the attempt count as an error (qc/f)^(2/exponent), so that it is
# retried smaller. Pairs that enter the range during the sub-step are not in this scan (the error
# estimate sees the force they gain at r*). qc: the largest closure; qg, qg2: its gaps.
_GAP_FAST = """
qmin = math.inf
for qs in range(m_sel):
    qdij = scratch[qs, 2]
    qr2 = scratch[qs, 3]
    if qr2 > qdij * qdij * GAP_FLOOR2:
        qk = sel[qs]
        qi = owner[qk]
        qj = nbr[qk]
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
_GAP_DETAIL = """
qc = 0.0
qt = 0
qg = 0.0
qg2 = 0.0
for qs in range(m_sel):
    qdij = scratch[qs, 2]
    qr = math.sqrt(scratch[qs, 3])
    if scratch[qs, 3] > qdij * qdij * GAP_FLOOR2:
        qk = sel[qs]
        qi = owner[qk]
        qj = nbr[qk]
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


def _gap_check_code(action: str) -> str:
    """The scan, and on a violation the detailed pass followed by ``action``."""
    return _GAP_FAST + "if qmin < 0.0:\n" + _indent(_GAP_DETAIL + action, 1) + "\n"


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
_GAP_SCAN_ARGS = "pos, diam, start, nbr, Lx, Ly, off, reach, r2hist, keep, gap_diag"
_GAP_HISTORY_PAIR = """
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
_GAP_HISTORY_FAST = """
qa = r - clo * dij
qb = keep * r + clo * dij
qv = min(qa * abs(qa) - keep2 * scratch[t, 4], scratch[t, 4] - qb * qb)
qmin = min(qmin, qv if scratch[t, 4] > dij * dij * GAP_FLOOR2 else math.inf)
"""
_GAP_HISTORY_DETAIL = """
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
                k = sel[t]
                gap_diag[0] = qf
                gap_diag[1] = gp
                gap_diag[2] = g
                gap_diag[3] = owner[k]
                gap_diag[4] = nbr[k]
"""


def _gap_history_scan(mi: str) -> str:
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
{_indent(_GAP_HISTORY_PAIR, 3)}
    return qc
"""


def _adaptive_noise(draw_into) -> tuple[str, str]:
    """(take, restore): the noise of an attempt over [t, t + dt] into kicks0, and its undoing.

    The future of each disk's Brownian path is a stack of pieces (st_t: their durations, shared
    by all disks; st_w: the increments, per disk), the earliest on top (index depth - 1). An
    attempt takes whole pieces from the top while they fit, splits the next one at the
    attempt's end with a Brownian bridge (W(a) | W(L) ~ N(a W(L)/L, a (L - a)/L); the rest stays
    on the stack), or, once the stack is empty, draws a fresh increment (counter ``cnt``). A
    rejection puts every piece back, the bridged or fresh one included, so the path's values at
    every point already drawn are kept: the accepted increments are those of one Wiener process,
    whatever was rejected (rejection sampling with memory).
    """
    take = f"""
need = dt
ntaken = 0
pkind = 0
pfast = False
if depth == 0:
    cnt = ad_i[0]
    ad_i[0] = cnt + 1
    amp_d = noise_amp * math.sqrt(need)
{_indent(draw_into("amp_d", "kicks0"), 1)}
    pkind = 2
    pfast = True
    piece_t = need
else:
    for i in range(n_mobile):
        kicks0[i, 0] = 0.0
        kicks0[i, 1] = 0.0
    eps_t = 1e-12 * dt
    while depth > 0 and need > eps_t:
        pl = st_t[depth - 1]
        if pl <= need + eps_t:
            for i in range(n_mobile):
                kicks0[i, 0] += st_w[depth - 1, i, 0]
                kicks0[i, 1] += st_w[depth - 1, i, 1]
            need -= pl
            depth -= 1
            ntaken += 1
        else:
            cnt = ad_i[0]
            ad_i[0] = cnt + 1
            amp_d = noise_amp * math.sqrt(need * (pl - need) / pl)
{_indent(draw_into("amp_d", "tmpk"), 3)}
            wb = need / pl
            for i in range(n_mobile):
                bx = wb * st_w[depth - 1, i, 0] + tmpk[i, 0]
                by = wb * st_w[depth - 1, i, 1] + tmpk[i, 1]
                tmpk[i, 0] = bx
                tmpk[i, 1] = by
                st_w[depth - 1, i, 0] -= bx
                st_w[depth - 1, i, 1] -= by
                kicks0[i, 0] += bx
                kicks0[i, 1] += by
            st_t[depth - 1] = pl - need
            piece_t = need
            pkind = 1
            need = 0.0
    if need > eps_t:
        cnt = ad_i[0]
        ad_i[0] = cnt + 1
        amp_d = noise_amp * math.sqrt(need)
{_indent(draw_into("amp_d", "tmpk"), 2)}
        for i in range(n_mobile):
            kicks0[i, 0] += tmpk[i, 0]
            kicks0[i, 1] += tmpk[i, 1]
        piece_t = need
        pkind = 2
"""
    restore = """
if pkind == 0:
    depth += ntaken
else:
    # the taken pieces lie untouched at [depth, depth + ntaken): shift them up by one and put
    # the bridged (or fresh) piece under them, above the bridged piece's remainder
    top = depth + ntaken
    if top + 1 > st_t.shape[0]:
        ncap = 2 * st_t.shape[0] + 8
        nst_t = np.empty(ncap)
        nst_w = np.empty((ncap, n_mobile, 2))
        nst_t[:top] = st_t[:top]
        nst_w[:top] = st_w[:top]
        st_t = nst_t
        st_w = nst_w
    for q in range(top - 1, depth - 1, -1):
        st_t[q + 1] = st_t[q]
        for i in range(n_mobile):
            st_w[q + 1, i, 0] = st_w[q, i, 0]
            st_w[q + 1, i, 1] = st_w[q, i, 1]
    st_t[depth] = piece_t
    if pfast:
        for i in range(n_mobile):
            st_w[depth, i, 0] = kicks0[i, 0]
            st_w[depth, i, 1] = kicks0[i, 1]
    else:
        for i in range(n_mobile):
            st_w[depth, i, 0] = tmpk[i, 0]
            st_w[depth, i, 1] = tmpk[i, 1]
    depth = top + 1
"""
    return take, restore


# the start of each mobile disk's update in the step loops: its position and the force on it
_DISK_STATE = "x = pos[i, 0]\ny = pos[i, 1]\nfx = force[i, 0]\nfy = force[i, 1]\niz = iz_all[i]"

# the start of every run_chunk: the cell and the shear state, unpacked from box (see Simulation)
_CHUNK_HEAD = """\
    n = pos.shape[0]
    Lx = box[0]
    Ly = box[1]
    off = box[2]
    strain = box[3]
    band_half = box[4]
    inv_area = 1.0 / (Lx * 2.0 * band_half)
    V = box[5]
    strain_build = box[6]"""


def _adaptive_chunk(*, chunk_args, rebuild, force_call, samp_set, n_obs, off_next, predictor, corrector, move_tail,
                    fast2, walls_code, box_code, finish_code, wrap, noisy, draw_into, gap_check,
                    walls, second_list, averaging) -> str:
    """run_chunk of an adaptive integrator (``Integrator.adaptive``): sub-steps within macro steps.

    The macro step (the ``dt`` argument, ``dt_macro`` here) is the clock: step s covers
    [s dt_macro, (s + 1) dt_macro] and no sub-step crosses its end, so the chunking cannot
    change the sequence of sub-steps. Persisted between calls (all updated in place):
    ad_f = [proposed h, time into the current macro step, smallest and largest accepted h,
    error at a failure, sum of the accepted h], ad_i = [draw counter, accepted, rejected, last attempt rejected,
    stack depth, list rebuilds forced by a predictor], and the noise stack st_t, st_w
    (returned, since a deep stack reallocates them). A call returns mid macro step only on a
    neighbour-list overflow (status 1, at the start of an attempt, before anything of it is
    drawn), and resumes there. Each attempt: forces at r_n (kept across rejections), the
    attempt's noise, the predictor (Euler) r*, forces at r*, the corrector (Heun); the error
    E^2 = max_i |r_heun - r_euler|^2 / tolerance^2 (infinite if a disk moves by max_step or
    more, or r* overlaps by more than max_overlap; with the gap check, the closure in units of
    run.max_gap_closure enters as (c/f)^(2/exponent), so that the controller aims at c = f).
    Accepted when E <= 1: the disks move to r_heun; else the noise goes back and h shrinks.
    ``averaging``: the observers sampled at the macro step's start ("snapshot"), and the code of
    the others (Observer.time_average): zero their sums, add on each accepted sub-step h times the
    Heun average of the accumulators at r_n and r*, write the sample at the macro step's end.
    """
    samp_off = "\n".join(f"samp{k} = False" for k in averaging["snapshot"])
    first_off = f"if not first:\n{_indent(samp_off, 1)}" if samp_off else ""
    avg_zero = f"if first:\n{_indent(averaging['zero'], 1)}" if averaging["zero"] else ""
    if noisy:
        take, restore = _adaptive_noise(draw_into)
        noise_alloc = ("kicks0 = np.empty((n_mobile, 2))\ntmpk = np.empty((n_mobile, 2))\ndepth = ad_i[4]\n"
                       "piece_t = 0.0\npkind = 0\nntaken = 0\npfast = False")
        noise_end = "ad_i[4] = depth"
        stack_clear = "depth = 0"
    else:
        take = restore = noise_alloc = noise_end = stack_clear = ""
    gap_alloc = ""
    stepd_rec = ""
    gap_err = ""
    if gap_check:
        gap_alloc = "stepd = np.empty((n, 2))\nkeep = 1.0 - max_closure"
        if second_list:
            gap_alloc += "\nsel2 = np.empty(cap, dtype=np.int64)\nscratch2 = np.empty((cap, 4))"
        stepd_rec = "stepd[i, 0] = ddx - gdot * y * dt\nstepd[i, 1] = ddy"
        wall_stepd = ("for i in range(n_mobile, n):\n    stepd[i, 0] = wall_sign[i] * V * dt - gdot * pos[i, 1] * dt\n"
                      "    stepd[i, 1] = 0.0\n") if walls else ""
        gap_err = wall_stepd + _gap_check_code("""
qe = (qc / max_closure) ** (2.0 / expo)
if not (qe <= err2):
    err2 = qe
""")
    body = f"""
step = step0 + s
{samp_set}
first = ad_f[1] == 0.0  # the macro step's first sub-step: the observers sample it
{first_off}
{avg_zero}
while True:  # one attempt per pass
    tc = ad_f[1]
    rem = dt_macro - tc
    h = ad_f[0]
    clip = h >= rem * (1.0 - 1e-9)  # the sub-step ends the macro step (a sliver of it is not left)
    if clip:
        h = rem
    dt = h
    built = False
{_indent(rebuild, 1)}
        built = True
        fresh = True
    if fresh:
{_indent(force_call, 2)}
        if rmin < min_ratio:
            status = 3
            break
        fresh = False
{_indent(take, 1)}
{_indent(off_next, 1)}
{_indent(predictor, 1)}
    covered = 2.0 * math.sqrt(maxp2) + r_list * (1.0 - sigma_min(strain + gdot * dt - strain_build)) < skin
    if not covered and not built:
        # the list cannot serve r*: rebuild it at r_n and attempt again, same h, same noise
{_indent(restore, 2)}
        nl[0] = 1
        ad_i[5] += 1
        continue
    err2 = math.inf
    if covered:
        # corrector (Heun) at r*, and the error estimate |r_heun - r_euler|
{_indent(fast2, 2)}
        err2 = 0.0
        for i in range(n_mobile):
{_indent(corrector, 3)}
            cdisp[i, 0] = ddx
            cdisp[i, 1] = ddy
            ex = ddx - px
            ey = ddy - py
            e2 = ex * ex + ey * ey
            if not (e2 <= err2):  # NaN sticks
                err2 = e2
            if not (abs(ddx - gdot * y * dt) < max_step and abs(ddy) < max_step):
                err2 = math.inf
{_indent(stepd_rec, 3)}
        err2 *= inv_tol2
        if not (rmin2 >= min_ratio):
            err2 = math.inf
{_indent(gap_err, 2)}
    if not (err2 <= 1.0):
        # rejected: the noise goes back to the stack, h shrinks (forces at r_n are kept)
{_indent(restore, 2)}
        ad_i[2] += 1
        ad_i[3] = 1
        fac = fmin
        if err2 < math.inf:
            fac = safety * err2 ** (-0.5 * expo)
            if fac < fmin:
                fac = fmin
        hn = h * fac
        if hn < dt_min:
            if h > dt_min * (1.0 + 1e-12):
                hn = dt_min
            else:
                ad_f[4] = err2
                status = 7
                break
        ad_f[0] = hn
        continue
    # accepted: the disks move to r_heun
    maxd2 = 0.0
    for i in range(n_mobile):
{_indent(_DISK_STATE, 2)}
        ddx = cdisp[i, 0]
        ddy = cdisp[i, 1]
{_indent(move_tail, 2)}
{_indent(walls_code, 1)}
{_indent(averaging["add"], 1)}
    strain += gdot * dt
{_indent(box_code, 1)}
    if first:
{_indent(finish_code, 2)}
{_indent(samp_off, 2)}
        first = False
    if 2.0 * math.sqrt(maxd2) + r_list * (1.0 - sigma_min(strain - strain_build)) >= skin:
        nl[0] = 1
    fresh = True
    # controller: h_new = h clip(safety E^-exponent, fmin, fmax), no growth right after a rejection
    fac = fmax
    if err2 > 0.0:
        fac = safety * err2 ** (-0.5 * expo)
    if ad_i[3] != 0 and fac > 1.0:
        fac = 1.0
    if fac > fmax:
        fac = fmax
    if fac < fmin:
        fac = fmin
    hn = h * fac
    if clip and ad_i[3] == 0 and hn < ad_f[0]:
        hn = ad_f[0]  # the step was only cut short by the macro grid: keep the proposal
    if hn > dt_macro:
        hn = dt_macro
    if hn < dt_min:
        hn = dt_min
    ad_f[0] = hn
    ad_i[3] = 0
    ad_i[1] += 1
    ad_f[5] += h
    if h < ad_f[2]:
        ad_f[2] = h
    if h > ad_f[3]:
        ad_f[3] = h
    if clip:
        ad_f[1] = 0.0
{_indent(averaging["finish"], 2)}
{_indent(stack_clear, 2)}
        break
    ad_f[1] = tc + h
if status != 0:
    break
done += 1
"""
    # drop the lines that empty fragments left blank
    body = "\n".join(line for line in body.split("\n") if line.strip())
    return f"""
@njit(cache=True)
def run_chunk({chunk_args}):
{_CHUNK_HEAD}
    status = 0
    done = 0
    npairs = start[n]
    cap = max(npairs, 64)
    owner = np.empty(cap, dtype=np.int64)
    sel = np.empty(cap, dtype=np.int64)
    scratch = np.empty((cap, 4))
    if nl[0] == 0:
        pair_owners(start, n, owner)
    dt_macro = dt
    inv_tol2 = 1.0 / (ad_par[0] * ad_par[0])
    dt_min = ad_par[1]
    safety = ad_par[2]
    fmin = ad_par[3]
    fmax = ad_par[4]
    expo = ad_par[5]
    pos2 = np.empty((n, 2))
    force2 = np.empty((n, 2))
    pdisp = np.empty((n_mobile, 2))
    cdisp = np.empty((n_mobile, 2))
    fresh = True
{_indent(noise_alloc, 1)}
{_indent(gap_alloc, 1)}
    for s in range(nsteps):
{_indent(body, 2)}
{_indent(noise_end, 1)}
    box[2] = off
    box[3] = strain
    box[6] = strain_build
    return status, done, st_t, st_w
"""


def generate_source(potentials: list[Potential], noise: Noise | None, boundary: Boundary,
                    integrator: Integrator, observers: list[Observer], gap_check: bool = False) -> str:
    """The text of the loop module for this combination of components.

    ``gap_check``: emit the gap-closure check (``run.max_gap_closure``, status 6): each step's
    displacements are compared, pair by pair, with the gaps of the pairs in range at the start
    of the step; with it off (the default) the loop has none of its code.
    """
    imports: dict[tuple[str, str], str] = {}

    def use(func, alias: str) -> str:
        ref = _kernel_ref(func)
        imports[ref] = alias
        return alias

    # --- pair loop -------------------------------------------------------------------------
    adaptive = bool(getattr(integrator, "adaptive", False))
    # the gap check: an adaptive integrator tests each attempt before accepting it ("forward",
    # see _GAP_FAST); the fixed-step ones compare each listed pair's distance with the one it
    # had at the previous step ("history", see _gap_history)
    gap_mode = None if not gap_check else ("forward" if adaptive else "history")
    scratch_cols = 5 if gap_mode == "history" else 4  # history: + the previous r^2 of each pair in range
    mi = use(boundary.minimum_image, "bnd_minimum_image")
    wrap = use(boundary.wrap, "bnd_wrap")
    pot_args = [f"P{k}" for k in range(len(potentials))]
    pot_calls = [f"{use(p.kernel, f'pot{k}_kernel')}(r, dij, P{k})" for k, p in enumerate(potentials)]
    force_expr = " + ".join(pot_calls) if pot_calls else "0.0"

    acc_names: list[list[str]] = []
    pair_blocks, particle_blocks, finish_blocks = [], [], []
    obs_args = []
    for k, obs in enumerate(observers):
        accs = [f"o{k}_a{m}" for m in range(obs.n_accumulators)]
        acc_names.append(accs)
        fields = {f"acc{m}": a for m, a in enumerate(accs)}
        fields.update(buf=f"buf{k}", row=f"row{k}", p=f"Q{k}")
        obs_args += [f"Q{k}", f"buf{k}"]
        if obs.pair_code.strip():
            pair_blocks.append((k, _fill(textwrap.dedent(obs.pair_code), fields)))
        if obs.particle_code.strip():
            particle_blocks.append((k, _fill(textwrap.dedent(obs.particle_code), fields)))
        finish_blocks.append((k, _fill(textwrap.dedent(obs.finish_code), fields)))
    all_accs = [a for accs in acc_names for a in accs]
    samp_args = [f"samp{k}" for k in range(len(observers))]

    if boundary.stress_weight is not None and any(observers[k].pair_code for k, _ in pair_blocks):
        weight = f"w = {use(boundary.stress_weight, 'bnd_stress_weight')}(yi, yi - dy, band_half)"
    else:
        weight = "w = 1.0"

    pair_obs = "\n".join(f"if samp{k}:\n{_indent(code, 1)}" for k, code in pair_blocks)
    if pair_blocks:
        pair_obs = weight + "\n" + pair_obs
    gap_args_of = {"forward": ["sel", "scratch"], "history": ["r2hist", "keep", "gap_diag"]}
    gap_args = gap_args_of.get(gap_mode, [])

    def forces_source(name: str, mode: str | None) -> str:
        """The pass with the observers' pair code; ``mode``: that of the gap check, or None."""
        acc_init = "\n".join(f"{a} = 0.0" for a in all_accs)
        acc_ret = ", ".join(["rmin"] + all_accs)
        args = gap_args_of.get(mode, [])
        forces_args = ", ".join(["pos", "diam", "start", "nbr", "force", "Lx", "Ly", "off", "band_half",
                                 "reach"] + args + pot_args + samp_args)
        # with the gap check, the observer pass also does the fast pass's part of it: it lists the
        # pairs in range (forward: sel, scratch, m), or compares each pair with its distance at the
        # previous step and records the new one (history: the largest closure qc, its pair in gap_diag)
        gap_list = ""
        if mode == "history":
            acc_init = (acc_init + "\nqc = 0.0").strip("\n")
            acc_ret += ", qc"
            gap_list = _GAP_HISTORY_PAIR
        elif mode == "forward":
            acc_init = (acc_init + "\nm = 0").strip("\n")
            acc_ret += ", m"
            gap_list = """
rc = dij + reach
r2 = dx * dx + dy * dy
sel[m] = k
scratch[m, 0] = dx
scratch[m, 1] = dy
scratch[m, 2] = dij
scratch[m, 3] = r2
m += np.int64(r2 < rc * rc * (1.0 + 1e-10))
"""
        gap_block = "\n" + _indent(gap_list, 3) if mode else ""
        return f"""
@njit(cache=True, error_model="numpy")
def {name}({forces_args}):
    n = pos.shape[0]
    for i in range(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
    rmin = math.inf
{_indent(acc_init, 1)}
    for i in range(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx, dy = {mi}(xi - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
            dij = 0.5 * (di + diam[j])
            # branch-free: every listed pair is evaluated, kernels return 0 out of range
            # (a data-dependent skip costs more in mispredictions than it saves)
            r = math.sqrt(dx * dx + dy * dy)
            if r < rmin * dij:
                rmin = r / dij{gap_block}
            f = {force_expr}
            fr = f / r
            fx = fr * dx
            fy = fr * dy
            fxi += fx
            fyi += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
{_indent(pair_obs, 3)}
        force[i, 0] += fxi
        force[i, 1] += fyi
    return ({acc_ret},)
"""

    forces_src = forces_source("forces", gap_mode)

    # Steps on which no pair observer samples use this path: no observer code, and the pairs
    # beyond d_ij + reach (the kernels' contract: force 0 there; most of the skin's pairs) are
    # dropped by a branch-free first pass, so the sqrt, the division and the kernels run only
    # on pairs in range. Same forces, bitwise, as forces() (the sums run in the same order,
    # only additions of +-0.0 are left out); rmin is taken over the pairs in range only.
    def fast_source(name: str, history: bool) -> str:
        args = ["pos", "diam", "owner", "nbr", "npairs", "sel", "scratch", "force", "Lx", "Ly", "off",
                "reach"] + (["r2hist", "keep", "gap_diag"] if history else []) + pot_args
        # history: the pair's r^2 at the previous step goes to scratch column 4, and a pair in
        # range then (with an open gap) stays listed, so that its opening is checked too
        hit = "np.int64(r2 < rc * rc * (1.0 + 1e-10))"
        h1 = ("\n        old = r2hist[k]\n        scratch[mu, 4] = old\n        r2hist[k] = r2"
              "\n        rc2 = rc * rc * (1.0 + 1e-10)") if history else ""
        if history:
            hit = "np.int64(r2 < rc2) | (np.int64(old < rc2) & np.int64(old > dij * dij * GAP_FLOOR2))"
        h0 = "\n    qmin = math.inf\n    clo = 1.0 - keep\n    keep2 = keep * keep" if history else ""
        h2 = _GAP_HISTORY_FAST if history else ""
        ret = "rmin, m" if gap_mode == "forward" else "rmin"
        end = "\n" + _indent(_GAP_HISTORY_DETAIL, 1) if history else ""
        if history:
            ret = "rmin, qc"
        return f"""
@njit(cache=True, error_model="numpy")
def {name}({", ".join(args)}):
    n = pos.shape[0]
    for i in range(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
    # pass 1: keep the pairs in range (store always, advance on a hit: no branch to mispredict)
    m = 0
    for k in range(npairs):
        iu = np.uint64(owner[k])  # unsigned indices: no negative-index wraparound code
        ju = np.uint64(nbr[k])
        dx, dy = {mi}(pos[iu, 0] - pos[ju, 0], pos[iu, 1] - pos[ju, 1], Lx, Ly, off)
        dij = 0.5 * (diam[iu] + diam[ju])
        rc = dij + reach
        r2 = dx * dx + dy * dy
        mu = np.uint64(m)
        sel[mu] = k
        scratch[mu, 0] = dx
        scratch[mu, 1] = dy
        scratch[mu, 2] = dij
        scratch[mu, 3] = r2{h1}
        m += {hit}
    # pass 2: the pairs in range, in list order (force 0 for those listed beyond it)
    rmin = math.inf{h0}
    cur = 0
    cu = np.uint64(0)
    fxi = 0.0
    fyi = 0.0
    for t in range(m):
        k = sel[t]
        i = owner[k]
        ju = np.uint64(nbr[k])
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
            rmin = r / dij{_indent(h2, 2) and chr(10) + _indent(h2, 2)}
        f = {force_expr}
        fr = f / r
        fx = fr * dx
        fy = fr * dy
        fxi += fx
        fyi += fy
        force[ju, 0] -= fx
        force[ju, 1] -= fy
    force[cu, 0] += fxi
    force[cu, 1] += fyi{end}
    return {ret}
"""

    fast_src = fast_source("forces_fast", False)
    if gap_mode == "history":
        # the first pass of each step checks the closures; a second (Heun's) pass stays plain
        fast_src += "\n" + fast_source("forces_fast_gap", True) + "\n" + _gap_history_scan(mi)

    # --- step loop -------------------------------------------------------------------------
    _check_integrator(integrator)
    two_stage = integrator.force_evaluations == 2
    adaptive = bool(getattr(integrator, "adaptive", False))
    m_noise = integrator.noise_steps
    # A noise component may also offer ``batch_kernel(key, step, amp, sz, out)``, which fills
    # every row i of ``out`` with exactly kernel(key, step, i, amp * sz[i]) in one call: the
    # loop then draws a step's noise for all disks at once (a vectorizable batch) before
    # moving them; otherwise the per-disk kernel is called inside the loop. An integrator that
    # reads the noise of m consecutive steps (``noise_steps``) gets m batches ``kicks0..``:
    # the first m - 1 are drawn at the chunk's start, then one per step (at step + m - 1),
    # and they rotate at the end of each step (the noise of a step is a pure function of
    # (seed, step, disk), so reusing a batch is exact and the chunking cannot matter).
    noise_batch = getattr(noise, "batch_kernel", None) if noise is not None else None
    batch_alloc = batch_call = batch_rotate = ""
    draw_into = None
    if adaptive:
        # The adaptive loop assembles each attempt's noise in kicks0 (see _adaptive_noise): fresh
        # draws and Brownian-bridge splits, keyed by the persisted draw counter ``cnt``.
        if noise_batch is not None:
            batch = use(noise_batch, "noise_batch_kernel")

            def draw_into(amp: str, out: str) -> str:
                return f"{batch}(noise_key, cnt, {amp}, sz, {out})"
        elif noise is not None:
            kick = use(noise.kernel, "noise_kernel")

            def draw_into(amp: str, out: str) -> str:
                return (f"for i in range(n_mobile):\n"
                        f"    {out}[i, 0], {out}[i, 1] = {kick}(noise_key, cnt, i, {amp} * sz[i])")
        draws = None if noise is None else "nx0 = kicks0[i, 0]\nny0 = kicks0[i, 1]"
    elif noise_batch is not None:
        batch = use(noise_batch, "noise_batch_kernel")
        kicks = [f"kicks{k}" for k in range(m_noise)]
        batch_alloc = "\n".join(f"{a} = np.empty((n_mobile, 2))" for a in kicks)
        batch_alloc += "".join(f"\n{batch}(noise_key, {_step_plus(k, 'step0')}, noise_amp, sz, kicks{k})"
                               for k in range(m_noise - 1))
        last = m_noise - 1
        batch_call = f"{batch}(noise_key, {_step_plus(last)}, noise_amp, sz, kicks{last})"
        if m_noise > 1:
            batch_rotate = f"{', '.join(kicks)} = {', '.join(kicks[1:] + kicks[:1])}"
        draws = "\n".join(f"nx{k} = kicks{k}[i, 0]\nny{k} = kicks{k}[i, 1]" for k in range(m_noise))
    elif noise is not None:
        kick = use(noise.kernel, "noise_kernel")
        draws = "\n".join(f"nx{k}, ny{k} = {kick}(noise_key, {_step_plus(k)}, i, noise_amp * sz[i])"
                          for k in range(m_noise))
    else:
        draws = None
    noise_code = "" if draws is None else draws + "\n" + textwrap.dedent(integrator.noise_update).strip("\n")
    disp = _fill(textwrap.dedent(integrator.displacement), {"noise": noise_code})
    corr = _fill(textwrap.dedent(integrator.corrector), {"noise": noise_code}) if two_stage else ""
    part_obs = "\n".join(f"if samp{k}:\n{_indent(code, 1)}" for k, code in particle_blocks)
    if particle_blocks:
        part_obs = "ux = gdot * y + fx * iz\nuy = fy * iz\n" + part_obs
    # adaptive: observers with time_average sample the average over the macro step's sub-steps
    # (their running sums, weighted by each accepted h, in ad_f[6:]); the others its start
    # fixed two-stage steps: those observers sample the Heun average of the two passes
    averaged = [k for k, obs in enumerate(observers)
                if two_stage and obs.n_accumulators and obs.time_average]
    finish, avg_zero, avg_add, avg_finish = [], [], [], []
    slot = 6
    for k, code in finish_blocks:
        accs = acc_names[k]
        if k in averaged and not adaptive:
            unpack = "".join(f"\n    {a} = 0.5 * (res[{1 + all_accs.index(a)}] + res2[{1 + all_accs.index(a)}])"
                             for a in accs)
            finish.append(f"if samp{k}:{unpack}\n{_indent(code, 1)}\n    rows[{k}] += 1")
            continue
        if k in averaged:
            slots = range(slot, slot + len(accs))
            slot += len(accs)
            avg_zero.append(f"if samp{k}:" + "".join(f"\n    ad_f[{q}] = 0.0" for q in slots))
            # the sub-step applies the Heun average of the forces at r_n and r*: so do its samples
            avg_add.append(f"if samp{k}:" + "".join(
                f"\n    ad_f[{q}] += 0.5 * h * (res[{1 + all_accs.index(a)}] + res2[{1 + all_accs.index(a)}])"
                for q, a in zip(slots, accs)))
            unpack = "".join(f"\n    {a} = ad_f[{q}] / dt_macro" for q, a in zip(slots, accs))
            avg_finish.append(f"if samp{k}:{unpack}\n{_indent(code, 1)}\n    rows[{k}] += 1")
            continue
        unpack = "".join(f"\n    {a} = res[{1 + all_accs.index(a)}]" for a in accs)
        finish.append(f"if samp{k}:{unpack}\n{_indent(code, 1)}\n    rows[{k}] += 1")
    finish_code = "\n".join(finish)
    averaging = {"snapshot": [k for k in range(len(observers)) if k not in averaged],
                 "zero": "\n".join(avg_zero), "add": "\n".join(avg_add), "finish": "\n".join(avg_finish)}
    samp_set = "\n".join(f"samp{k} = record and (step % every[{k}] == 0)\nrow{k} = rows[{k}]"
                         for k in range(len(observers)))
    call_fast = ", ".join(["pos", "diam", "owner", "nbr", "npairs", "sel", "scratch", "force", "Lx",
                           "Ly", "off", "reach"] + pot_args)
    full_obs = [k for k, obs in enumerate(observers) if obs.pair_code.strip() or obs.n_accumulators]
    if boundary.walls():
        walls_code = """
for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    delta[i, 0] += ddx - gdot * ref_y[i] * dt
    d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
    if d2 > maxd2:
        maxd2 = d2
    x, y = {wrap}(pos[i, 0] + ddx, pos[i, 1], Lx, Ly, off)
    pos[i, 0] = x
escape = 0.5 * Ly + wall_layer
for i in range(n_mobile):
    if abs(pos[i, 1]) > escape:
        status = 4
        break
if status != 0:
    break
""".replace("{wrap}", wrap)
        if getattr(boundary, "moves_walls_y", False):
            if adaptive:
                raise ValueError("walls that move in y need a fixed-step integrator")
            # walls under an imposed stress p_wall (box[7]), drag zeta_wall (box[8]) each: the gap
            # moves by dt (F_top + F_bottom - 2 p_wall Lx)/zeta_wall, from the forces at the start
            # of the step, each wall by half of it; the band, its area and V follow the gap
            walls_code = walls_code.replace("""for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    delta[i, 0] += ddx - gdot * ref_y[i] * dt""", """wall_load = 0.0
for i in range(n_mobile, n):
    wall_load += wall_sign[i] * force[i, 1]
gap0 = Ly
dgap = dt * (wall_load - 2.0 * p_wall * Lx) / zeta_wall
if not (abs(dgap) < max_step):
    status = 2
    break
for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    ddy = 0.5 * wall_sign[i] * dgap
    delta[i, 0] += ddx - gdot * ref_y[i] * dt
    delta[i, 1] += ddy""").replace("""    x, y = {wrap}(pos[i, 0] + ddx, pos[i, 1], Lx, Ly, off)
    pos[i, 0] = x
escape""".replace("{wrap}", wrap), """    x, y = {wrap}(pos[i, 0] + ddx, pos[i, 1] + ddy, Lx, Ly, off)
    pos[i, 0] = x
    pos[i, 1] = y
escape""".replace("{wrap}", wrap)).replace("escape = 0.5 * Ly + wall_layer", "escape = 0.5 * (Ly + dgap) + wall_layer")
            assert "dgap" in walls_code and "(Ly + dgap)" in walls_code
            # the gap, the band, its area and V change after the step's samples (taken at the
            # start of the step, with the start's band and area)
            wall_update = """
Ly += dgap
band_half = band_frac * Ly
inv_area = 1.0 / (Lx * 2.0 * band_half)
V = 0.5 * gdot * Ly
"""
    else:
        walls_code = ""
    if not getattr(boundary, "moves_walls_y", False):
        wall_update = ""
    if boundary.moves_image:
        box_code = """
off += gdot * dt * Ly
if off >= 0.5 * Lx:
    off -= Lx
elif off < -0.5 * Lx:
    off += Lx
"""
    else:
        box_code = ""
    chunk_args = ", ".join(
        ["nsteps", "step0", "record", "pos", "diam", "n_mobile", "wall_sign", "iz_all", "sz", "force",
         "start", "nbr", "delta", "ref_y", "box", "nl", "gdot", "dt", "skin", "reach", "r_list",
         "max_step", "min_ratio", "wall_layer", "noise_key", "noise_amp", "every", "rows"]
        + (["max_closure", "gap_diag"] if gap_check else []) + (["r2hist"] if gap_mode == "history" else [])
        + (["ad_par", "ad_f", "ad_i", "st_t", "st_w"] if adaptive else [])
        + pot_args + obs_args)
    call_forces = ", ".join(["pos", "diam", "start", "nbr", "force", "Lx", "Ly", "off", "band_half",
                             "reach"] + gap_args + pot_args + samp_args)
    # the first force pass of a step; with the gap check it also returns m_sel (forward: the
    # number of pairs in range listed in sel, scratch) or qc (history: the largest closure of the
    # step that ended here, then tested)
    gap_ret = {"forward": "m_sel", "history": "qc"}.get(gap_mode)
    fast_ret = f"rmin, {gap_ret}" if gap_ret else "rmin"
    fast_name = "forces_fast_gap" if gap_mode == "history" else "forces_fast"
    if gap_mode == "history":
        call_fast_first = call_fast.replace(", reach", ", reach, r2hist, keep, gap_diag", 1)
    else:
        call_fast_first = call_fast
    if full_obs:
        no_res = ", ".join(["rmin"] + ["0.0"] * len(all_accs) + ([gap_ret] if gap_ret else []))
        gap_unpack = f"\n    {gap_ret} = res[{1 + len(all_accs)}]" if gap_ret else ""
        force_call = f"""
if {" or ".join(f"samp{k}" for k in full_obs)}:
    res = forces({call_forces})
    rmin = res[0]{gap_unpack}
else:
    {fast_ret} = {fast_name}({call_fast_first})
    res = ({no_res},)
"""
    else:
        force_call = f"{fast_ret} = {fast_name}({call_fast_first})"
    if gap_mode == "history":
        force_call += "\nif qc > max_closure:\n    status = 6\n    break"
    rebuild = f"""
if nl[0] != 0:{{prescan}}
    count = build_pairs(pos, diam, Lx, Ly, off, {boundary.periodic_y}, reach + skin, start, nbr)
    nl[2] += 1
    if count > nbr.size:
        nl[1] = count
        status = 1
        break
    nl[0] = 0
    if count > owner.size:
        cap = count + count // 4 + 64
        owner = np.empty(cap, dtype=np.int64)
        sel = np.empty(cap, dtype=np.int64)
        scratch = np.empty((cap, {scratch_cols})){{grow2}}
    pair_owners(start, n, owner)
    npairs = count{{reset}}
    strain_build = strain
    for i in range(n):
        delta[i, 0] = 0.0
        delta[i, 1] = 0.0
        ref_y[i] = pos[i, 1]
"""
    second_list = gap_mode == "forward"  # the second pass keeps the first pass's list of pairs in range
    rebuild = rebuild.replace("{grow2}", "\n        sel2 = np.empty(cap, dtype=np.int64)\n"
                              "        scratch2 = np.empty((cap, 4))" if second_list else "")
    if gap_mode == "history":
        rebuild = rebuild.replace("{prescan}", f"\n    qc = gap_scan({_GAP_SCAN_ARGS})\n    if qc > max_closure:"
                                  "\n        status = 6\n        break")
        rebuild = rebuild.replace("{reset}", "\n    for k in range(count):\n        r2hist[k] = 0.0")
    else:
        rebuild = rebuild.replace("{prescan}", "").replace("{reset}", "")
    # the offset of t + dt, at which the step's new positions are wrapped
    if boundary.moves_image:
        off_next = """
off_next = off + gdot * dt * Ly
if off_next >= 0.5 * Lx:
    off_next -= Lx
elif off_next < -0.5 * Lx:
    off_next += Lx
"""
    else:
        off_next = "off_next = off"
    # the end of a fixed step, for each mobile disk once (ddx, ddy) is set: the blow-up bound, the
    # particle observers, the list's displacement record, and the move (wrapped at t + dt)
    move_tail = f"""
{part_obs}
delta[i, 0] += ddx - gdot * ref_y[i] * dt
delta[i, 1] += ddy
d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
if d2 > maxd2:
    maxd2 = d2
x, y = {wrap}(x + ddx, y + ddy, Lx, Ly, off_next)
pos[i, 0] = x
pos[i, 1] = y
""".strip("\n")
    move = ("if not (abs(ddx - gdot * y * dt) < max_step and abs(ddy) < max_step):\n"
            "    status = 2\n    break\n" + move_tail)
    if not two_stage:
        # One force evaluation: forces at r_n, then each disk moves by the displacement. The
        # new positions belong to t + dt, so a disk crossing y = +-Ly/2 is wrapped with the
        # offset of t + dt (off_next), the one the next step's minimum image reads them with
        # (wrapping with the start-of-step offset would put it gdot dt Ly off in x).
        step_src = f"""
{_indent(rebuild, 0)}
{_indent(samp_set, 0)}
{_indent(force_call, 0)}
if rmin < min_ratio:
    status = 3
    break
{_indent(batch_call, 0)}
{_indent(off_next, 0)}
maxd2 = 0.0
for i in range(n_mobile):
{_indent(_DISK_STATE, 1)}
{_indent(disp, 1)}
{_indent(move, 1)}
if status != 0:
    break
"""
        stage_alloc = ""
    else:
        # two force evaluations (predictor-corrector). The predicted positions r* (time t + dt)
        # go to pos2, wrapped with the offset of t + dt (off_next), the one their minimum
        # image needs; the second pass reuses the neighbour list, so the rebuild criterion is
        # checked for r* too: if r* could hold a pair the list misses, the list is rebuilt at
        # r_n and the step starts again (forces at r_n recomputed: the decision depends only
        # on the state, so runs stay reproducible and independent of the chunking). A list
        # just built that still cannot cover r* means one step moves a disk by about half the
        # skin: status 5 (raise the skin or lower dt). Observers see the first pass, and the
        # time-averaged ones the second too (the Heun average). The
        # step's final positions are wrapped with off_next as well (the offset at which the
        # next step's minimum image reads them; see the note at the one-stage wrap).
        if boundary.walls():
            pred_fixed = f"""
for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    ex = delta[i, 0] + ddx - gdot * ref_y[i] * dt
    ey = delta[i, 1]
    d2 = ex * ex + ey * ey
    if d2 > maxp2 or d2 != d2:
        maxp2 = d2
    x, y = {wrap}(pos[i, 0] + ddx, pos[i, 1], Lx, Ly, off_next)
    pos2[i, 0] = x
    pos2[i, 1] = pos[i, 1]
"""
        else:
            pred_fixed = """
for i in range(n_mobile, n):
    pos2[i, 0] = pos[i, 0]
    pos2[i, 1] = pos[i, 1]
"""
        # the corrector of both two-stage loops, per mobile disk: the start-of-step state, the
        # predictor's displacement and the forces at r*, then the integrator's corrector fragment
        corrector = f"""
{_indent(_DISK_STATE, 0)}
px = pdisp[i, 0]
py = pdisp[i, 1]
fx2 = force2[i, 0]
fy2 = force2[i, 1]
{corr.strip(chr(10))}
""".strip("\n")
        # the predictor (Euler) of both two-stage loops: r* = r + displacement into pos2 (wrapped
        # at t + dt), the displacement into pdisp, and maxp2, r*'s largest squared distance from
        # the list's reference (a NaN sticks: it fails the skin criterion)
        predictor = f"""
# predictor (Euler): r* = r + displacement, and its distance from the list's reference
maxp2 = 0.0
for i in range(n_mobile):
{_indent(_DISK_STATE, 1)}
{_indent(disp, 1)}
    pdisp[i, 0] = ddx
    pdisp[i, 1] = ddy
    ex = delta[i, 0] + ddx - gdot * ref_y[i] * dt
    ey = delta[i, 1] + ddy
    d2 = ex * ex + ey * ey
    if d2 > maxp2 or d2 != d2:  # a NaN sticks: it fails the criterion below
        maxp2 = d2
    x, y = {wrap}(x + ddx, y + ddy, Lx, Ly, off_next)
    pos2[i, 0] = x
    pos2[i, 1] = y
{pred_fixed.strip(chr(10))}
""".strip("\n")
        pairs2 = "sel2, scratch2" if second_list else "sel, scratch"
        call_fast2 = ", ".join(["pos2", "diam", "owner", "nbr", "npairs", pairs2, "force2", "Lx",
                                "Ly", "off_next", "reach"] + pot_args)
        fast2_ret = "rmin2, m2" if gap_mode == "forward" else "rmin2"
        fast2_fixed = f"{fast2_ret} = forces_fast({call_fast2})"
        if averaged and not adaptive:
            # with the observers at r* while a time-averaged one samples (no gap bookkeeping there:
            # the history check belongs to the first pass)
            name2 = "forces_plain" if gap_mode else "forces"
            call2 = ", ".join(["pos2", "diam", "start", "nbr", "force2", "Lx", "Ly", "off_next", "band_half",
                               "reach"] + pot_args + samp_args)
            fast2_fixed = (f"if {' or '.join(f'samp{k}' for k in averaged)}:\n    res2 = {name2}({call2})\n"
                           f"    rmin2 = res2[0]\nelse:\n    {fast2_fixed}")
            if gap_mode:
                forces_src += "\n" + forces_source("forces_plain", None)
        step_src = f"""
{_indent(batch_call, 0)}
{_indent(samp_set, 0)}
{_indent(off_next, 0)}
built = False
while True:
{_indent(rebuild, 1)}
        built = True
{_indent(force_call, 1)}
    if rmin < min_ratio:
        status = 3
        break
{_indent(predictor, 1)}
    if 2.0 * math.sqrt(maxp2) + r_list * (1.0 - sigma_min(strain + gdot * dt - strain_build)) < skin:
        break
    if built:
        status = 5
        break
    nl[0] = 1
if status != 0:
    break
# corrector: forces at r*, then the step
{fast2_fixed}
if rmin2 < min_ratio:
    status = 3
    break
maxd2 = 0.0
for i in range(n_mobile):
{_indent(corrector, 1)}
{_indent(move, 1)}
if status != 0:
    break
"""
        stage_alloc = "pos2 = np.empty((n, 2))\nforce2 = np.empty((n, 2))\npdisp = np.empty((n_mobile, 2))"
    keep_init = "\n    keep = 1.0 - max_closure" if gap_mode == "history" else ""
    # the last step of the chunk is checked within the chunk (its state restored on a stop)
    gap_end = (f"\n    if status == 0 and done > 0:\n        qc = gap_scan({_GAP_SCAN_ARGS})\n"
               "        if qc > max_closure:\n            status = 6") if gap_mode == "history" else ""
    wall_init = wall_end = ""
    if getattr(boundary, "moves_walls_y", False):
        wall_init = ("\n    p_wall = box[7]\n    zeta_wall = box[8]\n    band_frac = band_half / Ly"
                     "\n    wall_load = 0.0\n    gap0 = Ly")
        wall_end = "\n    box[1] = Ly\n    box[4] = band_half\n    box[5] = V"
    if adaptive:
        # the second pass (at r*) with the observers while a time-averaged one samples
        fast2_avg = f"{fast2_ret} = forces_fast({call_fast2})"
        if averaged:
            call_forces2 = call_forces.replace("pos, ", "pos2, ", 1).replace("force, ", "force2, ", 1) \
                .replace(" off, ", " off_next, ", 1)
            m2 = ""
            if gap_mode == "forward":
                call_forces2 = call_forces2.replace("sel, scratch", "sel2, scratch2" if second_list
                                                    else "sel, scratch", 1)
                m2 = f"\n    m2 = res2[{1 + len(all_accs)}]"
            fast2_avg = (f"if {' or '.join(f'samp{k}' for k in averaged)}:\n    res2 = forces({call_forces2})\n"
                         f"    rmin2 = res2[0]{m2}\nelse:\n    {fast2_avg}")
        chunk_src = _adaptive_chunk(
            chunk_args=chunk_args, rebuild=rebuild, force_call=force_call, samp_set=samp_set,
            n_obs=len(observers), off_next=off_next, predictor=predictor, corrector=corrector, move_tail=move_tail,
            fast2=fast2_avg, walls_code=walls_code,
            box_code=box_code, finish_code=finish_code, wrap=wrap, noisy=noise is not None,
            draw_into=draw_into, gap_check=gap_check, walls=boundary.walls(), second_list=second_list,
            averaging=averaging)
    else:
        chunk_src = f"""
@njit(cache=True)
def run_chunk({chunk_args}):
{_CHUNK_HEAD}{wall_init}
    status = 0
    done = 0
    # per-pair scratch of the fast force path: owner (the i of each listed pair), the pairs in
    # range and their dx, dy, d_ij, r^2
    npairs = start[n]
    cap = max(npairs, 64)
    owner = np.empty(cap, dtype=np.int64)
    sel = np.empty(cap, dtype=np.int64)
    scratch = np.empty((cap, {scratch_cols}))
    if nl[0] == 0:
        pair_owners(start, n, owner)
{_indent(batch_alloc, 1)}{keep_init}
{_indent(stage_alloc, 1)}
    for s in range(nsteps):
        step = step0 + s
{_indent(step_src, 2)}
{_indent(batch_rotate, 2)}
{_indent(walls_code, 2)}
        strain += gdot * dt
{_indent(box_code, 2)}
{_indent(finish_code, 2)}
{_indent(wall_update, 2)}
        done += 1
        if 2.0 * math.sqrt(maxd2) + r_list * (1.0 - sigma_min(strain - strain_build)) >= skin:
            nl[0] = 1{gap_end}
    box[2] = off
    box[3] = strain
    box[6] = strain_build{wall_end}
    return status, done
"""

    header = ["import math", "", "import numpy as np", "from numba import njit", "",
              "from rheosim.neighbours import build_pairs, pair_owners, sigma_min"]
    if gap_check:
        # gaps below 1e-9 d_ij are rounding (glued wall disks at contact): not checked
        header += ["", f"GAP_FLOOR2 = {(1.0 + 1e-9) ** 2!r}"]
    for (module, name), alias in sorted(imports.items(), key=lambda kv: kv[1]):
        header.append(f"from {module} import {name} as {alias}")
    return "\n".join(header) + "\n\n" + forces_src + "\n" + fast_src + "\n" + chunk_src


_IMPORT = re.compile(r"^\s*(?:from\s+(\.*[\w.]*)\s+import|import\s+([\w.]+))", re.M)


_EXTERNAL = {"numba", "numpy", "scipy", "llvmlite", "pydantic", "xarray", "zarr", "dask", "pandas",
             "typer", "rich"}


def _kernel_imports(module: ModuleType, text: str) -> list[str]:
    """Modules imported by ``text`` that may hold kernels: rheosim's own, and any non-library
    module that uses Numba (a plugin's helpers), whatever package it lives in."""
    names = []
    for rel, absolute in _IMPORT.findall(text):
        name = rel or absolute
        if name.startswith("."):
            name = importlib.util.resolve_name(name, module.__package__ or "")
        top = name.split(".")[0]
        if top in _EXTERNAL or top in sys.stdlib_module_names:
            continue
        names.append(name)
    return names


def _dependency_text(source: str) -> str:
    """Source of every module the generated text calls into, followed transitively through the
    imports of modules that use Numba (the cache key: Numba itself does not track them)."""
    todo = sorted(set(re.findall(r"^from (\S+) import", source, re.M)))
    seen: dict[str, str] = {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        try:
            mod = sys.modules.get(name) or importlib.import_module(name)
            text = inspect.getsource(mod)
        except (ImportError, OSError, TypeError):
            seen[name] = name
            continue
        if not (name.startswith("rheosim") or "numba" in text):
            continue  # plain Python: cannot change a compiled kernel
        seen[name] = text
        todo.extend(n for n in _kernel_imports(mod, text) if n not in seen)
    return "\n".join(f"# {name}\n{seen[name]}" for name in sorted(seen))


def compose(potentials, noise, boundary, integrator, observers, gap_check: bool = False) -> Composition:
    """Generate (or find in the cache) and import the loop module for these components.

    ``gap_check``: compile the gap-closure check in (see :func:`generate_source`)."""
    source = generate_source(potentials, noise, boundary, integrator, observers, gap_check=gap_check)
    digest = hashlib.sha256()
    digest.update(source.encode())
    digest.update(_dependency_text(source).encode())
    digest.update(numba.__version__.encode())
    key = digest.hexdigest()[:20]
    path = cache_dir() / f"loop_{key}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    name = f"rheosim_loop_{key}"
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    names = {
        "potentials": [p.kind for p in potentials],
        "noise": [noise.kind] if noise is not None else [],
        "boundary": [boundary.kind],
        "integrator": [integrator.kind],
        "observers": [o.kind for o in observers],
    }
    return Composition(source=source, key=key, path=path, module=module, components=names)
