"""Uniform white noise of the Brownian variance: each component a sqrt(3) U(-1, 1), so its second
moment is a^2 (the same diffusion constant kT/zeta) while its kurtosis is 9/5, not 3."""
from __future__ import annotations

import math
from typing import Literal

from numba import njit

from rheosim.components import Context, Noise
from rheosim.registry import register
from rheosim.rng import uniform_pair

ROOT3 = math.sqrt(3.0)


@njit
def uniform_kick(key, step, i, amp):
    u0, u1 = uniform_pair(key, step, i)  # in [0, 1)
    return amp * ROOT3 * (2.0 * u0 - 1.0), amp * ROOT3 * (2.0 * u1 - 1.0)


@register
class UniformNoise(Noise):
    """Displacement variance 2 kT dt / zeta_i per component, uniformly distributed."""

    kind: Literal["toy_uniform"] = "toy_uniform"
    kernel = uniform_kick

    def amplitude(self, ctx: Context) -> float:
        return math.sqrt(2.0 * ctx.kT * ctx.dt / ctx.zeta)
