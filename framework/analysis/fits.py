"""Fits for tables and figures: labelled FitResults (a shared Herschel-Bulkley law over groups,
a weighted line), their systematic errors from the points' own, their Dataset form (on fit x
parameter) and one-line summaries. The fit type is :class:`rheosim.analysis.rheology.FitResult`,
the same as ``rheosim fit``'s."""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import xarray as xr

from rheosim.analysis.rheology import HB, LINEAR, FitError, FitResult, pm

def failed(label: str, model: str, why) -> FitResult:
    """A fit that could not be made, and why."""
    return FitResult(label=label, model=model, message=f"failed: {why}")


def as_fit(label: str, model: str, res) -> FitResult:
    """The FitResult labelled, its notes (errors scaled, fixed parameters) in ``message``; or the
    failed fit of the FitError/ValueError a fit raised."""
    if isinstance(res, FitResult):
        note = ""
        if res.errors_scaled:
            note = f"errors scaled by sqrt(chi2/dof = {res.reduced_chi2:.3g})" if res.weighted else "unweighted"
        if res.fixed:
            note = (note + "; " if note else "") + "fixed: " + ", ".join(res.fixed)
        return replace(res, label=label, model=model, message=note)
    return failed(label, model, res)


def try_fit(label: str, model: str, f, *args, **kw) -> FitResult:
    """``f(*args, **kw)`` labelled, or the failed fit saying why."""
    try:
        return as_fit(label, model, f(*args, **kw))
    except (FitError, ValueError, np.linalg.LinAlgError) as err:
        return failed(label, model, err)


