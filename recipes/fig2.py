"""Fig. 2: (a) eta/eta_f against Pe at phi = 0.73 and 0.82, Brownian and analogue;
(b) the rheological regimes in the (phi, Pe) plane.

Paper (caption of its Fig. 2): Brownian squares (orange phi = 0.73, red 0.82), analogue
triangles (turquoise 0.73, yellow 0.82 pointing down); log-log axes. (b): Newtonian at small
Pe (viscosity eta_B), shear thinning, Newtonian at large Pe (eta_H).

Sweeps (recipes/shared.py): brownian_pair, analogue_pair (eps_c = EPS_C_LONG = 0.1 d, chosen from
the eps_c scan of docs/validation.md) and brownian_map (more phi for the regime map).

Regimes: rheosim.analysis.rheology.classify_regimes along each eta(Pe) curve (flat where
|d ln eta/d ln Pe| <= max(0.1, 2 sigma)); the boundary between two regimes is drawn at the
geometric mean of the two Pe values on either side of it.

Modes (the shared parameters are shared.PARAMS):

=======  =====  ==============================  ==============================  ================
mode     N      phi (a) / map                   Pe                              strain
=======  =====  ==============================  ==============================  ================
full     1000   0.73, 0.82 / 0.50 ... 0.79 (6)  1e-3 ... 100, half decades (11)  2 + 10
quick    100    0.73, 0.82 / 0.60, 0.67         0.01 ... 100 (9)                 0.3 + 1
smoke    32     0.73 / 0.65                     1, 10                           0.02 + 0.05
=======  =====  ==============================  ==============================  ================
"""
from __future__ import annotations

import numpy as np
import xarray as xr
from rheosim.analysis.rheology import classify_regimes, pm

from . import figure_data, figure_style, shared

TITLE = "eta/eta_f vs Pe at phi = 0.73, 0.82 (Brownian vs analogue) and the regime map in (phi, Pe)"
MODES = {mode: {"shared": shared.PARAMS[mode]} for mode in ("full", "quick", "smoke")}
REGIME_COLOURS = {"low_pe_plateau": "tab:blue", "shear_thinning": "gold", "high_pe_plateau": "hotpink",
                  "plateau": "grey", "unclassified": "white", "missing": "white"}
REGIME_NAMES = {"low_pe_plateau": "Newtonian, low Pe (eta_B)", "shear_thinning": "shear thinning",
                "high_pe_plateau": "Newtonian, high Pe (eta_H)", "plateau": "flat (side undetermined)"}


def sweeps(mode: str) -> dict:
    return {**shared.brownian_pair(mode), **shared.analogue_pair(mode), **shared.brownian_map(mode)}


def regimes(ds: xr.Dataset) -> xr.DataArray:
    """classify_regimes along Pe for every (system, phi)."""
    out = np.full(ds.eta.shape, "missing", dtype=object)
    dims = ds.eta.dims
    eta = ds.eta.transpose("system", "phi", "Pe")
    err = ds.eta_err.transpose("system", "phi", "Pe")
    for i in range(ds.sizes["system"]):
        for j in range(ds.sizes["phi"]):
            out[i, j] = classify_regimes(ds.Pe.values, eta.values[i, j], err.values[i, j])
    return xr.DataArray(out, dims=("system", "phi", "Pe"), coords={d: ds[d] for d in ("system", "phi", "Pe")},
                        attrs={"long_name": "rheological regime (classify_regimes)"}).transpose(*dims)


