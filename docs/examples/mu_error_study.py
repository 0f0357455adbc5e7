"""Coverage of mu = tau/P's error bar over seeds, estimator by estimator (docs/accuracy.md,
"Are the error bars honest?", the mu table; issue 21 item 10).

    python docs/examples/mu_error_study.py [SCENE ...]      # about 1 min per scene on one core

For each scene of tests/test_error_coverage.py, seeds 1000-1063 (64 for the Brownian Lees-Edwards
scene, 32 otherwise; the test uses seeds 0-63, held apart), prints the rms reported error over
the seed-to-seed scatter of the mean (1 for honest error bars) for tau, P and, for mu, of:

* ``linear_envelope``: blocking of the linearised series tau - mu P with the coarse-block envelope
  (rheosim before this study);
* ``linear_jonsson``: the same at Jonsson's level alone (rheosim's mu estimator now);
* ``covariance``: mu sqrt(e_tau^2/tau^2 + e_P^2/P^2 - 2 rho e_tau e_P/(tau P)), the errors of tau
  and P from their own estimator and rho the correlation of 16 block means;
* ``independent``: the same with rho = 0 (what the sweeps' fallback propagation assumes).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import rheosim
from rheosim.core.statistics import block_average, mean_with_error

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
from test_error_coverage import SCENES, STRESS  # noqa: E402


def _rho(t: np.ndarray, p: np.ndarray, blocks: int = 16) -> float:
    m = t.size // blocks * blocks
    return float(np.corrcoef(t[:m].reshape(blocks, -1).mean(1), p[:m].reshape(blocks, -1).mean(1))[0, 1])


def errors_of(t: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """tau, P, mu and mu's error by each estimator, for one run's series."""
    et, ep = mean_with_error(t), mean_with_error(p)
    tm, pm = t.mean(), p.mean()
    mu = tm / pm
    rel = (et.stderr / tm) ** 2 + (ep.stderr / pm) ** 2
    cross = 2 * _rho(t, p) * et.stderr * ep.stderr / (tm * pm)
    return {"tau": tm, "tau_err": et.stderr, "P": pm, "P_err": ep.stderr, "mu": mu,
            "linear_envelope": block_average(t - mu * p).stderr / pm,
            "linear_jonsson": block_average(t - mu * p, envelope_blocks=None).stderr / pm,
            "covariance": mu * math.sqrt(max(rel - cross, 0.0)), "independent": mu * math.sqrt(rel)}


def study(name: str) -> dict[str, float]:
    scene, run, seeds = SCENES[name]
    rows = []
    for seed in range(1000, 1000 + seeds):
        spec = {**scene, "observers": STRESS, "run": run, "system": {**scene["system"], "seed": seed}}
        sim = rheosim.Simulation(spec)
        sim.run_scene()
        ds = rheosim.results_dataset(sim)
        rows.append(errors_of(np.asarray(ds.tau_series.values).ravel(), np.asarray(ds.P_series.values).ravel()))

    def ratio(value: str, err: str) -> float:
        v = np.array([r[value] for r in rows])
        e = np.array([r[err] for r in rows])
        return round(math.sqrt(np.mean(e ** 2)) / v.std(ddof=1), 3)

    out = {"seeds": seeds, "tau": ratio("tau", "tau_err"), "P": ratio("P", "P_err")}
    for k in ("linear_envelope", "linear_jonsson", "covariance", "independent"):
        out[f"mu {k}"] = ratio("mu", k)
    return out


if __name__ == "__main__":
    for name in sys.argv[1:] or sorted(SCENES):
        print(name, study(name), flush=True)
