"""``generate_source``: the loop module of one combination of components, assembled from the
feature modules (forces, noise, observers, boundaries, gap check, the fixed-step and the
sub-stepping loops)."""
from __future__ import annotations

from rheosim.core.components import Boundary, Integrator, Noise, Observer, Potential
from rheosim.core.loop_interface import Stop, set_status
from rheosim.core.loop_pieces import list_adoption
from rheosim.geometry.pair_lists import ALL_PAIRS_SOURCE
from rheosim.compose.boundaries import boundary_code
from rheosim.compose.collisions import (COLLISION_ARGS, MAX_STEP_REBUILDS, collision_call, collision_source, crossing_fragment,
                                        resolve_fragment)
from rheosim.compose.fixed_loop import fixed_chunk, move_code, one_stage_step, two_stage_pieces
from rheosim.compose.forces import GAP_ARGS_OF, branch_fast_source, fast_source, forces_source
from rheosim.compose.gap_check import GAP_SCAN_ARGS, gap_history_scan
from rheosim.compose.near import (NEAR_ALLOC, NEAR_CHECK, NEAR_GROW, NEAR_REBUILT, NEAR_REFRESH, check_near, near_forces_source,
                   near_header, near_pass, near_refresh_source, near_walls)
from rheosim.compose.noise import noise_code
from rheosim.compose.observers import declare_observer_args, observer_code, sampling
from rheosim.compose.parallel import MOVE_ALLOC, check_parallel, parallel_forces_source, parallel_move
from rheosim.compose.plan import Plan, label
from rheosim.compose.sort import check_sort, sort_code
from rheosim.compose.substep_loop import SUBSTEP_ARGS, error_fragment, substep_chunk
from rheosim.core.source_text import fill, indent

def check_integrator(integrator: Integrator) -> None:
    """Refuse an integrator whose class variables the composer cannot honour, naming the fault."""
    name = label(integrator)
    if integrator.force_evaluations not in (1, 2):
        raise ValueError(f"{name}: force_evaluations must be 1 or 2, got {integrator.force_evaluations!r}")
    if not (isinstance(integrator.noise_steps, int) and integrator.noise_steps >= 1):
        raise ValueError(f"{name}: noise_steps must be an integer >= 1, got {integrator.noise_steps!r}")
    if (integrator.force_evaluations == 2) != bool(integrator.corrector.strip()):
        raise ValueError(f"{name}: a corrector fragment is needed exactly when force_evaluations == 2")
    for slot, text in (("displacement", integrator.displacement), ("corrector", integrator.corrector)):
        if text.strip() and "{noise}" not in text:
            raise ValueError(f"{name}: {slot} has no {{noise}} field (where the noise goes)")
    if integrator.adaptive:
        if integrator.force_evaluations != 2 or integrator.noise_steps != 1:
            raise ValueError(f"{name}: an adaptive integrator needs force_evaluations == 2 (the embedded "
                             "pair: displacement the lower order, corrector the higher) and noise_steps == 1")
        missing = [a for a in ("tolerance", "dt_min", "dt_initial", "safety", "factor_min", "factor_max",
                               "error_exponent", "error_code") if not hasattr(integrator, a)]
        if missing:
            raise ValueError(f"{name}: an adaptive integrator needs {', '.join(missing)}")
    if getattr(integrator, "crossing_code", "").strip() and not integrator.collisions:
        raise ValueError(f"{name}: a crossing_code is the first sweep's rule of a collision step; it needs "
                         "collisions = True")
    if integrator.collisions:
        if integrator.force_evaluations != 1 or integrator.adaptive:
            raise ValueError(f"{name}: a collision step follows a one-stage fixed step (force_evaluations == 1)")
        missing = [a for a in ("tolerance", "max_sweeps") if not hasattr(integrator, a)]
        if missing:
            raise ValueError(f"{name}: an integrator with collisions needs {', '.join(missing)}")


# the strips of the parallel loop's force pass, from the list and the heights at its build
STRIPS_CALL = "nstrip, sbase, spair, kfirst, rstrip = build_strips(ref_y, n_mobile, start, nbr, Ly, {periodic_y}, r_list)"

