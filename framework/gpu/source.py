"""The CUDA chunk kernel of a scene, generated from its components' slots.

One thread block runs one system for a whole chunk of steps (each system its own count, first
step and recording flag); its threads share the disks
(disk i on thread i mod blockDim). Each step: (list rebuild) -> forces -> (samples) -> move, with
a block barrier between phases. Per disk the kernel runs the same fragments as the CPU loop: the
boundary's minimum image and wrap, the potentials' pair kernels, the noise kernel, the
integrator's ``displacement`` and ``noise_update``, and the observers' ``pair_code`` and
``finish_code`` (their kernels compiled for the device by :func:`~rheosim.gpu.device.device_function`).

Determinism: the neighbour list is full (both i-j and j-i), so each disk's force is summed by one
thread in list order (j ascending) with no atomics; every scalar of the step (offset, strain, the
rebuild decision, the status) is computed identically by every thread from per-thread partial
maxima; on a sampling step one thread runs the observers' fragments over all pairs in order. The
results therefore do not depend on the block size, and differ from the CPU loop (a half list,
summed pair by pair) by rounding only.
"""
from __future__ import annotations

import textwrap

from rheosim.core.loop_pieces import MOVE_IN_BOUNDS, pair_force, pair_geometry, record_displacement, skin_covers
from rheosim.core.source_text import fill, indent
from rheosim.core.loop_interface import Stop, box_loads, box_stores, set_status

# the scene's scalars from box (as CHUNK_HEAD of the CPU loop), per system s
_HEAD = """\
s = cuda.blockIdx.x
t = cuda.threadIdx.x
bs = cuda.blockDim.x
n = pos.shape[1]
n_mobile = n
""" + box_loads("Lx", "Ly", "off", "strain", "band_half", row="s") + """
inv_area = 1.0 / (Lx * 2.0 * band_half)
""" + box_loads("V", "strain_build", row="s") + """
gdot = gdot_a[s]
dt = dt_a[s]
skin = skin_a[s]
r_list = r_list_a[s]
reach = reach_a[s]
noise_key = key_a[s]
noise_amp = amp_a[s]
maxnb = nbr.shape[2]
rebuild = ctl[s, 0]
nsteps = nsteps_a[s]
step0 = step0_a[s]
record = record_a[s] != 0
status = 0
done = 0"""


def displacement_code(plan, sz: str, disk: str = "i") -> str:
    """The integrator's ``displacement`` of disk ``i`` (ddx, ddy) with its noise draws (the noise
    kernel keyed by (noise_key, step + k, {disk}), the disk's permanent id, amplitude
    ``noise_amp * {sz}``) and ``noise_update``."""
    integ = plan.integrator
    draws = "\n".join(f"nx{k}, ny{k} = noise_kernel(noise_key, step + {k}, {disk}, noise_amp * {sz})"
                      for k in range(integ.noise_steps)) if plan.noise is not None else ""
    update = textwrap.dedent(integ.noise_update).strip("\n") if plan.noise is not None else ""
    return fill(textwrap.dedent(integ.displacement), {"noise": (draws + "\n" + update).strip("\n")})


def force_expression(n_pot: int, index: str = "") -> str:
    """The pair force of r, dij: the sum of the potentials' device kernels ``pot{k}`` with their
    parameters ``P{k}{index}``."""
    return " + ".join(f"pot{k}(r, dij, P{k}{index})" for k in range(n_pot)) or "0.0"


