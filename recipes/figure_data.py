"""Combining the recipes' sweeps into figure data: summary grids joined along Pe and phi, and
the Newtonian plateaus with the laws fitted to them (the viscosity divergence, paper Eq. 4)."""
from __future__ import annotations

import math

import numpy as np
import xarray as xr
from rheosim.analysis.fits import as_fit, failed, fit_curve, linear_fit, try_fit, with_systematic
from rheosim.analysis.rheology import LINEAR, FitError, FitResult
from rheosim.analysis.rigid_limit import fit_dt_limit

from . import shared

# ------------------------------------------------------------------------------ combining data
SUMMARY = ("tau", "P", "mu", "J", "eta", "N1", "max_overlap", "kn", "wall_time_s")


def pick(ds: xr.Dataset, names=SUMMARY) -> xr.Dataset:
    """The summary variables (with their _err and, where the stiffness study gives one, their
    _sys: the systematic-error estimate) that a figure keeps."""
    keep = [v for n in names for v in (n, f"{n}_err", f"{n}_sys") if v in ds.data_vars]
    return ds[keep]


HARD_DIM = "hd_dt"  # the time steps of a hard-disk point's runs [eta_f d^3/kT]
ADDED = {"wall_time_s": "sum", "max_overlap": "max"}  # summaries of a point's runs that are not extrapolated


def _dt_limit(values, errors, dts, law):
    """(limit, its error, chi^2) of one point's runs at ``dts`` (NaN where a run is missing). The
    error is scaled by sqrt(chi^2/dof) where that exceeds 1: runs that scatter beyond their errors
    about the law widen the limit's error instead of passing unnoticed."""
    ok = np.isfinite(values) & np.isfinite(errors) & (errors > 0)
    if ok.sum() < 3:
        return math.nan, math.nan, math.nan
    fit = fit_dt_limit(np.asarray(dts)[ok], values[ok], errors[ok], law)
    scale = math.sqrt(max(1.0, fit.chi2 / fit.dof)) if fit.dof > 0 else 1.0
    return fit.q_inf, fit.q_inf_err * scale, fit.chi2


def hard_disk_limit(inputs, keys: list[str], names=SUMMARY) -> xr.Dataset:
    """The points of the hard-disk sweeps ``keys`` (one per dt, shared.pe_scan) at dt -> 0.

    Each summary q with an error is fitted by q(dt) = q_0 + c dt^(1/2) (fit_dt_limit 'sqrt', the
    collision step's bias: docs/hard_disks.md) through the point's runs: q = q_0, q_err its error
    (scaled by sqrt(chi^2/dof) where that exceeds 1).
    q_sys is |q_0(1/2) - q_0(0.4)|, the spread between the exponent 1/2 and the 0.4 measured in
    dense states at rest: the law's systematic error. q_dt_chi2 is the fit's chi^2 (1 dof), and
    q_at_dt the runs themselves along ``hd_dt``. wall_time_s is the runs' sum, max_overlap
    their largest; ``hard_disk`` is True on every point."""
    dts = [float(inputs.store(k).sweep.base["integrator"]["dt"]) for k in keys]
    runs = xr.concat([pick(inputs.grid(k), names) for k in keys], dim=xr.Variable(HARD_DIM, dts), join="outer")
    out = xr.Dataset(coords={c: runs[c] for c in runs.coords if c != HARD_DIM})
    for q in names:
        if q in ADDED and q in runs:
            out[q] = getattr(runs[q], ADDED[q])(HARD_DIM, skipna=False)
            continue
        if q not in runs or f"{q}_err" not in runs:
            continue
        fits = {law: xr.apply_ufunc(_dt_limit, runs[q], runs[f"{q}_err"], input_core_dims=[[HARD_DIM], [HARD_DIM]],
                                    output_core_dims=[[], [], []], vectorize=True, kwargs={"dts": dts, "law": law})
                for law in ("sqrt", "dense")}
        lim, err, chi2 = fits["sqrt"]
        units = runs[q].attrs.get("units", "")
        out[q] = lim.assign_attrs(units=units, long_name=f"{q} of hard disks at dt -> 0 (dt^1/2 fit)")
        out[f"{q}_err"] = err.assign_attrs(units=units)
        out[f"{q}_sys"] = abs(lim - fits["dense"][0]).assign_attrs(
            units=units, long_name=f"systematic error of {q} from the dt law (exponent 1/2 against 0.4)")
        out[f"{q}_dt_chi2"] = chi2.assign_attrs(units="1", long_name=f"chi^2 of the dt^1/2 fit of {q} (1 dof)")
        out[f"{q}_at_dt"] = runs[q].assign_attrs(units=units, long_name=f"{q} of each hard-disk run, by its dt")
    out["hard_disk"] = xr.full_like(out[next(q for q in names if q in out)], True, dtype=bool).assign_attrs(
        long_name="point from hard disks (heyes_melrose) at dt -> 0, not soft contacts")
    return _transfer_bias(out, runs)