# the arguments of forces_fast() at the start of a step (then the gap history, then the potentials')
FAST_ARGS = ["pos", "diam", "start", "nbr", "sel", "scratch", "force", "Lx", "Ly", "off", "reach"]


def _force_call(plan, obs, call_forces, fast=None) -> tuple[str, str, str]:
    """The first force pass of a step: (force_call, fast_ret, gap_ret). With the gap check it also
    returns m_sel (forward: the number of pairs in range listed in sel, scratch) or qc (history:
    the largest closure of the step that ended here, then tested)."""
    gap_mode = plan.gap_mode
    gap_ret = {"forward": "m_sel", "history": "qc"}.get(gap_mode)
    fast_ret = f"rmin, {gap_ret}" if gap_ret else "rmin"
    fast_name = "forces_fast_gap" if gap_mode == "history" else "forces_fast"
    history = ["r2hist", "keep", "gap_diag"] if gap_mode == "history" else []
    call_fast_first = ", ".join(FAST_ARGS + history + plan.pot_args)
    if fast is not None:  # the parallel loop's pass
        fast_name, call_fast_first = fast
    # the near list's pass while it pays, else the Verlet list's (see near.py)
    fast_stmt = (near_pass(plan, fast_ret, call_fast_first) if plan.near
                 else f"{fast_ret} = {fast_name}({call_fast_first})")
    if obs.full_obs:
        no_res = ", ".join(["rmin"] + ["0.0"] * len(obs.all_accs) + ([gap_ret] if gap_ret else []))
        gap_unpack = f"\n    {gap_ret} = res[{1 + len(obs.all_accs)}]" if gap_ret else ""
        force_call = f"""
if {" or ".join(f"samp{k}" for k in obs.full_obs)}:
    res = forces({call_forces})
    rmin = res[0]{gap_unpack}
else:
{indent(fast_stmt, 1)}
    res = ({no_res},)
"""
    else:
        force_call = fast_stmt
    if gap_mode == "history":
        force_call += f"\nif qc > max_closure:\n    {set_status(Stop.GAP)}\n    break"
    return force_call, fast_ret, gap_ret


def builder_name(plan) -> str:
    """The list builder of this loop: the half stencil for sorted disks, on threads in the parallel
    loop (rheosim.geometry.neighbours_par: the same list bit for bit); every pair tested with the boundary's
    minimum image where its images are not the cell lists' (Boundary.cell_images, rheosim.geometry.pair_lists)."""
    if not plan.boundary.cell_images:
        return "build_pairs_all"
    return ("build_pairs_half" if plan.sorted else "build_pairs") + ("_par" if plan.parallel else "")


def builder_call(plan, off: str = "off") -> str:
    """The rebuild's call: the cell lists take the image shift from the boundary (image_shift)."""
    shift = f"{plan.image_shift}(Lx, Ly, {off})" if plan.boundary.cell_images else off
    return f"{builder_name(plan)}(pos, diam, Lx, Ly, {shift}, {plan.boundary.periodic_y}, reach + skin, start, nbr)"


def _rebuild(plan, second_list: bool) -> str:
    """The neighbour-list rebuild at the start of a step (with the gap check's scan before it)."""
    rebuild = f"""
if nl[0] != 0:{{prescan}}{{sort}}
    count = {builder_call(plan)}
    nl[2] += 1
    if count > nbr.size{{headroom}}:
        nl[1] = count
        {set_status(Stop.LIST_FULL)}
        break
    nl[0] = 0
{indent(list_adoption(plan.scratch_cols, "strain", grow="{grow2}{near_grow}", after_owners="{reset}",
                      after_refs="{strips}"), 1)}
"""
    history = plan.gap_mode == "history"
    return fill(rebuild, {
        # a collision step may rebuild the list inside a step, where it cannot grow: keep 1/8 free
        "headroom": " - nbr.size // 8" if plan.collisions else "",
        # the forward gap check's second pass keeps its own list of the pairs in range
        "grow2": ("\n        sel2 = np.empty((cap, 2), dtype=np.int64)\n        scratch2 = np.empty((cap, 4))"
                  if second_list else "")
,
        # the history gap check scans the old list before it is renumbered, and clears the history
        "prescan": f"\n    qc = gap_scan({GAP_SCAN_ARGS})\n    if qc > max_closure:\n        {set_status(Stop.GAP)}\n        break"
                   if history else "",
        "reset": "\n    for k in range(count):\n        r2hist[k] = 0.0" if history else "",
        # the parallel loop's force pass runs by strips of the list's heights (see rheosim.geometry.strips)
        "strips": "\n    " + STRIPS_CALL.replace("{periodic_y}", str(plan.boundary.periodic_y)) if plan.parallel else "",
        # a sorted loop reorders the disks before the list is built (the old list scanned first)
        "sort": indent(sort_code(plan), 1) and "\n" + indent(sort_code(plan), 1),
        # the near list's arrays grow with owner (see near.py)
        "near_grow": "\n" + indent(NEAR_GROW, 2) if plan.near else ""}) + (
        # the near list follows the Verlet list (see near.py)
        indent(NEAR_REBUILT, 1) + "\n" + indent(NEAR_REFRESH, 0) if plan.near else "")


