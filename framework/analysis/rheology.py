"""Fits of the paper's rheological laws, with parameter uncertainties (numpy/scipy/xarray).

Units follow the outputs: d = 1, eta_f = 1; stresses in E/d^2; ``eta`` is eta/eta_f,
``J = eta_f gammadot / P`` and ``mu = tau/P`` are dimensionless; ``phi`` is an area fraction.

Fitting conventions (shared by every fit here)
----------------------------------------------
* Weighted least squares with weights 1/err^2. Points with a NaN value or a non-finite or
  non-positive error are dropped; without errors the fit is unweighted and its errors come from
  the residual scatter (``weighted=False``, ``p_value`` NaN).
* Parameter errors are sqrt(diag(cov)) with cov = (J^T W J)^-1 at the optimum. When the reduced
  chi^2 exceeds 1 the covariance is multiplied by it (``errors_scaled=True``): the error bars of
  the data are then taken to be underestimated, never overestimated.
* Models that are linear in all but one parameter are solved by variable projection: the linear
  parameters are exact for each value of the non-linear one, which is found by a log-spaced grid
  then a bounded Brent search. No starting values are needed, so the fits cannot diverge. An
  optimum on the edge of the search range raises ``FitError``.
* Herschel-Bulkley (paper Eq. 3) is fitted in linear space on mu (errors of J neglected); the
  viscosity divergence is fitted in log space, ln eta = ln A - beta ln(phi_J - phi) with
  err(ln eta) = eta_err/eta, because eta spans decades with roughly constant relative errors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats

__all__ = ["FitError", "FitResult", "herschel_bulkley", "viscosity_divergence",
           "eps_c_from_viscosity", "classify_regimes", "pm", "REGIMES"]

HB, DIV, LINEAR = "herschel_bulkley", "viscosity_divergence", "linear"
_NAMES = {HB: ("mu_c", "a", "nu"), DIV: ("A", "phi_J", "beta")}
PARAMETERS = _NAMES[HB] + _NAMES[DIV]
REGIMES = ("low_pe_plateau", "shear_thinning", "high_pe_plateau", "plateau", "unclassified", "missing")
POOL_DIMS = ("seed", "sample", "replica")


class FitError(ValueError):
    """A fit that cannot be made (too few usable points, or an unconstrained parameter)."""


@dataclass(frozen=True)
class FitResult:
    """A fitted model, or why it failed (``message`` "failed: ..."; no parameters). ``params``/``errors``
    hold every parameter (fixed ones with error 0); ``cov`` is over ``params`` in order (zero rows
    for fixed ones); ``x_range`` is the span of the fitted x (J or phi); ``label`` names it in a
    figure's table, ``message`` holds notes (errors scaled, fixed parameters) or the failure.
    ``systematic``: per parameter, how far the fit moves when its points move by their systematic
    errors (:func:`rheosim.analysis.fits.with_systematic`; empty: not estimated). The one fit type
    of ``rheosim fit``, the recipes and the ``ds.rheo`` accessor."""

    params: dict[str, float] = field(default_factory=dict)
    errors: dict[str, float] = field(default_factory=dict)
    cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    chi2: float = math.nan
    dof: int = 0
    reduced_chi2: float = math.nan
    p_value: float = math.nan
    n_points: int = 0
    model: str = ""
    fixed: tuple[str, ...] = ()
    errors_scaled: bool = False
    weighted: bool = True
    x_range: tuple[float, float] = (math.nan, math.nan)
    label: str = ""
    message: str = ""
    systematic: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return bool(self.params) and not self.message.startswith("failed")

    def predict(self, x):
        """The model at x: mu(J) for Herschel-Bulkley (``a`` NaN for a shared fit with one a per
        group), eta(phi) (NaN for phi >= phi_J) for the divergence, intercept + slope x for a line;
        NaN everywhere for a failed fit."""
        x, p = np.asarray(x, dtype=float), self.params
        if not self.ok:
            return np.full(x.shape, np.nan)
        if self.model == HB:
            return p["mu_c"] + p.get("a", np.nan) * x ** p["nu"]
        if self.model == LINEAR:
            return p["intercept"] + p["slope"] * x
        gap = p["phi_J"] - x
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(gap > 0, p["A"] * np.abs(gap) ** -p["beta"], np.nan)


def _usable(model, k, x, y, err, extra=None):
    """Flattened finite points with weights; FitError when fewer than k + 1 remain."""
    x, y = (np.ravel(np.asarray(v, dtype=float)) for v in (x, y))
    if x.shape != y.shape:
        raise ValueError(f"{model}: x and y differ in size ({x.size} vs {y.size})")
    ok = np.isfinite(x) & np.isfinite(y) & (True if extra is None else extra(x, y))
    if err is not None:
        err = np.broadcast_to(np.ravel(np.asarray(err, dtype=float)), x.shape)
        ok &= np.isfinite(err) & (err > 0)
    n = int(ok.sum())
    if n < k + 1:
        raise FitError(f"{model}: {n} usable point(s) of {x.size} (NaN or invalid ones dropped); "
                       f"need at least {k + 1} for {k} free parameter(s)")
    w = np.ones(n) if err is None else 1.0 / err[ok] ** 2
    return x[ok], y[ok], (None if err is None else err[ok]), w


def _linear(X, y, w):
    """Weighted linear least squares: coefficients and chi^2."""
    sw = np.sqrt(w)
    coef = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
    r = (y - X @ coef) * sw
    return coef, float(r @ r)


def _profile(chi2_of, lo, hi, what, n=48):
    """Minimise chi2_of over [lo, hi] (log-spaced grid, then bounded Brent in log x)."""
    grid = np.geomspace(lo, hi, n)
    vals = np.array([chi2_of(g) for g in grid])
    k = int(np.nanargmin(vals))
    res = optimize.minimize_scalar(lambda t: chi2_of(math.exp(t)), method="bounded",
                                   bounds=(math.log(grid[max(k - 1, 0)]), math.log(grid[min(k + 1, n - 1)])),
                                   options={"xatol": 1e-10})
    x = math.exp(res.x) if res.fun <= vals[k] else grid[k]
    if min(abs(math.log(x / lo)), abs(math.log(x / hi))) < 1e-6:
        raise FitError(f"{what} ran to the edge of its search range [{lo:.3g}, {hi:.3g}]: "
                       "the data do not constrain it (fix it, or check the data)")
    return x


def _result(model, values, free, jac, w, chi2, n, weighted, x, transform=None):
    """Assemble a FitResult: covariance of the free parameters, scaled when chi2/dof > 1."""
    names, k = _NAMES[model], int(sum(free))
    dof = n - k
    red = chi2 / dof
    cov_free = np.linalg.pinv(jac.T @ (jac * w[:, None]))
    scaled = (not weighted) or red > 1.0
    if scaled:
        cov_free = cov_free * red
    cov = np.zeros((3, 3))
    idx = np.flatnonzero(free)
    cov[np.ix_(idx, idx)] = cov_free
    if transform is not None:  # d(reported)/d(fitted), diagonal
        cov = cov * np.outer(transform, transform)
    err = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return FitResult(params=dict(zip(names, map(float, values))), errors=dict(zip(names, map(float, err))),
                     cov=cov, chi2=chi2, dof=dof, reduced_chi2=red,
                     p_value=float(stats.chi2.sf(chi2, dof)) if weighted else math.nan, n_points=n,
                     model=model, fixed=tuple(nm for nm, f in zip(names, free) if not f),
                     errors_scaled=bool(scaled), weighted=weighted, x_range=(float(x.min()), float(x.max())))


def herschel_bulkley(J, mu, mu_err=None, *, nu=None) -> FitResult:
    """Fit mu = mu_c + a J^nu (paper Eq. 3) to the effective friction mu = tau/P against the
    viscous number J = eta_f gammadot/P (both dimensionless). nu free in [0.01, 5] or fixed.
    Points with J <= 0 are dropped; see the module docstring for weights and errors."""
    k = 3 if nu is None else 2
    J, mu, err, w = _usable(HB, k, J, mu, mu_err, extra=lambda x, y: x > 0)
    ones = np.ones_like(J)

    def lin(v):
        return _linear(np.column_stack([ones, J ** v]), mu, w)

    nu = _profile(lambda v: lin(v)[1], 0.01, 5.0, "nu") if nu is None else float(nu)
    (mu_c, a), chi2 = lin(nu)
    jac = np.column_stack([ones, J ** nu, a * J ** nu * np.log(J)])[:, :k]
    return _result(HB, (mu_c, a, nu), [True, True, k == 3], jac, w, chi2, J.size, err is not None, J)


def viscosity_divergence(phi, eta, eta_err=None, *, phi_J=None, beta=None) -> FitResult:
    """Fit eta = A (phi_J - phi)^-beta (eta = eta/eta_f, phi an area fraction) in log space,
    weights (eta/eta_err)^2. phi_J is searched in (max phi + 1e-6, max phi + 1]; a fixed phi_J
    must exceed max phi. beta may be fixed too (the paper: 2)."""
    free = [True, phi_J is None, beta is None]
    k = sum(free)
    phi, eta, err, w = _usable(DIV, k, phi, eta, eta_err, extra=lambda x, y: y > 0)
    if err is not None:
        w = (eta / err) ** 2
    y, top = np.log(eta), float(phi.max())
    if phi_J is not None and phi_J <= top:
        raise ValueError(f"{DIV}: fixed phi_J = {phi_J} must exceed the largest phi = {top}")

    def lin(pj):
        lg = np.log(pj - phi)
        if beta is None:
            (ln_a, b), chi2 = _linear(np.column_stack([np.ones_like(phi), -lg]), y, w)
        else:
            b = float(beta)
            (ln_a,), chi2 = _linear(np.ones((phi.size, 1)), y + b * lg, w)
        return ln_a, b, chi2

    if phi_J is None:
        phi_J = top + _profile(lambda dlt: lin(top + dlt)[2], 1e-6, 1.0, "phi_J - max(phi)")
    ln_a, b, chi2 = lin(float(phi_J))
    jac = np.column_stack([np.ones_like(phi), -b / (phi_J - phi), -np.log(phi_J - phi)])
    A = math.exp(ln_a)
    return _result(DIV, (A, phi_J, b), free, jac[:, free], w, chi2, phi.size, err is not None, phi,
                   transform=np.array([A, 1.0, 1.0]))


def eps_c_from_viscosity(phi_B, eta_B, fit_H: FitResult, eta_B_err=None, *, extrapolate=False):
    """Invert paper Eq. 4, eta_B(phi) = eta_H((1 + eps_c/d)^2 phi), with eta_H = fit_H.predict:
    phi_eff = phi_J - (A/eta_B)^(1/beta), eps_c = sqrt(phi_eff/phi) - 1 (in units of d).

    Returns (eps_c, eps_c_err) as arrays; the error is linear propagation of eta_B_err and of
    fit_H.cov (marginal per point: the fit's errors are correlated across phi). NaN where eta_B is
    missing or non-positive, or, unless ``extrapolate``, where phi_eff lies outside the phi range
    the fit was made on."""
    if fit_H.model != DIV:
        raise ValueError(f"fit_H must be a {DIV} fit, got {fit_H.model}")
    phi, eta = np.asarray(phi_B, dtype=float), np.asarray(eta_B, dtype=float)
    e_eta = np.zeros_like(eta) if eta_B_err is None else np.asarray(eta_B_err, dtype=float)
    A, pj, b = (fit_H.params[n] for n in _NAMES[DIV])
    with np.errstate(invalid="ignore", divide="ignore"):
        good = (eta > 0) & (phi > 0)
        u = np.where(good, (A / np.where(good, eta, 1.0)) ** (1.0 / b), np.nan)
        phi_eff = pj - u
        if not extrapolate:
            lo, hi = fit_H.x_range
            good &= (phi_eff >= lo) & (phi_eff <= hi)
        good &= phi_eff > 0
        eps = np.where(good, np.sqrt(phi_eff / phi) - 1.0, np.nan)
        # gradient of phi_eff with respect to (A, phi_J, beta), then to eta_B
        g = np.stack([-u / (b * A), np.ones_like(u), u * np.log(A / eta) / b ** 2])
        var = np.einsum("i...,ij,j...->...", g, fit_H.cov, g) + (u / (b * eta) * e_eta) ** 2
        err = np.where(good, np.sqrt(var) / (2.0 * np.sqrt(phi * phi_eff)), np.nan)
    return eps, err


def classify_regimes(Pe, eta, eta_err=None, *, slope_tol=0.1, n_sigma=2.0):
    """Label each point of one eta(Pe) curve at fixed phi (a string array, input order).

    Rule: the local slope s = d ln eta / d ln Pe is the centred difference over the neighbouring
    finite-Pe points (one-sided at the ends), with err(s) from err(ln eta) = eta_err/eta. A point
    is flat when |s| <= max(slope_tol, n_sigma err(s)), thinning otherwise. Flat points below the
    lowest-Pe thinning point are "low_pe_plateau", above the highest "high_pe_plateau", between
    them "shear_thinning". Pe = inf (athermal) is "high_pe_plateau". A curve with no thinning
    point is all "plateau" (side undetermined); fewer than two finite points: "unclassified";
    NaN or non-positive eta: "missing".
    """
    Pe, eta = np.ravel(np.asarray(Pe, dtype=float)), np.ravel(np.asarray(eta, dtype=float))
    err = np.zeros_like(eta) if eta_err is None else np.ravel(np.asarray(eta_err, dtype=float))
    out = np.full(Pe.shape, "missing", dtype=object)
    ok = np.isfinite(eta) & (eta > 0) & (Pe > 0)
    out[ok & np.isinf(Pe)] = "high_pe_plateau"
    idx = np.flatnonzero(ok & np.isfinite(Pe))
    idx = idx[np.argsort(Pe[idx])]
    if idx.size < 2:
        out[idx] = "unclassified"
        return out.astype(str)
    x, y = np.log(Pe[idx]), np.log(eta[idx])
    sy = np.nan_to_num(err[idx] / eta[idx], nan=0.0)
    lo = np.r_[0, np.arange(idx.size - 1)]
    hi = np.r_[np.arange(1, idx.size), idx.size - 1]
    slope = (y[hi] - y[lo]) / (x[hi] - x[lo])
    s_err = np.hypot(sy[hi], sy[lo]) / (x[hi] - x[lo])
    thin = np.abs(slope) > np.maximum(slope_tol, n_sigma * s_err)
    if not thin.any():
        out[idx] = "plateau"
    else:
        first, last = np.flatnonzero(thin)[[0, -1]]
        pos = np.arange(idx.size)
        out[idx] = np.where(pos < first, "low_pe_plateau", np.where(pos > last, "high_pe_plateau", "shear_thinning"))
    return out.astype(str)


def pm(v, e) -> str:
    """'0.041 ± 0.003' (two significant digits of the error when it starts with 1 or 2)."""
    if not np.isfinite(v):
        return "nan"
    if not (np.isfinite(e) and e > 0):
        return f"{v:.4g}" + (" (fixed)" if e == 0 else "")
    n = -math.floor(math.log10(e))
    n += f"{e:.{max(n, 0)}f}".lstrip("0.")[:1] in ("1", "2")  # two digits when the error starts with 1 or 2
    n = max(n, 0)
    return f"{v:.{n}f} ± {e:.{n}f}"
