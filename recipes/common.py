"""What the figure recipes share: the systems, the sweeps several figures use, styles and fits.

The three systems (SPEC 1):

* ``brownian``: harmonic contacts plus Brownian noise (kT = 1);
* ``analogue``: the generalized entropic potential (kT = 1 sets its scale), no noise;
* ``rigid``: harmonic contacts, no noise: the non-Brownian rigid reference. Its ``Pe`` label
  is the shear rate, gamma_dot = Pe kT (kT = 1), see docs/sweeps.md. ``rigid_pressure`` is the
  same system between walls under an imposed P = 1, so that its label is J itself.

Every sheared sweep runs under Lees-Edwards shear with the stiffness rule k_n = 10^4 P
(``[stiffness] kn_over_P``, calibrated per point by short runs; dt = dt_fraction zeta/k_n follows).

The cut-off of the analogue. The paper's Figs. 2, 4 and 5 use an analogue whose results "are
independent of eps_c provided eps_c > d/10" (its intermediate regime is then not interrupted at
small Pe, which is why mu_c is fitted on it); only Fig. 6 uses eps_c = 0.055 d, where the
analogue gains a low-Pe Newtonian plateau. Hence two values: EPS_C_LONG for Figs. 2, 4, 5 and
EPS_C_FIG6 for Fig. 6.

Shared sweeps (a store holds each under its key, so figures run into one store share them):

=================  =========================================  ===================
key                points                                     used by
=================  =========================================  ===================
brownian_pair      brownian x PHI_PAIR (0.73, 0.82) x Pe       fig 1, 2, 3, 4, 5, 6
analogue_pair      analogue (eps_c = EPS_C_LONG) x PHI_PAIR    fig 2, 4, 5
brownian_map       brownian x other phi x Pe                   fig 1, 2, 3, 6
rigid              rigid x phi, at one shear rate              fig 4
rigid_pressure     rigid x J, imposed P between walls          fig 4
=================  =========================================  ===================

A Pe scan is stored as two sweeps, ``<key>_lowpe`` (Pe <= 1) and ``<key>_highpe`` (Pe > 1),
which start the stiffness calibration from different k_n and sample the stress at different
intervals (see :func:`sheared_base`); :func:`grid` joins them along Pe.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from rheosim.analysis.rheology import FitError, FitResult
from rheosim.sweep import parse_sweep

EPS_C_LONG = 0.15    # d: the analogue of Figs. 2, 4, 5 (paper: results independent of eps_c > d/10)
EPS_C_FIG6 = 0.055   # d: the analogue of Fig. 6 (paper: eps_c = 0.055 d at phi = 0.73)

# The paper's numbers, quoted in the tables (not used by any fit)
PAPER = {
    "mu_c_rigid": "mu_c ~ 0.09 (rigid non-Brownian reference)",
    "mu_c_thermal": "mu_c ~ 0.04 (Brownian and analogue), independent of phi",
    "nu": "nu ~ 1/2",
    "eta_H": "eta_H ~ (phi_J - phi)^-2 (exponent 2 +- 0.5)",
    "P0": "zero-shear P ~ (phi_J - phi)^-2",
    "eps_c": "eps_c(0.73) ~ 0.055 d; viscosity and g(h) routes agree",
}


@dataclass(frozen=True)
class Params:
    """The parameters of the shared sweeps in one mode."""

    n: int                              # mobile disks
    pe: tuple[float, ...]               # Pe grid of the sheared Brownian and analogue sweeps
    phi_pair: tuple[float, ...]         # the paper's two phi (Figs. 2a, 4, 5)
    phi_map: tuple[float, ...]          # further Brownian phi (regime map, plateaus)
    phi_rigid: tuple[float, ...]        # the rigid reference, one point per phi
    rigid_pe: float                     # its shear-rate label (gamma_dot = Pe kT)
    equilibration_strain: float         # discarded strain before the production
    strain: float                       # production strain
    stiffness: dict = field(default_factory=dict)   # the [stiffness] table (k_n = 1e4 P rule)
    j_pressure: tuple[float, ...] = ()  # the rigid reference under an imposed P = 1: J = gamma_dot
    pressure_settle_strain: float = 1.0  # extra equilibration for the gap (~ J zeta n Ly dLy / 8)
    kn_start: float = 1.0e5             # k_n the calibration starts from [kT/d^2], Pe <= 1
    stress_every: int = 200             # steps between stress samples, Pe <= 1
    kn_start_high: float = 1.0e6        # the same for Pe > 1 (k_n ends near 1e4 P, P grows with Pe)
    stress_every_high: int = 20
    chunk: int = 50_000                 # steps per compiled call
    seed: int = 1


def _half_decades(lo: int, hi: int) -> tuple[float, ...]:
    """1, 3, 10, 30, ... from 10^lo to 10^hi (the Pe grids)."""
    out = []
    for k in range(lo, hi + 1):
        out.append(float(f"1e{k}"))
        if k < hi:
            out.append(float(f"3e{k}"))
    return tuple(out)


PARAMS = {
    # the paper: N ~ 1e3, k_n = 1e4 P, phi = 0.73 and 0.82, Pe over the three regimes
    "full": Params(n=1000, pe=_half_decades(-3, 2), phi_pair=(0.73, 0.82),
                   phi_map=(0.50, 0.60, 0.65, 0.70, 0.76, 0.79),
                   phi_rigid=(0.60, 0.65, 0.70, 0.74, 0.77, 0.79, 0.80, 0.81, 0.82), rigid_pe=1.0,
                   equilibration_strain=2.0, strain=10.0,
                   stiffness={"kn_over_P": 1.0e4, "tolerance": 0.05, "max_iterations": 6,
                              "strain": 0.5, "equilibration_strain": 0.3},
                   j_pressure=(1e-4, 3e-4, 1e-3, 3e-3, 1e-2), pressure_settle_strain=5.0,
                   stress_every=500, stress_every_high=50),
    # N = 100, Pe from 0.01 (the low-Pe plateau at phi = 0.73 lies below: not reached),
    # strain 1 after 0.3, a looser calibration: every figure in under 15 minutes on 2 cores
    "quick": Params(n=100, pe=_half_decades(-2, 2), phi_pair=(0.73, 0.82), phi_map=(0.60, 0.67),
                    phi_rigid=(0.68, 0.74, 0.78, 0.80, 0.815), rigid_pe=1.0,
                    equilibration_strain=0.3, strain=1.0,
                    stiffness={"kn_over_P": 1.0e4, "tolerance": 0.15, "max_iterations": 3,
                               "strain": 0.2, "equilibration_strain": 0.1},
                    j_pressure=(3e-4, 1e-3, 3e-3, 1e-2), pressure_settle_strain=1.0,
                    stress_every=200, stress_every_high=20),
    # seconds: tiny N, two points per sweep, a few hundredths of strain (CI)
    "smoke": Params(n=32, pe=(0.3, 3.0), phi_pair=(0.73,), phi_map=(0.65,), phi_rigid=(0.74, 0.78),
                    rigid_pe=1.0, equilibration_strain=0.02, strain=0.1,
                    stiffness={"kn_over_P": 1.0e4, "tolerance": 0.5, "max_iterations": 2,
                               "strain": 0.05, "equilibration_strain": 0.02},
                    j_pressure=(3e-3, 1e-2), pressure_settle_strain=0.02,
                    kn_start=1.0e5, stress_every=5, stress_every_high=5, chunk=20_000),
}


# ----------------------------------------------------------------------------------- systems
def harmonic(kn: float) -> dict:
    return {"kind": "harmonic", "kn": kn}


def entropic(kn: float, eps_c: float) -> dict:
    return {"kind": "generalized_entropic", "kn": kn, "eps_c": eps_c}


def brownian(p: Params) -> dict:
    """Variant: harmonic contacts (the base's) plus Brownian noise."""
    return {"set": {"noise": {"kind": "brownian"}}}


def analogue(p: Params, eps_c: float, kn: float | None = None) -> dict:
    """Variant: the generalized entropic potential with cut-off eps_c, no noise."""
    return {"set": {"potentials": [entropic(kn or p.kn_start, eps_c)]}}


def rigid(p: Params) -> dict:
    """Variant: the base as it is (harmonic contacts, no noise)."""
    return {}


def sheared_base(p: Params, n: int | None = None, high_pe: bool = False) -> dict:
    """The base scene of the sheared sweeps: harmonic contacts, Lees-Edwards shear, k_n = 1e4 P.

    ``high_pe``: the calibration starts from a stiffer k_n and the stress is sampled more
    often, so that the short first calibration run at a large shear rate still has samples
    (a fixed ``every`` cannot serve 1e4 to 1e8 steps per point)."""
    every = p.stress_every_high if high_pe else p.stress_every
    return {
        "system": {"n": n or p.n, "phi": p.phi_pair[0], "kT": 1.0, "Pe": 1.0, "seed": p.seed},
        "potentials": [harmonic(p.kn_start_high if high_pe else p.kn_start)],
        "boundary": {"kind": "lees_edwards"},
        "integrator": {"kind": "euler_maruyama", "dt_fraction": 0.05},
        "observers": [{"kind": "stress", "every": every}, {"kind": "contacts", "every": 10 * every}],
        "run": {"equilibration_strain": p.equilibration_strain, "strain": p.strain, "chunk": p.chunk},
        "stiffness": dict(p.stiffness),
    }


def sweep(name: str, base: dict, systems: dict, grid: dict):
    """A validated SweepSpec (every point checked before anything runs)."""
    return parse_sweep({"name": name, "base": base, "systems": systems, "grid": grid})


def pe_scan(key: str, p: Params, systems, phis, pes=None, n: int | None = None) -> dict:
    """A Pe scan as two sweeps, ``<key>_lowpe`` (Pe <= 1) and ``<key>_highpe`` (Pe > 1), which
    differ only in the calibration's starting k_n and the stress sampling interval (see
    sheared_base). ``systems``: label -> variant, or a function (p, high_pe) -> that dict.
    Read them back as one grid with :func:`grid`."""
    pes = list(p.pe if pes is None else pes)
    out = {}
    for part, high, values in (("lowpe", False, [v for v in pes if v <= 1]), ("highpe", True, [v for v in pes if v > 1])):
        if values:
            sys_ = systems(p, high) if callable(systems) else systems
            out[f"{key}_{part}"] = sweep(f"{key}_{part}", sheared_base(p, n, high), sys_,
                                         {"system.phi": list(phis), "system.Pe": values})
    return out


def _analogue_variant(eps_c):
    return lambda p, high: {"analogue": analogue(p, eps_c, p.kn_start_high if high else p.kn_start)}


# ----------------------------------------------------------------------------- shared sweeps
def brownian_pair(mode: str) -> dict:
    p = PARAMS[mode]
    return pe_scan("brownian_pair", p, {"brownian": brownian(p)}, p.phi_pair)


def analogue_pair(mode: str) -> dict:
    p = PARAMS[mode]
    return pe_scan("analogue_pair", p, _analogue_variant(EPS_C_LONG), p.phi_pair)


def brownian_map(mode: str) -> dict:
    p = PARAMS[mode]
    return pe_scan("brownian_map", p, {"brownian": brownian(p)}, p.phi_map)


def rigid_reference(mode: str) -> dict:
    p = PARAMS[mode]
    return {"rigid": sweep("rigid", sheared_base(p), {"rigid": rigid(p)},
                           {"system.phi": list(p.phi_rigid), "system.Pe": [p.rigid_pe]})}


PHI_PRESSURE_START = 0.80  # the packing the imposed-pressure runs start from (phi is their output)


def rigid_pressure(mode: str) -> dict:
    """The rigid reference between rough walls under an imposed normal stress P = 1 (kT = 1):
    J = eta_f gamma_dot / P is set by the shear rate (the Pe label: gamma_dot = Pe kT), phi is
    an output (``phi_measured``), and k_n = 1e4 P is known before the run (no calibration)."""
    p = PARAMS[mode]
    base = sheared_base(p)
    base["boundary"] = {"kind": "pressure_walls", "pressure": 1.0}
    base["system"]["phi"] = PHI_PRESSURE_START
    base["observers"] = base["observers"] + [{"kind": "wall_gap", "every": p.stress_every},
                                             {"kind": "velocity_profile", "every": p.stress_every}]
    # the gap settles within a strain of order J zeta n Ly dLy / 8 (pressure_walls): at J = 0.01
    # about 0.6 at N = 100 and 4.5 at N = 1000, hence J <= 0.01 and the extra strain
    base["run"]["equilibration_strain"] = p.equilibration_strain + p.pressure_settle_strain
    return {"rigid_pressure": sweep("rigid_pressure", base, {"rigid_pressure": rigid(p)},
                                    {"system.phi": [PHI_PRESSURE_START], "system.Pe": list(p.j_pressure)})}


# ------------------------------------------------------------------------------ combining data
SUMMARY = ("tau", "P", "mu", "J", "eta", "N1", "max_overlap", "kn", "wall_time_s")


def pick(ds: xr.Dataset, names=SUMMARY) -> xr.Dataset:
    """The summary variables (with their _err) that a figure keeps."""
    keep = [v for n in names for v in (n, f"{n}_err") if v in ds.data_vars]
    return ds[keep]


def grid(inputs, key: str, names=SUMMARY) -> xr.Dataset:
    """The summary grid of a sweep, or of a Pe scan split by pe_scan (its parts joined along Pe)."""
    keys = [k for k in inputs.keys() if k == key or k in (f"{key}_lowpe", f"{key}_highpe")]
    if not keys:
        raise KeyError(f"no sweep {key!r} among {inputs.keys()}")
    parts = [pick(inputs.grid(k), names) for k in keys]
    out = xr.concat(parts, dim="Pe").sortby("Pe") if len(parts) > 1 else parts[0]
    out.attrs = {}
    return out


def brownian_grid(inputs) -> xr.Dataset:
    """The Brownian points of brownian_pair and brownian_map as one (system, phi, Pe) grid."""
    parts = [grid(inputs, k) for k in ("brownian_pair", "brownian_map")
             if any(x.startswith(k) for x in inputs.keys())]
    out = xr.concat(parts, dim="phi").sortby("phi") if len(parts) > 1 else parts[0]
    out.attrs = {}
    return out


def union(*parts: xr.Dataset) -> xr.Dataset:
    """Grids of different systems on the union of their coordinates (NaN where a system has no point)."""
    out = xr.concat(list(parts), dim="system", join="outer", combine_attrs="drop")
    return out.sortby("phi").sortby("Pe")


# --------------------------------------------------------------- Newtonian plateaus and Eq. 4
def plateau_laws(data: xr.Dataset, system: str = "brownian", n_curve: int = 200):
    """The Newtonian plateaus of one system's eta(phi, Pe) grid and the laws fitted to them.

    * eta_B, eta_H: inverse-variance means of eta over the low-/high-Pe plateau points of each
      phi (rheology.fit_dataset, plateaus by classify_regimes);
    * eta_H = A (phi_J - phi)^-beta fitted with beta = 2 (the paper's law, drawn) and free;
    * eps_c(phi) from paper Eq. 4, eta_B(phi) = eta_H((1 + eps_c/d)^2 phi), inverted with the
      beta = 2 law (NaN where (1 + eps_c)^2 phi falls outside the phi range of that fit), and a
      straight line through those points (a constant when fewer than three);
    * eta_B drawn from Eq. 4 with that line: eta_H((1 + eps_c(phi))^2 phi).

    Returns (Dataset on phi and phi_curve, [Fit, ...]).
    """
    from rheosim.analysis.rheology import eps_c_from_viscosity, fit_dataset, viscosity_divergence

    fd = fit_dataset(data.sel(system=[system])).sel(system=system)
    phi = fd.phi.values
    out = xr.Dataset(coords={"phi": phi})
    for k in ("eta_B", "eta_B_err", "eta_H", "eta_H_err"):
        out[k] = ("phi", fd[k].values, fd[k].attrs)
    out["regime"] = (("phi", "Pe"), fd.regime.values.astype(object))
    out = out.assign_coords(Pe=fd.Pe.values)
    fits = []
    raw = {}
    for label, beta in (("eta_H divergence (beta = 2)", 2.0), ("eta_H divergence (beta free)", None)):
        try:
            raw[label] = viscosity_divergence(phi, out.eta_H.values, out.eta_H_err.values, beta=beta)
            fits.append(as_fit(label, "viscosity_divergence", raw[label]))
        except (FitError, ValueError) as err:
            fits.append(Fit(label, "viscosity_divergence", message=f"failed: {err}"))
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
        line = Fit(line.label, "linear", {"intercept": m, "slope": 0.0},
                   {"intercept": float(w.sum() ** -0.5), "slope": 0.0}, math.nan, int(ok.sum()),
                   f"constant (weighted mean): {int(ok.sum())} point(s), a line needs 3")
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


def get_from(fits: list, label: str):
    for f in fits:
        if f.label == label:
            return f
    return None


def kt_of(inputs, key: str) -> float:
    k = next(x for x in inputs.keys() if x.startswith(key))
    return float(inputs.store(k).sweep.base["system"]["kT"])


# ----------------------------------------------------------------------------------- styles
# the paper's symbols: Brownian squares (orange 0.73, red 0.82), analogue triangles (turquoise
# 0.73 up, yellow 0.82 down), the rigid reference green circles
STYLE = {
    ("brownian", 0.73): dict(marker="s", color="tab:orange"),
    ("brownian", 0.82): dict(marker="s", color="tab:red"),
    ("analogue", 0.73): dict(marker="^", color="turquoise"),
    ("analogue", 0.82): dict(marker="v", color="gold"),
    ("rigid", None): dict(marker="o", color="tab:green"),
    ("rigid_pressure", None): dict(marker="D", color="darkgreen"),
}
SYSTEM_MARKER = {"brownian": "s", "analogue": "^", "rigid": "o", "rigid_pressure": "D"}


def style(system: str, phi: float | None, k: int = 0) -> dict:
    """Marker and colour of a (system, phi) series: the paper's where it has one."""
    for (s, ph), st in STYLE.items():
        if s == system and (ph is None or (phi is not None and abs(ph - phi) < 1e-9)):
            return dict(st)
    grey = str(0.25 + 0.5 * (k % 4) / 3)
    return dict(marker=SYSTEM_MARKER.get(system, "o"), color=grey)


def mpl():
    """matplotlib with the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, png) -> None:
    """Tidy the log axes (no minor-tick labels), lay out, write the PNG and close the figure."""
    from matplotlib.ticker import NullFormatter

    plt = mpl()
    for ax in fig.axes:
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale == "log":
                axis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def legend(ax, **kw) -> None:
    """A legend if the axes have labelled artists (no warning on an empty panel)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def positive(v, e=None):
    """Values (and errors) with non-positive or NaN values masked: for log axes."""
    v = np.asarray(v, dtype=float)
    ok = np.isfinite(v) & (v > 0)
    if e is None:
        return np.where(ok, v, np.nan)
    return np.where(ok, v, np.nan), np.where(ok, np.asarray(e, dtype=float), np.nan)


# ------------------------------------------------------------------------------------ fits
@dataclass(frozen=True)
class Fit:
    """A fitted law for the tables: parameters with errors, or why it failed."""

    label: str
    model: str
    params: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)
    reduced_chi2: float = math.nan
    n_points: int = 0
    message: str = ""

    @property
    def ok(self) -> bool:
        return bool(self.params) and not self.message.startswith("failed")


