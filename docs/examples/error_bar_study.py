"""Are the reported error bars honest? 64 seeds of one short Brownian scene (issue 10, item 4).

    python docs/examples/error_bar_study.py [production strain] [equilibration strain]

Scene: N = 200, phi = 0.75, Pe = 1, harmonic k_n = 1e4, Euler-Maruyama, stress every 20 steps.
For tau, P and mu it prints the seed-to-seed scatter of the means, the root-mean-square of the
reported standard errors and their ratio (1 for honest error bars), the fraction of runs whose
mean lies beyond two reported errors of the ensemble mean (about 5 % expected), the drift of P
between the two halves of the production, and the integrated autocorrelation time of P from the
ensemble (pooled over seeds) against the one each run estimates for itself. About 10-30 s.
Its numbers, before and after the blocking envelope and the stratified sizes, are in
docs/accuracy.md ("Are the error bars honest?").
"""
import sys

import numpy as np

import rheosim
from rheosim.core.statistics import autocorr_estimate

SEEDS = 64


def scene(seed: int, strain: float, eq: float) -> dict:
    return {"system": {"n": 200, "phi": 0.75, "kT": 1.0, "Pe": 1.0, "seed": seed},
            "potentials": [{"kind": "harmonic", "kn": 1e4}], "noise": {"kind": "brownian"},
            "observers": [{"kind": "stress", "every": 20}],
            "run": {"equilibration_strain": eq, "strain": strain, "chunk": 20000}}


def main(strain: float = 2.0, eq: float = 0.5) -> None:
    rows, series = [], []
    for seed in range(SEEDS):
        sim = rheosim.Simulation(scene(seed, strain, eq))
        sim.run_scene()
        ds = rheosim.results_dataset(sim)
        rows.append({q: (float(ds[q].values.ravel()[0]), float(ds[f"{q}_err"].values.ravel()[0]))
                     for q in ("tau", "P", "mu")})
        series.append(sim.samples["stress"].values[:, 2])
    print(f"{SEEDS} seeds, equilibration strain {eq}, production strain {strain}, {len(series[0])} samples per run")
    for q in ("tau", "P", "mu"):
        v = np.array([r[q][0] for r in rows])
        e = np.array([r[q][1] for r in rows])
        sd = v.std(ddof=1)
        ratio = np.sqrt(np.mean(e ** 2)) / sd
        beyond = np.mean(np.abs(v - v.mean()) > 2 * e)
        print(f"  {q:4s} scatter {sd:.3g}, rms reported error {np.sqrt(np.mean(e ** 2)):.3g}, ratio {ratio:.2f}, "
              f"beyond 2 errors {100 * beyond:.0f} %")
    P = np.array(series)
    h = P.shape[1] // 2
    diff = P[:, :h].mean(1) - P[:, h:].mean(1)
    print(f"  P drift, first half - second half: {diff.mean():.3g} ± {diff.std(ddof=1) / np.sqrt(SEEDS):.2g}")
    x = P - P.mean(1, keepdims=True)
    lags = min(200, P.shape[1] // 4)
    acf = np.array([np.mean(x[:, :P.shape[1] - k] * x[:, k:]) for k in range(lags)]) / np.mean(x * x)
    t_ens = 0.5 + np.cumsum(acf[1:])
    t_run = np.median([autocorr_estimate(p).tau_int for p in P])
    print(f"  tau_int of P [samples]: ensemble {t_ens[min(49, lags - 2)]:.1f} (lag 50), "
          f"{t_ens[min(99, lags - 2)]:.1f} (lag 100); per-run estimate, median {t_run:.1f}")


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:3]))