def kernel_source(plan, obs_fragments: list[tuple[list[str], str, str]], n_pot: int) -> str:
    """Source of ``chunk_kernel``: ``obs_fragments`` holds, per observer, its accumulator names,
    its pair fragment and its finish fragment (fields filled)."""
    disp = displacement_code(plan, "sz[s, i]")
    force_expr = force_expression(n_pot, "[s]")
    accs = [a for names, _, _ in obs_fragments for a in names]
    acc_zero = "\n".join(f"{a} = 0.0" for a in accs)
    pair_obs = "\n".join(f"if samp{k}:\n{indent(code, 1)}" for k, (_, code, _) in enumerate(obs_fragments)
                         if code.strip())
    samp_set = "\n".join(f"samp{k} = record and (step % every[{k}] == 0)" for k in range(len(obs_fragments)))
    row_init = "\n".join(f"row{k} = rows[s, {k}]\nb{k} = buf{k}[s]" for k in range(len(obs_fragments)))
    row_end = "\n".join(f"rows[s, {k}] = row{k}" for k in range(len(obs_fragments)))
    # a sample: one thread runs the observers' pair fragments over every pair (i < j, i ascending,
    # each list in order) and their finish fragments, so any accumulator (a sum, a maximum) means
    # what it means in the CPU loop
    any_samp = " or ".join(f"samp{k}" for k in range(len(obs_fragments))) or "False"
    finish = "\n".join(f"if samp{k}:\n{indent(code, 1)}" for k, (_, _, code) in enumerate(obs_fragments))
    rows_up = "\n".join(f"if samp{k}:\n    row{k} += 1" for k in range(len(obs_fragments)))
    sample = f"""
if {any_samp}:
    if t == 0:
{indent(acc_zero, 2)}
        for i in range(n):
            xi = pos[s, i, 0]
            yi = pos[s, i, 1]
            di = diam[s, i]
            for c in range(nnb[s, i]):
                j = nbr[s, i, c]
                if j > i:
                    dx, dy = bnd_minimum_image(xi - pos[s, j, 0], yi - pos[s, j, 1], Lx, Ly, off)
                    dij = 0.5 * (di + diam[s, j])
                    r = math.sqrt(dx * dx + dy * dy)
{indent(pair_force(force_expr), 5)}
                    w = 1.0
{indent(pair_obs, 5)}
{indent(finish, 2)}
{indent(rows_up, 1)}
    cuda.syncthreads()
""" if obs_fragments else ""
    args = ["nsteps_a", "step0_a", "record_a", "pos", "diam", "iz_all", "sz", "box", "force", "nbr", "nnb", "delta",
            "ref_y", "ctl", "tred", "every", "rows", "gdot_a", "dt_a", "skin_a", "r_list_a", "reach_a",
            "max_step", "min_ratio", "key_a", "amp_a"]
    args += [f"P{k}" for k in range(n_pot)] + [f"buf{k}" for k in range(len(obs_fragments))]
    args += [f"Q{k}" for k in range(len(obs_fragments))]
    body = f"""
{_HEAD}
{row_init}
for s_ in range(nsteps):
    step = step0 + s_
    if rebuild != 0:
        # the full list of each disk: every j within r_list, in ascending j
        lmax = 0
        for i in range(t, n, bs):
            xi = pos[s, i, 0]
            yi = pos[s, i, 1]
            c = 0
            for j in range(n):
                if j != i:
                    dx, dy = bnd_minimum_image(xi - pos[s, j, 0], yi - pos[s, j, 1], Lx, Ly, off)
                    if dx * dx + dy * dy < r_list * r_list:
                        if c < maxnb:
                            nbr[s, i, c] = j
                        c += 1
            nnb[s, i] = c
            if c > lmax:
                lmax = c
            delta[s, i, 0] = 0.0
            delta[s, i, 1] = 0.0
            ref_y[s, i] = yi
        tred[s, t, 3] = lmax
        cuda.syncthreads()
        need = 0.0
        for q in range(bs):
            if tred[s, q, 3] > need:
                need = tred[s, q, 3]
        if need > maxnb:
            {set_status(Stop.LIST_FULL)}
            if t == 0:
                ctl[s, 3] = need
            break
        rebuild = 0
        strain_build = strain
{indent(samp_set, 1)}
    # forces on each disk from its full list (and the observers' pair fragments, each pair once)
    lrmin = math.inf
    for i in range(t, n, bs):
        xi = pos[s, i, 0]
        yi = pos[s, i, 1]
        di = diam[s, i]
        fxi = 0.0
        fyi = 0.0
        for c in range(nnb[s, i]):
            j = nbr[s, i, c]
{indent(pair_geometry("bnd_minimum_image", "pos[s, j, 0]", "pos[s, j, 1]", "diam[s, j]", "lrmin"), 3)}
{indent(pair_force(force_expr), 3)}
            fxi += fx
            fyi += fy
        force[s, i, 0] = fxi
        force[s, i, 1] = fyi
    tred[s, t, 0] = lrmin
    cuda.syncthreads()
    rmin = math.inf
    for q in range(bs):
        if tred[s, q, 0] < rmin:
            rmin = tred[s, q, 0]
    if rmin < min_ratio:
        {set_status(Stop.OVERLAP)}
        break
{indent(sample, 1)}
{indent(plan_fragment(plan, 'image_next'), 1)}
    # the move of each disk: the integrator's displacement, the blow-up bound, the list record
    lmax2 = 0.0
    bad = 0.0
    for i in range(t, n, bs):
        x = pos[s, i, 0]
        y = pos[s, i, 1]
        fx = force[s, i, 0]
        fy = force[s, i, 1]
        iz = iz_all[s, i]
{indent(disp, 2)}
        if not ({MOVE_IN_BOUNDS}):
            bad = 1.0
{indent(record_displacement("s, i"), 2)}
        d2 = delta[s, i, 0] * delta[s, i, 0] + delta[s, i, 1] * delta[s, i, 1]
        if d2 > lmax2 or d2 != d2:
            lmax2 = d2
        x, y = bnd_wrap(x + ddx, y + ddy, Lx, Ly, off_next)
        pos[s, i, 0] = x
        pos[s, i, 1] = y
    tred[s, t, 1] = lmax2
    tred[s, t, 2] = bad
    cuda.syncthreads()
    maxd2 = 0.0
    anybad = 0.0
    for q in range(bs):
        if tred[s, q, 1] > maxd2 or tred[s, q, 1] != tred[s, q, 1]:
            maxd2 = tred[s, q, 1]
        if tred[s, q, 2] > anybad:
            anybad = tred[s, q, 2]
    if anybad > 0.0:
        {set_status(Stop.BLOW_UP)}
        break
    strain += gdot * dt
{indent(plan_fragment(plan, 'box_advance'), 1)}
    done += 1
    if not ({skin_covers()}):
        rebuild = 1
    cuda.syncthreads()
if t == 0:
{indent(box_stores("off", "strain", "strain_build", row="s"), 1)}
    ctl[s, 0] = rebuild
    ctl[s, 1] = status
    ctl[s, 2] = done
{indent(row_end, 1)}
"""
    return f"def chunk_kernel({', '.join(args)}):\n{indent(body, 1)}\n"


def plan_fragment(plan, slot: str) -> str:
    """A boundary fragment as the CPU loop runs it (``image_next``, ``box_advance``)."""
    text = textwrap.dedent(getattr(plan.boundary, slot)).strip("\n")
    return fill(text, {"wrap": "bnd_wrap"})
