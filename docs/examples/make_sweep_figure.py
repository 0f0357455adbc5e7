"""Run (or resume) docs/examples/pe_scan.toml and draw docs/img/sweep_example.png.

    python docs/examples/make_sweep_figure.py [--out pe_scan.zarr]

The figure: eta/eta_f against Pe (left) and mu against J (right), one curve per phi, with
the standard errors the store holds; the Herschel-Bulkley fit of `rheosim fit` on the right.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from rheosim.analysis.sweep_fits import fit_dataset, format_fits  # noqa: E402
from rheosim.scene.sweep import load_sweep  # noqa: E402
from rheosim.sweeps.runner import run_sweep  # noqa: E402

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="pe_scan.zarr")
    ap.add_argument("--png", default=str(HERE.parent / "img" / "sweep_example.png"))
    args = ap.parse_args()
    report = run_sweep(load_sweep(HERE / "pe_scan.toml"), args.out, progress=True)
    print(f"ran {report.ran} points in {report.wall_time_s:.0f} s ({report.done_before} done before)")
    ds = xr.open_zarr(args.out, consolidated=False, chunks=None).load()
    fits = fit_dataset(ds)
    print(format_fits(fits))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    for phi in ds.phi.values:
        d = ds.sel(system=ds.system.values[0], phi=phi)
        ax1.errorbar(d.Pe, d.eta, d.eta_err, marker="o", capsize=2, label=f"φ = {phi:.2f}")
        ax2.errorbar(d.J, d.mu, d.mu_err, marker="o", ls="none", capsize=2, label=f"φ = {phi:.2f}")
    hb = fits.sel(system=ds.system.values[0], fit="hb")
    if str(hb.status.values) == "ok":
        v = {p: float(hb.value.sel(parameter=p)) for p in ("mu_c", "a", "nu")}
        J = np.logspace(np.log10(float(ds.J.min())), np.log10(float(ds.J.max())), 50)
        ax2.plot(J, v["mu_c"] + v["a"] * J ** v["nu"], "k--", lw=1,
                 label=f"HB: μ_c = {v['mu_c']:.3f}, ν = {v['nu']:.2f}")
    ax1.set(xscale="log", yscale="log", xlabel="Pe", ylabel="η/η_f", title="analogue, N = 200")
    ax2.set(xscale="log", xlabel="J = η_f γ̇/P", ylabel="μ = τ/P")
    ax1.legend()
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.png, dpi=120)
    print(f"figure: {args.png}")


if __name__ == "__main__":
    main()
