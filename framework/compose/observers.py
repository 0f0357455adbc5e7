"""The observers' code in the loop: their pair fragments (in the ``forces`` pass), particle
fragments (in the move), the end of each sample (``finish_code``), and the averages of the
``time_average`` observers over a two-stage step or an adaptive macro step."""
from __future__ import annotations

import textwrap
from dataclasses import dataclass, field

from rheosim.compose.names import check_fragment, fill_fragment
from rheosim.compose.plan import label
from rheosim.core.source_text import indent, kernel_ref


@dataclass
class ObserverCode:
    """What the observers add to the loop module (names: ``o{k}_a{m}`` accumulators,
    ``samp{k}`` the sample flag, ``row{k}`` the row, ``Q{k}`` parameters, ``buf{k}`` the buffer)."""

    acc_names: list[list[str]] = field(default_factory=list)
    pair_blocks: list[tuple[int, str]] = field(default_factory=list)
    particle_blocks: list[tuple[int, str]] = field(default_factory=list)
    finish_blocks: list[tuple[int, str]] = field(default_factory=list)
    pair_obs: str = ""
    bond_obs: str = ""  # the pair code of the observers that also sum over bonds (Observer.bond_pairs)

    @property
    def all_accs(self) -> list[str]:
        return [a for accs in self.acc_names for a in accs]


def _block(obs, slot: str, fields: dict, provided: set[str]) -> str:
    """A fragment of observer k, its fields filled, checked and headed by a comment naming it."""
    code = fill_fragment(textwrap.dedent(getattr(obs, slot)), fields, obs, slot)
    check_fragment(code, obs, slot, extra=set(fields.values()), provided=provided)
    return f"# {label(obs)}: {slot}\n" + code


def observer_code(plan) -> ObserverCode:
    """The observers' fragments, declared arguments and the pair pass's sampling code."""
    out = ObserverCode()
    provided = set(plan.boundary.provides)
    for k, obs in enumerate(plan.observers):
        accs = [f"o{k}_a{m}" for m in range(obs.n_accumulators)]
        out.acc_names.append(accs)
        fields = {f"acc{m}": a for m, a in enumerate(accs)}
        fields.update(buf=f"buf{k}", row=f"row{k}", p=f"Q{k}")
        for name, func in obs.kernels.items():  # the observer's own compiled helpers
            fields[name] = plan.imports.get(kernel_ref(func)) or plan.use(func, f"obs{k}_{name}")
        if obs.pair_code.strip():
            out.pair_blocks.append((k, _block(obs, "pair_code", fields, provided)))
        if obs.particle_code.strip():
            out.particle_blocks.append((k, _block(obs, "particle_code", fields, provided)))
        out.finish_blocks.append((k, _block(obs, "finish_code", fields, provided)))
    out.samp_args = [f"samp{k}" for k in range(len(plan.observers))]
    # an observer whose pair fragment reads or writes its parameter array (per-disk state built
    # from pairs: {p}[i] += ...) gets that array in the pair pass too
    out.samp_args += [f"Q{k}" for k, o in enumerate(plan.observers) if "{p}" in o.pair_code]
    boundary = plan.boundary
    if boundary.stress_weight is not None and out.pair_blocks:
        weight = f"w = {plan.use(boundary.stress_weight, 'bnd_stress_weight')}(yi, yi - dy, band_half)"
    else:
        weight = "w = 1.0"
    out.pair_obs = "\n".join(f"if samp{k}:\n{indent(code, 1)}" for k, code in out.pair_blocks)
    if out.pair_blocks:
        out.pair_obs = weight + "\n" + out.pair_obs
    bond_blocks = [(k, code) for k, code in out.pair_blocks if plan.observers[k].bond_pairs]
    if plan.bond_expr and bond_blocks:
        out.bond_obs = weight + "\n" + "\n".join(f"if samp{k}:\n{indent(code, 1)}" for k, code in bond_blocks)
    return out


def declare_observer_args(plan) -> None:
    for k, obs in enumerate(plan.observers):
        plan.declare(f"Q{k}", label(obs))
        plan.declare(f"buf{k}", label(obs))


def sampling(plan, obs: ObserverCode) -> None:
    """The step loop's observer code: the sample flags, the particle fragments (``part_obs``), the
    end of each sample (``finish_code``) and the averaging of ``time_average`` observers.

    Adaptive: those observers sample the average over the macro step's sub-steps (their running
    sums, weighted by each accepted h, in ad_f[6:]), the others its start; fixed two-stage steps:
    those observers sample the Heun average of the two passes."""
    observers = plan.observers
    obs.part_obs = "\n".join(f"if samp{k}:\n{indent(code, 1)}" for k, code in obs.particle_blocks)
    if obs.particle_blocks:
        # ``disk``: the permanent id of disk i, where per-disk output goes (i itself unsorted)
        obs.part_obs = f"ux = gdot * y + fx * iz\nuy = fy * iz\ndisk = {plan.disk_index()}\n" + obs.part_obs
    obs.averaged = [k for k, o in enumerate(observers) if plan.two_stage and o.n_accumulators and o.time_average]
    all_accs = obs.all_accs

    def count(k: int) -> str:  # the row count of a sample (none for an observer without rows)
        return f"\n    rows[{k}] += 1" if observers[k].keeps_rows else ""

    finish, avg_zero, avg_add, avg_finish = [], [], [], []
    slot = 6
    for k, code in obs.finish_blocks:
        accs = obs.acc_names[k]
        if k in obs.averaged and not plan.adaptive:
            unpack = "".join(f"\n    {a} = 0.5 * (res[{1 + all_accs.index(a)}] + res2[{1 + all_accs.index(a)}])"
                             for a in accs)
            finish.append(f"if samp{k}:{unpack}\n{indent(code, 1)}{count(k)}")
            continue
        if k in obs.averaged:
            slots = range(slot, slot + len(accs))
            slot += len(accs)
            avg_zero.append(f"if samp{k}:" + "".join(f"\n    ad_f[{q}] = 0.0" for q in slots))
            # the sub-step applies the Heun average of the forces at r_n and r*: so do its samples
            avg_add.append(f"if samp{k}:" + "".join(
                f"\n    ad_f[{q}] += 0.5 * h * (res[{1 + all_accs.index(a)}] + res2[{1 + all_accs.index(a)}])"
                for q, a in zip(slots, accs)))
            unpack = "".join(f"\n    {a} = ad_f[{q}] / dt_macro" for q, a in zip(slots, accs))
            avg_finish.append(f"if samp{k}:{unpack}\n{indent(code, 1)}{count(k)}")
            continue
        # with a collision step, its forces' part (collide's return, after worst, sweeps, maxd2)
        extra = (lambda a: f" + cres[{3 + all_accs.index(a)}]") if plan.collisions else (lambda a: "")
        unpack = "".join(f"\n    {a} = res[{1 + all_accs.index(a)}]{extra(a)}" for a in accs)
        finish.append(f"if samp{k}:{unpack}\n{indent(code, 1)}{count(k)}")
    obs.finish_code = "\n".join(finish)
    obs.averaging = {"snapshot": [k for k in range(len(observers)) if k not in obs.averaged],
                     "zero": "\n".join(avg_zero), "add": "\n".join(avg_add), "finish": "\n".join(avg_finish)}
    obs.samp_set = "\n".join(f"samp{k} = record and (step % every[{k}] == 0)\nrow{k} = rows[{k}]"
                             for k in range(len(observers)))
    obs.full_obs = [k for k, o in enumerate(observers) if o.pair_code.strip() or o.n_accumulators]
