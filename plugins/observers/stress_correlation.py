"""The shear-stress autocorrelation C(t) = <S_xy(0) S_xy(t)>, accumulated on the fly by a
multiple-tau correlator, and the Green-Kubo zero-shear particle-borne viscosity
eta_B = (A/kT) int_0^inf C(t) dt (docs/validation.md, "Green-Kubo viscosity")."""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from rheosim.core.components import Context, Observer
from rheosim.core.dataset_parts import STRESS_UNITS, TIME_UNITS
from rheosim.core.registry import register

from rheosim.plugins.observers.multiple_tau import correlator_result, new_correlator, stress_correlation_sample

SUMMARIES = [
    ("eta_gk", "1", "zero-shear particle-borne viscosity eta_B/eta_f, Green-Kubo (A/kT) int C dt"),
    ("G_inf", STRESS_UNITS, "high-frequency shear modulus (A/kT) C(0)"),
    ("t_gk", TIME_UNITS, "cut-off time of the Green-Kubo integral"),
]


@register
class StressCorrelation(Observer):
    """Shear-stress autocorrelation (multiple-tau correlator) and the Green-Kubo eta_B at Pe = 0."""

    kind: Literal["stress_correlation"] = "stress_correlation"
    bond_pairs = True  # the bonds' virial is stress too
    every: int = Field(1, ge=1, description="sampling period [steps]; resolve the contact relaxation zeta/k_n "
                                            "(about 20 steps at the default dt)")
    points: int = Field(16, ge=4, le=1024, description="lags per level of the correlator p [1]")
    average: int = Field(2, ge=2, le=16, description="block-averaging factor m between levels [1]")
    levels: int = Field(24, ge=1, le=64, description="levels: the largest lag is (p - 1) m^(levels - 1) samples [1]")
    noise_sigmas: float = Field(2.0, gt=0, le=10, description="the cut-off: the first lag where C falls below "
                                                              "this many of its standard errors [1]")
    n_accumulators = 1
    time_average = True  # the stress the step applies, as the stress observer (Observer)
    keeps_rows = False  # the correlator is the state: O(levels points) memory whatever the run length
    kernels = {"sample": stress_correlation_sample}
    pair_code = """
{acc0} += w * fx * dy
"""
    finish_code = """
{sample}({p}, {acc0} * inv_area, inv_area, step, {buf})
"""

    @model_validator(mode="after")
    def _points_multiple_of_average(self):
        if self.points % self.average:
            raise ValueError(f"points = {self.points} must be a multiple of average = {self.average}")
        return self

    def values(self, ctx: Context) -> list[str]:
        return ["chunk_mark"]  # scratch only (keeps_rows = False): no sample is stored

    def parameters(self, ctx: Context) -> np.ndarray:
        return new_correlator(self.points, self.average, self.levels)

    def summaries(self) -> list[tuple[str, str, str]]:
        return list(SUMMARIES)

    def dataset(self, samples, sim, out) -> None:
        """C(t) on the lag coordinate ``gk_lag`` [time], its pair counts, the running integral
        (A/kT) int_0^t C, and eta_gk, G_inf, t_gk with errors (rheosim.analysis.green_kubo)."""
        from rheosim.analysis.green_kubo import green_kubo

        k = [o.kind for o in sim.spec.observers].index(self.kind)
        res = correlator_result(sim.observer_params[k])
        tau_s = self.every * sim.dt
        t = res["lag"] * tau_s
        kT = float(sim.spec.system.kT)
        su2 = f"({STRESS_UNITS})^2"
        out.coord("gk_lag", "gk_lag", t, long_name="lag of the stress autocorrelation", units=TIME_UNITS)
        out.value("gk_C", res["C"], su2, "shear-stress autocorrelation <S_xy(0) S_xy(t)>", dims=("phi", "Pe", "gk_lag"))
        out.value("gk_pairs", res["count"], "1", "products averaged at each lag", dims=("phi", "Pe", "gk_lag"))
        why = None
        if res["n"] < 2 * self.points:
            why = f"too few samples ({res['n']}) for the correlator"
        elif kT <= 0:
            why = "undefined: Green-Kubo needs kT > 0"
        elif sim.gamma_dot != 0:
            why = "undefined: Green-Kubo needs an unsheared scene (Pe = 0)"
        area = 1.0 / res["inv_area"] if res["inv_area"] > 0 else math.nan
        if why is None:
            gk = green_kubo(t, res["C"], res["n"] * tau_s, area, kT, noise_sigmas=self.noise_sigmas)
            out.value("gk_eta_running", gk.running, "1", "(A/kT) int_0^t C(s) ds", dims=("phi", "Pe", "gk_lag"))
            out.scalar("eta_gk", gk.eta, gk.eta_err, "1", SUMMARIES[0][2], note=gk.note, method=gk.method)
            out.scalar("G_inf", gk.G_inf, gk.G_inf_err, STRESS_UNITS, SUMMARIES[1][2])
            out.scalar("t_gk", gk.t_cut, 0.0, TIME_UNITS, SUMMARIES[2][2])
            if gk.warning:
                out.data["eta_gk"][2]["error_warning"] = gk.warning
        else:
            for name, units, long_name in SUMMARIES:
                out.scalar(name, math.nan, math.nan, units, long_name, note=why)
        mean = res["mean"]
        out.scalar("gk_Sxy_mean", mean, math.nan, STRESS_UNITS,
                   "mean S_xy of the correlated samples (0 at Pe = 0 by symmetry)")


def correlator_from_dataset(ds, kT: float) -> dict:
    """A point's correlator read back from its run Dataset (gk_lag, gk_C, gk_pairs, G_inf), in the
    form of :func:`correlator_result`, for pooling independent runs (multiple_tau.pooled_result):
    ``lag`` in sample intervals, ``n`` the samples (the products at lag 0), ``inv_area`` from
    G_inf = (A/kT) C(0) at the run's ``kT`` [E], ``tau_s`` the sampling interval [time]. Not kept
    by the Dataset: the levels (zeros) and the mean square (NaN)."""
    t = ds.gk_lag.values
    C = ds.gk_C.values.reshape(-1)
    count = ds.gk_pairs.values.reshape(-1)
    tau_s = float(t[1])  # lag 1 is one sample interval (level 0 holds every lag below p)
    return {"lag": np.round(t / tau_s).astype(np.int64), "C": C, "count": count,
            "level": np.zeros(C.size, dtype=np.int64), "n": int(count[0]),
            "mean": float(ds.gk_Sxy_mean.squeeze()), "mean_sq": math.nan,
            "inv_area": float(C[0] / (kT * float(ds.G_inf.squeeze()))), "tau_s": tau_s, "kT": float(kT)}
