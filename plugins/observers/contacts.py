"""Contacts and overlaps: coordination number z, largest and mean overlap (d_ij - r)/d_ij."""
from __future__ import annotations

from typing import Literal

from rheosim.core.components import Context, Observer
from rheosim.core.registry import register


LONG_NAMES = {
    "z": "coordination number (contacts r < d_ij per disk)",
    "max_overlap": "largest overlap (d_ij - r)/d_ij",
    "mean_overlap": "mean overlap of contacts (d_ij - r)/d_ij",
}


@register
class Contacts(Observer):
    """z = 2 n_contacts / n_mobile (pairs with r < d_ij); the rigid-limit check is max overlap << 1."""

    kind: Literal["contacts"] = "contacts"
    n_accumulators = 3
    pair_code = """
if r < dij:
    ov = (dij - r) / dij
    {acc0} += 1.0
    {acc2} += ov
    if ov > {acc1}:
        {acc1} = ov
"""
    finish_code = """
{buf}[{row}, 0] = 2.0 * {acc0} / n_mobile
{buf}[{row}, 1] = {acc1}
{buf}[{row}, 2] = {acc2} / {acc0} if {acc0} > 0.0 else 0.0
"""

    def values(self, ctx: Context) -> list[str]:
        return ["z", "max_overlap", "mean_overlap"]

    def summaries(self) -> list[tuple[str, str, str]]:
        return [(name, "1", long) for name, long in LONG_NAMES.items()]

    def dataset(self, samples, sim, out) -> None:
        for k, name in enumerate(LONG_NAMES):
            out.mean(name, samples.values[:, k], "1", LONG_NAMES[name])
        if samples.values.size:
            out.data["max_overlap"][2]["largest_seen"] = float(samples.values[:, 1].max())
