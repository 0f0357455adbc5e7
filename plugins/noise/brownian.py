"""Brownian white noise: <xi xi> = 2 zeta kT per component (SPEC 1), counter-based."""
from __future__ import annotations

import math
from typing import Callable, ClassVar, Literal

from numba import njit

from rheosim.core.components import Context, Noise
from rheosim.core.registry import register
from rheosim.core.rng import normal_pair, scaled_normal_pairs, scaled_normal_pairs_at


@njit
def brownian_kick(key, step, i, amp):
    """Random displacement (amp N(0,1), amp N(0,1)) of disk i at this step, keyed by (key, step, i)."""
    z0, z1 = normal_pair(key, step, i)
    return amp * z0, amp * z1


@njit
def brownian_kicks(key, step, amp, sz, out):
    """Every row i of ``out``: exactly brownian_kick(key, step, i, amp * sz[i]), drawn as one batch."""
    scaled_normal_pairs(key, step, amp, sz, out)


@njit
def brownian_kicks_at(key, step, amp, sz, ids, out):
    """Every row i of ``out``: exactly brownian_kick(key, step, ids[i], amp * sz[i]) (the noise keyed by
    the permanent disk id ``ids[i]``, for spatially sorted loops), drawn as one batch."""
    scaled_normal_pairs_at(key, step, amp, sz, ids, out)


@register
class Brownian(Noise):
    """Thermal noise at the scene's kT: displacement variance 2 kT dt / zeta_i per component."""

    kind: Literal["brownian"] = "brownian"
    kernel = brownian_kick
    batch_kernel: ClassVar[Callable | None] = brownian_kicks
    batch_kernel_at: ClassVar[Callable | None] = brownian_kicks_at

    def amplitude(self, ctx: Context) -> float:
        if not ctx.kT > 0:
            raise ValueError("noise.brownian needs system.kT > 0")
        return math.sqrt(2.0 * ctx.kT * ctx.dt / ctx.zeta)
