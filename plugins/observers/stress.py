"""Particle-borne stress S_ab = (1/A) sum_{i<j} F_ij^a r_ij^b (SPEC 1): P = S_yy, tau = -S_xy."""
from __future__ import annotations

from typing import Literal

import math

from rheosim.core.components import Context, Observer
from rheosim.core.dataset_parts import STRESS_UNITS, TIME_UNITS, ratio
from rheosim.core.registry import register


LONG_NAMES = {
    "tau": "shear stress -S_xy (particle-borne)",
    "P": "pressure S_yy (particle-borne)",
    "N1": "first normal stress difference S_xx - S_yy",
    "P_iso": "isotropic pressure (S_xx + S_yy)/2",
    "mu": "effective friction tau/P",
    "J": "viscous number eta_f gammadot/P",
    "eta": "particle-borne viscosity tau/(gammadot eta_f)",
}


@register
class Stress(Observer):
    """Samples S_xx, S_xy, S_yy over the stress region (whole cell, or the walls' central band)."""

    kind: Literal["stress"] = "stress"
    n_accumulators = 3
    bond_pairs = True  # the bonds' virial is stress too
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

    def summaries(self) -> list[tuple[str, str, str]]:
        return [(name, "1" if name in ("mu", "J", "eta") else STRESS_UNITS, LONG_NAMES[name]) for name in LONG_NAMES]

    def dataset(self, samples, sim, out) -> None:
        """tau = -S_xy, P = S_yy, N1, P_iso with block-averaged errors; mu = tau/P (ratio estimator),
        J = gamma_dot/P and eta = tau/gamma_dot (eta_f = 1; undefined when unsheared); the series."""
        gdot, su = sim.gamma_dot, STRESS_UNITS
        sxx, sxy, syy = samples.values[:, 0], samples.values[:, 1], samples.values[:, 2]
        tau_s, p_s = -sxy, syy
        tau, tau_e = out.mean("tau", tau_s, su, LONG_NAMES["tau"])
        p, p_e = out.mean("P", p_s, su, LONG_NAMES["P"])
        out.mean("N1", sxx - syy, su, LONG_NAMES["N1"], n_eff=False)
        out.mean("P_iso", 0.5 * (sxx + syy), su, LONG_NAMES["P_iso"], n_eff=False)
        if gdot > 0:
            mu, mu_e = ratio(tau_s, p_s)
            out.scalar("mu", mu, mu_e, "1", LONG_NAMES["mu"])
            out.scalar("J", gdot / p, gdot * p_e / p**2, "1", LONG_NAMES["J"])
            out.scalar("eta", tau / gdot, tau_e / gdot, "1", LONG_NAMES["eta"])
            # a flag on tau or P carries over to what is computed from them
            out.inherit_warning("mu", "tau", "P")
            out.inherit_warning("J", "P")
            out.inherit_warning("eta", "tau")
        else:
            for name in ("mu", "J", "eta"):
                out.scalar(name, math.nan, math.nan, "1", LONG_NAMES[name],
                           note="undefined: the scene is unsheared (shear_rate = 0)")
        t = samples.steps * sim.dt
        out.series("tau_series", tau_s, su, "shear stress time series")
        out.series("P_series", p_s, su, "pressure time series")
        out.series("N1_series", sxx - syy, su, "normal stress difference time series")
        out.coord("time", "sample", t, long_name="time", units=TIME_UNITS)
        out.coord("strain", "sample", gdot * t, long_name="shear strain since start", units="1")
