"""Entropic logarithmic repulsions of the athermal analogue (paper Eq. 2 and its generalisation).

Both are repulsions of magnitude ~ kT/h for gaps 0 < h < eps_c and vanish beyond the cut-off
eps_c (SPEC 1: the paper's printed sign is a typo). The generalised form (finite k_n) is
finite at contact and tends to the harmonic k_n (d_ij - r) in deep overlap.
"""
from __future__ import annotations

import math
from typing import Literal

from numba import njit
from pydantic import Field

from rheosim.core.components import Context, Potential
from rheosim.plugins.potentials.entropic_math import (
    generalized_entropic_force,
    generalized_entropic_force_s0,
    pure_entropic_force,
)
from rheosim.core.registry import register

_EPS_C = Field(0.1, gt=0, le=1.0, description="cut-off gap eps_c beyond which the force vanishes [d]")


@njit
def entropic_log_force(r, dij, p):
    """kT / (r - d_ij) - c kT / r for 0 < r - d_ij < eps_c; +inf at or inside contact.
    p = (kT, eps_c, c): c = 0 the pure form, c = 1 the k_n -> infinity limit of the generalized one."""
    if r - dij >= p[1]:
        return 0.0
    return pure_entropic_force(r, dij, p[0]) - p[2] * p[0] / r


@njit
def generalized_entropic_kernel(r, dij, p):
    """Generalised entropic force for r - d_ij < eps_c, else 0. p = (kT, k_n, eps_c, s0, exact).

    When k_n d_min^2/kT is large (exact = 0) the contact length s0 = sqrt(pi kT/(2 k_n)) is the
    same for every pair to double precision and is passed in; otherwise it is computed per pair.
    """
    if r - dij >= p[2]:
        return 0.0
    if p[4] != 0.0:
        return generalized_entropic_force(r, dij, p[0], p[1])
    return generalized_entropic_force_s0(r, dij, p[0], p[1], p[3])


@register
class EntropicLog(Potential):
    """Entropic repulsion of a hard core, kT/h (``form = "pure"``, paper Eq. 2) or kT/h - kT/r
    (``"generalized_limit"``: generalized_entropic at k_n -> infinity, the analogue's rigid limit);
    unbounded at contact, needs an explicit dt (or the adaptive integrator)."""

    kind: Literal["entropic_log"] = "entropic_log"
    family = "analogue"
    unbounded_at_contact = True
    eps_c: float = _EPS_C
    form: Literal["pure", "generalized_limit"] = Field(
        "pure", description='"pure": f = kT/h (paper Eq. 2); "generalized_limit": f = kT/h - kT/r, the limit '
                            "k_n -> infinity of generalized_entropic (its contact length s0 -> 0) [-]")
    kernel = entropic_log_force

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        return (float(ctx.kT), float(self.eps_c), 1.0 if self.form == "generalized_limit" else 0.0)

    def reach(self, ctx: Context) -> float:
        return float(self.eps_c)

    def stiffness(self, ctx: Context) -> float | None:
        return None


@register
class GeneralizedEntropic(Potential):
    """Generalised entropic potential Phi = -kT ln(Z(r)/r), Z = int_0^r exp(-U/kT) ds, U harmonic."""

    kind: Literal["generalized_entropic"] = "generalized_entropic"
    family = "analogue"
    stiffness_field = "kn"
    kn: float = Field(
        1.0e4, gt=0, le=1e12,
        description="stiffness k_n of the underlying harmonic contact [E/d^2]; k_n d^2/kT in [1e2, 1e8]",
    )
    eps_c: float = _EPS_C
    kernel = generalized_entropic_kernel

    def parameters(self, ctx: Context) -> tuple[float, ...]:
        if not ctx.kT > 0:
            raise ValueError("potentials.generalized_entropic needs system.kT > 0 (its energy scale)")
        kT, kn = float(ctx.kT), float(self.kn)
        # erf(a d_ij) = 1 to double precision once a d_ij > 6, i.e. k_n d_ij^2/kT > 72
        exact = 0.0 if kn * ctx.d_min**2 / kT > 72.0 else 1.0
        return (kT, kn, float(self.eps_c), contact_offset(kT, kn), exact)

    def reach(self, ctx: Context) -> float:
        return float(self.eps_c)

    def stiffness(self, ctx: Context) -> float | None:
        # deep overlap: k_n; at contact kT/s0^2 = 2 k_n/pi < k_n
        return float(self.kn)


def contact_offset(kT: float, kn: float) -> float:
    """s0 ~ sqrt(pi kT/(2 k_n)): the gap shift of the generalised force at contact [d]."""
    return math.sqrt(math.pi * kT / (2.0 * kn))
