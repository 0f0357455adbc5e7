"""``ds.rheo``: the rheology of a sweep store or of a recipe's figure Dataset, in one accessor.

Registered on ``import rheosim``. It reads any Dataset laid out like a sweep store: dimensions
``phi`` and ``Pe`` (and ``system`` and any other grid axes) with the summary variables ``mu``,
``J``, ``eta`` and their ``*_err`` (``xr.open_zarr("pe_scan.zarr")``, or a recipe's
``xr.open_zarr("fig4.zarr", group="figures/fig4")``)::

    ds.rheo.done                          # bool mask of the finished points
    ds.rheo.fit_hb(system="analogue")     # FitResult of mu = mu_c + a J^nu (nu free, or nu=0.5)
    ds.rheo.divergence(system="rigid")    # FitResult of eta_H = A (phi_J - phi)^-beta
    ds.rheo.plot("eta", x="Pe")           # error bars, one line per other coordinate; the Axes
    ds.rheo.labelled()                    # a copy whose coordinates carry units and long_name

The fits are those of :mod:`rheosim.analysis.rheology` (``rheosim fit``): the same points, the
same weights. Units: d = 1, eta_f = 1; ``eta`` is eta/eta_f, ``mu`` and ``J`` dimensionless.
"""
from __future__ import annotations

import itertools

import numpy as np
import xarray as xr

# long_name and units of the coordinates a store always has (the others come from the spec's
# field descriptions when the store is written, see rheosim.results.store)
COORD_ATTRS = {
    "phi": ("area fraction of mobile disks", "1"),
    "Pe": ("Peclet number eta_f gammadot d^3/kT", "1"),
    "system": ("system variant (the sweep's systems label)", ""),
}
_LOG_SPAN = 20.0  # an axis whose positive values span more than this factor is drawn in log scale


