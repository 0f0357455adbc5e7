"""Brownian hard disks by overlap removal with the contacts made *within* a step: the Heyes-Melrose
step (heyes_melrose) whose first collision sweep reflects each pair's gap on the Brownian bridge
between the step's two ends (Lepingle, Math. Comput. Simul. 38, 119 (1995): the Euler scheme for a
reflected diffusion that samples the path's minimum; for the dt^(1/2) weak error of the plain
projection it removes, Costantini, Pacchiarotti & Sartoretto, SIAM J. Appl. Math. 58, 73 (1998) and
Gobet, Monte Carlo Methods Appl. 7, 193 (2001)).

A pair's gap h(t) = r - d_ij over one free step is, to O(dt), a Brownian motion of diffusivity
D_i + D_j with a constant drift, pinned at its two ends h0 (start) and h1 (after the move). Its
lowest point m then has P(m < x) = exp(-(h0 - x)(h1 - x)/(D_rel dt)) for x < min(h0, h1), whatever
the drift, so with an exponential number E of mean 1,

    m = ((h0 + h1) - sqrt((h0 - h1)^2 + 4 D_rel dt E)) / 2,

and the reflected gap ends at h1 + max(0, -m) (Skorokhod): the pair is parted by ov = -m, also
when it is apart at both ends but touched in between (the plain step misses those, and puts
overlapping pairs at contact where the reflected path would have ended apart). The separation is
the contact's impulse, F = ov/((1/zeta_i + 1/zeta_j) dt), acting at contact (r = d_ij). The later
sweeps are the plain ones (pushes that make new overlaps are removed to contact). A start inside
the core, h0 < 0 (the first step from a soft packing), counts as at contact, h0 = 0; without noise
(D_rel = 0) the rule is then the plain step's, ov = -h1 for an overlap.

For two disks the contact pressure is then exact within its 0.6 % error at dt = 1e-3 and 1.1 % low
at 4e-3, where the plain step is 7.6 % and about 14 % low (docs/validation.md); in a dense packing
the pairs of one disk are reflected one after the other, and the many-body part of the bias is
measured, not assumed (docs/validation.md).
"""
from __future__ import annotations

from typing import Literal

from rheosim.core.registry import register
from rheosim.plugins.integrators.heyes_melrose import HeyesMelrose


@register
class HeyesMelroseBridge(HeyesMelrose):
    """Heyes-Melrose hard disks whose first collision sweep samples each pair's Brownian bridge."""

    kind: Literal["heyes_melrose_bridge"] = "heyes_melrose_bridge"
    order = ("the contact stress of two disks weak order 1 (the plain step: 1/2); 1 pass of the list per step, "
             "the bridge's pass, then the collision sweeps")
    # a start inside the core (the first step from a soft packing's overlaps) counts as at contact
    crossing_code = """
a = max(h0, 0.0)
ov = 0.5 * (math.sqrt((a - h1) * (a - h1) + 4.0 * drel_dt * e1) - (a + h1))
"""
