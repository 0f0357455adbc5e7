"""The fixed-step loop: the end of a step (``move``), the one-stage and the two-stage
(predictor-corrector) step, and the ``run_chunk`` skeleton that runs them."""
from __future__ import annotations

from dataclasses import dataclass

from rheosim.core.loop_interface import Stop, box_stores, set_status
from rheosim.core.loop_pieces import MOVE_IN_BOUNDS, advected_x, record_displacement, skin_covers, skin_spent
from rheosim.compose.forces import forces_source
from rheosim.compose.near import NEAR_MOVE
from rheosim.core.source_text import CHUNK_HEAD, DISK_STATE, chunk_scratch, indent


def move_code(part_obs: str, wrap: str, near: bool = False) -> tuple[str, str]:
    """(move_tail, move): the end of a fixed step for one mobile disk once (ddx, ddy) is set
    (``near``: with the near list's displacement record, see near.py)."""
    near_move = "\n" + NEAR_MOVE.strip("\n") if near else ""
    # the end of a fixed step, for each mobile disk once (ddx, ddy) is set: the blow-up bound, the
    # particle observers, the list's displacement record, and the move (wrapped at t + dt)
    move_tail = f"""
{part_obs}
{record_displacement()}
d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
if d2 > maxd2:
    maxd2 = d2{near_move}
x, y = {wrap}(x + ddx, y + ddy, Lx, Ly, off_next)
pos[i, 0] = x
pos[i, 1] = y
""".strip("\n")
    move = (f"if not ({MOVE_IN_BOUNDS}):\n"
            f"    {set_status(Stop.BLOW_UP)}\n    break\n" + move_tail)
    return move_tail, move


def one_stage_step(*, rebuild, samp_set, force_call, batch_call, off_next, disp, move, near=False,
                   keep_start=False) -> str:
    """One force evaluation per step (``keep_start``: the positions at its start copied to pos0,
    for a collision step's crossing rule)."""
    # One force evaluation: forces at r_n, then each disk moves by the displacement. The
    # new positions belong to t + dt, so a disk crossing y = +-Ly/2 is wrapped with the
    # offset of t + dt (off_next), the one the next step's minimum image reads them with
    # (wrapping with the start-of-step offset would put it gdot dt Ly off in x).
    step_src = f"""
{indent(rebuild, 0)}
{indent(samp_set, 0)}
{indent(force_call, 0)}
if rmin < min_ratio:
    {set_status(Stop.OVERLAP)}
    break
{indent(batch_call, 0)}
{indent(off_next, 0)}{chr(10) + "pos0[:, :] = pos" if keep_start else ""}
maxd2 = 0.0{chr(10) + "maxe2 = 0.0" if near else ""}
for i in range(n_mobile):
{indent(DISK_STATE, 1)}
{indent(disp, 1)}
{indent(move, 1)}
if status != 0:
    break
"""
    return step_src


@dataclass(frozen=True)
class TwoStagePieces:
    """The loop text of a two-stage (predictor-corrector) step. ``predictor``/``corrector``: the
    per-disk code of each stage (the adaptive loop reuses them); ``call_fast2``/``fast2_ret``: the
    second force pass's arguments and results; ``step_src``: the whole fixed step; ``stage_alloc``:
    its arrays; ``extra_src``: a force pass it needs beside the usual ones ('' if none)."""

    predictor: str
    corrector: str
    call_fast2: str
    fast2_ret: str
    step_src: str
    stage_alloc: str
    extra_src: str


# the two-stage step's arrays: r* (pos2), the forces there, and each disk's predictor displacement
STAGE_ALLOC = "pos2 = np.empty((n, 2))\nforce2 = np.empty((n, 2))\npdisp = np.empty((n_mobile, 2))"


def predictor_code(plan, disp: str) -> str:
    """The predictor (Euler) of both two-stage loops: r* = r + displacement into pos2 (wrapped at
    t + dt), the displacement into pdisp, and maxp2, r*'s largest squared distance from the list's
    reference (a NaN sticks: it fails the skin criterion); wall disks move with their wall."""
    wrap = plan.wrap
    if plan.boundary.walls():
        pred_fixed = f"""
for i in range(n_mobile, n):
    ddx = wall_sign[i] * V * dt
    ex = {advected_x()}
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
    return f"""
