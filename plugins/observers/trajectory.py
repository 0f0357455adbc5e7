"""Trajectory: the wrapped positions of every mobile disk, with the cell's shear at each frame.

A sample (a *frame*) is taken at the start of a step, like every observer: the positions
x_i, y_i (wrapped into the cell, y from the mid-plane) of the n_mobile mobile disks, then the
Lees-Edwards offset of the image above (the one the step's minimum image uses, in
[-Lx/2, Lx/2)) and the accumulated shear strain at that step. With those two numbers the
frames can be unwrapped exactly into the non-affine displacements
(:func:`rheosim.analysis.structure.nonaffine_displacements`): the offset at the frame says
where a disk that crossed y = +-Ly/2 stands relative to the image it left.

Memory: 8 (2 N + 2) bytes per frame (about 8 2N: 16 kB per frame for N = 1000), held in
memory for the whole run and written whole to the results. Choose ``every`` for the times the
analysis needs: the frames must be close enough that no disk moves by more than a quarter
of the cell relative to the flow between two of them (the unwrapping checks it), and the
mean-square displacement is only resolved at lags that are multiples of ``every dt``.
For 10^4 frames of 1000 disks: 160 MB.

The results hold it as ``positions(phi, Pe, frame, disk, xy)`` with ``frame_time``,
``frame_strain`` and ``frame_offset`` on ``frame`` and ``diameters(phi, Pe, disk)``, not as
per-column summaries (``summary = False``).
"""
from __future__ import annotations

from typing import ClassVar, Literal

import numpy as np
from pydantic import Field

from rheosim.core.components import Context, Observer
from rheosim.core.registry import register


@register
class Trajectory(Observer):
    """Frames of all mobile positions every ``every`` steps (memory 8 (2N + 2) bytes per frame)."""

    kind: Literal["trajectory"] = "trajectory"
    every: int = Field(100, ge=1, description="steps between frames [steps]; memory 16 N bytes per frame")
    summary: ClassVar[bool] = False  # series only: no per-column mean in the results
    # ``off`` and ``strain`` are the loop's Lees-Edwards offset and strain at the start of the
    # step, the same instant as the start-of-step x, y (the composer's locals, see compose.py);
    # ``disk`` is the disk's permanent id (its index unless the loop is sorted: run.sort)
    particle_code = """
{buf}[{row}, disk] = x
{buf}[{row}, {p}[0] + disk] = y
{buf}[{row}, 2 * {p}[0]] = off
{buf}[{row}, 2 * {p}[0] + 1] = strain
"""

    def parameters(self, ctx: Context) -> tuple[int, ...]:
        return (int(ctx.n_mobile),)

    def values(self, ctx: Context) -> list[str]:
        n = ctx.n_mobile
        return [f"x_{i}" for i in range(n)] + [f"y_{i}" for i in range(n)] + ["offset", "strain"]

    def dataset_variables(self, steps: np.ndarray, values: np.ndarray, sim) -> tuple[dict, dict]:
        """(data variables, coordinates) of the results Dataset, see the module docstring."""
        from rheosim.core.dataset_parts import TIME_UNITS

        n = sim.state.n_mobile
        frames = values.shape[0]
        pos = np.stack([values[:, :n], values[:, n:2 * n]], axis=-1)  # (frame, disk, xy)
        data = {
            "positions": (("phi", "Pe", "frame", "disk", "xy"), pos[None, None],
                          {"long_name": "wrapped positions of the mobile disks (y from the mid-plane)",
                           "units": "d", "memory_note": "8 bytes x 2 x n_mobile per frame"}),
            "diameters": (("phi", "Pe", "disk"), sim.state.diameters[None, None, :n].copy(),
                          {"long_name": "diameters of the mobile disks", "units": "d"}),
        }
        coords = {
            "frame_time": ("frame", steps * sim.dt, {"long_name": "time of the frame", "units": TIME_UNITS}),
            "frame_strain": ("frame", values[:, 2 * n + 1] if frames else np.zeros(0),
                             {"long_name": "accumulated shear strain at the frame", "units": "1"}),
            "frame_offset": ("frame", values[:, 2 * n] if frames else np.zeros(0),
                             {"long_name": "Lees-Edwards x-offset of the image above at the frame", "units": "d"}),
            "xy": ("xy", np.array(["x", "y"], dtype=object)),  # object: zarr v3 strings
        }
        return data, coords
