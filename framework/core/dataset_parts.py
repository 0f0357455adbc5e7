"""What an observer adds to a run's Dataset: summaries (a mean with its standard error), time
series and coordinates, collected by :class:`DatasetParts` (see ``Observer.dataset``).

Summary variables live on (phi, Pe) with a ``<name>_err`` twin; errors come from block averaging
(:func:`rheosim.core.statistics.mean_with_error`), ratios of correlated series from the linearised
series (:func:`~rheosim.core.statistics.ratio_with_error`).
"""
from __future__ import annotations

import math

import numpy as np

from rheosim.core.statistics import mean_with_error, ratio_with_error

STRESS_UNITS = "E/d^2"
TIME_UNITS = "eta_f d^3/E"
SERIES_DIMS = ("phi", "Pe", "sample")
# fewer effective samples than this and the error bar is itself too uncertain to trust (the
# 64-seed study of docs/examples/error_bar_study.py: n_eff ~ 14 gave errors 0.78-0.86 of the scatter)
N_EFF_MIN = 30.0
DRIFT_SIGMAS = 3.0  # the two halves of a series differing by more than this: not stationary


def warnings_of(series: np.ndarray, n_eff: float, method: str) -> str:
    """Why an error bar should not be trusted ("" if none): the estimator did not converge, too few
    effective samples (n_eff < N_EFF_MIN), or a drift (the halves' means differ by more than
    DRIFT_SIGMAS combined errors: the production still remembers its start)."""
    out = []
    if method.startswith(("blocking:", "autocorrelation:")):
        out.append(method.split(":", 1)[1])
    if np.isfinite(n_eff) and n_eff < N_EFF_MIN:
        out.append(f"too short: {n_eff:.1f} effective samples < {N_EFF_MIN:.0f}")
    h = series.size // 2
    if h >= 16:
        a, b = mean_with_error(series[:h]), mean_with_error(series[h:])
        both = float(np.hypot(a.stderr, b.stderr))
        if both > 0 and abs(a.mean - b.mean) > DRIFT_SIGMAS * both:
            out.append(f"drift: the halves differ by {abs(a.mean - b.mean) / both:.1f} errors (lengthen the equilibration)")
    return "; ".join(out)


def estimate(series: np.ndarray) -> tuple[float, float, float, str]:
    """Mean, standard error, effective sample count and the estimator's verdict."""
    if series.size == 0:
        return math.nan, math.nan, math.nan, "no samples"
    est = mean_with_error(series)
    return float(est.mean), float(est.stderr), float(est.n_eff), str(est.method)


def ratio(num: np.ndarray, den: np.ndarray) -> tuple[float, float]:
    """num/den of two correlated series; error from the linearised series num - R den."""
    if num.size == 0:
        return math.nan, math.nan
    est = ratio_with_error(num, den)
    return float(est.mean), float(est.stderr)


class DatasetParts:
    """Variables and coordinates of a run's Dataset, filled by its observers."""

    def __init__(self):
        self.data: dict[str, tuple] = {}
        self.coords: dict[str, tuple] = {}

    def scalar(self, name: str, value: float, err: float, units: str, long_name: str, *, note: str | None = None,
               n_eff=None, method=None) -> None:
        """A summary ``name`` on (phi, Pe) and its standard error ``name_err``."""
        attrs = {"long_name": long_name, "units": units}
        if note:
            attrs["note"] = note
        if n_eff is not None:
            attrs["n_eff"] = n_eff
        if method is not None:
            attrs["error_method"] = method
            if method.startswith(("blocking:", "autocorrelation:")):  # the estimator's own verdict
                # (did not converge, too few samples): the error bar is a rough guess
                attrs["error_unconverged"] = method.split(":", 1)[1]
        self.data[name] = (("phi", "Pe"), [[value]], attrs)
        self.data[f"{name}_err"] = (("phi", "Pe"), [[err]], {"long_name": f"standard error of {name}", "units": units})

    def mean(self, name: str, series: np.ndarray, units: str, long_name: str, *, n_eff: bool = True) -> tuple[float, float]:
        """The mean of a sampled series with its block-averaged error; returns (mean, error). An error
        bar not to be trusted carries ``error_warning`` (see :func:`warnings_of`)."""
        m, e, ne, method = estimate(series)
        self.scalar(name, m, e, units, long_name, n_eff=ne if n_eff else None, method=method)
        warning = warnings_of(np.asarray(series, dtype=float), ne, method) if series.size else ""
        if warning:
            self.data[name][2]["error_warning"] = warning
        return m, e

    def inherit_warning(self, name: str, *sources: str) -> None:
        """Give the derived ``name`` the error warnings of the means it is computed from."""
        said = [f"from {s}: {self.data[s][2]['error_warning']}" for s in sources
                if s in self.data and self.data[s][2].get("error_warning")]
        if said and name in self.data:
            self.data[name][2]["error_warning"] = "; ".join(said)

    def value(self, name: str, value: float, units: str, long_name: str, dims=("phi", "Pe")) -> None:
        """A variable without an error (a fit, a profile)."""
        arr = np.asarray(value)
        self.data[name] = (dims, arr[None, None] if arr.ndim else [[value]], {"long_name": long_name, "units": units})

    def series(self, name: str, values: np.ndarray, units: str, long_name: str, dim: str = "sample") -> None:
        """A time series on ``dim`` (one value per sample)."""
        self.data[name] = (("phi", "Pe", dim), np.asarray(values)[None, None, :], {"long_name": long_name, "units": units})

    def systematic(self, name: str, value: float, note: str) -> None:
        """``name_sys``: the estimated systematic error of the summary ``name`` (same units), beside
        its statistical ``name_err``; ``note`` says where it comes from, or why it is NaN."""
        units = self.data[name][2].get("units", "")
        self.data[f"{name}_sys"] = (("phi", "Pe"), [[value]], {
            "long_name": f"systematic error of {name} from the contact stiffness (estimate)", "units": units,
            "note": note})

    def coord(self, name: str, dim: str, values, **attrs) -> None:
        self.coords[name] = (dim, values, attrs) if attrs else (dim, values)
