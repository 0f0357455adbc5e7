"""Fig. 4: Herschel-Bulkley rheology, mu = tau/P = mu_c + a J^nu (paper Eq. 3), J = eta_f gammadot/P.
(a) mu - mu_c against J, log-log, Brownian, analogue and the rigid non-Brownian reference, with
lines of slope 1/2; (b) mu_c against phi; (c) a against phi.

Paper (caption of its Fig. 4 and text): same symbols as Fig. 2; green circles: rigid
non-Brownian reference, each point a different phi; grey lines: Eq. 3 with nu = 1/2. mu_c is
extracted from the analogue (whose intermediate regime is not interrupted at small Pe) and
the same mu_c is subtracted from the Brownian data. (b), (c): analogue triangles, the rigid
reference a green line. Numbers: mu_c ~ 0.09 rigid, ~ 0.04 Brownian and analogue, nu ~ 1/2.

The rigid reference runs two ways: ``rigid`` at fixed phi under Lees-Edwards shear (one shear
rate per phi: in the rigid limit J depends on phi only), and ``rigid_pressure`` between rough
walls under an imposed normal stress P (boundary pressure_walls), the granular
pressure-controlled approach: J is set by the shear rate and phi is an output. Its J uses the
bulk shear rate fitted to the velocity profile (the walls slip a little) and the paper's drag at
the output phi (see _pressure_grid); a point whose band pressure is not the imposed one (the
gap still moving) is left out of the fits ("unsettled").

Fits (all weighted by 1/err^2; the points, by classify_regimes along each eta(Pe): for the
Brownian and analogue systems their shear-thinning points only, the paper's "intermediate Pe
regime (shear thinning region shown in Fig. 1)" of its Fig. 4 caption: neither the low-Pe
Newtonian plateau nor the high-Pe one, where J stops moving with Pe and the points pile up at
one J; for the rigid references every point but a low-Pe plateau):
* ``hb shared mu_c, nu free: <system>`` (analogue, Brownian): mu = mu_c + a_phi J^nu with one
  mu_c and nu and one a per phi (hb_shared): a depends on phi (panel c), mu_c should not;
* ``hb shared mu_c, nu = 1/2: <system>``: the same with nu = 1/2 (the paper's grey lines);
* ``hb nu free: rigid`` and ``hb nu = 1/2: rigid`` (rheology.herschel_bulkley): the rigid
  reference, one point per phi, on one curve mu(J);
* ``hb nu = 1/2: <system> phi=<phi>``: per phi (panels b, c).
Each fit carries systematic errors (fit_systematic): how far its parameters move when every
point's J and mu move together by their stored systematic errors (J_sys, mu_sys: stiffness, or
the hard disks' dt law), the largest over the four sign pairs (analysis.fits.with_systematic).
The table sets the paper's numbers beside them (recipes/paper.py).
Panel (a) subtracts the mu_c of the analogue's nu = 1/2 fit from the analogue and Brownian
data, as the paper does, and the rigid fit's own from the rigid data; points with mu <= mu_c
cannot be drawn on log axes and are counted in the table.

Modes (shared.PARAMS): full N = 1000, phi = 0.73, 0.82 (Brownian, analogue), rigid phi = 0.60 ...
0.82 (9); quick N = 100, rigid phi = 0.68 ... 0.815 (5), Pe = 0.01 ... 100; smoke N = 32.
"""
from __future__ import annotations

import numpy as np
import xarray as xr
from rheosim.analysis.fits import fit_lines, fits_dataset, get_fit, hb_shared, try_fit, with_systematic
from rheosim.analysis.rheology import FitResult, classify_regimes, herschel_bulkley

from . import figure_data, figure_style, paper, shared

TITLE = "Herschel-Bulkley: mu - mu_c vs J (Brownian, analogue, rigid reference); mu_c(phi), a(phi)"
MODES = {mode: {"shared": shared.PARAMS[mode]} for mode in ("full", "quick", "smoke")}
SYSTEMS = ("brownian", "analogue", "rigid", "rigid_pressure")
ONE_CURVE = ("rigid", "rigid_pressure")  # one curve mu(J), not one per phi


def sweeps(mode: str) -> dict:
    return {**shared.brownian_pair(mode), **shared.analogue_pair(mode), **shared.rigid_reference(mode),
            **shared.rigid_pressure(mode)}


