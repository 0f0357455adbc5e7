"""Fig. 5: the rescaled pressure P d^2/kT against Pe (Brownian and analogue, phi = 0.73 and
0.82); inset: the pressure as Pe -> 0 against phi, two ways, with the hard-disk fluid's.

The inset draws what docs/validation.md ("The zero-shear pressure of Fig. 5") found: filled
symbols, the unsheared runs (Pe = 0); the Brownian ones follow the equation of state of the
hard-disk fluid (SHY mixture for k_n -> infinity, the solid line; full mode runs them at that
limit, quick mode 3-5 % below it at its finite k_n) up to phi = 0.76 and do not diverge near phi_J ~ 0.85, and the analogue's are the static
pressure of a relaxed packing. Open symbols: the sheared pressure at the lowest Pe run
(Brownian: brownian_pair and brownian_map; analogue: analogue_pair), with its (phi_J - phi)^-beta
law fitted from phi = 0.73 (LOW_PE_FIT_PHI; dashed; beta free where four phi allow it, else 2):
the protocol the paper's inset most likely used. The (phi_J - phi)^-2 fits of the unsheared
points are kept in the table.

Paper (caption of its Fig. 5): same symbols as Fig. 2; inset: Brownian squares, analogue
triangles, line: a phenomenological fit diverging as (phi_J - phi)^-2. Its text: the analogue
captures the dynamic pressure of shearing but not the thermal one.

P is the particle-borne pressure S_yy (contacts, or the entropic forces): the ideal-gas part
n kT is not in it (for the Brownian system it would add n kT = 4 phi kT/(pi <d^2>) ~ phi kT/d^2).

Sweeps: brownian_pair, brownian_map and analogue_pair (shared with Figs. 1-4) and ``zero_shear``:
unsheared scenes (Pe = 0, ``run.steps``), Brownian and analogue (eps_c = EPS_C_LONG = 0.1 d as in the
sheared sweeps). Full and smoke run both at their rigid limit (zero_shear): the Brownian disks as
hard disks under heyes_melrose_bridge, the analogue in entropic_log's generalized_limit form. Quick
keeps soft contacts at a fixed k_n (the k_n = 1e4 P rule calibrates under shear only; 1e5 kT/d^2,
2100 to 9000 P from phi = 0.73 up), whose steps give about 1 + 2 Brownian times zeta d^2/kT at
phi = 0.73 (dt = 0.05 zeta/k_n): the start (a random packing, overlaps up to 1 %) must be
forgotten before P is averaged.

Modes:

=======  =====  ================================  ===============================  ===========================
mode     N      zero-shear phi                    contacts                         equilibration + average
=======  =====  ================================  ===============================  ===========================
full     1000   0.60 0.65 0.70 0.73 0.76 0.79 0.82   rigid limit (bridge dt 2.5e-4)   100 + 400 time units
quick    100    0.60 0.67 0.73 0.78 0.82             soft, k_n = 1e5                  2e6 + 4e6 steps
smoke    32     0.70 0.78                            rigid limit (bridge dt 1e-3)     0.5 + 1 time units
=======  =====  ================================  ===============================  ===========================

Sheared points as Fig. 2 (shared.PARAMS).
"""
from __future__ import annotations

import numpy as np
import xarray as xr
from rheosim.analysis.equation_of_state import contact_pressure, uniform_moments
from rheosim.analysis.fits import fit_curve, fit_lines, fits_dataset, try_fit
from rheosim.analysis.rheology import pm, viscosity_divergence

from . import figure_data, figure_style, paper, shared

TITLE = ("rescaled pressure P d^2/kT vs Pe; inset: P(phi) unsheared (with the hard-disk fluid) and at the "
         "lowest sheared Pe (with A (phi_J - phi)^-beta from phi = 0.73, beta free where four phi allow it)")
