"""Net force on the mobile disks, sum_i F_i (pair forces only): zero by Newton's third law in a
periodic cell; a Dataset variable per column and a column in a sweep's summary grid."""
from __future__ import annotations

from typing import Literal

from rheosim.components import Context, Observer
from rheosim.registry import register


@register
class NetForce(Observer):
    kind: Literal["toy_net_force"] = "toy_net_force"
    units = {"Fx": "E/d", "Fy": "E/d"}
    particle_code = """
{buf}[{row}, 0] += fx
{buf}[{row}, 1] += fy
"""

    def values(self, ctx: Context) -> list[str]:
        return ["Fx", "Fy"]
