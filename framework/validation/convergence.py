"""Error against run time: vary dt, integrator (and N, k_n/P, ...) and report work-precision.

``rheosim converge scene.toml --out conv.zarr`` runs the scene as a sweep (resumable, in
parallel) over ``integrator.kind`` x ``integrator.dt_fraction`` (plus any extra axes), then:

* **systematic error**: per observable q (tau, P, mu) and per value of the other axes, a
  weighted joint fit q(dt, k) = q0 + c_k dt^p_k + c'_k dt^(p_k+1) over every integrator k, with
  p_k its weak order (Euler-Maruyama and Leimkuhler-Matthews 1, Heun 2; the second term only
  with 4 or more dt); q0 is the dt -> 0 reference and |q - q0| the systematic error of each
  run, with its uncertainty;
* **statistical error** of prefixes of each run's production (1/8, 1/4, 1/2, all of it), so
  the run length is a fourth axis at no extra cost, and the wall-clock seconds each prefix took
  (NaN where the block-averaging estimate is flagged unconverged: too short to trust);
* **work-precision**: total error sqrt(sys^2 + stat^2) against wall seconds, one curve per
  integrator and dt, written as a Dataset and a picture;
* the largest dt (as dt_fraction of zeta/k_n) keeping the fitted systematic error under 1 % of
  |q0| for P and tau (each coefficient replaced by |c| + 2 sigma when not resolved: a bound).
"""
from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import xarray as xr

from rheosim.core.statistics import mean_with_error, ratio_with_error
from rheosim.core.registry import components
from rheosim.scene.specs import SpecError
from rheosim.results.store import SweepStore
from rheosim.scene.sweep import parse_sweep

QUANTITIES = ("tau", "P", "mu")
FRACTIONS = (0.125, 0.25, 0.5, 1.0)


def weak_order(kind: str) -> int:
    """Weak order of an integrator: what it declares (``Integrator.weak_order``)."""
    return int(components("integrator")[kind].weak_order)


def convergence_sweep(scene: dict, integrators, dt_fractions, extra_axes: dict | None = None,
                      name: str = "converge"):
    """The sweep of ``scene`` over integrators x dt_fractions (x extra axes)."""
    base = copy.deepcopy(scene)
    base.setdefault("integrator", {"kind": integrators[0]})
    if not isinstance(base["integrator"], dict):
        raise SpecError(f"integrator: expected a table (kind = ..., dt_fraction = ...), got {base['integrator']!r}")
    base["integrator"] = {"kind": base["integrator"].get("kind", integrators[0]),
                          "dt_fraction": float(dt_fractions[0])}
    grid = {"integrator.kind": list(integrators), "integrator.dt_fraction": [float(f) for f in dt_fractions]}
    grid.update(extra_axes or {})
    return parse_sweep({"name": name, "base": base, "grid": grid,
                        "names": {"integrator.kind": "integrator"}})


def _prefix_errors(run: xr.Dataset) -> dict[str, np.ndarray]:
    """Statistical errors of tau, P, mu over production prefixes (FRACTIONS)."""
    tau = np.asarray(run.tau_series.values).ravel()
    p = np.asarray(run.P_series.values).ravel()
    out = {q: np.full(len(FRACTIONS), np.nan) for q in QUANTITIES}

    def trusted(est) -> float:  # an error the estimator flags (too few samples, unconverged) is left out
        return float(est.stderr) if ":" not in est.method else math.nan

    for k, f in enumerate(FRACTIONS):
        m = int(len(tau) * f)
        if m < 32:
            continue
        out["tau"][k] = trusted(mean_with_error(tau[:m]))
        out["P"][k] = trusted(mean_with_error(p[:m]))
        out["mu"][k] = trusted(ratio_with_error(tau[:m], p[:m]))
    return out