def linear_fit(label: str, x, y, err=None) -> FitResult:
    """Weighted straight line y = intercept + slope x (errors from the covariance, scaled by
    sqrt(chi2/dof) when that exceeds 1); fails with fewer than three usable points."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    e = np.ones_like(y) if err is None else np.asarray(err, dtype=float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(e) & (e > 0)
    if ok.sum() < 3:
        return failed(label, LINEAR, f"{int(ok.sum())} usable point(s), need 3")
    X = np.column_stack([np.ones(ok.sum()), x[ok]])
    w = 1.0 / e[ok] ** 2
    cov = np.linalg.inv(X.T @ (X * w[:, None]))
    coef = cov @ (X.T @ (w * y[ok]))
    chi2 = float(((y[ok] - X @ coef) ** 2 * w).sum())
    red = chi2 / (ok.sum() - 2)
    if err is None or red > 1:
        cov = cov * red
    return FitResult(params={"intercept": float(coef[0]), "slope": float(coef[1])},
                     errors={"intercept": float(math.sqrt(cov[0, 0])), "slope": float(math.sqrt(cov[1, 1]))},
                     cov=cov, chi2=chi2, dof=int(ok.sum()) - 2, reduced_chi2=float(red), n_points=int(ok.sum()),
                     model=LINEAR, label=label, message="" if err is not None else "unweighted")


def hb_shared(label: str, J, mu, err, groups, nu: float | None = None) -> FitResult:
    """mu = mu_c + a_g J^nu with one mu_c and nu for all points and one a per group g (the phi
    of each point): the paper's Fig. 4a, where a depends on phi (its Fig. 4c) but mu_c and nu do
    not. Weighted by 1/err^2; nu profiled over [0.05, 3] (or fixed); errors from the covariance
    of (mu_c, a_g, nu), scaled by sqrt(chi2/dof) when that exceeds 1. Parameters: mu_c, nu and
    ``a[<group>]``."""
    from scipy import optimize

    J, mu, e = (np.asarray(v, dtype=float).ravel() for v in (J, mu, err))
    g = np.asarray(groups).ravel()
    ok = np.isfinite(J) & (J > 0) & np.isfinite(mu) & np.isfinite(e) & (e > 0)
    J, mu, e, g = J[ok], mu[ok], e[ok], g[ok]
    names = list(dict.fromkeys(g.tolist()))
    k = 1 + len(names) + (nu is None)
    if J.size < k + 1:
        return failed(label, HB, f"{J.size} usable point(s), need {k + 1} for {k} parameters")
    w = 1.0 / e ** 2
    onehot = np.array([[gi == n for n in names] for gi in g], dtype=float)

    def solve(v):
        X = np.column_stack([np.ones_like(J), onehot * (J ** v)[:, None]])
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(X * sw[:, None], mu * sw, rcond=None)[0]
        return coef, float((((mu - X @ coef) * sw) ** 2).sum())

    if nu is None:
        grid = np.geomspace(0.05, 3.0, 40)
        chi = [solve(v)[1] for v in grid]
        i = int(np.argmin(chi))
        if i in (0, grid.size - 1):
            return failed(label, HB, f"nu ran to the edge of [0.05, 3] (chi2 smallest at {grid[i]:.3g})")
        res = optimize.minimize_scalar(lambda t: solve(math.exp(t))[1], method="bounded",
                                       bounds=(math.log(grid[i - 1]), math.log(grid[i + 1])))
        nu_v = float(math.exp(res.x))
    else:
        nu_v = float(nu)
    coef, chi2 = solve(nu_v)
    a = onehot @ coef[1:]
    cols = [np.ones_like(J)] + [onehot[:, j] * J ** nu_v for j in range(len(names))]
    if nu is None:
        cols.append(a * J ** nu_v * np.log(J))
    jac = np.column_stack(cols)
    cov = np.linalg.pinv(jac.T @ (jac * w[:, None]))
    dof = J.size - k
    red = chi2 / dof
    note = ""
    if red > 1:
        cov, note = cov * red, f"errors scaled by sqrt(chi2/dof = {red:.3g})"
    err_ = np.sqrt(np.clip(np.diag(cov), 0, None))
    params = {"mu_c": float(coef[0]), "nu": nu_v}
    errors = {"mu_c": float(err_[0]), "nu": float(err_[-1]) if nu is None else 0.0}
    for j, n in enumerate(names):
        params[f"a[{n}]"], errors[f"a[{n}]"] = float(coef[1 + j]), float(err_[1 + j])
    if nu is not None:
        note = (note + "; " if note else "") + "fixed: nu"
    return FitResult(params=params, errors=errors, cov=cov, chi2=chi2, dof=dof, reduced_chi2=float(red),
                     n_points=int(J.size), model=HB, label=label, message=note)


def with_systematic(fit: FitResult, refit: Callable[..., FitResult], shifts: dict) -> FitResult:
    """``fit`` with ``systematic`` set: per parameter, the largest change when the fit is redone,
    ``refit(**moved)``, with the inputs of ``shifts`` (name: (values, their systematic errors))
    moved by their systematic errors, every point together and in every combination of signs of
    the inputs. The points of one fit usually share the cause (one stiffness rule, one dt law), so
    they move together, not independently; and the errors are magnitudes, so both directions are
    tried. (Where a fit mixes points of two causes, as a Brownian scan's hard-disk and soft points,
    they are still moved with one sign: an estimate, not a bound.) A point without an estimate (NaN) stays put;
    if no point has one, ``fit`` is returned as it is (systematic not estimated). A refit that
    fails gives NaN systematics."""
    if not fit.ok:
        return fit
    inputs = {k: (np.asarray(v, dtype=float), np.asarray(e, dtype=float)) for k, (v, e) in shifts.items()}
    if not any(np.isfinite(e).any() for _, e in inputs.values()):
        return fit
    worst = {p: 0.0 for p in fit.params}
    for signs in itertools.product((1.0, -1.0), repeat=len(inputs)):
        moved = {k: v + s * np.nan_to_num(e, nan=0.0) for s, (k, (v, e)) in zip(signs, inputs.items())}
        other = refit(**moved)
        for p in worst:
            q = other.params.get(p, math.nan) if other.ok else math.nan
            worst[p] = max(worst[p], abs(q - fit.params[p])) if np.isfinite(q) else math.nan
    missing = sum(int((~np.isfinite(e) & np.isfinite(v)).sum()) for v, e in inputs.values())
    notes = [f"systematic: {missing} input value(s) without an estimate kept in place"] if missing else []
    if any(not np.isfinite(w) for w in worst.values()):
        notes.append("systematic not estimated: a refit with the points moved failed")
    message = "; ".join([m for m in [fit.message] if m] + notes)
    return replace(fit, systematic=worst, message=message)


PARAMETER_ORDER = ("mu_c", "a", "nu", "A", "phi_J", "beta", "intercept", "slope")


def fits_dataset(fits: list[FitResult]) -> xr.Dataset:
    """Fits as variables on (fit, parameter): fit_value, fit_error, fit_model, fit_message,
    fit_reduced_chi2, fit_n_points (NaN parameters where a fit has none or failed)."""
    names = [p for p in PARAMETER_ORDER if any(p in f.params for f in fits)]
    names += [p for p in dict.fromkeys(k for f in fits for k in f.params) if p not in names]
    val = np.full((len(fits), len(names)), np.nan)
    err = np.full_like(val, np.nan)
    sys_ = np.full_like(val, np.nan)
    for i, f in enumerate(fits):
        for j, p in enumerate(names):
            val[i, j] = f.params.get(p, np.nan)
            err[i, j] = f.errors.get(p, np.nan)
            sys_[i, j] = f.systematic.get(p, np.nan)
    labels = np.array([f.label for f in fits], dtype=object)
    return xr.Dataset({
        "fit_value": (("fit", "parameter"), val, {"long_name": "fitted parameter"}),
        "fit_error": (("fit", "parameter"), err, {"long_name": "standard error of the fitted parameter (0: fixed)"}),
        "fit_systematic": (("fit", "parameter"), sys_, {"long_name": "systematic error of the fitted parameter, "
                                                                    "from the points' (NaN: not estimated)"}),
        "fit_model": (("fit",), np.array([f.model for f in fits], dtype=object)),
        "fit_message": (("fit",), np.array([f.message for f in fits], dtype=object)),
        "fit_reduced_chi2": (("fit",), np.array([f.reduced_chi2 for f in fits])),
        "fit_n_points": (("fit",), np.array([f.n_points for f in fits])),
    }, coords={"fit": labels, "parameter": np.array(names, dtype=object)})


def fits_from(ds: xr.Dataset) -> list[FitResult]:
    """The fits stored by fits_dataset (read back from a figure's Dataset)."""
    out = []
    if "fit" not in ds.dims:
        return out
    for i, label in enumerate(ds.fit.values):
        params, errors, systematic = {}, {}, {}
        for j, p in enumerate(ds.parameter.values):
            v = float(ds.fit_value.values[i, j])
            if np.isfinite(v):
                params[str(p)], errors[str(p)] = v, float(ds.fit_error.values[i, j])
                if "fit_systematic" in ds and not np.isnan(ds.fit_systematic.values[i, j]):
                    systematic[str(p)] = float(ds.fit_systematic.values[i, j])
        out.append(FitResult(params=params, errors=errors, reduced_chi2=float(ds.fit_reduced_chi2.values[i]),
                             n_points=int(ds.fit_n_points.values[i]), model=str(ds.fit_model.values[i]),
                             label=str(label), message=str(ds.fit_message.values[i]), systematic=systematic))
    return out


def get_fit(ds: xr.Dataset, label: str) -> FitResult | None:
    for f in fits_from(ds):
        if f.label == label:
            return f
    return None


def fit_lines(ds: xr.Dataset, width: int = 34) -> list[str]:
    """One line per stored fit: label, parameters with errors, chi2/dof and n (or why it failed)."""
    lines = []
    for f in fits_from(ds):
        if not f.ok:
            lines.append(f"  {f.label:{width}s} {f.message}")
            continue
        pars = ", ".join(f"{k} = {pm(v, f.errors.get(k, math.nan))}"
                         + (f" (sys {f.systematic[k]:.2g})" if k in f.systematic and f.errors.get(k) else "")
                         for k, v in f.params.items())
        tail = f"; chi2/dof = {f.reduced_chi2:.3g} (n = {f.n_points})" if np.isfinite(f.reduced_chi2) else ""
        lines.append(f"  {f.label:{width}s} {pars}{tail}" + (f" [{f.message}]" if f.message else ""))
    return lines


def fit_curve(f: FitResult | None, x):
    """The law of a fit at x (NaN if there is none or it failed): FitResult.predict."""
    x = np.asarray(x, dtype=float)
    return np.full(x.shape, np.nan) if f is None else f.predict(x)