# The observables whose dt bias a point without its own ladder takes as a ratio from a laddered
# neighbour (all positive; N1 changes sign and is left NaN there).
TRANSFERRED = ("tau", "P", "mu", "J", "eta")
# The relative systematic error of that transfer in q_0: the largest difference of the relative
# bias r(dt = 1e-3) between a Pe below 0.01 (3e-3, 1e-3) and 0.01, or its error where that is larger,
# over 1 - r: phi = 0.73, Pe = 1e-3 (0.048 +- 0.027 over 1 - 0.070: 0.051; the others 0.023-0.035)
# (docs/hard_disk_bias_transfer.json; docs/validation.md, "Brownian hard disks", the dt bias at low
# Pe; tests/test_hard_disk_bias_transfer.py holds it to it).
TRANSFER_SYS = 0.052


def _transfer_bias(out: xr.Dataset, runs: xr.Dataset) -> xr.Dataset:
    """Points run at the coarsest dt only (below shared.Params.hard_ladder_min_pe) at dt -> 0.

    For each system and phi the reference is the lowest-Pe point with its own limit (a ladder of
    runs). A point below it with a run at the coarsest dt but no limit gets
    q_0 = q(dt_0) K, K = q_0/q(dt_0) of the reference: the relative dt bias carried down in Pe,
    which holds where the bias is set by the near-contact structure that low Pe leaves as at rest
    (measured: docs/hard_disk_bias_transfer.json). q_err combines the point's and K's errors;
    q_sys the reference's relative law systematic and TRANSFER_SYS. ``hd_reference_Pe`` is the
    reference's Pe on such points (NaN on points with their own ladder)."""
    if "Pe" not in out.dims:
        return out
    coarse = runs.isel({HARD_DIM: int(np.argmax(runs[HARD_DIM].values))})
    order = np.argsort(out.Pe.values)
    pe = out.Pe.values[order]
    ref_pe = None
    for q in TRANSFERRED:
        if q not in out or f"{q}_sys" not in out:
            continue
        dims = [d for d in out[q].dims if d != "Pe"] + ["Pe"]
        lim, err, sys_ = (out[v].transpose(*dims).values[..., order].copy() for v in (q, f"{q}_err", f"{q}_sys"))
        q1, e1 = (coarse[v].transpose(*dims).values[..., order] for v in (q, f"{q}_err"))
        if ref_pe is None:
            ref_pe, ref_dims = np.full(lim.shape, np.nan), dims
        for idx in np.ndindex(lim.shape[:-1]):
            have = np.isfinite(lim[idx])
            if not have.any():
                continue
            r = int(np.argmax(have))  # the lowest laddered Pe
            k = lim[idx][r] / q1[idx][r]
            k_rel = math.hypot(err[idx][r] / lim[idx][r], e1[idx][r] / q1[idx][r])
            sys_rel = math.hypot(sys_[idx][r] / abs(lim[idx][r]), TRANSFER_SYS)
            below = ~have & np.isfinite(q1[idx]) & (pe < pe[r])
            lim[idx][below] = q1[idx][below] * k
            err[idx][below] = np.abs(lim[idx][below]) * np.hypot(e1[idx][below] / q1[idx][below], k_rel)
            sys_[idx][below] = np.abs(lim[idx][below]) * sys_rel
            ref_pe[idx][below] = pe[r]
        back = np.argsort(order)
        for v, a in ((q, lim), (f"{q}_err", err), (f"{q}_sys", sys_)):
            out[v] = xr.DataArray(a[..., back], dims=dims, coords={d: out[d] for d in dims}).transpose(
                *out[v].dims).assign_attrs(out[v].attrs)
    if ref_pe is not None:
        out["hd_reference_Pe"] = xr.DataArray(ref_pe[..., np.argsort(order)], dims=ref_dims,
                                              coords={d: out[d] for d in ref_dims}).assign_attrs(
            units="1", long_name="Pe of the laddered point whose dt bias this point takes (NaN: its own ladder)")
        transferred = np.isfinite(out["hd_reference_Pe"])
        for v in ADDED:  # such a point's cost and overlaps are its one run's
            if v in out and v in coarse:
                out[v] = xr.where(transferred, coarse[v], out[v]).assign_attrs(out[v].attrs)
    return out


