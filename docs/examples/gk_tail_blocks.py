"""Is the long tail of a Green-Kubo integral real? Block estimates of its rise between cut-offs.

    python docs/examples/gk_tail_blocks.py --store runs/fig1_full.zarr [--blocks 6]
                                           [--cuts 1 10 33 66] [--out docs/figure_pieces/gk_tail_blocks.json]

For every done point of the store's ``brownian_gk_*`` sweeps (Figs. 1 and 3), the shear-stress
series that the point keeps (``tau_series``, one instantaneous sample every h) is cut into
``--blocks`` consecutive blocks, and on each block the running integral (A/kT) int_0^t C is
computed at the cut-offs (rheosim.analysis.green_kubo.block_running_integrals, mean 0 at rest).
The rises between consecutive cut-offs are compared with the same rises of the point's own
correlator (sampled at every step). A rise is free of the series' sampling: the hard disks'
collisional stress is one step's impulse, and the series, sampled every h, holds that white part at
lag 0 only (where it weights it by h instead of dt), so only differences between cut-offs >= h
are comparable. The blocks are independent estimates (each is tens of correlation times long), so
a rise that is many block standard errors above zero is in the run, not in the tail model (with 6
blocks the standard error has 5 degrees of freedom: 3 of them is p = 0.03 two-sided, not 0.003).
A point of several replicas (phi = 0.79) is reported per replica; the figures pool them.

The record (``--out``) keeps per point: phi, the run length, the cut-offs, the correlator's
running integral at each, the blocks' rises (each block, their mean and standard error) and the
point's eta_gk with its error and cut-off. The time series are not in the carry files: this runs
only on the store that ran the points.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from rheosim.analysis.green_kubo import block_running_integrals
from rheosim.results.outputs import replace_atomically
from rheosim.results.store import SweepStore

OUT = Path(__file__).resolve().parents[1] / "figure_pieces" / "gk_tail_blocks.json"


def point_record(path: Path, cuts: np.ndarray, n_blocks: int) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a point's group has no consolidated metadata
        ds = xr.open_zarr(path).squeeze()
    for name in ("gk_lag", "gk_C", "gk_eta_running", "tau_series", "time", "G_inf"):
        if name not in ds or (name != "G_inf" and ds[name].squeeze().ndim != 1):
            raise SystemExit(f"{path}: no one-dimensional {name}: not a Green-Kubo point with its stress series")
    lag, C = ds.gk_lag.values.ravel(), ds.gk_C.values.ravel()
    running = ds.gk_eta_running.values.ravel()
    pref = float(ds.G_inf) / float(C[0])  # A/kT: G_inf = (A/kT) C(0)
    time = ds.time.values.ravel()
    h = float(time[1] - time[0])
    if not np.allclose(np.diff(time), h, rtol=1e-6, atol=0.0):
        raise SystemExit(f"{path}: the stress series is not evenly sampled")
    if cuts[0] < h:
        raise SystemExit(f"the least cut-off {cuts[0]:g} is below the sampling interval {h:g}: its rise would "
                         "hold the series' lag-0 white part")
    series = ds.tau_series.values.ravel()
    blocks = pref * block_running_integrals(series, h, cuts, n_blocks, mean=0.0)
    rises = np.diff(blocks, axis=1)
    corr = np.interp(cuts, lag, running)
    return {"point": path.name, "sweep": path.parents[1].name, "phi": float(ds.phi), "run_time": float(time[-1] - time[0] + h),
            "sample_interval": h, "n_blocks": n_blocks, "cuts": cuts.tolist(),
            "correlator_running": corr.tolist(),
            "correlator_rises": np.diff(corr).tolist(),
            "block_rises": rises.tolist(),
            "block_rise_mean": rises.mean(axis=0).tolist(),
            "block_rise_err": (rises.std(axis=0, ddof=1) / math.sqrt(n_blocks)).tolist(),
            "eta_gk": float(ds.eta_gk), "eta_gk_err": float(ds.eta_gk_err), "t_gk": float(ds.t_gk)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", required=True, type=Path, help="the figure store (its sweeps/brownian_gk_*)")
    ap.add_argument("--blocks", type=int, default=6)
    ap.add_argument("--cuts", type=float, nargs="+", default=[1.0, 10.0, 33.0, 66.0], help="cut-offs [time]")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    if args.blocks < 2:
        ap.error("--blocks: at least 2 (their scatter is the error)")
    cuts = np.asarray(sorted(args.cuts), dtype=float)
    points = sorted((args.store / "sweeps").glob("brownian_gk_*/runs/*"))
    done = {}
    for p in points:  # only the points their sweep calls done
        sweep = p.parents[1]
        if sweep not in done:
            st = SweepStore.open(sweep)
            done[sweep] = {q.key for q in st.points if st.point_status(q.key).state == "done"}
    points = [p for p in points if p.is_dir() and p.name in done[p.parents[1]] and (p / "tau_series").exists()]
    if not points:
        sys.exit(f"{args.store}: no Green-Kubo point with its stress series under sweeps/brownian_gk_*/runs")
    records = [point_record(p, cuts, args.blocks) for p in points]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"store": str(args.store.resolve()), "cuts": cuts.tolist(), "n_blocks": args.blocks,
                       "points": records}, indent=1) + "\n"
    replace_atomically(lambda tmp: tmp.write_text(text), args.out)
    for r in records:
        rises = "; ".join(f"{a:g}->{b:g}: corr {c:+.1f}, blocks {m:+.1f} ± {e:.1f}"
                          for a, b, c, m, e in zip(cuts[:-1], cuts[1:], r["correlator_rises"],
                                                   r["block_rise_mean"], r["block_rise_err"]))
        print(f"phi = {r['phi']:g} ({r['point']}): eta_gk {r['eta_gk']:.1f} ± {r['eta_gk_err']:.1f}, "
              f"t_gk {r['t_gk']:.3g}; I({cuts[0]:g}) = {r['correlator_running'][0]:.1f}; {rises}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