def _pressure_grid(inputs) -> xr.Dataset:
    """rigid_pressure with J of the paper's drag law at the output phi, and phi_measured kept.

    The runs keep the drag zeta(phi_0) of their starting packing (phi_0 = PHI_PRESSURE_START)
    while phi settles elsewhere. In the rigid limit zeta only sets the time unit, so a run at
    shear rate gamma_dot is the paper's model (zeta = 3 pi eta_f d/(1 - phi)) at phi_out and at
    gamma_dot zeta(phi_0)/zeta(phi_out): J = (gamma_dot_bulk / P) (1 - phi_out)/(1 - phi_0), with
    the bulk shear rate fitted to u_x(y) (the walls slip a little)."""
    g = figure_data.grid(inputs, "rigid_pressure", names=figure_data.SUMMARY + ("shear_rate_bulk", "phi_measured"))
    if "shear_rate_bulk" in g and "phi_measured" in g:
        J = g.shear_rate_bulk / g.P * (1 - g.phi_measured) / (1 - shared.PHI_PRESSURE_START)
        g["J_err"] = J * g.P_err / g.P
        g["J"] = J.assign_attrs(long_name="viscous number eta_f gammadot_bulk/P, paper's drag at phi_measured")
        g = g.drop_vars("shear_rate_bulk")
    return g


def _settled(data: xr.Dataset, i: int) -> np.ndarray:
    """Imposed-pressure points whose band pressure is the imposed P = 1 (a gap still moving
    leaves the band above or below it): |P - 1| <= 3 P_err + 0.05."""
    P, e = data.P.values[i], data.P_err.values[i]
    return np.abs(P - 1.0) <= 3 * e + 0.05


def _hb(label: str, J, mu, mu_e, J_sys, mu_sys, groups=None, nu: float | None = None):
    """A Herschel-Bulkley fit, one curve or shared over ``groups`` (the phi of each point), with
    its systematic errors from the points' (J and mu moved together by J_sys and mu_sys)."""
    def fit(J, mu):
        if groups is not None:
            return hb_shared(label, J, mu, mu_e, groups, nu=nu)
        return try_fit(label, "herschel_bulkley", herschel_bulkley, J, mu, mu_e, **({} if nu is None else {"nu": nu}))

    return with_systematic(fit(J, mu), fit, {"J": (J, J_sys), "mu": (mu, mu_sys)})