MODES = {
    # full and smoke: each system at its rigid limit (rigid_limit; zero_shear's docstring), quick soft
    "full": {"shared": shared.PARAMS["full"], "phi_zero": (0.60, 0.65, 0.70, 0.73, 0.76, 0.79, 0.82),
             "rigid_limit": True, "hard_dt": 2.5e-4, "limit_equilibration": 100.0, "limit_time": 400.0},
    "quick": {"shared": shared.PARAMS["quick"], "phi_zero": (0.60, 0.67, 0.73, 0.78, 0.82),
              "kn_zero": 1.0e5, "equilibration_steps": 2_000_000, "steps": 4_000_000, "rigid_limit": False},
    "smoke": {"shared": shared.PARAMS["smoke"], "phi_zero": (0.70, 0.78),
              "rigid_limit": True, "hard_dt": 1e-3, "limit_equilibration": 0.5, "limit_time": 1.0},
}


def zero_shear(mode: str):
    """The unsheared scenes (Pe = 0), Brownian and analogue, on phi_zero.

    ``rigid_limit`` (full, smoke): both at k_n -> infinity, with no stiffness. The Brownian disks
    as hard disks under heyes_melrose_bridge at hard_dt (full 2.5e-4: x = D_rel dt (P/n kT)^2 at
    most 0.025 up to phi = 0.82 with D_rel = 2 kT/zeta_eff, below the 0.043 at which the bridge's
    equation of state at rest was within 0.06 % of the Monte Carlo, docs/validation.md "Contacts
    within a step"; tests/test_validation_zero_shear.py); the analogue
    as entropic_log's generalized_limit form under adaptive_heun (shared.analogue_limit_base);
    both for limit_equilibration then limit_time [eta_f d^3/kT] (full: 100 + 400, about 2 + 8
    Brownian times d^2 zeta_eff/kT at phi = 0.82). Otherwise soft contacts at the fixed kn_zero and
    Euler-Maruyama at 0.05 zeta/k_n for equilibration_steps + steps (quick; the module docstring)."""
    m = MODES[mode]
    p = m["shared"]
    if m["rigid_limit"]:
        return shared.at_rest_rigid_limit("zero_shear", p, m["phi_zero"], shared.EPS_C_LONG, m["hard_dt"],
                                          m["limit_equilibration"], m["limit_time"])
    base = shared.sheared_base(p)
    base["system"]["Pe"] = 0.0
    base.pop("stiffness")
    base["potentials"] = [shared.harmonic(m["kn_zero"])]
    base["run"] = {"equilibration_steps": m["equilibration_steps"], "steps": m["steps"], "chunk": p.chunk}
    systems = {"brownian": shared.brownian(p),
               "analogue": {"set": {"potentials": [shared.entropic(m["kn_zero"], shared.EPS_C_LONG)]}}}
    return shared.sweep("zero_shear", base, systems, {"system.phi": list(m["phi_zero"]), "system.Pe": [0.0]})


def zero_shear_note(mode: str) -> str:
    """How the unsheared points were run (the Dataset's ``zero_shear`` attribute, the table's line)."""
    m = MODES[mode]
    if m["rigid_limit"]:
        return (f"rigid limit: Brownian hard disks (heyes_melrose_bridge, dt = {m['hard_dt']:g}), analogue "
                f"entropic_log generalized_limit (adaptive_heun); {m['limit_equilibration']:g} + "
                f"{m['limit_time']:g} time units")
    return f"soft contacts at k_n = {m['kn_zero']:g} kT/d^2 (Euler-Maruyama, 0.05 zeta/k_n)"


def sweeps(mode: str) -> dict:
    return {**shared.brownian_pair(mode), **shared.brownian_map(mode), **shared.analogue_pair(mode),
            "zero_shear": zero_shear(mode)}


# the lowest-Pe sheared P is fitted from this phi up: below it P follows the fluid, not a divergence
# (docs/validation.md: phi >= 0.73 gives phi_J = 0.856 +- 0.008, beta = 1.35 +- 0.15; quick mode has
# only 0.73 and 0.82 there, too few for a fit, so no law is drawn; full mode has four)
LOW_PE_FIT_PHI = 0.73


