"""The sub-stepping loop of an adaptive integrator (``Integrator.adaptive``): attempts of
controlled size inside macro steps, accepted or rejected, with the noise of each attempt from one
Brownian path (:mod:`.path_noise`). The framework owns the loop (the macro-step clock, the list,
the forces, the noise stack, the observers' sampling and averaging, the walls, the gap check, the
bookkeeping); the integrator brings only its algorithm, through the declared interface:

* ``displacement`` (the lower-order predictor r*) and ``corrector`` (the higher-order step), the
  fragments of every two-stage integrator;
* ``error_code``: the local error estimate of one disk, ``e2`` [d^2], from the corrector's
  move ``ddx, ddy`` and the predictor's ``px, py`` (Heun-Euler: their squared difference);
* the controller's constants ``safety``, ``factor_min``, ``factor_max``, ``error_exponent`` and
  the fields ``tolerance``, ``dt_min``, ``dt_initial``
  (h_new = h clip(safety E^-error_exponent, factor_min, factor_max), E^2 = max_i e2 / tolerance^2).

The persisted state between chunks is :class:`rheosim.compose.substep_state.SubstepState`."""
from __future__ import annotations

from rheosim.core.loop_interface import DIFFERENCE_ERROR, Stop, box_stores, set_status
from rheosim.core.loop_pieces import MOVE_IN_BOUNDS, skin_covers, skin_spent
from rheosim.compose.gap_check import gap_check_code
from rheosim.compose.names import must_set_fragment
from rheosim.compose.path_noise import adaptive_noise
from rheosim.core.source_text import CHUNK_HEAD, DISK_STATE, chunk_scratch, indent

# the loop arguments of the sub-stepping loop, bound by SubstepState.values()
SUBSTEP_ARGS = ("ad_par", "ad_f", "ad_i", "st_t", "st_w")

def error_fragment(integrator) -> str:
    """The integrator's ``error_code``, checked: it reads only its slot's names and sets ``e2``."""
    return must_set_fragment(integrator, "error_code", {"e2": "the squared local error estimate of disk i [d^2]"},
                             "rheosim.compose.substep_loop")


def substep_chunk(*, chunk_args, error_code, rebuild, force_call, samp_set, n_obs, off_next, predictor, corrector,
                  move_tail, fast2, walls_code, box_code, finish_code, wrap, noisy, draw_into, gap_check,
                    walls, second_list, averaging) -> str:
    """run_chunk of an adaptive integrator (``Integrator.adaptive``): sub-steps within macro steps;
    ``error_code`` the integrator's per-disk error estimate e2.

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
    first_off = f"if not first:\n{indent(samp_off, 1)}" if samp_off else ""
    avg_zero = f"if first:\n{indent(averaging['zero'], 1)}" if averaging["zero"] else ""
    if noisy:
        take, restore = adaptive_noise(draw_into)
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
            gap_alloc += "\nsel2 = np.empty((cap, 2), dtype=np.int64)\nscratch2 = np.empty((cap, 4))"
        stepd_rec = "stepd[i, 0] = ddx - gdot * y * dt\nstepd[i, 1] = ddy"
        wall_stepd = ("for i in range(n_mobile, n):\n    stepd[i, 0] = wall_sign[i] * V * dt - gdot * pos[i, 1] * dt\n"
                      "    stepd[i, 1] = 0.0\n") if walls else ""
        gap_err = wall_stepd + gap_check_code("""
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
{indent(rebuild, 1)}
        built = True
        fresh = True
    if fresh:
{indent(force_call, 2)}
        if rmin < min_ratio:
            {set_status(Stop.OVERLAP)}
            break
        fresh = False
{indent(take, 1)}
{indent(off_next, 1)}
{indent(predictor, 1)}
    covered = {skin_covers("maxp2", "strain + gdot * dt")}
    if not covered and not built:
        # the list cannot serve r*: rebuild it at r_n and attempt again, same h, same noise
{indent(restore, 2)}
        nl[0] = 1
        ad_i[5] += 1
        continue
    err2 = math.inf
    if covered:
        # corrector (Heun) at r*, and the error estimate |r_heun - r_euler|
{indent(fast2, 2)}
        err2 = 0.0
        for i in range(n_mobile):
{indent(corrector, 3)}
            cdisp[i, 0] = ddx
            cdisp[i, 1] = ddy
{indent(error_code, 3)}
            if not (e2 <= err2):  # NaN sticks
                err2 = e2
            if not ({MOVE_IN_BOUNDS}):
                err2 = math.inf
{indent(stepd_rec, 3)}
        err2 *= inv_tol2
        if not (rmin2 >= min_ratio):
            err2 = math.inf
{indent(gap_err, 2)}
    if not (err2 <= 1.0):
        # rejected: the noise goes back to the stack, h shrinks (forces at r_n are kept)
{indent(restore, 2)}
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
                {set_status(Stop.ADAPTIVE_MIN_DT)}
                break
        ad_f[0] = hn
        continue
    # accepted: the disks move to r_heun
    maxd2 = 0.0
    for i in range(n_mobile):
{indent(DISK_STATE, 2)}
        ddx = cdisp[i, 0]
        ddy = cdisp[i, 1]
{indent(move_tail, 2)}
{indent(walls_code, 1)}
{indent(averaging["add"], 1)}
    strain += gdot * dt
{indent(box_code, 1)}
    if first:
{indent(finish_code, 2)}
{indent(samp_off, 2)}
        first = False
    if {skin_spent()}:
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
{indent(averaging["finish"], 2)}
{indent(stack_clear, 2)}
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
{CHUNK_HEAD}
{chunk_scratch(4)}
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
{indent(noise_alloc, 1)}
{indent(gap_alloc, 1)}
    for s in range(nsteps):
{indent(body, 2)}
{indent(noise_end, 1)}
{indent(box_stores("off", "strain", "strain_build"), 1)}
    return status, done, st_t, st_w
"""