def analyse(inputs, mode: str) -> xr.Dataset:
    parts = [figure_data.grid(inputs, k) for k in ("brownian_pair", "analogue_pair", "rigid")]
    if "rigid_pressure" in inputs.keys():
        parts.append(_pressure_grid(inputs))
    data = figure_data.union(*parts)
    data = data.transpose("system", "phi", "Pe", ...)
    use = np.zeros(data.mu.shape, bool)
    regime = np.full(data.mu.shape, "missing", dtype=object)
    for i in range(data.sizes["system"]):
        for j in range(data.sizes["phi"]):
            regime[i, j] = classify_regimes(data.Pe.values, data.eta.values[i, j], data.eta_err.values[i, j])
            use[i, j] = np.isfinite(data.mu.values[i, j]) & (
                (regime[i, j] != "low_pe_plateau") if data.system.values[i] in ONE_CURVE
                else (regime[i, j] == "shear_thinning"))  # the paper's intermediate-Pe regime only
        if data.system.values[i] == "rigid_pressure":
            ok = _settled(data, i)
            regime[i] = np.where(np.isfinite(data.mu.values[i]) & ~ok, "unsettled", regime[i])
            use[i] &= ok
    data["regime"] = (("system", "phi", "Pe"), regime)
    data["hb_point"] = (("system", "phi", "Pe"), use, {"long_name": "point used in the Herschel-Bulkley fits"})
    phi_of = np.broadcast_to(data.phi.values[:, None], data.mu.shape[1:])
    fits, sub = [], {}
    mu_c_phi = np.full((data.sizes["system"], data.sizes["phi"]), np.nan)
    a_phi, mu_c_phi_err, a_phi_err = mu_c_phi.copy(), mu_c_phi.copy(), mu_c_phi.copy()
    sys_of = {name: (data[f"{name}_sys"].values if f"{name}_sys" in data else np.full(data.mu.shape, np.nan))
              for name in ("J", "mu")}
    for i, s in enumerate(data.system.values):
        m = use[i]
        J, mu, mu_e = data.J.values[i][m], data.mu.values[i][m], data.mu_err.values[i][m]
        J_s, mu_s = sys_of["J"][i][m], sys_of["mu"][i][m]
        if s in ONE_CURVE:   # one point per phi (or a phi that is an output): a single curve mu(J)
            fits.append(_hb(f"hb nu free: {s}", J, mu, mu_e, J_s, mu_s))
            half = _hb(f"hb nu = 1/2: {s}", J, mu, mu_e, J_s, mu_s, nu=0.5)
            fits.append(half)
            sub[s] = half.params.get("mu_c", np.nan)
            continue
        groups = np.array([f"{v:g}" for v in phi_of[m]])
        fits.append(_hb(f"hb shared mu_c, nu free: {s}", J, mu, mu_e, J_s, mu_s, groups))
        half = _hb(f"hb shared mu_c, nu = 1/2: {s}", J, mu, mu_e, J_s, mu_s, groups, nu=0.5)
        fits.append(half)
        sub[s] = half.params.get("mu_c", np.nan)
        for j, phi in enumerate(data.phi.values):
            mj = use[i, j]
            if not np.isfinite(data.mu.values[i, j]).any():  # no run at this phi
                continue
            label = f"hb nu = 1/2: {s} phi={phi:g}"
            if not mj.any():  # points, but none in the intermediate regime: say which regimes they are in
                found = sorted({str(r) for r, ok in zip(regime[i, j], np.isfinite(data.mu.values[i, j])) if ok})
                f = FitResult(label=label, model="herschel_bulkley",
                              message=f"failed: no shear-thinning point at phi = {phi:g} (its points: {', '.join(found)})")
            else:
                f = _hb(label, data.J.values[i, j][mj], data.mu.values[i, j][mj], data.mu_err.values[i, j][mj],
                        sys_of["J"][i, j][mj], sys_of["mu"][i, j][mj], nu=0.5)
            fits.append(f)
            if f.ok:
                mu_c_phi[i, j], mu_c_phi_err[i, j] = f.params["mu_c"], f.errors["mu_c"]
                a_phi[i, j], a_phi_err[i, j] = f.params["a"], f.errors["a"]
    # the paper subtracts the analogue's mu_c from the analogue and Brownian data (nu = 1/2 here)
    shift = [sub.get("analogue", np.nan) if s in ("brownian", "analogue") else sub.get(s, np.nan) for s in data.system.values]
    shift = xr.DataArray(shift, dims="system", coords={"system": data.system})
    data["mu_c_subtracted"] = shift.assign_attrs(long_name="mu_c subtracted in panel (a)")
    data["mu_reduced"] = (data.mu - shift).transpose(*data.mu.dims).assign_attrs(long_name="mu - mu_c (panel a)", units="1")
    for name, arr, long in (("mu_c_phi", mu_c_phi, "mu_c per phi (nu = 1/2)"), ("mu_c_phi_err", mu_c_phi_err, "its error"),
                            ("a_phi", a_phi, "a per phi (nu = 1/2)"), ("a_phi_err", a_phi_err, "its error")):
        data[name] = (("system", "phi"), arr, {"long_name": long, "units": "1"})
    data = xr.merge([data, fits_dataset(fits)], combine_attrs="drop")
    data.attrs.update(mode_note=shared.mode_note(mode), eps_c_analogue=shared.EPS_C_LONG,
                      rigid_note="rigid: fixed phi, one shear rate per phi (J depends on phi only); "
                                 "rigid_pressure: walls under an imposed P = 1, J from the bulk shear rate, "
                                 "phi an output (phi_measured)",
                      panel_a="mu - mu_c with mu_c of the nu = 1/2 fits: the analogue's for analogue and Brownian, "
                              "the rigid fit's for the rigid reference")
    return data


def table(data: xr.Dataset) -> str:
    lines = [shared.mode_note(data.attrs.get("recipe_mode", "full")),
             "Herschel-Bulkley mu = mu_c + a J^nu (paper Eq. 3); Brownian and analogue: their shear-thinning "
             "points only (the paper's intermediate Pe), rigid: all but a low-Pe plateau:"]
    lines += fit_lines(data, width=30)
    for s in data.system.values:
        r = data.mu_reduced.sel(system=s)
        n_all = int(np.isfinite(r).sum())
        n_neg = int((r <= 0).sum())
        if n_all:
            lines.append(f"  panel (a), {s}: mu_c subtracted = {float(data.mu_c_subtracted.sel(system=s)):.4g}; "
                         f"{n_neg} of {n_all} points have mu <= mu_c (not drawn)")
    lines += figure_data.systematic_lines(data)
    lines.append(f"Paper: {shared.PAPER['mu_c_rigid']}; {shared.PAPER['mu_c_thermal']}; {shared.PAPER['nu']}")
    lines += paper.lines(data, "fig4")
    return "\n".join(lines)


