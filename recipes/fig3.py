"""Fig. 3: the Newtonian plateaus eta_B(phi) (low Pe) and eta_H(phi) (high Pe) of the Brownian
suspension; eta_H fitted by A (phi_J - phi)^-2, eta_B drawn from it by paper Eq. 4.

Paper (caption of its Fig. 3): red squares eta_B, green triangles eta_H; black line on the
triangles: the law eta_H ~ (phi_J - phi)^-2; black line on the squares: deduced from it by
Eq. 4, eta_B(phi) = eta_H((1 + eps_c/d)^2 phi). Its text: exponent 2 +- 0.5.

Recipe: the Brownian Pe scans at every phi (sweeps brownian_pair + brownian_map, the same points
as Fig. 2); the plateaus, fits and eps_c by figure_data.plateau_laws: plateau points by
classify_regimes, eta_H fitted with beta = 2 (drawn, solid) and free (dashed), eps_c(phi) from
Eq. 4 per phi and a straight line through it, which draws the eta_B curve. A phi whose curve
does not reach a plateau has no point (quick mode: the low-Pe plateau is reached only at the
smaller phi).

Modes: as Fig. 2 (shared.PARAMS): full N = 1000, phi = 0.50 ... 0.82 (8), Pe = 1e-3 ... 100;
quick N = 100, phi = 0.60, 0.67, 0.73, 0.82, Pe = 0.01 ... 100; smoke N = 32, two phi, Pe 0.3, 3.

Second estimate of eta_B: Green-Kubo at Pe = 0 (sweeps brownian_gk_<phi>, the stress_correlation
observer; docs/validation.md), drawn as open diamonds at every phi of shared.PARAMS[mode].gk_phi.
It stands in for the sheared plateau where that is out of reach (eta_B_used, eta_B_source; quick
mode: phi >= 0.73), with eps_c_gk from Eq. 4; the Eq. 4 curve and eps_c stay the sheared ones.
"""
from __future__ import annotations

import numpy as np
import xarray as xr
from rheosim.analysis.fits import fit_lines, fits_dataset, get_fit
from rheosim.analysis.rheology import eps_c_from_viscosity, pm

from . import figure_data, figure_style, paper, shared
from .figure_data import get_from

TITLE = "Newtonian plateaus eta_B(phi), eta_H(phi); eta_H ~ (phi_J - phi)^-2 fit, eta_B from Eq. 4"
MODES = {mode: {"shared": shared.PARAMS[mode]} for mode in ("full", "quick", "smoke")}


def sweeps(mode: str) -> dict:
    return {**shared.brownian_pair(mode), **shared.brownian_map(mode), **shared.brownian_gk(mode)}


def with_green_kubo(data: xr.Dataset, gk: xr.Dataset | None, fits) -> xr.Dataset:
    """The Green-Kubo eta_B (Pe = 0) beside the sheared plateau: eta_B_gk, G_inf, t_gk, P0_gk;
    eta_B_used (the plateau where it exists, else Green-Kubo) with eta_B_source; eps_c_gk from
    Eq. 4 with the Green-Kubo eta_B (the beta = 2 law of eta_H)."""
    if gk is None:
        return data
    data = xr.merge([data, gk], join="outer", combine_attrs="drop")
    plateau = np.isfinite(data.eta_B.values)
    gk_ok = np.isfinite(data.eta_B_gk.values)
    data["eta_B_used"] = ("phi", np.where(plateau, data.eta_B.values, data.eta_B_gk.values),
                          {"long_name": "eta_B/eta_f: the sheared low-Pe plateau, else Green-Kubo at Pe = 0"})
    data["eta_B_used_err"] = ("phi", np.where(plateau, data.eta_B_err.values, data.eta_B_gk_err.values))
    data["eta_B_source"] = ("phi", np.array(["sheared plateau" if a else "Green-Kubo" if b else "none"
                                             for a, b in zip(plateau, gk_ok)], dtype=object))
    h2 = get_from(fits, "eta_H divergence (beta = 2)")
    eps = err = np.full(data.phi.size, np.nan)
    if h2 is not None and h2.ok:
        eps, err = eps_c_from_viscosity(data.phi.values, data.eta_B_gk.values, h2, data.eta_B_gk_err.values)
    data["eps_c_gk"] = ("phi", eps, {"units": "d", "long_name": "eps_c from Eq. 4 with the Green-Kubo eta_B"})
    data["eps_c_gk_err"] = ("phi", err, {"units": "d"})
    return data


