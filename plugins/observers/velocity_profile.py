"""Velocity profile u_x(y): mean drift velocity gamma_dot y + F_x/zeta of mobile disks in y bins."""
from __future__ import annotations

from typing import Literal

import math

import numpy as np
from pydantic import Field

from rheosim.core.components import Context, Observer
from rheosim.core.dataset_parts import TIME_UNITS, estimate
from rheosim.core.registry import register

BULK = "shear rate fitted to the central 70 % of u_x(y)"


@register
class VelocityProfile(Observer):
    """Per sample, the sum of u_x and the count of disks in each of ``bins`` slabs across Ly.

    The noise has zero mean, so the drift velocity is the unbiased, low-variance estimator of u_x.
    """

    kind: Literal["velocity_profile"] = "velocity_profile"
    bins: int = Field(16, ge=2, le=1000, description="number of slabs across the cell height [-]")
    particle_code = """
b = int((y / Ly + 0.5) * {p}[0])
if b < 0:
    b = 0
elif b >= {p}[1]:
    b = {p}[1] - 1
{buf}[{row}, b] += ux
{buf}[{row}, {p}[1] + b] += 1.0
"""

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        return (float(self.bins), int(self.bins))

    def values(self, ctx: Context) -> list[str]:
        return [f"ux_sum_{b}" for b in range(self.bins)] + [f"count_{b}" for b in range(self.bins)]

    def summaries(self) -> list[tuple[str, str, str]]:
        return [("shear_rate_bulk", f"1/({TIME_UNITS})", BULK)]  # no error: a fit to u_x(y)

    def dataset(self, samples, sim, out) -> None:
        """u_x(y) on the bin centres with per-bin errors, and the bulk shear rate (a linear fit to the
        central 70 %). Under walls that move in y the bins follow the gap: their coordinates use its
        mean (the wall_gap observer's samples)."""
        nb = samples.values.shape[1] // 2
        sums, counts = samples.values[:, :nb], samples.values[:, nb:]
        with np.errstate(invalid="ignore", divide="ignore"):
            per_sample = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
            ux = sums.sum(0) / counts.sum(0)
        err = np.array([estimate(col[np.isfinite(col)])[1] if np.isfinite(col).sum() > 32 else math.nan
                        for col in per_sample.T])
        Ly = sim.state.Ly
        gap = sim.samples.get("wall_gap")
        if sim.moving_walls and gap is not None and gap.values.size:
            Ly = float(np.mean(gap.values[:, 0]))
        y = (np.arange(nb) + 0.5) / nb * Ly - Ly / 2
        out.coord("y", "y", y, long_name="height from mid-plane", units="d")
        units = f"d/({TIME_UNITS})"
        out.data["u_x"] = (("phi", "Pe", "y"), ux[None, None, :], {"long_name": "mean velocity u_x(y)", "units": units})
        out.data["u_x_err"] = (("phi", "Pe", "y"), err[None, None, :],
                               {"long_name": "standard error of u_x", "units": units})
        good = np.isfinite(ux) & (np.abs(y) < 0.35 * Ly)
        if good.sum() >= 2:
            slope = np.polyfit(y[good], ux[good], 1)[0]
            out.data["shear_rate_bulk"] = (("phi", "Pe"), [[slope]], {"long_name": BULK, "units": f"1/({TIME_UNITS})"})
