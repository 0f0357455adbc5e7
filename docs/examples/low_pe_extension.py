"""One sheared point below a sweep's lowest Pe: is its low-Pe "plateau" the Newtonian limit?

    python docs/examples/low_pe_extension.py --store runs/fig4_full.zarr --sweep brownian_pair_lowpe_hd0
                                             --phi 0.73 --pe 3e-4 [--max-strain 8] [--rel-error 0.03]
                                             [--min-strain 4] [--check-strain 2] [--equilibration-strain S]
                                             [--out docs/figure_pieces/low_pe_extension.json]

The new point is the sweep's own point at (phi, its lowest Pe), with only Pe changed and the
precision budget set here (target ``--rel-error`` on tau, at most ``--max-strain`` strains). It
starts from that point's final state, as the sweep's continuation would (its equilibration strain
discarded), so the new point and the one it extends share N, seed, integrator, dt and observers,
and their ratio carries no dt or size bias. The store is only read. The record (``--out``, one
entry per (store, sweep, phi, Pe), replaced when rerun, written atomically) keeps both points' tau, P, eta with errors, the
new point's strain, steps, wall and CPU seconds, whether its precision target was met, and the
slope d ln eta / d ln Pe between them (its error treats the two points as independent: the new
one discards its start's memory as equilibration).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from rheosim.core.version import __version__
from rheosim.results.io import results_dataset
from rheosim.results.outputs import replace_atomically
from rheosim.results.store import SweepStore
from rheosim.runtime.calibration import calibrated_simulation
from rheosim.scene.specs import parse_scene

OUT = Path(__file__).resolve().parents[1] / "figure_pieces" / "low_pe_extension.json"


def _lowest(store: SweepStore, phi: float):
    at = [p for p in store.points if abs(float(p.coords["phi"]) - phi) < 1e-9 and float(p.coords["Pe"]) > 0]
    if not at:
        raise SystemExit(f"the sweep has no sheared point at phi = {phi}")
    return min(at, key=lambda p: float(p.coords["Pe"]))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", required=True, type=Path)
    ap.add_argument("--sweep", required=True)
    ap.add_argument("--phi", required=True, type=float)
    ap.add_argument("--pe", required=True, type=float)
    ap.add_argument("--max-strain", type=float, default=8.0)
    ap.add_argument("--rel-error", type=float, default=0.03)
    ap.add_argument("--min-strain", type=float, default=4.0, help="production before the first check")
    ap.add_argument("--check-strain", type=float, default=2.0)
    ap.add_argument("--equilibration-strain", type=float, default=None,
                    help="discarded first (default: the sweep's continuation's)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    store = SweepStore.open(args.store / "sweeps" / args.sweep)
    base = _lowest(store, args.phi)
    pe0 = float(base.coords["Pe"])
    if not 0 < args.pe < pe0:
        raise SystemExit(f"--pe {args.pe:g}: give a Pe below the sweep's lowest at phi = {args.phi:g} ({pe0:g})")
    start = store.final_state(base.key)
    if start is None or store.point_status(base.key).state != "done":
        raise SystemExit(f"{base.key}: not done (no final state to start from)")
    scene = dict(base.scene)
    scene["system"] = {**scene["system"], "Pe": args.pe}
    cont = store.sweep.continuation
    eq = args.equilibration_strain if args.equilibration_strain is not None else (  # as sweeps.point would
        cont.equilibration_strain if cont is not None and cont.equilibration_strain is not None
        else scene["run"].get("equilibration_strain", 0.0))
    scene["run"] = {**scene["run"], "equilibration_strain": eq, "strain": min(args.min_strain, args.max_strain)}
    scene["precision"] = {**scene.get("precision", {}), "rel_error": args.rel_error, "max_strain": args.max_strain,
                          "check_strain": args.check_strain}
    spec = parse_scene(scene)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.out.exists():
        json.loads(args.out.read_text())  # an unreadable record is refused before the run, not after
    t0, c0 = time.perf_counter(), time.process_time()
    sim = calibrated_simulation(spec, state=start).run_scene()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ds = results_dataset(sim)
    ref = store.run_dataset(base.key)
    names = ("tau", "P", "eta")
    new = {n: [float(ds[n].squeeze()), float(ds[f"{n}_err"].squeeze())] for n in names}
    old_point = {n: [float(ref[n].squeeze()), float(ref[f"{n}_err"].squeeze())] for n in names}
    (e1, s1), (e0, s0) = new["eta"], old_point["eta"]
    slope = math.log(e0 / e1) / math.log(pe0 / args.pe) if e0 > 0 and e1 > 0 else math.nan
    slope_err = math.hypot(s0 / e0, s1 / e1) / math.log(pe0 / args.pe)
    prec = sim.precision
    rec = {"store": str(args.store.resolve()), "sweep": args.sweep, "phi": args.phi, "Pe": args.pe, "from_point": base.key, "from_Pe": pe0,
           "new": new, "from": old_point, "slope_dlneta_dlnPe": [slope, slope_err],
           "eta_ratio": [e1 / e0, (e1 / e0) * math.hypot(s0 / e0, s1 / e1)],
           "production_strain": float(prec.production_steps * sim.dt * sim.gamma_dot) if prec else math.nan,
           "precision_rel_error": float(prec.rel_error) if prec else math.nan,
           "precision_reached": bool(prec.reached) if prec else False,
           "precision_message": prec.message if prec else "",
           "steps": int(sim.steps_run), "dt": float(sim.dt), "wall_time_s": wall, "cpu_time_s": cpu,
           "rheosim_version": __version__, "scene": scene}
    # read again now (another run may have added its entry meanwhile); replace this entry only
    old = json.loads(args.out.read_text()) if args.out.exists() else {"points": []}
    same = (rec["store"], args.sweep, args.phi, args.pe)
    old["points"] = [p for p in old["points"] if (p.get("store"), p["sweep"], p["phi"], p["Pe"]) != same]
    old["points"].append(rec)
    text = json.dumps(old, indent=1, default=float) + "\n"
    replace_atomically(lambda tmp: tmp.write_text(text), args.out)
    print(f"{args.sweep} phi = {args.phi:g}: Pe = {args.pe:g}: eta = {new['eta'][0]:.4g} ± {new['eta'][1]:.2g}, "
          f"P = {new['P'][0]:.4g} ± {new['P'][1]:.2g} (at Pe = {pe0:g}: eta = {e0:.4g} ± {s0:.2g}); slope "
          f"{slope:+.3f} ± {slope_err:.3f}; {wall / 3600:.2f} h; wrote {args.out}")


if __name__ == "__main__":
    main()