def lowest_pe(grid: xr.Dataset, name: str = "P") -> xr.Dataset:
    """Per (system, phi) the value of ``name`` (and its error) at the lowest Pe where it is finite,
    and that Pe: the low-Pe end of the sheared curves."""
    v = grid[name].transpose("system", "phi", "Pe").values
    e = grid[f"{name}_err"].transpose("system", "phi", "Pe").values
    pe = grid.Pe.values
    out_v, out_e, out_pe = (np.full(v.shape[:2], np.nan) for _ in range(3))
    for i in range(v.shape[0]):
        for j in range(v.shape[1]):
            ok = np.flatnonzero(np.isfinite(v[i, j]))
            if ok.size:
                k = ok[np.argmin(pe[ok])]
                out_v[i, j], out_e[i, j], out_pe[i, j] = v[i, j, k], e[i, j, k], pe[k]
    dims = ("system_low", "phi_low")
    coords = {"system_low": grid.system.values, "phi_low": grid.phi.values}
    return xr.Dataset({name: (dims, out_v), f"{name}_err": (dims, out_e), "Pe_low": (dims, out_pe)}, coords=coords)


def analyse(inputs, mode: str) -> xr.Dataset:
    kT = figure_data.kt_of(inputs, "brownian_pair")
    names = ("P", "eta", "J")
    sheared = figure_data.union(*(figure_data.grid(inputs, k, names) for k in ("brownian_pair", "analogue_pair")))
    # the inset's lowest-Pe points: Brownian from brownian_pair and (if run) brownian_map, on one phi axis
    sheared_all = figure_data.union(figure_data.pick(figure_data.brownian_grid(inputs), names),
                                    figure_data.grid(inputs, "analogue_pair", names))
    data = xr.Dataset({"P_reduced": (sheared.P / kT).assign_attrs(units="1", long_name="P d^2/kT (particle-borne)"),
                       "P_reduced_err": (sheared.P_err / kT).assign_attrs(units="1")})
    if "hard_disk" in sheared:  # the Brownian points that are the hard-disk limit (Pe <= 1)
        data["hard_disk"] = (sheared.hard_disk.fillna(0) == 1).assign_attrs(
            long_name="point is the hard-disk dt -> 0 limit (else soft contacts, k_n = 1e4 P)")
    if "hd_reference_Pe" in sheared:  # hard-disk points whose dt bias is their laddered neighbour's
        data["hd_reference_Pe"] = sheared.hd_reference_Pe
    z = figure_data.grid(inputs, "zero_shear", ("P", "max_overlap")).isel(Pe=0, drop=True)
    z = z.rename(phi="phi_zero", system="system_zero")
    data["P0_reduced"] = (z.P / kT).assign_attrs(units="1", long_name="zero-shear P d^2/kT (particle-borne)")
    data["P0_reduced_err"] = (z.P_err / kT).assign_attrs(units="1")
    data["P0_max_overlap"] = z.max_overlap.assign_attrs(long_name="largest overlap (d_ij - r)/d_ij, zero shear")
    fits = []
    curve = np.linspace(float(z.phi_zero.min()), float(z.phi_zero.max()), 2)
    laws = {}
    for s in z.system_zero.values:
        p0, e0 = data.P0_reduced.sel(system_zero=s).values, data.P0_reduced_err.sel(system_zero=s).values
        for label, beta in ((f"P0 divergence (beta = 2): {s}", 2.0), (f"P0 divergence (beta free): {s}", None)):
            fits.append(try_fit(label, "viscosity_divergence", viscosity_divergence, z.phi_zero.values,
                                       p0, e0, beta=beta))
        f = fits[-2]
        if f.ok:
            curve = np.union1d(curve, np.linspace(float(z.phi_zero.min()), f.params["phi_J"] - 1e-3, 100))
        laws[s] = f
    # the low-Pe end of the sheared curves, and its (phi_J - phi)^-2 law: what the paper's inset
    # most likely shows (docs/validation.md, "The zero-shear pressure of Fig. 5")
    low = lowest_pe(sheared_all)
    data["P_lowpe_reduced"] = (low.P / kT).assign_attrs(units="1", long_name="sheared P d^2/kT at the lowest Pe run")
    data["P_lowpe_reduced_err"] = (low.P_err / kT).assign_attrs(units="1")
    data["Pe_low"] = low.Pe_low.assign_attrs(long_name="the Pe of P_lowpe_reduced")
    low_laws = {}
    dense = low.phi_low.values >= LOW_PE_FIT_PHI - 1e-9
    for s in low.system_low.values:
        args = (low.phi_low.values[dense], data.P_lowpe_reduced.sel(system_low=s).values[dense],
                data.P_lowpe_reduced_err.sel(system_low=s).values[dense])
        two = try_fit(f"lowest-Pe P divergence, phi >= {LOW_PE_FIT_PHI:g} (beta = 2): {s}", "viscosity_divergence",
                      viscosity_divergence, *args, beta=2.0)
        free = try_fit(f"lowest-Pe P divergence, phi >= {LOW_PE_FIT_PHI:g} (beta free): {s}", "viscosity_divergence",
                       viscosity_divergence, *args)
        fits += [two, free]
        f = free if free.ok else two  # drawn: beta free where four phi allow it, else 2, else none
        low_laws[s] = f
        if f.ok:
            curve = np.union1d(curve, np.linspace(LOW_PE_FIT_PHI, f.params["phi_J"] - 1e-3, 100))
    data = data.assign_coords(phi_curve=("phi_curve", curve))
    data["P0_law"] = (("system_zero", "phi_curve"), np.array([fit_curve(laws[s], curve)
                                                              for s in z.system_zero.values]),
                      {"long_name": "fit A (phi_J - phi)^-2 of the zero-shear pressure"})
    data["P_lowpe_law"] = (("system_low", "phi_curve"), np.array([fit_curve(low_laws[s], curve)
                                                                 for s in low.system_low.values]),
                           {"long_name": "fit A (phi_J - phi)^-beta of the lowest-Pe sheared pressure (beta free, else 2)"})
    m = uniform_moments()
    data["P0_fluid"] = ("phi_curve", np.asarray(contact_pressure(np.clip(curve, 0.0, 0.9), m["m1"], m["m2"])),
                        {"long_name": "hard-disk fluid contact pressure P d^2/kT (SHY mixture, Henderson Z_s)"})
    data = xr.merge([data, fits_dataset(fits)], combine_attrs="drop")
    data.attrs.update(mode_note=shared.mode_note(mode), kT=kT, zero_shear=zero_shear_note(mode),
                      pressure_note="particle-borne S_yy; the ideal-gas n kT is not included")
    if not MODES[mode]["rigid_limit"]:
        data.attrs["kn_zero"] = MODES[mode]["kn_zero"]
    return data


