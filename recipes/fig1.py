"""Fig. 1: the suspension viscosity eta_s/eta_f (a) against Pe and (b) against phi, our fitted laws
drawn, with a user's measurements overlaid.

Paper (caption of its Fig. 1): experimental and numerical data from the literature (PMMA
colloids against Pe; non-Brownian and Brownian suspensions against phi), with the laws fitted
to the simulations (Fig. 3) drawn over them. No third-party data ship with rheosim: give your
own as CSV files (``--csv``, repeatable), with a header row naming the columns:

    phi,eta_s          (or)    Pe,eta_s          optional third column: label
    0.45,12.3                  0.01,40.1
    ...

A file whose first column is ``phi`` goes to panel (b), ``Pe`` to panel (a); ``eta_s`` is
eta_s/eta_f, the whole suspension's viscosity over the fluid's. rows starting with # are skipped.

What is drawn. The simulations give the particle-borne viscosity eta (contact stresses only);
the suspension's is eta_s = eta_f + eta, so every simulated value and law is drawn as
eta_s/eta_f = 1 + eta/eta_f. The model has no hydrodynamic interactions beyond the mean-field
drag, so it underestimates eta_s in the dilute regime (the paper's point in its Fig. 1).
(a): the Brownian eta_s/eta_f(Pe) at each simulated phi, its plateaus as horizontal lines.
(b): 1 + eta_H and 1 + eta_B per phi with the laws of Fig. 3 (eta_H ~ (phi_J - phi)^-2;
eta_B from Eq. 4 with the straight-line eps_c(phi)), and 1 + eta_B from Green-Kubo at Pe = 0
(Fig. 3's second estimate, sweeps brownian_gk_<phi>).

Data: the sweeps of Fig. 3 (brownian_pair + brownian_map), run here, or read from another
recipe store of the same mode with ``--from fig3.zarr`` (nothing is run then). Modes: as Fig. 3.
"""
from __future__ import annotations

import csv as csvlib
from pathlib import Path

import numpy as np
import xarray as xr
from rheosim.analysis.fits import fit_lines, fits_dataset
from rheosim.analysis.rheology import pm

from . import figure_data, figure_style, paper, shared

TITLE = "eta_s/eta_f vs Pe and vs phi: our fitted laws (eta_s = eta_f + eta), a user's CSV overlaid"
MODES = {mode: {"shared": shared.PARAMS[mode]} for mode in ("full", "quick", "smoke")}


def sweeps(mode: str) -> dict:
    return {**shared.brownian_pair(mode), **shared.brownian_map(mode), **shared.brownian_gk(mode)}


