"""Particle-borne stress S_ab = (1/A) sum_{i<j} F_ij^a r_ij^b (SPEC 1): P = S_yy, tau = -S_xy."""
from __future__ import annotations

from typing import Literal

from rheosim.components import Context, Observer
from rheosim.registry import register


@register
class Stress(Observer):
    """Samples S_xx, S_xy, S_yy over the stress region (whole cell, or the walls' central band)."""

    kind: Literal["stress"] = "stress"
    n_accumulators = 3
    time_average = True  # adaptive sub-steps: the time average over the macro step (Observer)
    pair_code = """
{acc0} += w * fx * dx
{acc1} += w * fx * dy
{acc2} += w * fy * dy
"""
    finish_code = """
{buf}[{row}, 0] = {acc0} * inv_area
{buf}[{row}, 1] = {acc1} * inv_area
{buf}[{row}, 2] = {acc2} * inv_area
"""

    def values(self, ctx: Context) -> list[str]:
        return ["S_xx", "S_xy", "S_yy"]
