"""The kernels of one large system on the GPU (:mod:`.large`), generated from the scene's slots
with the fragments of :mod:`.source`: each launch runs over all disks, one thread per disk, many
blocks.

A step is two launches: ``step_kernel`` (each disk's force summed over its full row in row order,
then its move: the integrator's ``displacement`` with the noise keyed by (seed, step, disk id),
the blow-up bound, the list record and the boundary's wrap; positions read from one buffer and
written to the other) and ``decide_kernel`` (one block: the step's smallest r/d_ij, largest list
displacement and blow-up flag, reduced over the disks, then the status, the box's advance and the
skin criterion, as the CPU loop's end of step). On a sampling step, before them, the observers'
pair fragments run per disk over its row (j > i) in ``sample_pairs``, their accumulators are
combined in disk order in fixed chunks of ``SAMPLE_CHUNK`` (``sample_reduce``, independent of the
block size) and their finish fragments run on one thread (``sample_finish``).

Every kernel of step k does nothing unless the device's control record says that k steps are
done, with no stop and no list rebuild pending: the host queues a window of steps and reads the
record once per window.
"""
from __future__ import annotations

import ast
import textwrap

from rheosim.core.loop_pieces import MOVE_IN_BOUNDS, pair_force, pair_geometry, record_displacement, skin_covers
from rheosim.core.source_text import indent
from rheosim.core.loop_interface import Stop, box_loads, box_ref, box_stores
from rheosim.gpu.source import displacement_code, force_expression, plan_fragment

SAMPLE_CHUNK = 256  # accumulators combined per thread of sample_reduce, in disk order
MAX_THREADS = 1024  # threads per block at most (the step's shared partials)

_RUN = "if ctl[0] != 0.0 or ctl[1] != 0.0 or ctl[2] != k:\n    return"


def combine_rules(names: list[str], pair_code: str) -> list[str] | None:
    """How each accumulator of a pair fragment combines partial results: 'sum' (it is only ever
    increased, ``acc += ...``) or 'max' (only ``if v > acc: acc = v``); None if another use."""
    tree = ast.parse(textwrap.dedent(pair_code))
    rules = {a: set() for a in names}
    allowed = set()  # ids of the Name nodes of the recognized forms
    for node in ast.walk(tree):
        if isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name) and node.target.id in rules:
            if not isinstance(node.op, ast.Add):
                return None
            rules[node.target.id].add("sum")
            allowed.add(id(node.target))
        if (isinstance(node, ast.If) and isinstance(node.test, ast.Compare) and len(node.test.ops) == 1
                and isinstance(node.test.ops[0], ast.Gt) and isinstance(node.test.comparators[0], ast.Name)
                and node.test.comparators[0].id in rules and len(node.body) == 1 and not node.orelse):
            acc, st = node.test.comparators[0].id, node.body[0]
            if (isinstance(st, ast.Assign) and len(st.targets) == 1 and isinstance(st.targets[0], ast.Name)
                    and st.targets[0].id == acc and ast.dump(st.value) == ast.dump(node.test.left)):
                rules[acc].add("max")
                allowed |= {id(node.test.comparators[0]), id(st.targets[0])}
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id in rules and id(node) not in allowed:
            return None
    if any(len(r) > 1 for r in rules.values()):
        return None
    return [(rules[a] or {"sum"}).pop() for a in names]


def _combine(acc: str, value: str, rule: str) -> str:
    return f"{acc} = {acc} + {value}" if rule == "sum" else f"if {value} > {acc}:\n    {acc} = {value}"


