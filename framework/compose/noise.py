"""The noise draws of the step loop, and the integrator's displacement fragments they fill.

A noise component may also offer ``batch_kernel(key, step, amp, sz, out)``, which fills every row
i of ``out`` with exactly kernel(key, step, i, amp * sz[i]) in one call: the loop then draws a
step's noise for all disks at once (a vectorizable batch) before moving them; otherwise the
per-disk kernel is called inside the loop. An integrator that reads the noise of m consecutive
steps (``noise_steps``) gets m batches ``kicks0..``: the first m - 1 are drawn at the chunk's
start, then one per step (at step + m - 1), and they rotate at the end of each step (the noise of
a step is a pure function of (seed, step, disk), so reusing a batch is exact and the chunking
cannot matter). The adaptive loop assembles each attempt's noise in kicks0 (see
rheosim.compose.path_noise): fresh draws and Brownian-bridge splits, keyed by the persisted draw
counter ``cnt``.
"""
from __future__ import annotations

import textwrap
from dataclasses import dataclass

from rheosim.compose.names import check_fragment, fill_fragment
from rheosim.compose.plan import label
from rheosim.core.source_text import fill, step_plus


@dataclass
class NoiseCode:
    draws: str | None = None  # per-disk: nx0, ny0, ... for disk i
    batch_alloc: str = ""
    batch_call: str = ""
    batch_rotate: str = ""
    batch_block: str = ""  # parallel loop: the batch of disks lo:hi, drawn in the move's blocks
    draw_into: object = None  # adaptive: draw_into(amp, out) -> code filling out with a fresh draw
    disp: str = ""  # the integrator's displacement, noise filled in
    corr: str = ""  # its corrector (two-stage)


def noise_code(plan) -> NoiseCode:
    """The draws for this scene's noise and integrator, and the integrator fragments filled."""
    noise, integrator = plan.noise, plan.integrator
    m_noise = integrator.noise_steps
    out = NoiseCode()
    noise_batch = noise.batch_kernel if noise is not None else None
    noise_at = getattr(noise, "batch_kernel_at", None)
    if plan.sorted and noise_at is None:
        noise_batch = None  # the per-disk kernel, called with the disk's id
    if plan.parallel:
        # the move's blocks draw their disks' batch keyed by id (batch_kernel_at), else per disk
        noise_batch = noise_at
    if plan.adaptive:
        if noise_batch is not None:
            batch = plan.use(noise_batch, "noise_batch_kernel")
            out.draw_into = lambda amp, dest: f"{batch}(noise_key, cnt, {amp}, sz, {dest})"
        elif noise is not None:
            kick = plan.use(noise.kernel, "noise_kernel")
            out.draw_into = lambda amp, dest: (f"for i in range(n_mobile):\n"
                                               f"    {dest}[i, 0], {dest}[i, 1] = {kick}(noise_key, cnt, i, {amp} * sz[i])")
        out.draws = None if noise is None else "nx0 = kicks0[i, 0]\nny0 = kicks0[i, 1]"
    elif noise_batch is not None:
        # a sorted loop keys each row by the disk's permanent id (batch_kernel_at), drawn before
        # a rebuild's sort and permuted by it
        batch = plan.use(noise_at if plan.sorted or plan.parallel else noise_batch, "noise_batch_kernel")
        ids = "ids, " if plan.sorted or plan.parallel else ""
        kicks = [f"kicks{k}" for k in range(m_noise)]
        plan.disk_arrays += [(a, "pairs") for a in kicks] if plan.sorted else []
        out.batch_alloc = "\n".join(f"{a} = np.empty((n_mobile, 2))" for a in kicks)
        out.batch_alloc += "".join(f"\n{batch}(noise_key, {step_plus(k, 'step0')}, noise_amp, sz, {ids}kicks{k})"
                                   for k in range(m_noise - 1))
        last = m_noise - 1
        out.batch_call = f"{batch}(noise_key, {step_plus(last)}, noise_amp, sz, {ids}kicks{last})"
        if plan.parallel:
            out.batch_block = (f"{batch}(noise_key, {step_plus(last)}, noise_amp, sz[lo:hi], ids[lo:hi], "
                               f"kicks{last}[lo:hi])")
        if m_noise > 1:
            out.batch_rotate = f"{', '.join(kicks)} = {', '.join(kicks[1:] + kicks[:1])}"
        out.draws = "\n".join(f"nx{k} = kicks{k}[i, 0]\nny{k} = kicks{k}[i, 1]" for k in range(m_noise))
    elif noise is not None:
        kick = plan.use(noise.kernel, "noise_kernel")
        out.draws = "\n".join(f"nx{k}, ny{k} = {kick}(noise_key, {step_plus(k)}, {plan.disk_index()}, noise_amp * sz[i])"
                              for k in range(m_noise))
    update = textwrap.dedent(integrator.noise_update).strip("\n")
    check_fragment(update, integrator, "noise_update")
    code = "" if out.draws is None else out.draws + "\n" + update
    head = f"# {label(integrator)}: "
    out.disp = _fragment(integrator, "displacement", code, head)
    out.corr = _fragment(integrator, "corrector", code, head) if plan.two_stage else ""
    return out


def _fragment(integrator, slot: str, noise: str, head: str) -> str:
    text = textwrap.dedent(getattr(integrator, slot))
    check_fragment(fill_fragment(text, {"noise": "pass"}, integrator, slot), integrator, slot)
    return head + slot + "\n" + fill(text, {"noise": noise})