# predictor (Euler): r* = r + displacement, and its distance from the list's reference
maxp2 = 0.0
for i in range(n_mobile):
{indent(DISK_STATE, 1)}
{indent(disp, 1)}
    pdisp[i, 0] = ddx
    pdisp[i, 1] = ddy
    ex = {advected_x()}
    ey = delta[i, 1] + ddy
    d2 = ex * ex + ey * ey
    if d2 > maxp2 or d2 != d2:  # a NaN sticks: it fails the criterion below
        maxp2 = d2
    x, y = {wrap}(x + ddx, y + ddy, Lx, Ly, off_next)
    pos2[i, 0] = x
    pos2[i, 1] = y
{pred_fixed.strip(chr(10))}
""".strip("\n")


def corrector_code(corr: str) -> str:
    """The corrector of both two-stage loops, per mobile disk: the start-of-step state, the
    predictor's displacement and the forces at r*, then the integrator's corrector fragment."""
    return f"""
{indent(DISK_STATE, 0)}
px = pdisp[i, 0]
py = pdisp[i, 1]
fx2 = force2[i, 0]
fy2 = force2[i, 1]
{corr.strip(chr(10))}
""".strip("\n")


def second_pass(plan, obs, second_list: bool) -> tuple[str, str, str, str]:
    """The force pass at r*: (call_fast2, fast2_ret, the fixed step's statement, extra force-pass
    source). The forward gap check keeps its own list of pairs in range (``second_list``); with a
    time-averaged observer sampling, the fixed step runs the observers' pass at r* instead."""
    pairs2 = "sel2, scratch2" if second_list else "sel, scratch"
    call_fast2 = ", ".join(["pos2", "diam", "start", "nbr", pairs2, "force2", "Lx",
                            "Ly", "off_next", "reach"] + plan.pot_args)
    fast2_ret = "rmin2, m2" if plan.gap_mode == "forward" else "rmin2"
    fast2_fixed = f"{fast2_ret} = forces_fast({call_fast2})"
    extra_src = ""
    if obs.averaged and not plan.adaptive:
        # with the observers at r* while a time-averaged one samples (no gap bookkeeping there:
        # the history check belongs to the first pass)
        name2 = "forces_plain" if plan.gap_mode else "forces"
        call2 = ", ".join(["pos2", "diam", "start", "nbr", "force2", "Lx", "Ly", "off_next", "band_half",
                           "reach"] + plan.pot_args + obs.samp_args)
        fast2_fixed = (f"if {' or '.join(f'samp{k}' for k in obs.averaged)}:\n    res2 = {name2}({call2})\n"
                       f"    rmin2 = res2[0]\nelse:\n    {fast2_fixed}")
        if plan.gap_mode:
            extra_src = "\n" + forces_source(plan, obs, "forces_plain", None)
    return call_fast2, fast2_ret, fast2_fixed, extra_src


def two_stage_pieces(*, plan, obs, nz, rebuild, samp_set, force_call, batch_call, off_next, move,
                     second_list) -> TwoStagePieces:
    """Two force evaluations per step (predictor-corrector).

    The predicted positions r* (time t + dt) go to pos2, wrapped with the offset of t + dt
    (off_next), the one their minimum image needs; the second pass reuses the neighbour list, so
    the rebuild criterion is checked for r* too: if r* could hold a pair the list misses, the list
    is rebuilt at r_n and the step starts again (forces at r_n recomputed: the decision depends only
    on the state, so runs stay reproducible and independent of the chunking). A list just built
    that still cannot cover r* means one step moves a disk by about half the skin: status 5 (raise
    the skin or lower dt). Observers see the first pass, and the time-averaged ones the second too
    (the Heun average). The step's final positions are wrapped with off_next as well (the offset at
    which the next step's minimum image reads them; see the note at the one-stage wrap)."""
    predictor, corrector = predictor_code(plan, nz.disp), corrector_code(nz.corr)
    call_fast2, fast2_ret, fast2_fixed, extra_src = second_pass(plan, obs, second_list)
    step_src = f"""
{indent(batch_call, 0)}
{indent(samp_set, 0)}
{indent(off_next, 0)}
built = False
while True:
{indent(rebuild, 1)}
        built = True
{indent(force_call, 1)}
    if rmin < min_ratio:
        {set_status(Stop.OVERLAP)}
        break
{indent(predictor, 1)}
    if {skin_covers("maxp2", "strain + gdot * dt")}:
        break
    if built:
        {set_status(Stop.PREDICTOR_SKIN)}
        break
    nl[0] = 1
if status != 0:
    break
# corrector: forces at r*, then the step
{fast2_fixed}
if rmin2 < min_ratio:
    {set_status(Stop.OVERLAP)}
    break
maxd2 = 0.0
for i in range(n_mobile):
{indent(corrector, 1)}
{indent(move, 1)}
if status != 0:
    break
"""
    return TwoStagePieces(predictor, corrector, call_fast2, fast2_ret, step_src, STAGE_ALLOC, extra_src)


def _after(code: str, level: int) -> str:
    """``code`` on the lines after, indented (nothing when it is empty)."""
    return code and "\n" + indent(code, level)


def fixed_chunk(*, chunk_args, wall_init, scratch_cols, batch_alloc, keep_init, stage_alloc, step_src,
                batch_rotate, walls_code, box_code, finish_code, wall_update, gap_end, wall_end,
                parallel: bool = False, near_alloc: str = "", near_walls: str = "", near_check: str = "",
                collide_code: str = "") -> str:
    """run_chunk of the fixed-step integrators (``parallel``: compiled with Numba's prange; the
    ``near_*`` pieces: the near list's, see near.py; ``collide_code``: a hard-core integrator's
    collision step after the move, see collisions.py)."""
    flags = "cache=True, parallel=True" if parallel else "cache=True"
    chunk_src = f"""
@njit({flags})
def run_chunk({chunk_args}):
{CHUNK_HEAD}{wall_init}
{chunk_scratch(scratch_cols)}{_after(near_alloc, 1)}
{indent(batch_alloc, 1)}{keep_init}
{indent(stage_alloc, 1)}
    for s in range(nsteps):
        step = step0 + s
{indent(step_src, 2)}
{indent(batch_rotate, 2)}
{indent(walls_code, 2)}{_after(collide_code, 2)}{_after(near_walls, 2)}
        strain += gdot * dt
{indent(box_code, 2)}
{indent(finish_code, 2)}
{indent(wall_update, 2)}
        done += 1
        if {skin_spent()}:
            nl[0] = 1{_after(near_check, 2)}{gap_end}
{indent(box_stores("off", "strain", "strain_build"), 1)}{wall_end}
    return status, done
"""
    return chunk_src