def _fit_reference(dt, kinds, q, err):
    """Weighted least squares q = q0 + sum_k [c_k dt^p_k + c'_k dt^(p_k+1)] (the next-order term
    only for integrators with at least 4 points); returns q0, its error and, per integrator,
    the list of (coefficient, error, power). Errors are scaled by sqrt(chi2/dof) when that is > 1."""
    good = np.isfinite(q) & np.isfinite(err) & (err > 0)
    kinds = np.asarray(kinds)[good]
    ks = sorted(set(kinds))
    dt, q, err = dt[good], q[good], err[good]
    cols, labels = [np.ones(good.sum())], [None]
    for k in ks:
        p = weak_order(k)
        mine = kinds == k
        powers = [p, p + 1] if mine.sum() >= 4 else [p]
        for power in powers:
            cols.append(np.where(mine, dt**power, 0.0))
            labels.append((k, power))
    if good.sum() < len(cols) + 1:
        return math.nan, math.nan, {}
    A = np.stack(cols, axis=1)
    w = 1.0 / err
    scale_cols = np.abs(A).max(axis=0)  # conditioning: dt^p spans decades
    Aw = A * w[:, None] / scale_cols
    coef, *_ = np.linalg.lstsq(Aw, q * w, rcond=None)
    cov = np.linalg.inv(Aw.T @ Aw)
    coef = coef / scale_cols
    cov = cov / np.outer(scale_cols, scale_cols)
    resid = (q - A @ coef) * w
    dof = len(q) - len(coef)
    cov = cov * (max(1.0, float(resid @ resid) / dof) if dof > 0 else 1.0)
    terms: dict[str, list] = {k: [] for k in ks}
    for i, lab in enumerate(labels[1:], start=1):
        terms[lab[0]].append((float(coef[i]), float(math.sqrt(cov[i, i])), lab[1]))
    return float(coef[0]), float(math.sqrt(cov[0, 0])), terms


def _dt_for(target: float, terms: list) -> float:
    """Largest dt with sum_j b_j dt^p_j <= target, b_j = |c_j| if resolved (> 2 sigma), else |c_j| + 2 sigma."""
    bounds = [(abs(c) if abs(c) > 2 * ce else abs(c) + 2 * ce, p) for c, ce, p in terms]
    if all(b == 0 for b, _ in bounds):
        return math.inf
    lo, hi = 0.0, 1.0
    while sum(b * hi**p for b, p in bounds) < target and hi < 1e6:
        hi *= 2
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sum(b * mid**p for b, p in bounds) < target else (lo, mid)
    return lo


