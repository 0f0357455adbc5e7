"""Fig. 6: (a) eta/eta_f against Pe at phi = 0.73 for N = 800 and 1800 Brownian disks and N = 800
analogue disks with eps_c = 0.055 d; (b) eps_c against phi, from viscosity matching (Eq. 4)
and from the first peak of g(h), with a straight line through the viscosity points; (c) the
position-averaged g(h) at phi = 0.73 and 0.82, Brownian and analogue.

Paper (caption of its Fig. 6): (a) orange squares N = 800, green diamonds N = 1800, blue
triangles the analogue; (b) blue circles eps_c from the viscosities of the low-Pe Newtonian
regime, red squares from the peak of g, black line a linear fit on the blue points; (c) lines:
Brownian 0.73 orange, 0.82 red, analogue 0.73 violet, 0.82 blue. eps_c is the gap at the first
peak of g. g comes from unsheared Brownian runs, positions averaged over the cage persistence
time (the inflection point of the mean-square displacement against time).

Sweeps:
* ``sizes`` (panel a): three systems, brownian_N<n1>, brownian_N<n2>, analogue_N<n1>, at phi = 0.73.
  Full and smoke: ``sizes_brownian_*`` (both Brownian sizes, hard disks at Pe <= 1 on the same dt
  ladder as brownian_pair, soft above) and ``sizes_analogue_*`` (the analogue at its rigid limit at
  Pe <= 1, soft above), so that the sizes compare like with like at every Pe; quick: one soft scan
  ``sizes_*`` of the three (brownian_N<n1> read from ``brownian_pair`` when it is the same scan);
* ``brownian_pair`` + ``brownian_map`` (shared with Figs. 2 and 3): eta_B(phi), eta_H(phi) and
  eps_c by Eq. 4 (figure_data.plateau_laws, the same numbers as Fig. 3);
* ``gaps`` (panels b, c): unsheared (Pe = 0) Brownian and analogue (eps_c = 0.055 d) scenes with
  the ``trajectory`` observer: at their rigid limit in full and smoke mode (hard disks under the
  bridge, the analogue's limit form; tests/test_gaps_rigid_limit.py), at a fixed k_n in quick
  mode (the k_n = 1e4 P rule needs shear).

g(h) per point (rheosim.analysis.structure): non-affine displacements, the MSD (centre-of-mass
drift removed), cage time = its inflection (``cage_time``); positions averaged over consecutive
windows of that length (``time_averaged_positions``), gaps of all pairs histogrammed
(``gap_distribution``, per-disk normalisation) and the first peak located (``first_peak``).
When the MSD shows no inflection in the run (a glass that never leaves its cage, or the
athermal analogue, which does not move once relaxed) the window is the whole run, and
``cage_note`` says so.

Modes:

=======  =====================  ==================================================================
mode     sizes (a)              gaps (b, c)
=======  =====================  ==================================================================
full     N = 800, 1800; Pe 11   N = 1000, phi 0.70 ... 0.82 (5), rigid limit, 10 + 150 time units, 5000 frames
quick    N = 100, 225; Pe 9     N = 100, phi 0.60 0.67 0.73 0.82, k_n 1e5, 1e5 + 2e6 steps, 5000 frames
smoke    N = 32, 48; Pe 2       N = 32, phi 0.73, rigid limit, 0.2 + 2 time units, 100 frames
=======  =====================  ==================================================================
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr
from rheosim.analysis import structure
from rheosim.analysis.fits import fit_curve, fit_lines, fits_dataset, get_fit
from rheosim.analysis.rheology import pm

from . import figure_data, figure_style, shared

TITLE = "size and eps_c = 0.055 d analogue at phi = 0.73; eps_c(phi) from viscosity and from g(h); g(h)"
MODES = {
    "full": {"shared": shared.PARAMS["full"], "sizes": (800, 1800), "phi_sizes": 0.73,
             "phi_gaps": (0.70, 0.73, 0.76, 0.79, 0.82), "n_gaps": 1000,
             # the rigid limit (gaps): 10 + 150 time units, 5000 frames (the soft runs it replaced,
             # k_n = 1e6 for 1e6 + 5.7e7 steps, covered 89-149 time units at phi = 0.70-0.82)
             "gaps_limit": True, "gaps_dt": 2.5e-4, "gaps_equilibration": 10.0, "gaps_time": 150.0, "frames": 5000},
    "quick": {"shared": shared.PARAMS["quick"], "sizes": (100, 225), "phi_sizes": 0.73,
              "phi_gaps": (0.60, 0.67, 0.73, 0.82), "n_gaps": 100, "kn_gaps": 1.0e5,
              "equilibration_steps": 100_000, "steps": 2_000_000, "every": 400, "gaps_limit": False},
    "smoke": {"shared": shared.PARAMS["smoke"], "sizes": (32, 48), "phi_sizes": 0.73,
              "phi_gaps": (0.73,), "n_gaps": 32,
              "gaps_limit": True, "gaps_dt": 1e-3, "gaps_equilibration": 0.2, "gaps_time": 2.0, "frames": 100},
}
H_EDGES = np.linspace(-0.02, 0.40, 106)   # gap bins [d], 0.004 d wide
N_LAGS = 60                               # MSD lags kept (log-spaced) in the figure data


def _from_brownian_pair(mode: str) -> bool:
    """True when the smaller Brownian size is brownian_pair's own scan at phi_sizes (same N, seed
    and parameters): it is then read from there, not run twice. Asked only where the mode runs no
    hard disks (quick): with ``hard_dts``, sizes() runs its own hard-disk scan of both sizes."""
    m = MODES[mode]
    p = m["shared"]
    return m["sizes"][0] == p.n and any(abs(f - m["phi_sizes"]) < 1e-12 for f in p.phi_pair)


def sizes(mode: str):
    """Panel (a)'s scans at phi_sizes. Where the mode runs the Brownian Pe <= 1 points as hard disks
    (shared.Params.hard_dts: full, smoke), both Brownian sizes are one pe_scan with the same
    hard-disk ladder (``sizes_brownian_*``) and the analogue its own at the analogue's rigid limit
    where the mode has one (``sizes_analogue_*``): the sizes compare like with like, and N = 1000
    (brownian_pair) is the same model. Otherwise (quick) one soft scan of the three systems
    (``sizes_lowpe``, ``sizes_highpe``)."""
    m = MODES[mode]
    p = m["shared"]
    n1, n2 = m["sizes"]
    phi = [m["phi_sizes"]]
    if p.hard_dts:
        brownian = {f"brownian_N{n}": {"set": {"noise": {"kind": "brownian"}, "system.n": n}} for n in (n1, n2)}
        limit = (lambda p, n: shared.analogue_limit_base(p, shared.EPS_C_FIG6, n)) if p.analogue_limit else None

        def analogue(p, high):
            return {f"analogue_N{n1}": shared.analogue(p, shared.EPS_C_FIG6, p.kn_start_high if high else p.kn_start)}

        return {**shared.pe_scan("sizes_brownian", p, brownian, phi, hard=True),
                **shared.pe_scan("sizes_analogue", p, analogue, phi, n=n1, limit_base=limit)}
    reuse = _from_brownian_pair(mode)

    def systems(p, high_pe):
        analogue = shared.analogue(p, shared.EPS_C_FIG6, p.kn_start_high if high_pe else p.kn_start)
        out = {} if reuse else {f"brownian_N{n1}": {"set": {"noise": {"kind": "brownian"}, "system.n": n1}}}
        out[f"brownian_N{n2}"] = {"set": {"noise": {"kind": "brownian"}, "system.n": n2}}
        out[f"analogue_N{n1}"] = {"set": {**analogue["set"], "system.n": n1}}
        return out

    return shared.pe_scan("sizes", p, systems, phi)


def _size_grid(inputs, mode: str) -> xr.Dataset:
    """eta of the size check at phi_sizes, (system, Pe): brownian_N<n1>, brownian_N<n2>, analogue_N<n1>."""
    m = MODES[mode]
    n1 = m["sizes"][0]
    if m["shared"].hard_dts:  # two scans (sizes): the Brownian hard-disk one and the analogue's
        sz = figure_data.union(figure_data.grid(inputs, "sizes_brownian", ("eta",)),
                               figure_data.grid(inputs, "sizes_analogue", ("eta",)))
        return sz.sel(phi=m["phi_sizes"])
    sz = figure_data.grid(inputs, "sizes", ("eta",)).sel(phi=m["phi_sizes"])
    if _from_brownian_pair(mode):
        own = figure_data.grid(inputs, "brownian_pair", ("eta",)).sel(phi=m["phi_sizes"], system=["brownian"])
        own = own.assign_coords(system=[f"brownian_N{n1}"])
        sz = xr.concat([own, sz], dim="system", join="outer")
    return sz


def gaps(mode: str):
    """Panels (b, c)'s unsheared scenes, Brownian and analogue, on phi_gaps, with the trajectory.

    Where the mode has ``gaps_limit`` (full, smoke) both run at their rigid limit, as Fig. 5's
    zero_shear: the Brownian disks as hard disks under heyes_melrose_bridge at ``gaps_dt``, the
    analogue in entropic_log's generalized_limit form under adaptive_heun, for gaps_equilibration
    then gaps_time [eta_f d^3/kT] with ``frames`` trajectory frames. Otherwise (quick) soft
    contacts at kn_gaps for equilibration_steps + steps, a frame every ``every`` steps."""
    m = MODES[mode]
    p = m["shared"]
    if m["gaps_limit"]:
        def observers(dt):  # a frame (and a stress sample) every gaps_time / frames
            every = max(1, math.ceil(m["gaps_time"] / dt) // m["frames"])
            return [{"kind": "stress", "every": every}, {"kind": "trajectory", "every": every}]

        return shared.at_rest_rigid_limit("gaps", p, m["phi_gaps"], shared.EPS_C_FIG6, m["gaps_dt"],
                                          m["gaps_equilibration"], m["gaps_time"], n=m["n_gaps"], observers=observers)
    base = shared.sheared_base(p, n=m["n_gaps"])
    base["system"]["Pe"] = 0.0
    base.pop("stiffness")
    base["potentials"] = [shared.harmonic(m["kn_gaps"])]
    base["observers"] = [{"kind": "stress", "every": m["every"]}, {"kind": "trajectory", "every": m["every"]}]
    base["run"] = {"equilibration_steps": m["equilibration_steps"], "steps": m["steps"], "chunk": p.chunk}
    systems = {"brownian": shared.brownian(p),
               "analogue": {"set": {"potentials": [shared.entropic(m["kn_gaps"], shared.EPS_C_FIG6)]}}}
    return shared.sweep("gaps", base, systems, {"system.phi": list(m["phi_gaps"]), "system.Pe": [0.0]})


def sweeps(mode: str) -> dict:
    return {**sizes(mode), **shared.brownian_pair(mode), **shared.brownian_map(mode), "gaps": gaps(mode)}


def gap_analysis(run: xr.Dataset) -> dict:
    """MSD, cage time, position-averaged g(h) and its first peak for one unsheared run."""
    arr = structure.trajectory_arrays(run)
    t = arr["times"]
    u = structure.nonaffine_displacements(arr["positions"], t, arr["Lx"], arr["Ly"], arr["shear_rate"], arr["offsets"])
    m = structure.msd(u, t, remove_drift=True)
    try:
        tc = structure.cage_time(m.lags, m.msd)
        note = "inflection of the MSD"
    except ValueError as err:
        tc = float(t[-1] - t[0])
        note = f"whole run (no inflection: {str(err).split(':')[0]})"
    avg = structure.time_averaged_positions(arr["positions"], t, arr["Lx"], arr["Ly"], tc, arr["shear_rate"],
                                            arr["offsets"])
    per_config = [structure.gap_distribution(avg.positions[c], arr["diameters"], arr["Lx"], arr["Ly"],
                                             np.atleast_1d(avg.offsets)[c] if np.ndim(avg.offsets) else avg.offsets,
                                             bins=H_EDGES)[1] for c in range(avg.positions.shape[0])]
    h = 0.5 * (H_EDGES[1:] + H_EDGES[:-1])
    g = np.mean(per_config, axis=0)
    try:
        peak, peak_err = structure.first_peak_with_error(h, per_config)
    except ValueError:
        peak, peak_err = np.nan, np.nan
    keep = np.unique(np.geomspace(1, m.lags.size, N_LAGS).astype(int) - 1)
    lag_t, msd_v = np.full(N_LAGS, np.nan), np.full(N_LAGS, np.nan)
    lag_t[:keep.size], msd_v[:keep.size] = m.lags[keep], m.msd[keep]
    return {"h": h, "g": g, "peak": peak, "peak_err": peak_err, "cage_time": tc, "cage_note": note, "windows": avg.positions.shape[0],
            "lag_time": lag_t, "msd": msd_v}


def analyse(inputs, mode: str) -> xr.Dataset:
    m = MODES[mode]
    # (a) the size comparison
    sz = _size_grid(inputs, mode)
    data = xr.Dataset({"eta_sizes": sz.eta.rename(system="system_sizes").assign_attrs(units="1", long_name="eta/eta_f"),
                       "eta_sizes_err": sz.eta_err.rename(system="system_sizes")})
    data = data.rename(Pe="Pe_sizes")
    # (b) viscosity route
    laws, fits = figure_data.plateau_laws(figure_data.brownian_grid(inputs))
    data["eps_c_visc"] = laws.eps_c.rename(phi="phi_visc")
    data["eps_c_visc_err"] = laws.eps_c_err.rename(phi="phi_visc")
    data["eta_B"] = laws.eta_B.rename(phi="phi_visc")
    data["eta_B_err"] = laws.eta_B_err.rename(phi="phi_visc")
    # (b, c) g(h) route
    gsweep = inputs.grid("gaps")  # a single sweep (Pe = 0)
    systems, phis = list(gsweep.system.values), list(gsweep.phi.values)
    shape = (len(systems), len(phis))
    g = np.full(shape + (H_EDGES.size - 1,), np.nan)
    peak, tcage, nwin = np.full(shape, np.nan), np.full(shape, np.nan), np.zeros(shape, int)
    peak_err = np.full(shape, np.nan)
    lag_t, msd_v = np.full(shape + (N_LAGS,), np.nan), np.full(shape + (N_LAGS,), np.nan)
    notes = np.full(shape, "not run", dtype=object)
    h = 0.5 * (H_EDGES[1:] + H_EDGES[:-1])
    for i, s in enumerate(systems):
        for j, phi in enumerate(phis):
            run = inputs.run("gaps", {"system": s, "phi": phi, "Pe": 0.0})
            if run is None:
                continue
            r = gap_analysis(run)
            g[i, j], peak[i, j], tcage[i, j], nwin[i, j] = r["g"], r["peak"], r["cage_time"], r["windows"]
            peak_err[i, j] = r["peak_err"]
            lag_t[i, j], msd_v[i, j], notes[i, j] = r["lag_time"], r["msd"], r["cage_note"]
    gd = xr.Dataset({
        "g": (("system_gaps", "phi_gaps", "h"), g, {"long_name": "gap distribution g(h), per disk (neighbours per unit gap)",
                                                    "units": "1/d"}),
        "eps_c_gh": (("system_gaps", "phi_gaps"), peak, {"units": "d", "long_name": "first peak of g(h)"}),
        "eps_c_gh_err": (("system_gaps", "phi_gaps"), peak_err, {
            "units": "d", "long_name": "standard error of the peak: bootstrap over the averaged configurations, "
                                       "with the bin resolution; NaN with one configuration"}),
        "cage_time": (("system_gaps", "phi_gaps"), tcage, {"units": "eta_f d^3/kT",
                                                           "long_name": "averaging window (cage persistence time)"}),
        "cage_note": (("system_gaps", "phi_gaps"), notes),
        "n_windows": (("system_gaps", "phi_gaps"), nwin, {"long_name": "averaged configurations in g(h)"}),
        "msd_time": (("system_gaps", "phi_gaps", "lag"), lag_t, {"units": "eta_f d^3/kT"}),
        "msd": (("system_gaps", "phi_gaps", "lag"), msd_v, {"units": "d^2", "long_name": "non-affine MSD"}),
    }, coords={"system_gaps": np.array(systems, dtype=object), "phi_gaps": np.array(phis), "h": h})
    data = xr.merge([data, gd, fits_dataset(fits)], combine_attrs="drop")
    data.attrs.update(mode_note=shared.mode_note(mode), eps_c_analogue=shared.EPS_C_FIG6,
                      g_note="g(h) dh = mean number of neighbours with a gap in [h, h + dh] (per-disk normalisation)")
    return data


def table(data: xr.Dataset) -> str:
    lines = [shared.mode_note(data.attrs.get("recipe_mode", "full")),
             "(a) eta/eta_f at phi = 0.73 against Pe:"]
    for s in data.system_sizes.values:
        d = data.sel(system_sizes=s)
        vals = ", ".join(f"{pe:g}: {pm(float(v), float(e))}" for pe, v, e in zip(d.Pe_sizes.values, d.eta_sizes.values,
                                                                                      d.eta_sizes_err.values))
        lines.append(f"  {s:16s} {vals}")
    lines.append("(b) eps_c [d] from viscosity matching (Eq. 4, Brownian eta_B with the eta_H ~ (phi_J - phi)^-2 law):")
    for phi, v, e in zip(data.phi_visc.values, data.eps_c_visc.values, data.eps_c_visc_err.values):
        lines.append(f"  phi = {phi:<6g} {pm(float(v), float(e))}")
    lines += fit_lines(data, width=32)
    lines.append("(b, c) first peak of g(h) [d] (cage time used for the averaging):")
    for s in data.system_gaps.values:
        for phi in data.phi_gaps.values:
            d = data.sel(system_gaps=s, phi_gaps=phi)
            lines.append(f"  {s:9s} phi = {phi:<5g} eps_c = {pm(float(d.eps_c_gh), float(d.eps_c_gh_err))}   "
                         f"cage time = {float(d.cage_time):.3g} "
                         f"({d.cage_note.item()}, {int(d.n_windows)} windows)")
    lines.append(f"Paper: {shared.PAPER['eps_c']}")
    return "\n".join(lines)


def plot(data: xr.Dataset, png) -> None:
    plt = figure_style.mpl()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    ax = axes[0]
    looks = [dict(marker="s", color="tab:orange", mfc="none"), dict(marker="D", color="tab:green", mfc="none"),
             dict(marker="^", color="tab:blue")]
    for k, s in enumerate(data.system_sizes.values):
        d = data.sel(system_sizes=s)
        y, e = figure_style.positive(d.eta_sizes, d.eta_sizes_err)
        label = str(s).replace("_N", ", N = ") + (f" (ε_c = {data.attrs.get('eps_c_analogue')} d)" if "analogue" in str(s) else "")
        ax.errorbar(d.Pe_sizes, y, e, ls="-", lw=1, capsize=2, label=label, **looks[k % 3])
    ax.set(xscale="log", yscale="log", xlabel="Pe", ylabel="η/η_f", title="(a) φ = 0.73")
    figure_style.legend(ax, fontsize=7)
    ax = axes[1]
    ax.errorbar(data.phi_visc, data.eps_c_visc, data.eps_c_visc_err, ls="none", marker="o", color="tab:blue",
                capsize=2, label="viscosity matching (Eq. 4)")
    if "brownian" in data.system_gaps.values:
        ax.errorbar(data.phi_gaps, data.eps_c_gh.sel(system_gaps="brownian"),
                    data.eps_c_gh_err.sel(system_gaps="brownian").fillna(0.0), ls="none", marker="s",
                    color="tab:red", capsize=2, label="first peak of g(h), Brownian")
    f = get_fit(data, "eps_c(phi) line (Eq. 4 points)")
    if f is not None and f.ok:
        xs = np.linspace(min(float(data.phi_visc.min()), float(data.phi_gaps.min())),
                         max(float(data.phi_visc.max()), float(data.phi_gaps.max())), 20)
        ax.plot(xs, fit_curve(f, xs), "k-", lw=1, label="linear fit (viscosity points)")
    ax.set(xlabel="φ", ylabel="ε_c / d", title="(b)")
    figure_style.legend(ax, fontsize=7)
    ax = axes[2]
    colours = {("brownian", 0.73): "tab:orange", ("brownian", 0.82): "tab:red",
               ("analogue", 0.73): "darkviolet", ("analogue", 0.82): "tab:blue"}
    for s in data.system_gaps.values:
        for k, phi in enumerate(data.phi_gaps.values):
            c = colours.get((str(s), round(float(phi), 4)))
            if c is None and len(data.phi_gaps) > 2:
                continue  # panel (c) shows the paper's phi
            gg = data.g.sel(system_gaps=s, phi_gaps=phi)
            if np.isfinite(gg).any():
                ax.plot(data.h, gg, "-" if s == "brownian" else "--", color=c or str(0.3 + 0.2 * k), lw=1.2,
                        label=f"{s}, φ = {phi:g}")
    ax.set(xlabel="gap h = r − d_ij  [d]", ylabel="g(h) (per disk, 1/d)", title="(c) position-averaged g(h)")
    figure_style.legend(ax, fontsize=7)
    fig.suptitle(f"Fig. 6 — {shared.mode_note(data.attrs.get('recipe_mode', 'full'))}", fontsize=9)
    figure_style.save(fig, png)