def analyse(inputs, mode: str) -> xr.Dataset:
    grid = figure_data.brownian_grid(inputs)
    laws, fits = figure_data.plateau_laws(grid)
    data = xr.merge([laws, grid.sel(system="brownian", drop=True)[["eta", "eta_err"]]], combine_attrs="drop")
    data = xr.merge([data, fits_dataset(fits)], combine_attrs="drop")
    data = with_green_kubo(data, figure_data.gk_grid(inputs), fits)
    data.attrs.update(mode_note=shared.mode_note(mode),
                      eta_note="particle-borne eta/eta_f; the suspension's eta_s/eta_f is 1 + eta/eta_f")
    return data


def table(data: xr.Dataset) -> str:
    lines = [shared.mode_note(data.attrs.get("recipe_mode", "full")), "Fits:"] + fit_lines(data)
    lines.append("Plateaus per phi (eta/eta_f) and eps_c from Eq. 4 [d]:")
    for phi in data.phi.values:
        d = data.sel(phi=phi)
        lines.append(f"  phi = {phi:<6g} eta_B = {pm(float(d.eta_B), float(d.eta_B_err)):>18s}   "
                     f"eta_H = {pm(float(d.eta_H), float(d.eta_H_err)):>18s}   "
                     f"eps_c = {pm(float(d.eps_c), float(d.eps_c_err))}")
    if "eta_B_gk" in data:
        lines.append("Green-Kubo eta_B at Pe = 0 ((A/kT) int <S_xy(0) S_xy(t)> dt; used where the plateau is missing):")
        for phi in data.phi.values:
            d = data.sel(phi=phi)
            if np.isfinite(float(d.eta_B_gk)):
                lines.append(f"  phi = {phi:<6g} eta_B_gk = {pm(float(d.eta_B_gk), float(d.eta_B_gk_err)):>18s}   "
                             f"cut-off t = {float(d.t_gk):.3g}   eps_c = {pm(float(d.eps_c_gk), float(d.eps_c_gk_err))}"
                             f"   eta_B used: {str(d.eta_B_source.values)}"
                             + figure_data.deviation_note(float(d.eta_B_gk), float(d.eta_B_gk_err), float(d.eta_B),
                                                          float(d.eta_B_err), "the sheared plateau")
                             + ("   (systematic not estimated)" if not np.isfinite(float(d.get("eta_B_gk_sys", np.nan))) else ""))
    lines.append(f"Paper: {shared.PAPER['eta_H']}; eta_B = eta_H((1 + eps_c/d)^2 phi) (Eq. 4); {shared.PAPER['eps_c']}")
    lines += paper.lines(data, "fig3")
    return "\n".join(lines)


def plot(data: xr.Dataset, png) -> None:
    plt = figure_style.mpl()
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    labelled: list = []
    for var, st, label in (("eta_B", dict(marker="s", color="tab:red"), "η_B (low-Pe plateau)"),
                           ("eta_H", dict(marker="^", color="tab:green"), "η_H (high-Pe plateau)")):
        y, e = figure_style.positive(data[var], data[f"{var}_err"])
        ax.errorbar(data.phi, y, e, ls="none", capsize=2, label=label, **st)
        figure_style.mark_hard_disks(ax, data.phi, y, data.get(f"{var}_hard_disk"), labelled)
    if "eta_B_gk" in data:
        y, e = figure_style.positive(data.eta_B_gk, data.eta_B_gk_err)
        ax.errorbar(data.phi, y, e, ls="none", capsize=2, marker="D", mfc="none", color="tab:red",
                    label="η_B (Green–Kubo, Pe = 0)")
    h2 = get_fit(data, "eta_H divergence (beta = 2)")
    hf = get_fit(data, "eta_H divergence (beta free)")
    if h2 is not None and h2.ok:
        ax.plot(data.phi_curve, figure_style.positive(data.eta_H_law), "k-", lw=1,
                label=f"η_H ∝ (φ_J − φ)^−2, φ_J = {h2.params['phi_J']:.3f}")
        ax.plot(data.phi_curve, figure_style.positive(data.eta_B_eq4), "k-", lw=1, alpha=0.6, label="η_B from Eq. 4")
    if hf is not None and hf.ok:
        ax.plot(data.phi_curve, figure_style.positive(data.eta_H_law_free), "k--", lw=0.8,
                label=f"β free: β = {hf.params['beta']:.2f}")
    ax.set(yscale="log", xlabel="φ", ylabel="η/η_f (particle-borne)")
    figure_style.legend(ax, fontsize=7)
    ax.set_title(f"Fig. 3 — {shared.mode_note(data.attrs.get('recipe_mode', 'full'))}", fontsize=8)
    figure_style.save(fig, png)