def grid(inputs, key: str, names=SUMMARY) -> xr.Dataset:
    """The summary grid of a sweep, or of a Pe scan split by pe_scan (its parts joined along Pe;
    hard-disk parts, one sweep per dt, taken to dt -> 0 by :func:`hard_disk_limit`). A scan with
    a hard-disk part has ``hard_disk`` (False on its soft-contact points)."""
    keys = [k for k in inputs.keys() if k == key or k in (f"{key}_lowpe", f"{key}_highpe")]
    hard = sorted((k for k in inputs.keys() if k.startswith(f"{key}_{shared.HARD_PART}")),
                  key=lambda k: int(k.rsplit(shared.HARD_PART, 1)[1]))
    if not keys and not hard:
        raise KeyError(f"no sweep {key!r} among {inputs.keys()}")
    parts = [pick(inputs.grid(k), names) for k in keys]
    if hard:
        parts = [p.assign(hard_disk=xr.full_like(p[next(iter(p.data_vars))], False, dtype=bool)) for p in parts]
        limit = hard_disk_limit(inputs, hard, names)
        extra = [v for v in limit.data_vars if v not in parts[0]] if parts else []
        parts.append(limit.drop_vars(extra))
    out = xr.concat(parts, dim="Pe").sortby("Pe") if len(parts) > 1 else parts[0]
    if hard and len(parts) > 1:
        out = xr.merge([out, limit[extra]], join="outer", combine_attrs="drop_conflicts")
    out.attrs = {}
    return with_systematic_check(out)


CHECKED = ("tau", "P", "mu")  # the observables whose systematic error a point is checked for


def with_systematic_check(ds: xr.Dataset) -> xr.Dataset:
    """``systematic_check`` per point: 0 where tau, P and mu each have a systematic estimate (_sys:
    stiffness, or the hard disks' dt law and transfer) below half their statistical error, 1 where
    one is at or above half (the point's systematic error is not negligible: a fit must carry it),
    2 where one has no estimate; NaN-valued (missing) points are 2 as well. The issue's target:
    every full-mode point at 0, or flagged."""
    have = [q for q in CHECKED if q in ds and f"{q}_err" in ds]
    if not have:
        return ds
    big = xr.zeros_like(ds[have[0]], dtype=bool)
    unknown = xr.zeros_like(big)
    for q in have:
        err = ds[f"{q}_err"]
        sys_ = ds[f"{q}_sys"] if f"{q}_sys" in ds else xr.full_like(err, np.nan)
        unknown = unknown | ~np.isfinite(sys_) | ~np.isfinite(err)
        big = big | (sys_ >= 0.5 * err)
    check = xr.where(unknown, 2, xr.where(big, 1, 0)).astype(np.int8)
    ds["systematic_check"] = check.assign_attrs(
        flag_values=np.array([0, 1, 2], dtype=np.int8),
        flag_meanings="sys_below_half_err sys_at_or_above_half_err sys_not_estimated",
        long_name=f"systematic error of {', '.join(have)} against half the statistical error")
    return ds