def analyse(store_path: str | Path) -> xr.Dataset:
    """Systematic and statistical errors, wall times and the 1 % dt of a convergence store."""
    st = SweepStore.open(store_path)
    ds = st.dataset().load()
    zeta_over_k = (ds.dt / ds.dt_fraction).where(ds.status == 1)  # dt = dt_fraction zeta/k
    other = [d for d in ds.status.dims if d not in ("integrator", "dt_fraction")]
    shape = ds.status.shape + (len(FRACTIONS),)
    stat = {q: np.full(shape, np.nan) for q in QUANTITIES}
    wall = np.full(shape, np.nan)
    for p in st.points:
        if int(ds.status.values[p.index]) != 1:
            continue
        run = st.run_dataset(p.key)
        errs = _prefix_errors(run)
        for q in QUANTITIES:
            stat[q][p.index] = errs[q]
        # production seconds only: compilation and equilibration are not the integrator's cost
        wall[p.index] = float(run.attrs["production_wall_time_s"]) * np.array(FRACTIONS)
    dims = list(ds.status.dims) + ["fraction"]
    out = xr.Dataset(coords={**{d: ds[d] for d in ds.status.dims}, "fraction": ("fraction", list(FRACTIONS))})
    out["wall_time_s"] = (dims, wall, {"long_name": "wall-clock seconds of this production prefix", "units": "s"})
    ref_dims = other + ["quantity"]
    ref_shape = tuple(ds.sizes[d] for d in other) + (len(QUANTITIES),)
    q0 = np.full(ref_shape, np.nan)
    q0_err = np.full(ref_shape, np.nan)
    kinds = list(ds.integrator.values)
    dt1 = np.full(ref_shape[:-1] + (len(kinds), len(QUANTITIES)), np.nan)
    coef = np.full_like(dt1, np.nan)
    coef_err = np.full_like(dt1, np.nan)
    coef2 = np.full_like(dt1, np.nan)
    dt1_bound = np.zeros(dt1.shape, dtype=bool)  # some coefficient unresolved: dt1 is only a lower bound
    for iq, q in enumerate(QUANTITIES):
        sys_err = np.full(ds.status.shape, np.nan)
        sys_unc = np.full(ds.status.shape, np.nan)
        for idx in np.ndindex(*(ds.sizes[d] for d in other)):
            sel = dict(zip(other, idx))
            sub = ds.isel(sel)
            v = sub[q].transpose("integrator", "dt_fraction").values
            e = sub[f"{q}_err"].transpose("integrator", "dt_fraction").values
            dts = sub.dt.transpose("integrator", "dt_fraction").values
            kk = np.repeat(np.array(kinds, dtype=object)[:, None], v.shape[1], axis=1)
            ref, ref_e, slopes = _fit_reference(dts.ravel(), kk.ravel(), v.ravel(), e.ravel())
            q0[idx + (iq,)] = ref
            q0_err[idx + (iq,)] = ref_e
            unit = float(np.nanmean(zeta_over_k.isel(sel).values))
            for ik, k in enumerate(kinds):
                if k not in slopes:
                    continue
                c, ce, _ = slopes[k][0]
                coef[idx + (ik, iq)] = c
                coef_err[idx + (ik, iq)] = ce
                if len(slopes[k]) > 1:
                    coef2[idx + (ik, iq)] = slopes[k][1][0]
                dt1[idx + (ik, iq)] = _dt_for(0.01 * abs(ref), slopes[k]) / unit
                dt1_bound[idx + (ik, iq)] = any(abs(cj) <= 2 * cje for cj, cje, _ in slopes[k])
            full = [slice(None)] * len(ds.status.dims)
            for d, i in sel.items():
                full[ds.status.dims.index(d)] = i
            sys_err[tuple(full)] = np.abs(sub[q].transpose(*[d for d in ds.status.dims if d not in sel]).values - ref)
            sys_unc[tuple(full)] = np.hypot(sub[f"{q}_err"].transpose(*[d for d in ds.status.dims if d not in sel]).values, ref_e)
        out[f"{q}_sys"] = (list(ds.status.dims), sys_err, {"long_name": f"|{q} - {q}(dt -> 0)|", "units": ds[q].attrs.get("units", "")})
        out[f"{q}_sys_unc"] = (list(ds.status.dims), sys_unc, {"long_name": f"uncertainty of {q}_sys"})
        out[f"{q}_stat"] = (dims, stat[q], {"long_name": f"statistical error of {q} over the production prefix"})
        total = np.sqrt(sys_err[..., None] ** 2 + stat[q] ** 2)
        out[f"{q}_total"] = (dims, total, {"long_name": f"sqrt({q}_sys^2 + {q}_stat^2)"})
        out[q] = ds[q]
        out[f"{q}_err"] = ds[f"{q}_err"]
    out["dt"] = ds.dt
    out["reference"] = (ref_dims, q0, {"long_name": "dt -> 0 value from the joint fit q0 + c_k dt^p_k"})
    out["reference_err"] = (ref_dims, q0_err, {"long_name": "standard error of the reference"})
    out["dt_coefficient"] = (other + ["integrator", "quantity"], coef, {"long_name": "c_k of q0 + c_k dt^p_k"})
    out["dt_coefficient_err"] = (other + ["integrator", "quantity"], coef_err)
    out["dt_coefficient2"] = (other + ["integrator", "quantity"], coef2,
                              {"long_name": "c'_k of the next-order term dt^(p_k+1) (NaN: not fitted)"})
    out["dt_fraction_1pct"] = (other + ["integrator", "quantity"], dt1,
                               {"long_name": "largest dt_fraction with a systematic error under 1 % (bound if c is unresolved)"})
    out["dt_fraction_1pct_is_bound"] = (other + ["integrator", "quantity"], dt1_bound.astype(np.int8),
                                        {"long_name": "1: a dt coefficient is unresolved (|c| <= 2 sigma), so "
                                                      "dt_fraction_1pct is a lower bound, not an estimate"})
    out = out.assign_coords(quantity=("quantity", list(QUANTITIES)))
    out.attrs = {"source": str(store_path), "method": __doc__.split("\n\n")[1].strip(),
                 "wall_time": "production seconds only (compilation and equilibration excluded)"}
    return out


