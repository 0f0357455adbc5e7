"""The paper's laws fitted over a sweep's grid: derived quantities (eta_s, J from P, errors
propagated), the Newtonian plateaus per phi, Herschel-Bulkley mu(J) and the viscosity divergence
per system, eps_c from paper Eq. 4, and a text table of the results (``rheosim fit``). The fits
themselves and their conventions: :mod:`rheosim.analysis.rheology`."""
from __future__ import annotations


import numpy as np
import xarray as xr

from rheosim.analysis.rheology import (_NAMES, DIV, HB, PARAMETERS, POOL_DIMS, FitError, FitResult, classify_regimes,
                       eps_c_from_viscosity, herschel_bulkley, pm, viscosity_divergence)

__all__ = ["derived", "fit_dataset", "format_fits"]


def derived(ds: xr.Dataset, kT=None) -> xr.Dataset:
    """A copy of ds with derived quantities: mu = tau/P and J = mu/eta (= eta_f gammadot/P) when
    absent; mu_err and J_err by linear propagation (tau and P errors taken as independent) where
    absent or NaN; P_reduced = P d^2/kT with its error when kT (argument, ``ds.attrs["kT"]`` or a
    ``kT`` variable/coordinate, in the energy unit E) is known; NaN where kT <= 0."""
    out = ds.copy()
    if "mu" not in out and {"tau", "P"} <= set(out.data_vars):
        out["mu"] = (out.tau / out.P).assign_attrs(units="1", long_name="effective friction tau/P")
    if "J" not in out and {"mu", "eta"} <= set(out.data_vars):
        out["J"] = (out.mu / out.eta).assign_attrs(units="1", long_name="viscous number eta_f gammadot/P")
    prop = {}
    if {"mu", "tau", "P", "tau_err", "P_err"} <= set(out.data_vars):
        prop["mu"] = abs(out.mu) * np.hypot(out.tau_err / out.tau, out.P_err / out.P)
    if {"J", "P", "P_err"} <= set(out.data_vars):
        prop["J"] = abs(out.J) * out.P_err / abs(out.P)
    for name, lin in prop.items():
        e = f"{name}_err"
        out[e] = (lin if e not in out else out[e].fillna(lin)).assign_attrs(
            units="1", long_name=f"standard error of {name}")
    kT = kT if kT is not None else out.attrs.get("kT", out["kT"] if "kT" in out.variables else None)
    if kT is not None and "P" in out:
        kT = xr.DataArray(kT) if not isinstance(kT, xr.DataArray) else kT
        kT = kT.where(kT > 0)
        out["P_reduced"] = (out.P / kT).assign_attrs(units="1", long_name="reduced pressure P d^2/kT")
        if "P_err" in out:
            out["P_reduced_err"] = (out.P_err / kT).assign_attrs(units="1", long_name="standard error of P_reduced")
    return out


def with_systematic(ds: xr.Dataset) -> tuple[xr.Dataset, str]:
    """``ds`` with mu_err, J_err and eta_err replaced by hypot(err, sys) where a ``*_sys`` estimate
    exists, and a note of what was combined (how many points had no estimate)."""
    out = ds.copy()
    said = []
    for name in ("mu", "J", "eta"):
        err, sys_ = f"{name}_err", f"{name}_sys"
        if err not in out:
            continue
        if sys_ not in out:
            said.append(f"{name}: no {sys_}, statistical only")
            continue
        missing = int((out[err].notnull() & out[sys_].isnull()).sum())
        out[err] = np.hypot(out[err], out[sys_].fillna(0.0)).assign_attrs(out[err].attrs)
        said.append(f"{name}: statistical and systematic in quadrature" + (f" ({missing} points without a "
                                                                          "systematic estimate)" if missing else ""))
    return out, "; ".join(said)