def read_csv(path) -> dict:
    """{'x_name': 'phi' or 'Pe', 'x', 'eta_s', 'label'} from a CSV with a header row."""
    path = Path(path)
    rows = [r for r in csvlib.reader(path.read_text().splitlines()) if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 2:
        raise ValueError(f"{path}: needs a header row and at least one data row")
    head = [c.strip() for c in rows[0]]
    x_name = {"phi": "phi", "pe": "Pe"}.get(head[0].lower())
    if x_name is None or len(head) < 2:
        raise ValueError(f"{path}: the header must be 'phi,eta_s' or 'Pe,eta_s' (optionally ',label'), got {head}")
    try:
        x = np.array([float(r[0]) for r in rows[1:]])
        y = np.array([float(r[1]) for r in rows[1:]])
    except (ValueError, IndexError) as err:
        raise ValueError(f"{path}: not a number in the first two columns ({err})") from None
    labels = [r[2].strip() if len(r) > 2 and r[2].strip() else path.stem for r in rows[1:]]
    return {"x_name": x_name, "x": x, "eta_s": y, "label": labels, "file": str(path)}


def analyse(inputs, mode: str, csv=None, source=None) -> xr.Dataset:
    grid = figure_data.brownian_grid(inputs)
    laws, fits = figure_data.plateau_laws(grid)
    b = grid.sel(system="brownian", drop=True)
    data = xr.Dataset({
        "eta_s": (1.0 + b.eta).assign_attrs(units="1", long_name="eta_s/eta_f = 1 + eta/eta_f (Brownian)"),
        "eta_s_err": b.eta_err.assign_attrs(units="1"),
        "eta_s_B": (1.0 + laws.eta_B).assign_attrs(long_name="1 + eta_B/eta_f (low-Pe plateau)"),
        "eta_s_B_err": laws.eta_B_err,
        "eta_s_H": (1.0 + laws.eta_H).assign_attrs(long_name="1 + eta_H/eta_f (high-Pe plateau)"),
        "eta_s_H_err": laws.eta_H_err,
        "eta_s_H_law": (1.0 + laws.eta_H_law).assign_attrs(long_name="1 + A (phi_J - phi)^-2"),
        "eta_s_B_law": (1.0 + laws.eta_B_eq4).assign_attrs(long_name="1 + eta_H((1 + eps_c(phi))^2 phi) (Eq. 4)"),
    })
    if "hard_disk" in b:  # the points that are the hard-disk limit (Pe <= 1), the others soft contacts
        data["hard_disk"] = (b.hard_disk.fillna(0) == 1).assign_attrs(
            long_name="point is the hard-disk dt -> 0 limit (else soft contacts, k_n = 1e4 P)")
    if "hd_reference_Pe" in b:  # hard-disk points whose dt bias is their laddered neighbour's
        data["hd_reference_Pe"] = b.hd_reference_Pe
    data = xr.merge([data, fits_dataset(fits)], combine_attrs="drop")
    gk = figure_data.gk_grid(inputs)
    if gk is not None:  # the Green-Kubo eta_B at Pe = 0 (Fig. 3's second estimate)
        data = xr.merge([data, xr.Dataset({
            "eta_s_B_gk": (1.0 + gk.eta_B_gk).assign_attrs(units="1", long_name="1 + eta_B/eta_f, Green-Kubo at Pe = 0"),
            "eta_s_B_gk_err": gk.eta_B_gk_err.assign_attrs(units="1")})], join="outer", combine_attrs="drop")
    files = [csv] if isinstance(csv, str | Path) else list(csv or [])
    pts = [read_csv(f) for f in files]
    if pts:
        data["csv_x"] = ("csv_point", np.concatenate([p["x"] for p in pts]))
        data["csv_eta_s"] = ("csv_point", np.concatenate([p["eta_s"] for p in pts]), {"long_name": "eta_s/eta_f (user CSV)"})
        data["csv_axis"] = ("csv_point", np.array(sum(([p["x_name"]] * p["x"].size for p in pts), []), dtype=object))
        data["csv_label"] = ("csv_point", np.array(sum((p["label"] for p in pts), []), dtype=object))
        data.attrs["csv_files"] = ", ".join(p["file"] for p in pts)
    data.attrs.update(mode_note=shared.mode_note(mode),
                      eta_s_note="eta_s/eta_f = 1 + eta/eta_f: the fluid's own viscosity added to the particle-borne one",
                      source=str(source) if source else "run here")
    return data


def table(data: xr.Dataset) -> str:
    lines = [shared.mode_note(data.attrs.get("recipe_mode", "full")),
             "eta_s/eta_f = 1 + eta/eta_f (fluid part added to the particle-borne viscosity). Laws (of eta/eta_f):"]
    lines += fit_lines(data, width=32)
    lines.append("Plateaus, eta_s/eta_f:")
    for phi in data.phi.values:
        d = data.sel(phi=phi)
        gk = (f"   Green-Kubo (Pe = 0) {pm(float(d.eta_s_B_gk), float(d.eta_s_B_gk_err))}"
              + figure_data.deviation_note(float(d.eta_s_B_gk), float(d.eta_s_B_gk_err), float(d.eta_s_B),
                                           float(d.eta_s_B_err), "the low-Pe plateau")
              + " (its systematic not estimated)"
              if "eta_s_B_gk" in data and np.isfinite(float(d.eta_s_B_gk)) else "")
        lines.append(f"  phi = {phi:<6g} low Pe {pm(float(d.eta_s_B), float(d.eta_s_B_err)):>16s}   "
                     f"high Pe {pm(float(d.eta_s_H), float(d.eta_s_H_err))}{gk}")
    if "csv_x" in data:
        lines.append(f"Overlaid: {int(data.sizes['csv_point'])} points from {data.attrs.get('csv_files')}")
    lines.append(f"Data from: {data.attrs.get('source', 'run here')}. Paper: {shared.PAPER['eta_H']}")
    lines += paper.lines(data, "fig1")
    return "\n".join(lines)


def plot(data: xr.Dataset, png) -> None:
    plt = figure_style.mpl()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2))
    labelled = []
    for k, phi in enumerate(data.phi.values):
        d = data.sel(phi=phi)
        st = figure_style.style("brownian", phi, k)
        y, e = figure_style.positive(d.eta_s, d.eta_s_err)
        ax1.errorbar(d.Pe, y, e, ls="-", lw=1, capsize=1.5, mfc="none", label=f"simulation, φ = {phi:g}", **st)
        figure_style.mark_hard_disks(ax1, d.Pe, y, d.get("hard_disk"), labelled)
        for var, ls in (("eta_s_B", ":"), ("eta_s_H", "--")):
            v = float(d[var])
            if np.isfinite(v):
                ax1.axhline(v, color=st["color"], ls=ls, lw=0.7)
    ax1.set(xscale="log", yscale="log", xlabel="Pe = η_f γ̇ d³/kT", ylabel="η_s/η_f = 1 + η/η_f", title="(a)")
    for var, st, label in (("eta_s_B", dict(marker="s", color="tab:red", mfc="none"), "1 + η_B (low Pe)"),
                           ("eta_s_H", dict(marker="^", color="tab:green", mfc="none"), "1 + η_H (high Pe)")):
        y, e = figure_style.positive(data[var], data[f"{var}_err"])
        ax2.errorbar(data.phi, y, e, ls="none", capsize=2, label=label, **st)
    if "eta_s_B_gk" in data:
        y, e = figure_style.positive(data.eta_s_B_gk, data.eta_s_B_gk_err)
        ax2.errorbar(data.phi, y, e, ls="none", capsize=2, marker="D", mfc="none", color="tab:purple",
                     label="1 + η_B (Green–Kubo, Pe = 0)")
    ax2.plot(data.phi_curve, figure_style.positive(data.eta_s_H_law), "k-", lw=1, label="fitted law, high Pe")
    ax2.plot(data.phi_curve, figure_style.positive(data.eta_s_B_law), "k-", lw=1, alpha=0.5, label="Eq. 4, low Pe")
    if "csv_x" in data:
        for axis, ax in (("Pe", ax1), ("phi", ax2)):
            m = data.csv_axis.values == axis
            for label in dict.fromkeys(data.csv_label.values[m]):
                mm = m & (data.csv_label.values == label)
                ax.plot(data.csv_x.values[mm], data.csv_eta_s.values[mm], "o", mfc="none", ms=5, label=f"{label} (CSV)")
    ax2.set(yscale="log", xlabel="φ", ylabel="η_s/η_f = 1 + η/η_f", title="(b)")
    figure_style.legend(ax1, fontsize=6)
    figure_style.legend(ax2, fontsize=7)
    fig.suptitle(f"Fig. 1 — η_s = η_f + η (fluid part added); {shared.mode_note(data.attrs.get('recipe_mode', 'full'))}",
                 fontsize=9)
    figure_style.save(fig, png)