def build(potentials: list[Potential], noise: Noise | None, boundary: Boundary, integrator: Integrator,
          observers: list[Observer], gap_check: bool = False, sort: str = "none",
          parallel: bool = False, near: bool = False) -> tuple[str, Plan]:
    """(source, plan): the loop module's text and the plan with its declared arguments (``near``:
    with the near list, see near.py)."""
    check_components(potentials, boundary, integrator)
    plan = Plan(list(potentials), noise, boundary, integrator, list(observers), gap_check=gap_check, sort=sort,
                parallel=parallel)
    check_sort(plan)
    if parallel:
        check_parallel(plan)
    gap_mode = plan.gap_mode
    declare_loop_args(plan)
    chunk_args = ", ".join(a.name for a in plan.args)

    obs = observer_code(plan)
    forces_src = forces_source(plan, obs, "forces", gap_mode)
    # without noise (and without the gap check's pair lists) the tested one-pass variant is faster
    fast_src = (branch_fast_source(plan, "forces_fast") if noise is None and gap_mode is None
                else fast_source(plan, "forces_fast", False))
    if gap_mode == "history":
        # the first pass of each step checks the closures; a second (Heun's) pass stays plain
        fast_src += "\n" + fast_source(plan, "forces_fast_gap", True) + "\n" + gap_history_scan(plan.mi)
    if near:  # the non-sampling steps' pass from the near list, and its refresh (see near.py)
        plan.near = True
        check_near(plan)
        fast_src += "\n" + near_refresh_source(plan) + "\n" + near_forces_source(plan)
    nz = noise_code(plan)
    sampling(plan, obs)
    collide_code = ""
    if plan.collisions:
        crossing = crossing_fragment(integrator) if plan.crossing else ""
        fast_src += "\n" + collision_source(plan, obs, resolve_fragment(integrator), crossing)
        collide_code = collision_call(plan, obs, builder_call(plan, "off_next"))
        fast_src += f"\n\nMAX_STEP_REBUILDS = {MAX_STEP_REBUILDS}\n"
    bnd = boundary_code(plan)
    def forces_call(pos, force, off, pairs) -> str:  # the arguments of forces() at a stage
        return ", ".join([pos, "diam", "start", "nbr", force, "Lx", "Ly", off, "band_half", "reach"]
                         + (pairs if gap_mode == "forward" else GAP_ARGS_OF.get(gap_mode, []))
                         + plan.pot_args + obs.samp_args)

    call_forces = forces_call("pos", "force", "off", ["sel", "scratch"])
    par = None
    if parallel:
        fast_src += "\n" + parallel_forces_source(plan)
        par = ("forces_par", ", ".join(["pos", "diam", "owner", "nbr", "nstrip", "sbase", "spair", "kfirst", "sel",
                                        "scratch", "rstrip", "force", "Lx", "Ly", "off", "reach"] + plan.pot_args))
    force_call, fast_ret, gap_ret = _force_call(plan, obs, call_forces, par)
    second_list = gap_mode == "forward"  # the second pass keeps the first pass's list of pairs in range
    rebuild = _rebuild(plan, second_list)
    move_tail, move = move_code(obs.part_obs, plan.wrap, near)
    if parallel:
        kicks = [f"kicks{k}" for k in range(integrator.noise_steps)] if nz.batch_block else []
        move_src, move_step = parallel_move(plan, nz.disp, plan.wrap, nz.batch_block, kicks)
        fast_src += "\n" + move_src
        step_src = "\n".join([indent(rebuild, 0), indent(obs.samp_set, 0), indent(force_call, 0),
                               f"if rmin < min_ratio:\n    {set_status(Stop.OVERLAP)}\n    break", indent(bnd.off_next, 0),
                               indent(move_step, 0)])
        stage_alloc = (MOVE_ALLOC + "\n"
                       + STRIPS_CALL.replace("{periodic_y}", str(plan.boundary.periodic_y)))
    elif not plan.two_stage:
        step_src = one_stage_step(rebuild=rebuild, samp_set=obs.samp_set, force_call=force_call,
                                  batch_call=nz.batch_call, off_next=bnd.off_next, disp=nz.disp, move=move,
                                  near=near, keep_start=plan.crossing)
        # a crossing rule reads the step's start positions (collisions.py)
        stage_alloc = "pos0 = np.empty((n, 2))" if plan.crossing else ""
    else:
        stages = two_stage_pieces(
            plan=plan, obs=obs, nz=nz, rebuild=rebuild, samp_set=obs.samp_set, force_call=force_call,
            batch_call=nz.batch_call, off_next=bnd.off_next, move=move, second_list=second_list)
        step_src, stage_alloc = stages.step_src, stages.stage_alloc
        forces_src += stages.extra_src
    if plan.adaptive:
        # the second pass (at r*) with the observers while a time-averaged one samples
        fast2_avg = f"{stages.fast2_ret} = forces_fast({stages.call_fast2})"
        if obs.averaged:
            call_forces2 = forces_call("pos2", "force2", "off_next",
                                       ["sel2", "scratch2"] if second_list else ["sel", "scratch"])
            m2 = f"\n    m2 = res2[{1 + len(obs.all_accs)}]" if gap_mode == "forward" else ""
            fast2_avg = (f"if {' or '.join(f'samp{k}' for k in obs.averaged)}:\n    res2 = forces({call_forces2})\n"
                         f"    rmin2 = res2[0]{m2}\nelse:\n    {fast2_avg}")
        chunk_src = substep_chunk(
            chunk_args=chunk_args, error_code=error_fragment(integrator), rebuild=rebuild, force_call=force_call, samp_set=obs.samp_set,
            n_obs=len(observers), off_next=bnd.off_next, predictor=stages.predictor, corrector=stages.corrector,
            move_tail=move_tail, fast2=fast2_avg, walls_code=bnd.walls_code, box_code=bnd.box_code,
            finish_code=obs.finish_code, wrap=plan.wrap, noisy=noise is not None, draw_into=nz.draw_into,
            gap_check=gap_check, walls=boundary.walls(), second_list=second_list, averaging=obs.averaging)
    else:
        keep_init = "\n    keep = 1.0 - max_closure" if gap_mode == "history" else ""
        # the last step of the chunk is checked within the chunk (its state restored on a stop)
        gap_end = (f"\n    if status == 0 and done > 0:\n        qc = gap_scan({GAP_SCAN_ARGS})\n"
                   f"        if qc > max_closure:\n            {set_status(Stop.GAP)}") if gap_mode == "history" else ""
        chunk_src = fixed_chunk(
            chunk_args=chunk_args, wall_init=bnd.wall_init, scratch_cols=plan.scratch_cols,
            batch_alloc=nz.batch_alloc, keep_init=keep_init, stage_alloc=stage_alloc, step_src=step_src,
            batch_rotate=nz.batch_rotate, walls_code=bnd.walls_code, box_code=bnd.box_code,
            finish_code=obs.finish_code, wall_update=bnd.wall_update, gap_end=gap_end, wall_end=bnd.wall_end,
            parallel=parallel, near_alloc=NEAR_ALLOC if near else "", near_walls=near_walls(plan) if near else "",
            near_check=NEAR_CHECK if near else "", collide_code=collide_code)

    return module_header(plan) + "\n\n" + forces_src + "\n" + fast_src + "\n" + chunk_src, plan