def as_fit(label: str, model: str, res) -> Fit:
    """A Fit from a FitResult, or from the FitError/ValueError a fit raised."""
    if isinstance(res, FitResult):
        note = ""
        if res.errors_scaled:
            note = f"errors scaled by sqrt(chi2/dof = {res.reduced_chi2:.3g})" if res.weighted else "unweighted"
        if res.fixed:
            note = (note + "; " if note else "") + "fixed: " + ", ".join(res.fixed)
        return Fit(label, model, dict(res.params), dict(res.errors), float(res.reduced_chi2), int(res.n_points), note)
    return Fit(label, model, message=f"failed: {res}")


def try_fit(label: str, model: str, f, *args, **kw) -> Fit:
    try:
        return as_fit(label, model, f(*args, **kw))
    except (FitError, ValueError, np.linalg.LinAlgError) as err:
        return Fit(label, model, message=f"failed: {err}")


def linear_fit(label: str, x, y, err=None) -> Fit:
    """Weighted straight line y = intercept + slope x (errors from the covariance, scaled by
    sqrt(chi2/dof) when that exceeds 1); fails with fewer than three usable points."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    e = np.ones_like(y) if err is None else np.asarray(err, dtype=float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(e) & (e > 0)
    if ok.sum() < 3:
        return Fit(label, "linear", message=f"failed: {int(ok.sum())} usable point(s), need 3")
    X = np.column_stack([np.ones(ok.sum()), x[ok]])
    w = 1.0 / e[ok] ** 2
    cov = np.linalg.inv(X.T @ (X * w[:, None]))
    coef = cov @ (X.T @ (w * y[ok]))
    chi2 = float(((y[ok] - X @ coef) ** 2 * w).sum())
    red = chi2 / (ok.sum() - 2)
    if err is None or red > 1:
        cov = cov * red
    return Fit(label, "linear", {"intercept": float(coef[0]), "slope": float(coef[1])},
               {"intercept": float(math.sqrt(cov[0, 0])), "slope": float(math.sqrt(cov[1, 1]))},
               float(red), int(ok.sum()), "" if err is not None else "unweighted")


def hb_shared(label: str, J, mu, err, groups, nu: float | None = None) -> Fit:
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
        return Fit(label, "herschel_bulkley", message=f"failed: {J.size} usable point(s), need {k + 1} for {k} parameters")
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
            return Fit(label, "herschel_bulkley", message=f"failed: nu ran to the edge of [0.05, 3] (chi2 smallest at {grid[i]:.3g})")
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
    return Fit(label, "herschel_bulkley", params, errors, float(red), int(J.size), note)


PARAMETER_ORDER = ("mu_c", "a", "nu", "A", "phi_J", "beta", "intercept", "slope")


def fits_dataset(fits: list[Fit]) -> xr.Dataset:
    """Fits as variables on (fit, parameter): fit_value, fit_error, fit_model, fit_message,
    fit_reduced_chi2, fit_n_points (NaN parameters where a fit has none or failed)."""
    names = [p for p in PARAMETER_ORDER if any(p in f.params for f in fits)]
    names += [p for p in dict.fromkeys(k for f in fits for k in f.params) if p not in names]
    val = np.full((len(fits), len(names)), np.nan)
    err = np.full_like(val, np.nan)
    for i, f in enumerate(fits):
        for j, p in enumerate(names):
            val[i, j] = f.params.get(p, np.nan)
            err[i, j] = f.errors.get(p, np.nan)
    labels = np.array([f.label for f in fits], dtype=object)
    return xr.Dataset({
        "fit_value": (("fit", "parameter"), val, {"long_name": "fitted parameter"}),
        "fit_error": (("fit", "parameter"), err, {"long_name": "standard error of the fitted parameter (0: fixed)"}),
        "fit_model": (("fit",), np.array([f.model for f in fits], dtype=object)),
        "fit_message": (("fit",), np.array([f.message for f in fits], dtype=object)),
        "fit_reduced_chi2": (("fit",), np.array([f.reduced_chi2 for f in fits])),
        "fit_n_points": (("fit",), np.array([f.n_points for f in fits])),
    }, coords={"fit": labels, "parameter": np.array(names, dtype=object)})


def fits_from(ds: xr.Dataset) -> list[Fit]:
    """The Fits stored by fits_dataset (read back from a figure's Dataset)."""
    out = []
    if "fit" not in ds.dims:
        return out
    for i, label in enumerate(ds.fit.values):
        params, errors = {}, {}
        for j, p in enumerate(ds.parameter.values):
            v = float(ds.fit_value.values[i, j])
            if np.isfinite(v):
                params[str(p)], errors[str(p)] = v, float(ds.fit_error.values[i, j])
        out.append(Fit(str(label), str(ds.fit_model.values[i]), params, errors,
                       float(ds.fit_reduced_chi2.values[i]), int(ds.fit_n_points.values[i]),
                       str(ds.fit_message.values[i])))
    return out


def get_fit(ds: xr.Dataset, label: str) -> Fit | None:
    for f in fits_from(ds):
        if f.label == label:
            return f
    return None


def pm(v: float, e: float) -> str:
    """'0.041 ± 0.003' (two significant digits of the error when it starts with 1 or 2)."""
    if not np.isfinite(v):
        return "nan"
    if not (np.isfinite(e) and e > 0):
        return f"{v:.4g}" + (" (fixed)" if e == 0 else "")
    n = -math.floor(math.log10(e))
    if f"{e:.{max(n, 0)}f}".lstrip("0.")[:1] in ("1", "2"):
        n += 1
    n = max(n, 0)
    return f"{v:.{n}f} ± {e:.{n}f}"


def fit_lines(ds: xr.Dataset, width: int = 34) -> list[str]:
    """One line per stored fit: label, parameters with errors, chi2/dof and n (or why it failed)."""
    lines = []
    for f in fits_from(ds):
        if not f.ok:
            lines.append(f"  {f.label:{width}s} {f.message}")
            continue
        pars = ", ".join(f"{k} = {pm(v, f.errors.get(k, math.nan))}" for k, v in f.params.items())
        tail = f"; chi2/dof = {f.reduced_chi2:.3g} (n = {f.n_points})" if np.isfinite(f.reduced_chi2) else ""
        lines.append(f"  {f.label:{width}s} {pars}{tail}" + (f" [{f.message}]" if f.message else ""))
    return lines


def fit_curve(f: Fit | None, x):
    """The law of a Fit at x (NaN if the fit failed): HB, divergence or line."""
    x = np.asarray(x, dtype=float)
    if f is None or not f.ok:
        return np.full(x.shape, np.nan)
    p = f.params
    if f.model == "herschel_bulkley":
        return p["mu_c"] + p.get("a", np.nan) * x ** p["nu"]
    if f.model == "viscosity_divergence":
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(p["phi_J"] > x, p["A"] * np.abs(p["phi_J"] - x) ** -p["beta"], np.nan)
    return p["intercept"] + p["slope"] * x


def mode_note(mode: str) -> str:
    return {"full": "full mode (the paper's parameters)",
            "quick": "quick mode (small N, short runs: shapes, not the paper's precision)",
            "smoke": "smoke mode (a software check: the numbers mean nothing)"}[mode]