def systematic_lines(data: xr.Dataset) -> list[str]:
    """Per system, how many of its done points have each ``systematic_check`` value."""
    if "systematic_check" not in data:
        return []
    lines = ["Systematic error of tau, P, mu against half the statistical error (systematic_check), per system:"]
    for s in data.system.values:
        c = data.systematic_check.sel(system=s).values
        done = np.isfinite(data.mu.sel(system=s).values)
        n = [int(((c == v) & done).sum()) for v in (0, 1, 2)]
        if done.any():
            lines.append(f"  {s}: {n[0]} below half, {n[1]} at or above half (flagged), {n[2]} not estimated, "
                         f"of {int(done.sum())} points")
    return lines


def brownian_grid(inputs) -> xr.Dataset:
    """The Brownian points of brownian_pair and brownian_map as one (system, phi, Pe) grid."""
    parts = [grid(inputs, k) for k in ("brownian_pair", "brownian_map")
             if any(x.startswith(k) for x in inputs.keys())]
    out = xr.concat(parts, dim="phi").sortby("phi") if len(parts) > 1 else parts[0]
    out.attrs = {}
    return out


GK = ("eta_gk", "G_inf", "t_gk", "P")


def gk_grid(inputs) -> xr.Dataset | None:
    """The Green-Kubo eta_B of the brownian_gk sweeps (one per phi) on phi: eta_B_gk, G_inf, t_gk,
    P0 with their errors, eta_B_gk_sys (NaN: not estimated), gk_replicas (the independent runs behind each), eta_gk_scatter (the
    replicas' own standard error of their mean: NaN for one run) and gk_warning (the estimator's
    warning, "" for none); None when the inputs hold none. A sweep of several replicas (a seed
    axis, shared.gk_replicas) is pooled by pooled_gk."""
    keys = sorted(k for k in inputs.keys() if k.startswith("brownian_gk_"))
    if not keys:
        return None
    parts = []
    for k in keys:
        g = inputs.grid(k).sel(system="brownian", drop=True).isel(Pe=0, drop=True)
        if "seed" in g.dims:
            parts.append(pooled_gk(inputs, k, g))
            continue
        phi = float(g.phi.values[0])
        run = inputs.run(k, {"system": "brownian", "phi": phi, "Pe": 0.0}) if np.isfinite(g.eta_gk).all() else None
        warning = run.eta_gk.attrs.get("error_warning", "") if run is not None and "eta_gk" in run else ""
        parts.append(pick(g, GK).assign(gk_replicas=xr.where(np.isfinite(g.eta_gk), 1, 0),
                                        eta_gk_scatter=xr.full_like(g.eta_gk, np.nan),
                                        gk_warning=("phi", np.array([warning], dtype=object))))
    out = xr.concat(parts, dim="phi").sortby("phi")
    names = {"eta_gk": "eta_B_gk", "eta_gk_err": "eta_B_gk_err", "P": "P0_gk", "P_err": "P0_gk_err"}
    out = out.rename({k: v for k, v in names.items() if k in out})
    # the hard disks' dt systematic is not resolved at the estimates' 9-30 % (docs/figures.md,
    # Fig. 3), nor the soft (quick) points' stiffness one: NaN, and so flagged as not estimated,
    # rather than a number no run supports
    out["eta_B_gk_sys"] = xr.full_like(out.eta_B_gk, np.nan).assign_attrs(
        long_name="systematic error of eta_B_gk (time step for hard disks, stiffness for soft contacts): not estimated")
    out.attrs = {}
    return out


