"""Run inside a fresh interpreter whose path holds the installed toy package (see
tests/test_third_party.py): each toy component against its physics, results as JSON on stdout."""
import json
import math
import sys

import numpy as np

import rheosim
from rheosim.registry import load_plugins, origin
from rheosim.simulation import SimulationError
from rheosim.state import State

out = {"entry_points": list(load_plugins()),
       "origins": {k: origin(kind, k) for kind, k in (("potential", "toy_wca"), ("noise", "toy_uniform"),
                                                       ("boundary", "toy_periodic"), ("integrator", "toy_midpoint"),
                                                       ("observer", "toy_net_force"))}}
WCA = {"kind": "toy_wca", "eps": 1.0}


def scene(pots, n, phi, **kw):
    d = {"system": {"n": n, "phi": phi, "kT": 1.0, "Pe": kw.pop("Pe", 0.0), "seed": 3},
         "potentials": pots, "observers": kw.pop("observers", []), "run": {"steps": 10, **kw.pop("run", {})}}
    d.update(kw)
    return d


# potential: the WCA force of a pair against its formula; the reach from d_max
st = State(positions=[[0.0, 0.0], [1.1, 0.0]], diameters=[1.0, 1.2], Lx=10.0, Ly=10.0)
sim = rheosim.Simulation(scene([WCA], 2, 0.01), state=st)
r, dij = 1.1, 1.1
exact = 24.0 * (2 * (dij / r) ** 12 - (dij / r) ** 6) / r
out["wca_force"] = [float(sim.forces()[1, 0]), exact]
out["wca_reach"] = [sim.reach, (2 ** (1 / 6) - 1) * 1.2]

# the reach check: a dense Brownian WCA run passes; the same force with reach 0 is caught
dense = scene([WCA], 64, 0.7, noise={"kind": "brownian"}, boundary={"kind": "toy_periodic"},
              run={"steps": 200, "chunk": 50, "check_reach": True})
rheosim.Simulation(dense).run(steps=200)
out["reach_ok"] = True
short = dict(dense, potentials=[{"kind": "toy_wca_short", "eps": 1.0}])
try:
    rheosim.Simulation(short).run(steps=200)
    out["reach_caught"] = ""
except SimulationError as err:
    out["reach_caught"] = str(err)

# noise: free disks (a dilute WCA gas) under the uniform noise: per-step displacement variance
# 2 kT dt/zeta, kurtosis 9/5
gas = scene([WCA], 400, 0.002, noise={"kind": "toy_uniform"}, boundary={"kind": "toy_periodic"},
            observers=[{"kind": "trajectory", "every": 1}], integrator={"kind": "euler_maruyama", "dt": 2e-4})
sim = rheosim.Simulation(gas)
sim.run(steps=60)
n = sim.state.n_mobile
frames = sim.samples["trajectory"].values
xy = np.stack([frames[:, :n], frames[:, n:2 * n]], axis=-1)
dxy = np.diff(xy, axis=0)
L = np.array([sim.state.Lx, sim.state.Ly])
dxy -= L * np.round(dxy / L)
dxy = dxy.ravel()
var = float(np.mean(dxy ** 2))
out["noise_var"] = [var, 2.0 * sim.dt / sim.zeta, float(np.std(dxy ** 2) / math.sqrt(dxy.size))]
out["noise_kurtosis"] = float(np.mean(dxy ** 4) / var ** 2)
out["noise_samples"] = int(dxy.size)

# boundary: the plain periodic box and Lees-Edwards at zero shear give the same Brownian trajectory
runs = {}
for b in ("toy_periodic", "lees_edwards"):
    sp = scene([{"kind": "harmonic", "kn": 1000.0}], 64, 0.6, noise={"kind": "brownian"}, boundary={"kind": b})
    runs[b] = rheosim.Simulation(sp).run(steps=400).positions
out["periodic_vs_le"] = float(np.max(np.abs(runs["toy_periodic"] - runs["lees_edwards"])))

# integrator: two overlapping disks relax under harmonic contacts, s(t) = d - (d - s0) exp(-2 k t / zeta)
errors = {}
for integ in ("toy_midpoint", "euler_maruyama"):
    errors[integ] = []
    for dt in (0.02, 0.01, 0.005):
        st = State(positions=[[0.0, 0.0], [0.8, 0.0]], diameters=[1.0, 1.0], Lx=10.0, Ly=10.0)
        sp = scene([{"kind": "harmonic", "kn": 1.0}], 2, 0.01, integrator={"kind": integ, "dt": dt},
                   run={"steps": 1, "max_overlap": 0.5})
        s = rheosim.Simulation(sp, state=st)
        T = 0.6
        s.run(steps=round(T / dt))
        sep = s.positions[1, 0] - s.positions[0, 0]
        exact = 1.0 - 0.2 * math.exp(-2.0 * 1.0 * T / s.zeta)
        errors[integ].append(abs(sep - exact))
out["order_errors"] = errors

# observer: the net pair force on the disks of a sheared dense WCA packing (Newton's third law),
# in the run's Dataset and as a column of a sweep's grid
obs = [{"kind": "stress", "every": 5}, {"kind": "toy_net_force", "every": 5}]
sp = scene([WCA], 64, 0.75, Pe=1.0, observers=obs, run={"steps": 300})
sim = rheosim.Simulation(sp)
sim.run(steps=300)
ds = rheosim.results_dataset(sim)
f = sim.samples["toy_net_force"].values
scale = float(np.mean(np.abs(sim.forces()[:sim.state.n_mobile])))
out["net_force"] = [float(np.max(np.abs(f))), scale]
out["dataset_vars"] = sorted(v for v in ds.data_vars if v.startswith("toy_net_force"))
out["dataset_units"] = ds["toy_net_force_Fx"].attrs.get("units")

from rheosim.sweep import parse_sweep
from rheosim.sweep_runner import run_sweep
from rheosim.store import SweepStore

base = dict(sp, run={"steps": 100})
sweep = parse_sweep({"name": "toys", "base": base, "grid": {"system.Pe": [0.5, 1.0]}})
store_path = sys.argv[1]
run_sweep(sweep, store_path, workers=1)
grid = SweepStore.create_or_open(store_path, sweep).dataset()
out["grid_vars"] = sorted(v for v in grid.data_vars if v.startswith("toy_net_force"))
out["grid_Fx"] = [float(v) for v in np.ravel(grid["toy_net_force_Fx"].values)]
out["grid_status"] = [int(v) for v in np.ravel(grid["status"].values)]
print(json.dumps(out))