def summary(an: xr.Dataset) -> str:
    """A text table: reference values and the 1 % dt per integrator."""
    lines = []
    other = [d for d in an.reference.dims if d != "quantity"]
    for idx in np.ndindex(*(an.sizes[d] for d in other)):
        sel = dict(zip(other, idx))
        label = ", ".join(f"{d}={an[d].values[i]}" for d, i in sel.items())
        sub = an.isel(sel)
        refs = "; ".join(f"{q}(dt->0) = {float(sub.reference.sel(quantity=q)):.5g} ± {float(sub.reference_err.sel(quantity=q)):.2g}"
                         for q in QUANTITIES)
        lines.append(f"{label}: {refs}")
        for k in an.integrator.values:
            parts = []
            for q in ("P", "tau"):
                d1 = float(sub.dt_fraction_1pct.sel(integrator=k, quantity=q))
                bound = "dt_fraction_1pct_is_bound" in sub and int(sub.dt_fraction_1pct_is_bound.sel(integrator=k, quantity=q))
                parts.append(f"in {q} at least {d1:.3g} (a bound: its dt coefficient is unresolved)" if bound
                             else f"in {q} {d1:.3g}")
            lines.append(f"    {k:<22} largest dt_fraction for < 1 % systematic error: {'; '.join(parts)}")
    return "\n".join(lines)


def plot(an: xr.Dataset, png: str | Path, title: str = "") -> Path:
    """The picture of :func:`figure`, written to ``png``."""
    import matplotlib.pyplot as plt

    fig = figure(an, title)
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return Path(png)


def _label_log_axis(axis, lo: float, hi: float) -> None:
    """A log axis holding fewer than two powers of ten (less than a decade, or 0.05-0.7) would
    show one label or none: give it four labelled ticks spread over (lo, hi) instead (axes with
    two decades' labels or more keep matplotlib's)."""
    from matplotlib.ticker import FixedLocator, FormatStrFormatter, NullFormatter, NullLocator

    if not (0 < lo < hi):
        return
    decades = math.floor(math.log10(hi) + 1e-12) - math.ceil(math.log10(lo) - 1e-12) + 1
    if decades >= 2:
        return
    axis.set_major_locator(FixedLocator(np.geomspace(lo, hi, 6)[1:-1]))
    axis.set_major_formatter(FormatStrFormatter("%.2g"))
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def figure(an: xr.Dataset, title: str = ""):
    """Two rows per observable (tau, P, mu): the value against dt with the fitted q0 + c_k dt^p_k
    (top), and work-precision, the total error of each full run against its production seconds,
    one curve per integrator along dt (bottom). Returns the matplotlib Figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    other = [d for d in an.reference.dims if d != "quantity"]
    sub = an.isel({d: 0 for d in other})
    fig, axes = plt.subplots(2, len(QUANTITIES), figsize=(4.2 * len(QUANTITIES), 6.6))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    order = np.argsort(sub.dt_fraction.values)
    for col, q in enumerate(QUANTITIES):
        top, bottom = axes[0, col], axes[1, col]
        ref = float(sub.reference.sel(quantity=q))
        ref_e = float(sub.reference_err.sel(quantity=q))
        for ik, k in enumerate(sub.integrator.values):
            c = colours[ik % len(colours)]
            s = sub.sel(integrator=k).isel(dt_fraction=order)
            f = s.dt_fraction.values
            top.errorbar(f * (1 + 0.03 * (ik - 1)), s[q], s[f"{q}_err"], fmt="o", color=c, ms=4, capsize=2, label=k)
            coef = float(sub.dt_coefficient.sel(integrator=k, quantity=q))
            coef2 = float(sub.dt_coefficient2.sel(integrator=k, quantity=q))
            if np.isfinite(coef):
                ff = np.linspace(0, f.max(), 50)
                dtt = ff * float((s.dt / s.dt_fraction).mean())
                p = weak_order(str(k))
                curve = ref + coef * dtt**p + (coef2 * dtt ** (p + 1) if np.isfinite(coef2) else 0.0)
                top.plot(ff, curve, "-", color=c, lw=1)
            full = s[f"{q}_total"].sel(fraction=1.0) / abs(ref)
            bottom.loglog(s.wall_time_s.sel(fraction=1.0), full, "-o", color=c, ms=4, lw=1, label=k)
        top.axhspan(ref - ref_e, ref + ref_e, color="0.85", zorder=0)
        top.axhline(ref, color="0.4", lw=0.8, zorder=0)
        top.set(xlabel="dt / (zeta/k_n)", ylabel=q, xlim=(0, None), title=f"{q}: dt -> 0 fit (grey: reference ± 1σ)")
        bottom.set(xlabel="production wall-clock seconds", ylabel=f"total relative error of {q}")
        bottom.autoscale_view()
        _label_log_axis(bottom.xaxis, *bottom.get_xlim())
        _label_log_axis(bottom.yaxis, *bottom.get_ylim())
    axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