def check_components(potentials: list[Potential], boundary: Boundary, integrator: Integrator) -> None:
    """Refuse, before anything is generated, what no loop can run: an integrator without its
    fragments, a hard core without a collision step, a bonded potential beside a pair potential
    or beside walls."""
    check_integrator(integrator)
    hard = [label(p) for p in potentials if p.needs_collisions]
    if hard and not integrator.collisions:
        raise ValueError(f"{hard[0]} is a hard core, which only an integrator with a collision step keeps "
                         f"(Integrator.collisions); {label(integrator)} has none")
    bonded = [label(p) for p in potentials if p.bonded]
    if bonded and len(bonded) < len(potentials):
        raise ValueError(f"{bonded[0]} is bonded and runs alone: beside a pair potential its partners (disks "
                         "2k and 2k + 1) would also interact as a pair, which no exclusion prevents")
    if bonded and boundary.walls():
        raise ValueError(f"{bonded[0]} is bonded and runs alone, so nothing would keep its disks from the "
                         f"wall disks of {label(boundary)}: use lees_edwards")


def declare_loop_args(plan: Plan) -> None:
    """Declare run_chunk's arguments after the framework's own (Plan): those of the gap check, the
    sub-stepping loop and the collision step where the plan has them, then the integrator's, the
    potentials' parameters and the observers'."""
    if plan.gap_check:
        plan.declare("max_closure", "framework: gap check")
        plan.declare("gap_diag", "framework: gap check")
    if plan.gap_mode == "history":
        plan.declare("r2hist", "framework: gap check")
    if plan.adaptive:
        for a in SUBSTEP_ARGS:
            plan.declare(a, "framework: sub-stepping loop")
    if plan.collisions:
        for a in COLLISION_ARGS:
            plan.declare(a, "framework: collision step")
    for a in plan.integrator.loop_args:
        plan.declare(a, label(plan.integrator))
    for k, p in enumerate(plan.potentials):
        plan.declare(f"P{k}", label(p))
    declare_observer_args(plan)