@xr.register_dataset_accessor("rheo")
class RheoAccessor:
    """Fits, plots and the done mask of a sweep Dataset (see the module docstring)."""

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    # ------------------------------------------------------------------ what is there
    @property
    def done(self) -> xr.DataArray:
        """True where a point finished: ``status == 1`` in a sweep store; in a figure Dataset
        (no status) where its values (eta, else mu, tau or P) are finite."""
        ds = self._ds
        if "status" in ds:
            mask = ds.status == 1
        else:
            name = next((v for v in ("eta", "mu", "tau", "P") if v in ds), None)
            if name is None:
                raise ValueError("ds.rheo.done: no 'status' and none of eta, mu, tau, P: not a sweep store "
                                 "or a recipe's figure Dataset")
            mask = np.isfinite(ds[name])
        return mask.rename("done").assign_attrs(long_name="point done", units="1")

    def labelled(self) -> xr.Dataset:
        """A copy whose coordinates phi, Pe and system carry ``long_name`` and ``units`` (kept
        where the store already has them)."""
        ds = self._ds.copy()
        for name, (long, units) in COORD_ATTRS.items():
            if name in ds.coords:
                ds[name].attrs = {"long_name": long, "units": units, **ds[name].attrs}
        return ds

    # ------------------------------------------------------------------ fits
    def _curves(self, system, what: str) -> xr.Dataset:
        """Done points of one system, as a Dataset on (phi, Pe) with mu, J, eta and errors."""
        from rheosim.analysis.sweep_fits import derived

        names = [v for v in ("tau", "tau_err", "P", "P_err", "mu", "mu_err", "J", "J_err", "eta", "eta_err")
                 if v in self._ds]
        ds = derived(self._ds[names].where(self.done))
        if "system" in ds.dims:
            labels = [str(s) for s in ds.system.values]
            if system is None and len(labels) > 1:
                raise ValueError(f"ds.rheo.{what}: give system=, one of {labels}")
            if system is not None and str(system) not in labels:
                raise ValueError(f"ds.rheo.{what}: no system {system!r}; the store has {labels}")
            ds = ds.isel(system=labels.index(str(system)) if system is not None else 0)
        elif system is not None:
            raise ValueError(f"ds.rheo.{what}: this Dataset has no system dimension; leave out system=")
        if "phi" not in ds.dims or "Pe" not in ds.dims:
            raise ValueError(f"ds.rheo.{what} needs dimensions phi and Pe (has {tuple(ds.dims)}); "
                             "a sweep over one phi: ds.expand_dims('phi') if phi is a coordinate")
        other = [d for d in ds.dims if d not in ("phi", "Pe")]
        if other:
            raise ValueError(f"ds.rheo.{what}: select one value of {other} first, e.g. ds.sel({other[0]}=...)")
        for v in ("mu", "J", "eta"):
            if v not in ds:
                raise ValueError(f"ds.rheo.{what} needs the variable {v!r} (has {sorted(ds.data_vars)})")
        return ds.transpose("phi", "Pe")

    def fit_hb(self, system=None, nu: float | None = None, *, exclude_low_pe: bool = True):
        """Herschel-Bulkley mu = mu_c + a J^nu (paper Eq. 3) over every done (phi, Pe) point of
        ``system``, leaving out the low-Pe plateau points when ``exclude_low_pe`` (as
        ``rheosim fit``); ``nu`` free in [0.01, 5] or fixed. Returns a FitResult."""
        from rheosim.analysis.rheology import classify_regimes, herschel_bulkley

        ds = self._curves(system, "fit_hb")
        eta_err = ds["eta_err"].values if "eta_err" in ds else None
        regime = np.array([classify_regimes(ds.Pe.values, ds.eta.values[i], None if eta_err is None else eta_err[i])
                           for i in range(ds.sizes["phi"])])
        use = regime != "low_pe_plateau" if exclude_low_pe else np.ones(regime.shape, bool)
        mu_err = ds["mu_err"].values[use] if "mu_err" in ds else None
        return herschel_bulkley(ds.J.values[use], ds.mu.values[use], mu_err, nu=nu)

    def divergence(self, system=None, *, phi_J: float | None = None, beta: float | None = None):
        """Viscosity divergence eta_H = A (phi_J - phi)^-beta of the high-Pe plateau viscosity
        eta_H(phi) of ``system`` (the plateau means of ``rheosim fit``); phi_J and beta free or
        fixed. Returns a FitResult."""
        from rheosim.analysis.rheology import viscosity_divergence
        from rheosim.analysis.sweep_fits import fit_dataset

        ds = self._curves(system, "divergence")
        plateau = fit_dataset(ds)
        return viscosity_divergence(ds.phi.values, plateau.eta_H.values, plateau.eta_H_err.values,
                                    phi_J=phi_J, beta=beta)

    # ------------------------------------------------------------------ plots
    def plot(self, var: str, x: str = "Pe", *, along: str = "Pe", ax=None, xscale: str = "auto",
             yscale: str = "auto", **errorbar):
        """Error bars of ``var`` (with ``var_err``) against ``x``, done points only: one line per
        combination of the other dimensions (labelled ``phi=0.8, system=rigid``; those of length 1
        go to the title). ``x`` is a
        dimension or a variable (``plot("mu", x="J")``: one line along ``along`` per phi); axes in
        log scale where the positive values span more than a factor 20 ("auto"). Returns the Axes."""
        import matplotlib.pyplot as plt

        ds = self.labelled()
        for name in (var, x):
            if name not in ds.variables:
                raise ValueError(f"ds.rheo.plot: no variable or coordinate {name!r} "
                                 f"(variables: {sorted(ds.data_vars)}, dimensions: {list(ds.dims)})")
        done = self.done
        y = ds[var].where(done)
        line_along = x if x in y.dims else along
        if line_along not in y.dims:
            raise ValueError(f"ds.rheo.plot: {var!r} has no dimension {line_along!r} to draw lines along "
                             f"(dimensions {y.dims}); give along=")
        xs = ds[x].where(done) if x not in ds.dims else ds[x]
        yerr = ds[f"{var}_err"].where(done) if f"{var}_err" in ds else None
        xerr = ds[f"{x}_err"].where(done) if f"{x}_err" in ds and x not in ds.dims else None
        y, xs = xr.broadcast(y, xs)
        others = [d for d in y.dims if d != line_along]
        ax = ax if ax is not None else plt.subplots()[1]
        style = {"marker": "o", "capsize": 2, "linestyle": "-"} | errorbar
        for combo in itertools.product(*(range(y.sizes[d]) for d in others)):
            sel = dict(zip(others, combo))
            label = ", ".join(f"{d}={_fmt(ds[d].values[i])}" for d, i in sel.items() if y.sizes[d] > 1) or None
            pick = lambda a: None if a is None else np.asarray(  # noqa: E731
                a.broadcast_like(y).isel(sel).transpose(line_along).values, dtype=float)
            ax.errorbar(pick(xs), pick(y), yerr=pick(yerr), xerr=pick(xerr), label=label, **style)
        ax.set_xlabel(_label(ds[x]))
        ax.set_ylabel(_label(ds[var]))
        ax.set_xscale(_scale(xs.values) if xscale == "auto" else xscale)
        ax.set_yscale(_scale(y.values) if yscale == "auto" else yscale)
        single = [f"{d}={_fmt(ds[d].values[0])}" for d in others if y.sizes[d] == 1]
        if single:
            ax.set_title(", ".join(single), fontsize="medium")
        if any(y.sizes[d] > 1 for d in others):
            ax.legend(fontsize="small")
        return ax


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float | np.floating) else str(v)


def _label(da: xr.DataArray) -> str:
    long, units = da.attrs.get("long_name", da.name), da.attrs.get("units", "")
    return f"{da.name}: {long} [{units}]" if units not in ("", None) else f"{da.name}: {long}"


def _scale(values) -> str:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return "log" if v.size and (v > 0).all() and v.max() / v.min() > _LOG_SPAN else "linear"
