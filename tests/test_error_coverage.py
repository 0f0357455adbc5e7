"""Coverage of the reported error bars: many independent seeds of cheap sheared scenes, the
scatter of their means against the standard errors each run reports (issue 10; the study is
docs/examples/error_bar_study.py, the numbers are in docs/accuracy.md).

* Brownian, Lees-Edwards: the issue's own scene (N = 200, phi = 0.75, Pe = 1; 0.5 strain of
  equilibration, 2 of production), 64 seeds. The blocking estimator alone (Jonsson's level)
  reported 0.81 (tau) and 0.71 (P) of the seed-to-seed scatter; with the envelope over coarser
  blocks, 0.92 and 0.83.
* Athermal between walls (N = 100, phi = 0.78) and the analogue (N = 100, phi = 0.78, Lees-
  Edwards), 3 + 8 strains, 32 seeds: 0.82 / 0.74 and 0.99 / 1.00 (were 0.75 / 0.68 and
  0.87 / 0.92). Between walls, part of the scatter is the walls' own disorder (each seed draws its
  rough walls; the number of wall disks correlates with P at -0.33), which no time series of one
  run can see: pool seeds (a sweep's seed axis) for an error bar that includes it.

* mu = tau/P (issue 21 item 10), from its own estimator (the linearised ratio series,
  :func:`~rheosim.core.statistics.ratio_with_error`), in the three scenes above and in two the
  tau/P checks did not use: rigid athermal disks under Lees-Edwards (N = 100, phi = 0.80) and
  Brownian disks between walls (N = 100, phi = 0.75). The estimator (blocking without the
  envelope) was chosen on seeds 1000-1063 (docs/accuracy.md); these tests use seeds 0-63.

The error bars must not be too small: the rms reported error over the scatter stays above
1 - 3/sqrt(2 (n - 1)) for n seeds. And because these runs hold only 5-30 effective samples, each
error bar is itself uncertain (the z-scores spread by 1.2-1.5, as Student's t does with so few
degrees of freedom): the Dataset says so (error_warning "too short", or the estimator
"unconverged") on most of them.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import rheosim

STRESS = [{"kind": "stress", "every": 20}]
SHORT = {"equilibration_strain": 0.5, "strain": 2.0, "chunk": 20000}
LONG = {"equilibration_strain": 3.0, "strain": 8.0, "chunk": 20000}
SCENES = {  # name: (scene, run, seeds)
    "brownian_le": ({"system": {"n": 200, "phi": 0.75, "kT": 1.0, "Pe": 1.0},
                     "potentials": [{"kind": "harmonic", "kn": 1e4}], "noise": {"kind": "brownian"}}, SHORT, 64),
    "athermal_walls": ({"system": {"n": 100, "phi": 0.78, "kT": 1.0, "Pe": 1.0},
                        "potentials": [{"kind": "harmonic", "kn": 1e4}], "boundary": {"kind": "walls"}}, LONG, 32),
    "analogue_le": ({"system": {"n": 100, "phi": 0.78, "kT": 1.0, "Pe": 1.0},
                     "potentials": [{"kind": "generalized_entropic", "kn": 1e4, "eps_c": 0.1}]}, LONG, 32),
    "rigid_le": ({"system": {"n": 100, "phi": 0.80, "kT": 1.0, "Pe": 1.0},
                  "potentials": [{"kind": "harmonic", "kn": 1e4}]}, LONG, 32),
    "brownian_walls": ({"system": {"n": 100, "phi": 0.75, "kT": 1.0, "Pe": 1.0},
                        "potentials": [{"kind": "harmonic", "kn": 1e4}], "noise": {"kind": "brownian"},
                        "boundary": {"kind": "walls"}}, SHORT, 32),
}
TAU_P_SCENES = ("analogue_le", "athermal_walls", "brownian_le")  # mu is checked in all five


def _runs(name):
    scene, run, seeds = SCENES[name]
    out = []
    for seed in range(seeds):
        spec = {**scene, "observers": STRESS, "run": run}
        spec["system"] = {**spec["system"], "seed": seed}
        sim = rheosim.Simulation(spec)
        sim.run_scene()
        ds = rheosim.results_dataset(sim)
        out.append({q: (float(ds[q].values.ravel()[0]), float(ds[f"{q}_err"].values.ravel()[0]),
                        ds[q].attrs.get("error_warning", "")) for q in ("tau", "P", "mu")})
    return out


@pytest.fixture(scope="module")
def runs():
    """The seeds of each scene, run once per module (dict.setdefault would evaluate its default,
    the whole set of runs, at every call)."""
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = _runs(name)
        return cache[name]
    return get


@pytest.mark.parametrize(("name", "q"), [(n, q) for n in sorted(SCENES) for q in ("tau", "P", "mu")
                                         if q == "mu" or n in TAU_P_SCENES])
def test_reported_errors_are_not_smaller_than_the_seed_to_seed_scatter(runs, name, q):
    v = np.array([r[q][0] for r in runs(name)])
    e = np.array([r[q][1] for r in runs(name)])
    ratio = math.sqrt(np.mean(e ** 2)) / v.std(ddof=1)
    assert ratio > 1.0 - 3.0 / math.sqrt(2 * (v.size - 1)), (name, q, ratio)
    assert ratio < 1.0 + 3.0 / math.sqrt(2 * (v.size - 1)), (name, q, ratio)  # nor inflated


@pytest.mark.parametrize("name", TAU_P_SCENES)
def test_runs_too_short_for_their_error_bars_say_so(runs, name):
    for q in ("tau", "P"):
        warnings = [r[q][2] for r in runs(name)]
        assert sum(bool(w) for w in warnings) >= 0.75 * len(warnings), (q, warnings)  # too short, unconverged