def weighted_mean(v, e=None, axis=None):
    """Inverse-variance mean and error (scaled by sqrt(chi2/dof) when > 1); NaN when empty.
    Without errors: the plain mean and std/sqrt(n)."""
    weighted = e is not None
    e = np.ones_like(v) if e is None else e
    ok = np.isfinite(v) & np.isfinite(e) & (e > 0)
    w = np.where(ok, 1.0 / np.where(ok, e, 1.0) ** 2, 0.0)
    sw, n = w.sum(axis), ok.sum(axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = (w * np.where(ok, v, 0.0)).sum(axis) / sw
        chi2 = (w * np.where(ok, v - (m if axis is None else np.expand_dims(m, axis)), 0.0) ** 2).sum(axis)
        red = np.where(n > 1, chi2 / np.maximum(n - 1, 1), 1.0)
        err = np.sqrt((np.maximum(red, 1.0) if weighted else np.where(n > 1, red, np.nan)) / sw)
    return np.where(n > 0, m, np.nan), np.where(n > 0, err, np.nan)


def _pool(ds, name, pool):
    """{name: mean, name_err: error} over the pooled dims (plain mean when there is no error)."""
    val = ds[name].stack(_p=pool)
    err = ds[f"{name}_err"].stack(_p=pool).transpose(*val.dims) if f"{name}_err" in ds else None
    m, e = weighted_mean(val.values, None if err is None else err.values, axis=-1)
    like = val.isel(_p=0, drop=True)
    return {name: like.copy(data=m)} | ({} if err is None else {f"{name}_err": like.copy(data=e)})


def _fit_or_error(f, *args):
    try:
        return f(*args)
    except FitError as exc:
        return exc


def fit_dataset(ds: xr.Dataset, *, reference="rigid", exclude_low_pe=True, slope_tol=0.1,
                n_sigma=2.0, extrapolate=False, systematic=False) -> xr.Dataset:
    """Fit a sweep Dataset (dims phi, Pe, plus system and any others; mu, J, eta with *_err).

    Dimensions named seed/sample/replica are pooled first (inverse-variance means). Every other
    dimension besides phi and Pe (system, n, ...) indexes separate fits. Per group:
      * ``regime``: classify_regimes along Pe at each phi;
      * ``fit="hb"``: Herschel-Bulkley on all (phi, Pe) points of the group (as in paper Fig. 4a),
        leaving out low-Pe plateau points (Newtonian, not HB) when ``exclude_low_pe``;
        ``hb_phi_*``: the same fit per phi (mu_c(phi), a(phi): paper Fig. 4b, c);
      * ``eta_H``/``eta_B``: weighted means of eta over the high/low-Pe plateau points per phi;
        ``fit="divergence"``: viscosity_divergence of eta_H(phi);
      * ``eps_c``: Eq. 4 inverted from eta_B with the divergence fit of the ``reference`` system
        (same other coordinates) when that fit is ok, else the group's own (``eps_c_reference``;
        "" when neither is ok); NaN beyond that fit's phi range unless ``extrapolate``.
    ``systematic``: weigh the points by their statistical and systematic errors in quadrature
    (``mu_sys``, ``J_sys``, ``eta_sys``: the stiffness estimate a stored point carries; a point
    without an estimate keeps its statistical error, and the attrs count such points).
    Failed fits have status "failed", the reason in ``message`` and NaN numbers.
    """
    ds = derived(ds)
    errors_note = "statistical (the points' *_err)"
    if systematic:
        ds, errors_note = with_systematic(ds)
    for v in ("mu", "J", "eta"):
        if v not in ds:
            raise ValueError(f"fit_dataset needs a variable {v!r} (has {sorted(ds.data_vars)})")
    ds = ds[[v for v in ("mu", "mu_err", "J", "J_err", "eta", "eta_err") if v in ds]]
    pool = [d for d in POOL_DIMS if d in ds.dims]
    if pool:
        ds = xr.Dataset({k: v for name in ("mu", "J", "eta") for k, v in _pool(ds, name, pool).items()})
    if "phi" not in ds.dims or "Pe" not in ds.dims:
        raise ValueError(f"fit_dataset needs dimensions phi and Pe (has {tuple(ds.dims)})")
    gdims = [d for d in ds.mu.dims if d not in ("phi", "Pe")]
    ds = ds.transpose(*gdims, "phi", "Pe")
    gshape, phi, Pe = tuple(ds.sizes[d] for d in gdims), ds.phi.values, ds.Pe.values
    nphi, npar = phi.size, len(PARAMETERS)
    nan = lambda *s: np.full(gshape + s, np.nan)  # noqa: E731
    txt = lambda *s: np.full(gshape + s, "", dtype=object)  # noqa: E731
    o = {"value": nan(2, npar), "error": nan(2, npar), "hb_phi_value": nan(nphi, npar), "hb_phi_error": nan(nphi, npar)}
    for p in ("", "hb_phi_"):
        s = (2,) if p == "" else (nphi,)
        o.update({p + k: nan(*s) for k in ("chi2", "dof", "reduced_chi2", "p_value", "n_points")})
        o.update({p + "status": txt(*s), p + "message": txt(*s), p + "errors_scaled": np.zeros(gshape + s, bool)})
    o.update({k: nan(nphi) for k in ("eta_H", "eta_H_err", "eta_B", "eta_B_err", "eps_c", "eps_c_err")})
    o["regime"], o["eps_c_reference"] = txt(nphi, Pe.size), txt()
    fits = {}

    def store(p, at, res):
        ok = isinstance(res, FitResult)
        o[p + "status"][at], o[p + "message"][at] = ("ok" if ok else "failed"), ("" if ok else str(res))
        if not ok:
            return
        if res.errors_scaled:
            o[p + "message"][at] = (f"errors scaled by sqrt(reduced chi2 = {res.reduced_chi2:.3g})" if res.weighted
                                    else "unweighted (no errors): errors from the residual scatter")
        for n, v in res.params.items():
            o[p + "value"][at + (PARAMETERS.index(n),)], o[p + "error"][at + (PARAMETERS.index(n),)] = v, res.errors[n]
        for k in ("chi2", "dof", "reduced_chi2", "p_value", "n_points", "errors_scaled"):
            o[p + k][at] = getattr(res, k)

    for g in np.ndindex(gshape):
        sub = {v: ds[v].values[g] for v in ds.data_vars}
        mu_e = sub.get("mu_err")
        eta_e = sub.get("eta_err")
        reg = np.array([classify_regimes(Pe, sub["eta"][i], None if eta_e is None else eta_e[i],
                                         slope_tol=slope_tol, n_sigma=n_sigma) for i in range(nphi)])
        o["regime"][g] = reg
        use = reg != "low_pe_plateau" if exclude_low_pe else np.ones(reg.shape, bool)
        store("", g + (0,), _fit_or_error(herschel_bulkley, sub["J"][use], sub["mu"][use],
                                          None if mu_e is None else mu_e[use]))
        for i in range(nphi):
            store("hb_phi_", g + (i,), _fit_or_error(herschel_bulkley, sub["J"][i][use[i]], sub["mu"][i][use[i]],
                                                       None if mu_e is None else mu_e[i][use[i]]))
        for key, label in (("eta_H", "high_pe_plateau"), ("eta_B", "low_pe_plateau")):
            m = reg == label
            o[key][g], o[key + "_err"][g] = weighted_mean(np.where(m, sub["eta"], np.nan), eta_e, axis=-1)
        fits[g] = _fit_or_error(viscosity_divergence, phi, o["eta_H"][g], None if eta_e is None else o["eta_H_err"][g])
        store("", g + (1,), fits[g])

    sys_ax = gdims.index("system") if "system" in gdims else None
    systems = list(ds.system.values) if sys_ax is not None else []
    for g in np.ndindex(gshape):
        ref = g
        if reference in systems:
            r = g[:sys_ax] + (systems.index(reference),) + g[sys_ax + 1:]
            ref = r if isinstance(fits[r], FitResult) else g
        if isinstance(fits[ref], FitResult):
            o["eps_c_reference"][g] = str(systems[ref[sys_ax]]) if sys_ax is not None else "own"
            o["eps_c"][g], o["eps_c_err"][g] = eps_c_from_viscosity(phi, o["eta_B"][g], fits[ref], o["eta_B_err"][g],
                                                                 extrapolate=extrapolate)

    G = tuple(gdims)
    dims = {"value": G + ("fit", "parameter"), "error": G + ("fit", "parameter"), "regime": G + ("phi", "Pe"),
            "hb_phi_value": G + ("phi", "parameter"), "hb_phi_error": G + ("phi", "parameter"), "eps_c_reference": G}
    data = {k: (dims.get(k, G + (("phi",) if k.startswith(("hb_phi_", "eta_", "eps_")) else ("fit",))),
                v.astype(str) if v.dtype == object else v) for k, v in o.items()}
    coords = {d: ds[d].values for d in gdims} | {"fit": ["hb", "divergence"], "parameter": list(PARAMETERS),
                                                  "phi": phi, "Pe": Pe}
    out = xr.Dataset(data, coords=coords)
    for k in ("eta_H", "eta_B", "eta_H_err", "eta_B_err"):
        out[k].attrs.update(units="1", long_name=f"{k[:5]} plateau viscosity eta/eta_f" + (" (error)" * ("err" in k)))
    out["eps_c"].attrs.update(units="d", long_name="cut-off eps_c from paper Eq. 4")
    out.attrs.update(
        errors=errors_note,
        hb_model="mu = mu_c + a J^nu (paper Eq. 3), linear in mu, J errors neglected",
        divergence_model="eta_H = A (phi_J - phi)^-beta, fitted as ln eta with err eta_err/eta",
        weighting="1/err^2; covariance scaled by the reduced chi2 when it exceeds 1 (see message)",
        plateaus=f"classify_regimes(slope_tol={slope_tol}, n_sigma={n_sigma}); plateau eta = inverse-variance mean",
        hb_points="all points except the low-Pe plateau" if exclude_low_pe else "all points",
        eps_c=f"paper Eq. 4 inverted from eta_B with the {reference!r} system's eta_H fit when ok, else its own")
    return out


def unconstrained(values: dict[str, tuple[float, float]], n_points: int) -> str:
    """Why a fit's parameters say nothing ('' when they do): fewer than one degree of freedom per
    parameter, or a parameter whose error is as large as its value (not resolved at 1 sigma)."""
    npar = len(values)
    why = []
    if n_points - npar < npar:
        why.append(f"{n_points} points for {npar} parameters (fewer than one degree of freedom per parameter)")
    loose = [n for n, (v, e) in values.items() if not (np.isfinite(e) and abs(v) > e)]
    if loose:
        why.append(f"{', '.join(loose)} not resolved at 1 sigma")
    return "; ".join(why)


def format_fits(fit_ds: xr.Dataset) -> str:
    """A short text table of the fits in a fit_dataset result, e.g. 'mu_c = 0.041 ± 0.003'."""
    gdims = [d for d in fit_ds.status.dims if d != "fit"]
    lines = []
    for g in np.ndindex(tuple(fit_ds.sizes[d] for d in gdims)):
        sub = fit_ds.isel(dict(zip(gdims, g)))
        label = ", ".join(f"{d}={sub[d].item()}" for d in gdims) or "all"
        for f, model in (("hb", HB), ("divergence", DIV)):
            s = sub.sel(fit=f)
            if s.status.item() != "ok":
                lines.append(f"{label:24s} {f:10s} failed: {s.message.item()}")
                continue
            names = _NAMES[model]
            vals = {n: (s.value.sel(parameter=n).item(), s.error.sel(parameter=n).item()) for n in names}
            pars = ", ".join(f"{n} = {pm(*vals[n])}" for n in names)
            warn = unconstrained(vals, int(s.n_points.item()))
            lines.append(f"{label:24s} {f:10s} {pars}; chi2/dof = {s.reduced_chi2.item():.3g} "
                         f"(n = {int(s.n_points.item())})" + (f" [{s.message.item()}]" if s.message.item() else "")
                         + (f" [UNCONSTRAINED: {warn}]" if warn else ""))
        eps = [f"{p:.3g}: {pm(v, e)}" for p, v, e in zip(sub.phi.values, sub.eps_c.values, sub.eps_c_err.values)
               if np.isfinite(v)]
        if eps:
            lines.append(f"{label:24s} eps_c/d    " + "; ".join(f"phi={t}" for t in eps)
                         + f" (eta_H of {sub.eps_c_reference.item()})")
    return "\n".join(lines)