def module_header(plan: Plan) -> str:
    """The loop module's imports and constants: the list builder the plan's loop uses (half stencil
    when sorted, threaded when parallel, all pairs without cell images), the gap check's floor, the
    near list's constants and every component kernel under its alias."""
    header = ["import math", "", "import numpy as np", "from numba import njit" + (", prange" if plan.parallel else ""),
              "", "from rheosim.geometry.neighbours import build_pairs, pair_owners, sigma_min"]
    if plan.sorted:  # disks stored in the cells' row order: the half-stencil build (the same pairs)
        header[-1] = "from rheosim.geometry.neighbours import build_pairs_half, pair_owners, sigma_min"
    if plan.parallel:  # its builder is the threaded one
        header[-1] = header[-1].replace("build_pairs_half, " if plan.sorted else "build_pairs, ", "")
        header += [f"from rheosim.geometry.neighbours_par import {builder_name(plan)}", "from rheosim.geometry.strips import build_strips"]
    if not plan.boundary.cell_images:  # the all-pairs builder, with the boundary's minimum image
        header += ["", ALL_PAIRS_SOURCE.strip("\n").replace("cache=CACHE", "cache=True")]
    if plan.gap_check:
        # gaps below 1e-9 d_ij are rounding (glued wall disks at contact): not checked
        header += ["", f"GAP_FLOOR2 = {(1.0 + 1e-9) ** 2!r}"]
    if plan.near:
        header += near_header()
    for (module, name), alias in sorted(plan.imports.items(), key=lambda kv: kv[1]):
        header.append(f"from {module} import {name} as {alias}")
    return "\n".join(header)


def generate_source(potentials, noise, boundary, integrator, observers, gap_check: bool = False,
                    sort: str = "none", near: bool = False) -> str:
    """The text of the loop module for this combination of components.

    ``gap_check``: emit the gap-closure check (``run.max_gap_closure``, status 6): each step's
    displacements are compared, pair by pair, with the gaps of the pairs in range at the start
    of the step; with it off (the default) the loop has none of its code. ``sort``: ``"cell"`` or
    ``"hilbert"`` for a spatially sorted loop (``run.sort``, see sort.py); ``"none"`` emits none of it.
    ``near``: the near list (``run.near_list``, see near.py); off, the loop has none of its code.
    """
    return build(potentials, noise, boundary, integrator, observers, gap_check, sort, near=near)[0]