def boundaries(pe: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(end of the low-Pe plateau, start of the high-Pe plateau): geometric means of the Pe on
    either side of each change of regime; NaN where the curve does not show it."""
    order = np.argsort(pe)
    pe, labels = pe[order], labels[order]
    low = high = np.nan
    for k in range(pe.size - 1):
        if labels[k] == "low_pe_plateau" and labels[k + 1] != "low_pe_plateau":
            low = float(np.sqrt(pe[k] * pe[k + 1]))
        if labels[k] != "high_pe_plateau" and labels[k + 1] == "high_pe_plateau" and labels[k] != "missing":
            high = float(np.sqrt(pe[k] * pe[k + 1]))
    return low, high


def analyse(inputs, mode: str) -> xr.Dataset:
    data = figure_data.union(figure_data.brownian_grid(inputs), figure_data.grid(inputs, "analogue_pair"))
    data["regime"] = regimes(data)
    low, high = [], []
    for phi in data.phi.values:
        lo, hi = boundaries(data.Pe.values, data.regime.sel(system="brownian", phi=phi).values)
        low.append(lo)
        high.append(hi)
    data["Pe_low_plateau_end"] = ("phi", np.array(low), {"long_name": "Brownian: end of the low-Pe Newtonian plateau"})
    data["Pe_high_plateau_start"] = ("phi", np.array(high), {"long_name": "Brownian: start of the high-Pe Newtonian plateau"})
    data["phi_pair"] = ("phi_pair", np.array(shared.PARAMS[mode].phi_pair), {"long_name": "phi of panel (a)"})
    data.eta.attrs.update(units="1", long_name="particle-borne viscosity eta/eta_f (fluid part excluded)")
    data.attrs.update(panel_a="eta(system, phi_pair, Pe)", panel_b="regime(system='brownian', phi, Pe)",
                      eps_c_analogue=shared.EPS_C_LONG, mode_note=shared.mode_note(mode))
    return data


def table(data: xr.Dataset) -> str:
    lines = [shared.mode_note(data.attrs.get("recipe_mode", "full")),
             "eta/eta_f (particle-borne) against Pe: Brownian | analogue (eps_c = "
             f"{data.attrs.get('eps_c_analogue', shared.EPS_C_LONG)} d) | ratio analogue/Brownian"]
    for phi in data.phi_pair.values:
        lines.append(f"phi = {phi:g}")
        for pe in data.Pe.values:
            b = data.sel(system="brownian", phi=phi, Pe=pe)
            a = data.sel(system="analogue", phi=phi, Pe=pe) if "analogue" in data.system else None
            eb, ea = float(b.eta), float(a.eta) if a is not None else np.nan
            ratio = ea / eb if np.isfinite(ea) and np.isfinite(eb) and eb > 0 else np.nan
            lines.append(f"  Pe = {pe:<8.3g} {pm(eb, float(b.eta_err)):>20s} | "
                         f"{pm(ea, float(a.eta_err)) if a is not None else 'nan':>20s} | {ratio:.3g}"
                         f"   [{b.regime.item()}]")
    lines.append("Brownian regimes per phi (end of the low-Pe plateau, start of the high-Pe plateau):")
    for phi in data.phi.values:
        lo, hi = float(data.Pe_low_plateau_end.sel(phi=phi)), float(data.Pe_high_plateau_start.sel(phi=phi))
        lines.append(f"  phi = {phi:<6g} low plateau ends at Pe ~ {lo:.3g}; high plateau from Pe ~ {hi:.3g}"
                     .replace("nan", "(not seen)"))
    lines.append("Paper: three regimes for the Brownian system, the second Newtonian one at Pe > 1; "
                 "analogue and Brownian agree above a cross-over Pe")
    return "\n".join(lines)


def plot(data: xr.Dataset, png) -> None:
    plt = figure_style.mpl()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    pairs = [float(v) for v in data.phi_pair.values]
    labelled = []
    k = 0
    for phi in data.phi.values:
        if any(abs(phi - q) < 1e-9 for q in pairs):
            continue
        d = data.sel(system="brownian", phi=phi)
        y, e = figure_style.positive(d.eta, d.eta_err)
        ax1.errorbar(d.Pe, y, e, ls="-", lw=0.8, ms=3, capsize=1.5, alpha=0.6,
                     label=f"Brownian, φ = {phi:g} (map)", **figure_style.style("brownian", phi, k))
        figure_style.mark_hard_disks(ax1, d.Pe, y, d.get("hard_disk"), labelled)
        k += 1
    for system, name in (("brownian", "Brownian"), ("analogue", "analogue")):
        if system not in data.system:
            continue
        for phi in pairs:
            d = data.sel(system=system, phi=phi)
            y, e = figure_style.positive(d.eta, d.eta_err)
            st = figure_style.style(system, phi)
            ax1.errorbar(d.Pe, y, e, ls="-", lw=1, capsize=2, mfc="none" if system == "brownian" else st["color"],
                         label=f"{name}, φ = {phi:g}", **st)
            figure_style.mark_hard_disks(ax1, d.Pe, y, d.get("hard_disk"), labelled)
    ax1.set(xscale="log", yscale="log", xlabel="Pe = η_f γ̇ d³/kT", ylabel="η/η_f (particle-borne)",
            title="(a)")
    figure_style.legend(ax1, fontsize=7)
    b = data.sel(system="brownian")
    phis = np.repeat(b.phi.values[:, None], b.sizes["Pe"], axis=1)
    pes = np.repeat(b.Pe.values[None, :], b.sizes["phi"], axis=0)
    reg = b.regime.transpose("phi", "Pe").values
    for label, colour in REGIME_COLOURS.items():
        m = reg == label
        if m.any() and label in REGIME_NAMES:
            ax2.scatter(phis[m], pes[m], c=colour, marker="s", s=60, edgecolors="k", linewidths=0.5,
                        label=REGIME_NAMES[label])
    for var, ls in (("Pe_low_plateau_end", "--"), ("Pe_high_plateau_start", "-.")):
        v = data[var].values
        ok = np.isfinite(v)
        if ok.any():
            ax2.plot(data.phi.values[ok], v[ok], "k" + ls, lw=1)
    ax2.set(yscale="log", xlabel="φ", ylabel="Pe", title="(b) Brownian regimes")
    figure_style.legend(ax2, fontsize=7, loc="best")
    fig.suptitle(f"Fig. 2 — {shared.mode_note(data.attrs.get('recipe_mode', 'full'))}", fontsize=9)
    figure_style.save(fig, png)