def table(data: xr.Dataset) -> str:
    lines = [shared.mode_note(data.attrs.get("recipe_mode", "full")),
             f"Zero-shear points: {data.attrs.get('zero_shear', '')}",
             "Zero-shear pressure P0 d^2/kT = A (phi_J - phi)^-beta:"] + fit_lines(data, width=36)
    lines.append("Zero-shear P0 d^2/kT per phi:")
    for phi in data.phi_zero.values:
        vals = "   ".join(f"{s}: {pm(float(data.P0_reduced.sel(system_zero=s, phi_zero=phi)), float(data.P0_reduced_err.sel(system_zero=s, phi_zero=phi)))}"
                           for s in data.system_zero.values)
        lines.append(f"  phi = {phi:<6g} {vals}")
    if "P_lowpe_reduced" in data:
        lines.append(f"Sheared P d^2/kT at the lowest Pe run (the inset's open symbols; dashed: their (phi_J - phi)^-beta "
                     f"law from phi = {LOW_PE_FIT_PHI:g}, drawn only where it could be fitted):")
        for s in data.system_low.values:
            for phi in data.phi_low.values:
                d = data.sel(system_low=s, phi_low=phi)
                if np.isfinite(float(d.P_lowpe_reduced)):
                    lines.append(f"  {s:9s} phi = {phi:<5g} Pe = {float(d.Pe_low):.3g}: "
                                 f"{pm(float(d.P_lowpe_reduced), float(d.P_lowpe_reduced_err))}")
    lines.append("Hard-disk fluid (SHY mixture, Henderson Z_s) P d^2/kT: " + ", ".join(
        f"{x:.2f}: {float(contact_pressure(x, 1.0, 13.0 / 12.0)):.2f}" for x in data.phi_zero.values))
    lines.append("Sheared P d^2/kT (panel) at the lowest and highest Pe:")
    for s in data.system.values:
        for phi in data.phi.values:
            d = data.sel(system=s, phi=phi)
            ok = np.isfinite(d.P_reduced.values)
            if ok.any():
                i, j = np.flatnonzero(ok)[[0, -1]]
                lines.append(f"  {s:9s} phi = {phi:<5g} Pe = {float(d.Pe[i]):.3g}: {pm(float(d.P_reduced[i]), float(d.P_reduced_err[i]))}"
                             f";  Pe = {float(d.Pe[j]):.3g}: {pm(float(d.P_reduced[j]), float(d.P_reduced_err[j]))}")
    lines.append(f"Paper: {shared.PAPER['P0']}; the analogue lacks the thermal part of the pressure")
    lines += paper.lines(data, "fig5")
    return "\n".join(lines)


