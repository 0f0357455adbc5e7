"""Green-Kubo eta_B of Brownian hard disks (heyes_melrose_bridge, no stiffness) at Pe = 0, beside
the sheared low-Pe plateau of the same hard disks: can the Green-Kubo points leave soft contacts?

    python docs/examples/hard_disk_green_kubo.py run [--phi 0.5 0.6] [--n 400] [--time 3000]
                                                 [--dts 1e-3 5e-4] [--out docs/hard_disk_green_kubo.json]
                                                 [--integrator heyes_melrose] [--equilibration 200] [--seed 2]
    python docs/examples/hard_disk_green_kubo.py report [--out ...]

Each run: N hard disks (the recipes' sizes and drag), a Lees-Edwards box at rest, the bridge
collision step at dt (``--integrator heyes_melrose``: the sheared ladder's plain step), 50 time units
discarded (``--equilibration``), then ``--time`` recorded by the stress_correlation
observer sampled at every step (``every = 1``: the collisional stress is impulsive, one step's,
and its correlation at lag 0 carries a part that a coarser sampling would weight by the sampling
interval instead of dt; the trapezoid sum over every step is the discrete chain's exact
Green-Kubo sum, rheosim.analysis.green_kubo). The record keeps eta_gk with its error, the cut-off,
G_inf, P and the CPU seconds per run. ``report`` prints them beside the references the record
names (the full mode's sheared hard-disk plateau and its soft Green-Kubo point at N = 1000).
The relative error of a Green-Kubo estimate does not depend on N (docs/validation.md, "Green-Kubo
viscosity"), so N = 400 costs 2.5 times less than the figures' 1000 at the same error.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
OUT = DOCS / "hard_disk_green_kubo.json"
# the full mode's numbers at N = 1000 (docs/figure_pieces/fig1_full_so_far.txt, 2026-12-25): the
# sheared low-Pe plateau of the hard disks, 1 + eta_B/eta_f, and the soft Green-Kubo point
# (harmonic k_n = 1e4 P0, Euler-Maruyama at 0.05 zeta/k_n, 3000 time units), eta_B/eta_f
REFERENCES = {"0.5": {"plateau_1_plus_eta_B": [3.36, 0.08], "soft_gk_eta_B": [2.017, 0.198]},
              "0.6": {"plateau_1_plus_eta_B": [8.5, 0.4], "soft_gk_eta_B": [6.118, 0.543]},
              "0.73": {"plateau_1_plus_eta_B": [116.0, 4.0]}}


def scene(phi: float, n: int, dt: float, time_units: float, seed: int = 1,
          integrator: str = "heyes_melrose_bridge", equilibration: float = 50.0) -> dict:
    return {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": 0.0, "seed": seed},
            "potentials": [{"kind": "hard_core"}], "noise": {"kind": "brownian"},
            "boundary": {"kind": "lees_edwards"},
            "integrator": {"kind": integrator, "dt": dt, "max_sweeps": 100_000},
            "observers": [{"kind": "stress_correlation", "every": 1}, {"kind": "stress", "every": 50}],
            "run": {"equilibration_steps": int(round(equilibration / dt)), "steps": int(round(time_units / dt)),
                    "chunk": 50_000}}


def run_one(phi: float, n: int, dt: float, time_units: float, integrator: str = "heyes_melrose_bridge",
            equilibration: float = 50.0, seed: int = 1) -> dict:
    import rheosim
    sim = rheosim.Simulation(scene(phi, n, dt, time_units, seed=seed, integrator=integrator,
                                   equilibration=equilibration))
    t0 = time.process_time()
    sim.run_scene()
    ds = rheosim.results_dataset(sim)

    def v(name):
        return float(ds[name].squeeze())
    return {"phi": phi, "n": n, "dt": dt, "time": time_units, "integrator": integrator,
            "equilibration": equilibration, "seed": seed, "eta_gk": v("eta_gk"), "eta_gk_err": v("eta_gk_err"),
            "t_gk": v("t_gk"), "G_inf": v("G_inf"), "P": v("P"), "P_err": v("P_err"),
            "warning": ds.eta_gk.attrs.get("error_warning", ""), "cpu_s": time.process_time() - t0}


def load(out: Path) -> dict:
    return json.loads(out.read_text()) if out.exists() else {"runs": {}, "references": REFERENCES}


def run(args) -> None:
    from rheosim.results.outputs import replace_atomically
    out = Path(args.out)
    rec = load(out)
    for phi in args.phi:
        for dt in args.dts:
            key = f"{phi:g}/{args.n}/{dt:g}/{args.time:g}"
            if args.integrator != "heyes_melrose_bridge" or args.equilibration != 50.0:  # the record's own keys kept
                key += f"/{args.integrator}/eq{args.equilibration:g}"
            if args.seed != 1:
                key += f"/seed{args.seed}"
            if key in rec["runs"]:
                continue
            rec["runs"][key] = run_one(phi, args.n, dt, args.time, args.integrator, args.equilibration, args.seed)
            print(key, json.dumps(rec["runs"][key]), flush=True)
            body = json.dumps(rec, indent=1) + "\n"  # whole, then renamed: a kill keeps the runs before
            replace_atomically(lambda tmp: tmp.write_text(body), out)


def report(args) -> None:
    rec = load(Path(args.out))
    for key, r in sorted(rec["runs"].items()):
        ref = rec["references"].get(f"{r['phi']:g}", {})
        line = f"{key}: eta_B {r['eta_gk']:.3g} +- {r['eta_gk_err']:.2g} (t_gk {r['t_gk']:.3g}, {r['cpu_s']:.0f} s)"
        if "plateau_1_plus_eta_B" in ref:
            p, e = ref["plateau_1_plus_eta_B"]
            line += f"; sheared plateau {p - 1:.3g} +- {e:.2g}: {(r['eta_gk'] - (p - 1)) / math.hypot(r['eta_gk_err'], e):+.1f} sigma"
        if "soft_gk_eta_B" in ref:
            s, e = ref["soft_gk_eta_B"]
            line += f"; soft GK {s:.3g} +- {e:.2g}"
        print(line)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("--phi", type=float, nargs="+", default=[0.5, 0.6])
    r.add_argument("--n", type=int, default=400)
    r.add_argument("--time", type=float, default=3000.0)
    r.add_argument("--dts", type=float, nargs="+", default=[1e-3, 5e-4])
    r.add_argument("--integrator", default="heyes_melrose_bridge", choices=["heyes_melrose_bridge", "heyes_melrose"],
                   help="the bridge (the recipes' Green-Kubo points) or the plain overlap removal (their sheared ladder)")
    r.add_argument("--equilibration", type=float, default=50.0, help="discarded time units")
    r.add_argument("--seed", type=int, default=1, help="system.seed: another packing and noise (an independent run)")
    r.add_argument("--out", default=str(OUT))
    p = sub.add_parser("report")
    p.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    {"run": run, "report": report}[args.command](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
