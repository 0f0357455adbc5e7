"""Fig. 6's unsheared gap scenes (panels b, c) at their rigid limit (full and smoke mode): the
first peak of the position-averaged g(h) against the same scenes with soft contacts at
k_n = 1e6 kT/d^2, the settings they replaced (recipes/fig6.gaps).

N = 400 at phi = 0.73, 2 time units discarded, 20 recorded, 500 frames, seed 1. Measured on
2026-12-25 (one loaded core): the soft Brownian run gives a peak at 0.0443 +- 0.0028 d in 99 s,
the soft analogue 0.0540 d in 90 s; the limits 0.0436 +- 0.0065 in 4 s and 0.0541 in 1 s. CI
runs the limits against those soft numbers; RHEOSIM_FULL=1 reruns the soft scenes beside them.
"""
from __future__ import annotations

import copy
import math
import os

import numpy as np
import pytest

import rheosim
from rheosim.recipes import fig6
from rheosim.scene.sweep import expand

FULL = os.environ.get("RHEOSIM_FULL") == "1"
# the soft runs' first peaks [d] and errors (the analogue's is 0: its relaxed packing no longer moves)
SOFT_PEAK = {"brownian": (0.0443, 0.0028), "analogue": (0.0540, 0.0)}
HALF_BIN = 0.5 * (fig6.H_EDGES[1] - fig6.H_EDGES[0])  # the histogram's resolution, 0.002 d: an error's floor


def _peak(system: str, soft: bool) -> tuple[float, float]:
    point = next(p for p in expand(fig6.gaps("full")) if p.coords["phi"] == 0.73 and p.coords["system"] == system)
    scene = copy.deepcopy(point.scene)
    scene["system"]["n"] = 400
    if soft:
        scene["potentials"] = ([{"kind": "harmonic", "kn": 1e6}] if system == "brownian"
                               else [{"kind": "generalized_entropic", "kn": 1e6, "eps_c": fig6.shared.EPS_C_FIG6}])
        scene["integrator"] = {"kind": "euler_maruyama", "dt_fraction": 0.05}
    dt = rheosim.Simulation(scene).dt
    steps = int(20 / dt)
    every = max(1, steps // 500)
    scene["run"].update(steps=steps, equilibration_steps=int(2 / dt))
    scene["observers"] = [{"kind": "stress", "every": every}, {"kind": "trajectory", "every": every}]
    sim = rheosim.Simulation(scene)
    sim.run_scene()
    out = fig6.gap_analysis(rheosim.results_dataset(sim))
    return out["peak"], out["peak_err"]


@pytest.mark.parametrize("system", ["brownian", "analogue"])
def test_gap_peak_at_the_rigid_limit_is_the_stiff_soft_ones(system):
    """The full mode's gap scene (hard disks under the bridge, or the analogue's limit form) puts
    the first peak of g(h) where the soft k_n = 1e6 scene does, within 3 combined errors (each at
    least half a bin, 0.002 d: the analogue's peaks carry no scatter). At these lengths that
    resolves the Brownian peak to about +-0.02 d (3 sigma), the analogue's to +-0.008 d."""
    peak, err = _peak(system, soft=False)
    ref, ref_err = _peak(system, soft=True) if FULL else SOFT_PEAK[system]
    assert 0.02 < peak < 0.08
    # np.fmax: a NaN error (one averaged configuration) takes the floor
    assert abs(peak - ref) < 3 * math.hypot(np.fmax(err, HALF_BIN), np.fmax(ref_err, HALF_BIN)), (peak, err, ref)