def plot(data: xr.Dataset, png) -> None:
    plt = figure_style.mpl()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.4, 1, 1]})
    ax = axes[0]
    names = {"brownian": "Brownian", "analogue": "analogue", "rigid": "rigid reference",
             "rigid_pressure": "rigid, imposed P"}
    unreduced = False  # a system without a fitted mu_c (its fits failed) is drawn as mu itself
    labelled = []
    for s in data.system.values:
        phis = data.phi.values if s not in ONE_CURVE else [None]
        no_mu_c = not np.isfinite(float(data.mu_c_subtracted.sel(system=s)))
        for phi in phis:
            d = data.sel(system=s) if phi is None else data.sel(system=s, phi=phi)
            x = d.J.values.ravel()
            y, e = figure_style.positive((d.mu if no_mu_c else d.mu_reduced).values.ravel(), d.mu_err.values.ravel())
            if not np.isfinite(y).any():
                continue
            unreduced |= no_mu_c
            st = figure_style.style(s, phi)
            label = names[s] + ("" if phi is None else f", φ = {phi:g}") + (": μ, no μ_c fitted" if no_mu_c else "")
            ax.errorbar(x, y, e, ls="none", capsize=1.5, label=label,
                        mfc="none" if s == "brownian" or no_mu_c else st["color"], **st)
            hard = d.get("hard_disk")
            figure_style.mark_hard_disks(ax, x, y, None if hard is None else hard.values.ravel(), labelled)
    Jall = data.J.values[np.isfinite(data.J.values) & (data.J.values > 0)]
    if Jall.size:
        Jline = np.geomspace(Jall.min(), Jall.max(), 50)
        f = get_fit(data, "hb nu = 1/2: rigid")
        if f is not None and f.ok:
            ax.plot(Jline, f.params["a"] * Jline ** 0.5, "-", color="0.35", lw=1,
                    label=f"a J^½, rigid (a = {f.params['a']:.2f})")
        f = get_fit(data, "hb shared mu_c, nu = 1/2: analogue")
        if f is not None and f.ok:
            for k, (name, a) in enumerate((n, v) for n, v in f.params.items() if n.startswith("a[")):
                ax.plot(Jline, a * Jline ** 0.5, "--", color="0.6", lw=1,
                        label=f"a J^½, analogue φ = {name[2:-1]} (a = {a:.2f})")
    ax.set(xscale="log", yscale="log", xlabel="J = η_f γ̇/P",
           ylabel="μ − μ_c" + (" (open: μ, where no μ_c was fitted)" if unreduced else ""), title="(a)")
    figure_style.legend(ax, fontsize=6, loc="lower right", framealpha=0.6)
    for k, (var, ylabel, par) in enumerate((("mu_c_phi", "μ_c", "mu_c"), ("a_phi", "a", "a")), start=1):
        ax = axes[k]
        for s in ("analogue", "brownian"):
            if s not in data.system:
                continue
            d = data.sel(system=s)
            st = dict(marker="^" if s == "analogue" else "s", color="tab:cyan" if s == "analogue" else "tab:orange")
            ax.errorbar(d.phi, d[var], d[f"{var}_err"], ls="none", capsize=2, label=names[s], **st)
        for s, color in (("rigid", "tab:green"), ("rigid_pressure", "darkgreen")):
            f = get_fit(data, f"hb nu = 1/2: {s}")
            if f is not None and f.ok:
                v, e = f.params[par], f.errors[par]
                ax.axhline(v, color=color, lw=1.5, ls="-" if s == "rigid" else "--", label=names[s])
                ax.axhspan(v - e, v + e, color=color, alpha=0.15)
        ax.set(xlabel="φ", ylabel=ylabel, title=f"({'bc'[k - 1]}) ν = 1/2")
        figure_style.legend(ax, fontsize=7)
    fig.suptitle(f"Fig. 4 — {shared.mode_note(data.attrs.get('recipe_mode', 'full'))}", fontsize=9)
    figure_style.save(fig, png)
