"""The spatial sort of a sorted loop (``run.sort``): at a neighbour-list rebuild (every
``sort_every``-th one), before the list is built, the disks are reordered in space and every
per-disk array the loop holds is permuted with them.

The arrays are those declared in :attr:`Plan.disk_arrays` by the features that hold them: the
framework's (positions, diameters, wall flags, drag factors and ``ids``, each disk's permanent
id) and the noise's batches drawn before the rebuild. The list's displacement record
(``delta``, ``ref_y``) is reset by the rebuild, and the forces, the pair scratch and a
two-stage step's predicted positions are computed after it, so none of them needs permuting.
The list is then built by ``build_pairs_half`` (the same pairs as ``build_pairs``, from half the
cell stencil, about half the cost of the full one on sorted disks: docs/performance.md). The noise reads ``ids[i]`` as the disk index, so a disk's noise follows it (see noise.py); the
observers write per-disk output at ``disk = ids[i]`` (observers.py), and the Simulation keeps
the state the user sees in id order.
"""
from __future__ import annotations

from rheosim.core.capabilities import features, refusal
from rheosim.geometry.spatial_sort import MODES, permute_pairs, permute_rows, spatial_order
from rheosim.core.source_text import indent


def check_sort(plan) -> None:
    """Refuse a sort this loop cannot honour, naming the field."""
    if plan.sort not in ("none",) + MODES:
        raise ValueError(f"run.sort must be 'none', 'cell' or 'hilbert' here, got {plan.sort!r}")
    why = refusal("sort", features(plan.integrator, potentials=plan.potentials)) if plan.sorted else None
    if why:
        raise ValueError(f"run.sort = {plan.sort!r} needs a fixed-step integrator: {why}")


def sort_code(plan) -> str:
    """The sort block of the rebuild (indented for the body of ``if nl[0] != 0:``); '' unsorted."""
    if not plan.sorted:
        return ""
    order = plan.use(spatial_order, "spatial_order")
    rows = plan.use(permute_rows, "permute_rows")
    pairs = plan.use(permute_pairs, "permute_pairs")
    lines = [f"{pairs if kind == 'pairs' else rows}({name}, perm)" for name, kind in plan.disk_arrays]
    body = "\n".join(lines)
    return f"""
# framework: spatial sort (run.sort = {plan.sort!r}): disks close in space close in memory
if nl[2] % sort_every == 0:
    perm = {order}(pos, n_mobile, Lx, Ly, {plan.boundary.periodic_y}, r_list, {plan.sort == 'hilbert'})
{indent(body, 1)}"""