def pooled_gk(inputs, key: str, g: xr.Dataset) -> xr.Dataset:
    """One Green-Kubo point from its replicas (the points of sweep ``key`` along ``seed``): their
    A C(t) pooled lag by lag (multiple_tau.pooled_result; A the stress region's area) and
    integrated as one run of their summed length T, so that the noise floor, the cut-off and the
    error are the pooled run's (docs/examples/make_validation_gk.py pools its replicas the same
    way, and finds their scatter consistent with the pooled error: docs/validation.md).

    * Only a whole point is pooled: while a replica is not done, or holds no correlator (a point
      restored from a summary record has none; a carry file keeps it), the point is NaN and
      gk_replicas counts the replicas that could be pooled.
    * eta_gk_scatter: the replicas' own eta_gk, standard error of their mean, beside the pooled
      error (not folded into it: each replica cuts its integral at its own, higher noise floor).
    * gk_warning: the estimator's, and where the integral's effective range exceeds a tenth of one
      replica's length (the lags reach no further than a replica), that.
    * P: the inverse-variance mean of the replicas'."""
    from rheosim.analysis.green_kubo import green_kubo
    from rheosim.analysis.sweep_fits import weighted_mean
    from rheosim.plugins.observers.multiple_tau import pooled_result
    from rheosim.plugins.observers.stress_correlation import StressCorrelation, correlator_from_dataset
    from rheosim.results.io import spec_of

    phi = float(g.phi.values[0])
    results, obs = [], None
    for s in g.seed.values:
        ds = inputs.run(key, {"system": "brownian", "phi": phi, "Pe": 0.0, "seed": int(s)})
        if ds is None or "gk_C" not in ds or not np.isfinite(float(ds.G_inf.squeeze())):
            continue
        spec = spec_of(ds)
        results.append(correlator_from_dataset(ds, float(spec["system"]["kT"])))
        obs = StressCorrelation(**next(o for o in spec["observers"] if o["kind"] == "stress_correlation"))
    out = xr.full_like(pick(g.isel(seed=0, drop=True), GK), np.nan)  # the single run's variables
    out["eta_gk_scatter"] = xr.full_like(out.eta_gk, np.nan)
    out["gk_replicas"] = xr.full_like(out.eta_gk, len(results), dtype=int)
    out["gk_warning"] = ("phi", np.array([""], dtype=object))
    if len(results) < g.seed.size:
        out["gk_warning"].values[0] = f"{len(results)} of {g.seed.size} replicas with a correlator: not pooled"
        return out
    pooled = pooled_result(results)  # A C(t) over every replica's products
    tau_s, kT = results[0]["tau_s"], results[0]["kT"]
    T = pooled["n"] * tau_s
    gk = green_kubo(pooled["lag"] * tau_s, pooled["C"], T, 1.0, kT, noise_sigmas=obs.noise_sigmas)
    t_replica = min(r["n"] for r in results) * tau_s
    warning = gk.warning
    if not warning and gk.t_eff > 0.1 * t_replica:
        warning = f"a replica is only {t_replica / gk.t_eff:.0f} times the integral's range: lengthen the replicas"
    own = g.eta_gk.values.reshape(-1)
    p, p_err = weighted_mean(g.P.values.reshape(-1), g.P_err.values.reshape(-1))
    for v, val in (("eta_gk", gk.eta), ("eta_gk_err", gk.eta_err), ("G_inf", gk.G_inf),
                   ("G_inf_err", gk.G_inf_err), ("t_gk", gk.t_cut), ("t_gk_err", 0.0), ("P", float(p)),
                   ("P_err", float(p_err)), ("eta_gk_scatter", float(np.std(own, ddof=1) / math.sqrt(own.size)))):
        if v in out:
            out[v].values[...] = val
    out["gk_warning"].values[0] = warning
    return out


def deviation_note(value: float, err: float, ref: float, ref_err: float, what: str) -> str:
    """", +1.2 sigma from <what>": (value - ref) over the two errors combined in quadrature; "" where
    either value or error is missing (a second estimate set beside a first, e.g. Green-Kubo beside
    the sheared plateau)."""
    sigma = math.hypot(err, ref_err)
    if not all(math.isfinite(x) for x in (value, ref, sigma)) or sigma <= 0:
        return ""
    return f", {(value - ref) / sigma:+.1f} sigma from {what}"