def large_source(plan, obs_fragments, rules: list[list[str]], n_pot: int) -> str:
    """Source of step_kernel, decide_kernel and (with observers) sample_pairs, sample_reduce and
    sample_finish. ``obs_fragments``: per observer (accumulators, pair fragment, finish fragment),
    fields filled (:func:`~rheosim.gpu.kernel_parts.observer_fragments`); ``rules``: per observer, each
    accumulator's combine rule (:func:`combine_rules`)."""
    pots = "".join(f", P{k}" for k in range(n_pot))
    force_expr = force_expression(n_pot)
    image_next = plan_fragment(plan, "image_next") or "off_next = off"
    box_advance = plan_fragment(plan, "box_advance")
    disp = displacement_code(plan, "sz[i]", "ids[i]")  # the noise keyed by the permanent id
    src = f'''
MAX_THREADS = {MAX_THREADS}


def step_kernel(k, step0, pin, pout, diam, iz_all, sz, ids, box, ctl, nbr, nnb, delta, ref_y, red, gdot, dt,
                max_step, noise_key, noise_amp{pots}):
{indent(_RUN, 1)}
{indent(box_loads("Lx", "Ly", "off"), 1)}
    step = step0 + k
{indent(image_next, 1)}
    t = cuda.threadIdx.x
    tl = math.inf  # this thread's smallest r/d_ij, largest |delta|^2 (NaN sticks), blow-up flag
    td = 0.0
    tb = 0.0
    for i in range(cuda.grid(1), pin.shape[0], cuda.gridsize(1)):
        xi = pin[i, 0]
        yi = pin[i, 1]
        di = diam[i]
        fxi = 0.0
        fyi = 0.0
        lrmin = math.inf
        for c in range(nnb[i]):
            j = nbr[c, i]
{indent(pair_geometry("bnd_minimum_image", "pin[j, 0]", "pin[j, 1]", "diam[j]", "lrmin"), 3)}
{indent(pair_force(force_expr), 3)}
            fxi += fx
            fyi += fy
        x = xi
        y = yi
        fx = fxi
        fy = fyi
        iz = iz_all[i]
{indent(disp, 2)}
        bad = 0.0
        if not ({MOVE_IN_BOUNDS}):
            bad = 1.0
{indent(record_displacement(), 2)}
        x, y = bnd_wrap(x + ddx, y + ddy, Lx, Ly, off_next)
        pout[i, 0] = x
        pout[i, 1] = y
        d2 = delta[i, 0] * delta[i, 0] + delta[i, 1] * delta[i, 1]
        if lrmin < tl:
            tl = lrmin
        if d2 > td or d2 != d2:
            td = d2
        if bad > tb:
            tb = bad
    # the block's partials (minima and maxima: the same in any order, so for any grid)
    sh = cuda.shared.array((MAX_THREADS, 3), f8)
    sh[t, 0] = tl
    sh[t, 1] = td
    sh[t, 2] = tb
    cuda.syncthreads()
    if t == 0:
        for q in range(1, cuda.blockDim.x):
            if sh[q, 0] < tl:
                tl = sh[q, 0]
            if sh[q, 1] > td or sh[q, 1] != sh[q, 1]:
                td = sh[q, 1]
            if sh[q, 2] > tb:
                tb = sh[q, 2]
        b = cuda.blockIdx.x
        red[b, 0] = tl
        red[b, 1] = td
        red[b, 2] = tb


def decide_kernel(k, box, ctl, red, nred, tred, gdot, dt, skin, r_list, min_ratio):
{indent(_RUN, 1)}
    t = cuda.threadIdx.x
    bs = cuda.blockDim.x
    lr = math.inf
    md = 0.0
    bd = 0.0
    for i in range(t, nred, bs):
        if red[i, 0] < lr:
            lr = red[i, 0]
        if red[i, 1] > md or red[i, 1] != red[i, 1]:
            md = red[i, 1]
        if red[i, 2] > bd:
            bd = red[i, 2]
    tred[t, 0] = lr
    tred[t, 1] = md
    tred[t, 2] = bd
    cuda.syncthreads()
    if t == 0:
        rmin = math.inf
        maxd2 = 0.0
        anybad = 0.0
        for q in range(bs):
            if tred[q, 0] < rmin:
                rmin = tred[q, 0]
            if tred[q, 1] > maxd2 or tred[q, 1] != tred[q, 1]:
                maxd2 = tred[q, 1]
            if tred[q, 2] > anybad:
                anybad = tred[q, 2]
        if rmin < min_ratio:
            ctl[1] = {float(Stop.OVERLAP)!r}
        elif anybad > 0.0:
            ctl[1] = {float(Stop.BLOW_UP)!r}
        else:
{indent(box_loads("Lx", "Ly", "off"), 3)}
            strain = {box_ref("strain")} + gdot * dt
{indent(box_advance, 3)}
{indent(box_stores("off", "strain"), 3)}
            ctl[2] = k + 1
            if not ({skin_covers(build=box_ref("strain_build"))}):
                ctl[0] = 1.0
'''
    if obs_fragments:
        src += _sample_source(obs_fragments, rules, pots, force_expr)
    return src