def plot(data: xr.Dataset, png) -> None:
    plt = figure_style.mpl()
    fig, ax = plt.subplots(figsize=(6.2, 4.6))
    names = {"brownian": "Brownian", "analogue": "analogue"}
    labelled = []
    for s in data.system.values:
        for phi in data.phi.values:
            d = data.sel(system=s, phi=phi)
            y, e = figure_style.positive(d.P_reduced, d.P_reduced_err)
            if not np.isfinite(y).any():
                continue
            st = figure_style.style(s, phi)
            ax.errorbar(d.Pe, y, e, ls="-", lw=1, capsize=2, mfc="none" if s == "brownian" else st["color"],
                        label=f"{names.get(s, s)}, φ = {phi:g}", **st)
            figure_style.mark_hard_disks(ax, d.Pe, y, d.get("hard_disk"), labelled)
    ax.set(xscale="log", yscale="log", xlabel="Pe = η_f γ̇ d³/kT", ylabel="P d²/kT (particle-borne)")
    figure_style.legend(ax, fontsize=7, loc="lower right")
    inset = ax.inset_axes([0.17, 0.56, 0.36, 0.38])
    colors = {"brownian": "tab:orange", "analogue": "tab:cyan"}
    for s in data.system_zero.values:  # unsheared runs: filled
        d = data.sel(system_zero=s)
        y, e = figure_style.positive(d.P0_reduced, d.P0_reduced_err)
        inset.errorbar(d.phi_zero, y, e, ls="none", marker="s" if s == "brownian" else "^", ms=4,
                       color=colors.get(s, "k"), capsize=1.5, label=f"{names.get(s, s)}, unsheared")
    inset.plot(data.phi_curve, data.P0_fluid, "k-", lw=0.8, label="hard-disk fluid, k_n → ∞ (SHY)")
    if "P_lowpe_reduced" in data:  # the low-Pe end of the sheared curves: open, with its divergence law
        for s in data.system_low.values:
            d = data.sel(system_low=s)
            y, e = figure_style.positive(d.P_lowpe_reduced, d.P_lowpe_reduced_err)
            if not np.isfinite(y).any():
                continue
            inset.errorbar(d.phi_low, y, e, ls="none", marker="s" if s == "brownian" else "^", ms=4, mfc="none",
                           color=colors.get(s, "k"), capsize=1.5,
                           label=f"{names.get(s, s)}, sheared, Pe = {np.nanmin(d.Pe_low.values):.2g}")
            inset.plot(data.phi_curve, figure_style.positive(d.P_lowpe_law), "--", color=colors.get(s, "k"), lw=0.8)
    inset.legend(fontsize=4.5, loc="upper left", frameon=False)
    inset.set_yscale("log")
    inset.set_xlabel("φ", fontsize=7)
    inset.set_ylabel("P d²/kT: Pe = 0 (filled), lowest Pe (open)", fontsize=6)
    inset.tick_params(labelsize=6)
    ax.set_title(f"Fig. 5 — {shared.mode_note(data.attrs.get('recipe_mode', 'full'))}", fontsize=8)
    figure_style.save(fig, png)