def union(*parts: xr.Dataset) -> xr.Dataset:
    """Grids of different systems on the union of their coordinates (NaN where a system has no point)."""
    out = xr.concat(list(parts), dim="system", join="outer", combine_attrs="drop")
    return out.sortby("phi").sortby("Pe")


# --------------------------------------------------------------- Newtonian plateaus and Eq. 4
def plateau_laws(data: xr.Dataset, system: str = "brownian", n_curve: int = 200):
    """The Newtonian plateaus of one system's eta(phi, Pe) grid and the laws fitted to them.

    * eta_B, eta_H: inverse-variance means of eta over the low-/high-Pe plateau points of each
      phi (rheology.fit_dataset, plateaus by classify_regimes);
    * eta_H_sys: the systematic error of eta_H, the same weighted mean of its plateau points'
      eta_sys (one cause shared by the points: they move together; NaN if one has none);
    * eta_H = A (phi_J - phi)^-beta fitted with beta = 2 (the paper's law, drawn) and free, with
      their systematic errors from eta_H_sys (analysis.fits.with_systematic);
    * eps_c(phi) from paper Eq. 4, eta_B(phi) = eta_H((1 + eps_c/d)^2 phi), inverted with the
      beta = 2 law (NaN where (1 + eps_c)^2 phi falls outside the phi range of that fit), and a
      straight line through those points (a constant when fewer than three);
    * eta_B drawn from Eq. 4 with that line: eta_H((1 + eps_c(phi))^2 phi).

    Returns (Dataset on phi and phi_curve, [FitResult, ...]).
    """
    from rheosim.analysis.rheology import eps_c_from_viscosity, viscosity_divergence
    from rheosim.analysis.sweep_fits import fit_dataset

    fd = fit_dataset(data.sel(system=[system])).sel(system=system)
    phi = fd.phi.values
    out = xr.Dataset(coords={"phi": phi})
    for k in ("eta_B", "eta_B_err", "eta_H", "eta_H_err"):
        out[k] = ("phi", fd[k].values, fd[k].attrs)
    out["regime"] = (("phi", "Pe"), fd.regime.values.astype(object))
    out = out.assign_coords(Pe=fd.Pe.values)
    if "hard_disk" in data:  # which plateaus come from hard-disk points (dt -> 0) alone
        hard = (data.hard_disk.sel(system=system).fillna(0) == 1).reindex(phi=phi, Pe=fd.Pe.values, fill_value=False)
        for side, var in (("low_pe_plateau", "eta_B"), ("high_pe_plateau", "eta_H")):
            on = out.regime == side
            n_on = on.sum("Pe")
            out[f"{var}_hard_disk"] = ((n_on > 0) & ((on & hard.transpose(*on.dims)).sum("Pe") == n_on)).assign_attrs(
                long_name=f"{var}: every point of its plateau is the hard-disk dt -> 0 limit (else soft contacts "
                          "in part or in all)")
    out["eta_H_sys"] = ("phi", _plateau_systematic(data, system, out, "high_pe_plateau"),
                        {"long_name": "systematic error of eta_H (its plateau points' eta_sys, weighted as eta_H)"})
    fits = []
    raw = {}
    for label, beta in (("eta_H divergence (beta = 2)", 2.0), ("eta_H divergence (beta free)", None)):
        try:
            raw[label] = viscosity_divergence(phi, out.eta_H.values, out.eta_H_err.values, beta=beta)
        except (FitError, ValueError) as err:
            fits.append(failed(label, "viscosity_divergence", err))
            continue

        def refit(eta, label=label, beta=beta):
            return try_fit(label, "viscosity_divergence", viscosity_divergence, phi, eta, out.eta_H_err.values, beta=beta)

        fits.append(with_systematic(as_fit(label, "viscosity_divergence", raw[label]), refit,
                                    {"eta": (out.eta_H.values, out.eta_H_sys.values)}))
    law = raw.get("eta_H divergence (beta = 2)")
    eps = eps_err = np.full(phi.shape, np.nan)
    if law is not None:
        eps, eps_err = eps_c_from_viscosity(phi, out.eta_B.values, law, out.eta_B_err.values)
    out["eps_c"] = ("phi", eps, {"units": "d", "long_name": "eps_c from paper Eq. 4 (viscosity matching)"})
    out["eps_c_err"] = ("phi", eps_err, {"units": "d", "long_name": "standard error of eps_c"})
    line = linear_fit("eps_c(phi) line (Eq. 4 points)", phi, eps, eps_err)
    ok = np.isfinite(eps) & np.isfinite(eps_err) & (eps_err > 0)
    if not line.ok and ok.any():
        w = 1.0 / eps_err[ok] ** 2
        m = float((w * eps[ok]).sum() / w.sum())
        line = FitResult(params={"intercept": m, "slope": 0.0}, errors={"intercept": float(w.sum() ** -0.5), "slope": 0.0},
                         n_points=int(ok.sum()), model=LINEAR, label=line.label,
                         message=f"constant (weighted mean): {int(ok.sum())} point(s), a line needs 3")
    fits.append(line)
    lo = float(np.nanmin(phi)) if phi.size else 0.5
    hi = law.params["phi_J"] if law is not None else float(np.nanmax(phi))
    curve = np.linspace(lo, hi - 1e-4 * max(hi - lo, 1e-3), n_curve)
    out = out.assign_coords(phi_curve=("phi_curve", curve, {"long_name": "phi of the drawn laws"}))
    h2 = get_from(fits, "eta_H divergence (beta = 2)")
    out["eta_H_law"] = ("phi_curve", fit_curve(h2, curve), {"long_name": "eta_H = A (phi_J - phi)^-2 (fit)"})
    out["eta_H_law_free"] = ("phi_curve", fit_curve(get_from(fits, "eta_H divergence (beta free)"), curve),
                             {"long_name": "eta_H = A (phi_J - phi)^-beta (beta free)"})
    eps_line = fit_curve(line, curve)
    out["eps_c_line"] = ("phi_curve", eps_line, {"units": "d", "long_name": "eps_c(phi), straight line"})
    out["eta_B_eq4"] = ("phi_curve", fit_curve(h2, (1.0 + eps_line) ** 2 * curve),
                        {"long_name": "eta_B from Eq. 4: eta_H((1 + eps_c(phi))^2 phi)"})
    return out, fits