def _sample_source(obs_fragments, rules, pots: str, force_expr: str) -> str:
    n_obs = len(obs_fragments)
    accs = [a for names, _, _ in obs_fragments for a in names]
    flat_rules = [r for rs in rules for r in rs]
    samps = "".join(f", samp{k}" for k in range(n_obs))
    qs = "".join(f", Q{k}" for k in range(n_obs))
    bufs = "".join(f", buf{k}" for k in range(n_obs))
    zero = "\n".join(f"{a} = 0.0" for a in accs)
    pair = "\n".join(f"if samp{k}:\n{indent(code, 1)}" for k, (_, code, _) in enumerate(obs_fragments) if code.strip())
    store = "\n".join(f"acc[i, {m}] = {a}" for m, a in enumerate(accs))
    combine = "\n".join(_combine(f"v{m}", f"ain[q, {m}]", rule) for m, rule in enumerate(flat_rules)) or "pass"
    vzero = "\n".join(f"v{m} = 0.0" for m in range(len(accs)))
    vstore = "\n".join(f"aout[p, {m}] = v{m}" for m in range(len(accs)))
    load = "\n".join(f"{a} = afin[0, {m}]" for m, a in enumerate(accs))
    finish = "\n".join(f"row{k} = rows[{k}]\nb{k} = buf{k}\nif samp{k}:\n{indent(code, 1)}\n    rows[{k}] = row{k} + 1"
                       for k, (_, _, code) in enumerate(obs_fragments))
    return f'''

def sample_pairs(k, pos, diam, box, ctl, nbr, nnb, acc{samps}{pots}{qs}):
{indent(_RUN, 1)}
{indent(box_loads("Lx", "Ly", "off"), 1)}
    for i in range(cuda.grid(1), pos.shape[0], cuda.gridsize(1)):
        xi = pos[i, 0]
        yi = pos[i, 1]
        di = diam[i]
{indent(zero, 2)}
        for c in range(nnb[i]):
            j = nbr[c, i]
            if j > i:
                dx, dy = bnd_minimum_image(xi - pos[j, 0], yi - pos[j, 1], Lx, Ly, off)
                dij = 0.5 * (di + diam[j])
                r = math.sqrt(dx * dx + dy * dy)
{indent(pair_force(force_expr), 4)}
                w = 1.0
{indent(pair, 4)}
{indent(store, 2)}


def sample_reduce(ain, aout):
    for p in range(cuda.grid(1), aout.shape[0], cuda.gridsize(1)):
        a = p * {SAMPLE_CHUNK}
{indent(vzero, 2)}
        for q in range(a, min(a + {SAMPLE_CHUNK}, ain.shape[0])):
{indent(combine, 3)}
{indent(vstore, 2)}


def sample_finish(k, box, ctl, afin, rows, n_mobile{samps}{bufs}{qs}):
{indent(_RUN, 1)}
    if cuda.grid(1) != 0:
        return
{indent(box_loads("Lx", "Ly", "band_half"), 1)}
    inv_area = 1.0 / (Lx * 2.0 * band_half)
{indent(load, 1)}
{indent(finish, 1)}
'''
