"""The gap between the walls and the mobile disks' area fraction, for walls that move in y."""
from __future__ import annotations

from typing import Literal

import numpy as np

from rheosim.core.components import Context, Observer
from rheosim.core.registry import register


PHI = "area fraction of the mobile disks between the moving walls"


@register
class WallGap(Observer):
    """Samples, at the start of the step, the wall gap Ly [d] (between the wall planes) and the
    outward force of the disks on the walls per unit length, (F_top + F_bottom) / (2 Lx) [E/d^2]
    (the imposed P on average at steady state)."""

    kind: Literal["wall_gap"] = "wall_gap"
    units = {"Ly": "d", "wall_load": "E/d^2"}
    needs = ("gap0", "wall_load")  # provided by walls that move in y (pressure_walls)
    particle_code = ""
    finish_code = """
{buf}[{row}, 0] = gap0
{buf}[{row}, 1] = wall_load / (2.0 * Lx)
"""

    def values(self, ctx: Context) -> list[str]:
        return ["Ly", "wall_load"]

    def summaries(self) -> list[tuple[str, str, str]]:
        return [("phi_measured", "1", PHI)]  # the sweep grid's column: phi is an output

    def dataset(self, samples, sim, out) -> None:
        """The columns' means and series (Observer's default), and phi_measured from the gap."""
        super().dataset(samples, sim, out)
        st = sim.state
        d = st.diameters[:st.n_mobile]
        area = st.area if st.area is not None else st.Lx * st.Ly
        # the free area between the wall planes differs from the state's by Lx (gap - Ly)
        phi_s = float(np.sum(np.pi * d * d / 4.0)) / (area + st.Lx * (samples.values[:, 0] - st.Ly))
        out.mean("phi_measured", phi_s, "1", PHI)