def _plateau_systematic(data: xr.Dataset, system: str, out: xr.Dataset, side: str) -> np.ndarray:
    """Per phi, the inverse-variance weighted mean of eta_sys over the points of one plateau
    (``side``: out.regime), weighted as the plateau's eta is; NaN where a point has no estimate
    or the grid has no eta_sys."""
    res = np.full(out.sizes["phi"], np.nan)
    if "eta_sys" not in data or "eta_err" not in data:
        return res
    sel = dict(phi=out.phi.values, Pe=out.Pe.values)
    sys_ = data.eta_sys.sel(system=system).reindex(**sel).transpose("phi", "Pe").values
    err = data.eta_err.sel(system=system).reindex(**sel).transpose("phi", "Pe").values
    eta = data.eta.sel(system=system).reindex(**sel).transpose("phi", "Pe").values
    # the plateau's points as its mean takes them (finite eta with a positive finite error)
    on = (out.regime.transpose("phi", "Pe").values == side) & np.isfinite(eta) & np.isfinite(err) & (err > 0)
    for i in range(res.size):
        m = on[i]
        if m.any() and np.isfinite(sys_[i][m]).all():
            w = 1.0 / err[i][m] ** 2
            res[i] = float((w * sys_[i][m]).sum() / w.sum())
    return res


def get_from(fits: list, label: str):
    for f in fits:
        if f.label == label:
            return f
    return None


def kt_of(inputs, key: str) -> float:
    k = next(x for x in inputs.keys() if x.startswith(key))
    return float(inputs.store(k).sweep.base["system"]["kT"])
