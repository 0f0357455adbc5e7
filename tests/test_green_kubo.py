"""The stress_correlation observer (multiple-tau correlator) and the Green-Kubo eta_B
(docs/validation.md, "Green-Kubo viscosity").

Exact checks of the correlator against numpy on the same series (level 0 the direct correlation,
level l that of the block means of m^l samples), its chunk independence and roll-back after an
abandoned chunk; the integral and its error bar on AR(1) series of known integral; a short
Brownian run whose correlator equals the stress observer's stored series; the long cross-check
against the sheared low-Pe plateau (slow, RHEOSIM_FULL=1).
"""
from __future__ import annotations

import importlib.util
import math
import os
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from scipy.signal import lfilter

import rheosim
from rheosim.analysis.green_kubo import cost_at_equal_error, green_kubo
from rheosim.plugins.observers.multiple_tau import (HEADER, absorb_sample, correlator_result, new_correlator,
                                                    pooled_result, smoothing_weights)
from rheosim.plugins.observers.stress_correlation import correlator_from_dataset

FULL = os.environ.get("RHEOSIM_FULL") == "1"
DRIVER = Path(__file__).resolve().parents[1] / "docs" / "examples" / "make_validation_gk.py"


@njit
def feed(q, xs, step0, chunk):
    """Absorb xs (steps step0, step0 + 1, ...) in chunks of ``chunk`` samples, as the loop does."""
    for k in range(xs.size):
        absorb_sample(q, xs[k], step0 + k, k % chunk == 0)


def ar1(a: float, n: int, rng) -> np.ndarray:
    """x_t = a x_{t-1} + sqrt(1 - a^2) xi_t, started stationary: C(k) = a^|k|."""
    xi = rng.standard_normal(n) * math.sqrt(1 - a * a)
    xi[0] = rng.standard_normal()
    return lfilter([1.0], [1.0, -a], xi)


def test_correlator_is_the_direct_and_the_block_averaged_correlation():
    rng = np.random.default_rng(1)
    x = ar1(0.9, 5000, rng) + 0.3
    p, m = 16, 2
    q = new_correlator(p, m, 8)
    feed(q, x, 0, 10**9)
    r = correlator_result(q)
    assert r["n"] == x.size and r["mean"] == pytest.approx(x.mean(), rel=1e-12)
    for lag, c, count, lev in zip(r["lag"], r["C"], r["count"], r["level"]):
        b = m**lev
        blocks = x[: x.size // b * b].reshape(-1, b).mean(axis=1) if b > 1 else x
        j = lag // b
        direct = np.mean(blocks[j:] * blocks[: blocks.size - j])
        assert count == blocks.size - j
        assert c == pytest.approx(direct, rel=1e-11, abs=1e-14), (lag, lev)
    # level 0 covers lags 0..p-1, level l lags j m^l for j = p/m .. p-1: no lag twice
    assert list(r["lag"][:p]) == list(range(p)) and np.all(np.diff(r["lag"]) > 0)
    assert r["lag"][p] == 16 and r["lag"][p + 1] == 18 and r["level"][p] == 1
    # the smoothing of a block-mean correlation: a triangle over the direct one (exact in expectation)
    a, b, j = 0.8, 4, 3
    k, w = smoothing_weights(b)
    expect = sum(a ** abs(j * b + v - u) for u in range(b) for v in range(b)) / b**2
    assert np.sum(w * a ** np.abs(j * b + k)) == pytest.approx(expect, rel=1e-14)
    with pytest.raises(ValueError, match="multiple of m"):
        new_correlator(10, 4, 3)


def test_correlator_state_survives_chunking_and_rolls_back_an_abandoned_chunk():
    x = ar1(0.95, 3000, np.random.default_rng(2))
    whole = new_correlator(16, 2, 10)
    feed(whole, x, 100, 10**9)
    for chunk in (1, 7, 250, 2999):
        q = new_correlator(16, 2, 10)
        feed(q, x, 100, chunk)
        size = int(q[3])
        np.testing.assert_array_equal(q[HEADER:HEADER + size], whole[HEADER:HEADER + size])
    # a chunk of samples 1000..1499 absorbed, then abandoned (a blow-up): the rerun from step 1100
    # (sample 1000) restores the state at the chunk's start
    q = new_correlator(16, 2, 10)
    feed(q, x[:1000], 100, 500)
    feed(q, x[1000:1500], 1100, 500)
    feed(q, x[1000:], 1100, 500)
    size = int(q[3])
    np.testing.assert_array_equal(q[HEADER:HEADER + size], whole[HEADER:HEADER + size])


# the estimator on AR(1) (a = 0.95, 40000 samples; 2000 runs, seeds 20-29): a bias of +3.0 +- 0.26 %
# and an rms error bar 0.91 of the runs' scatter (sets of 200 runs: 0.85-0.96; docs/validation.md,
# Green-Kubo limitations). Measured, not corrected: the cut-off and the tail's decay rate are read
# from the same noisy C(t), which the error formula 2|I|(t/T)^1/2 does not see. The test pins
# both, so that a change shows.
AR1_BIAS, AR1_ERROR_OVER_SCATTER = 0.030, 0.91


def test_ar1_integral_bias_and_error_bar_are_the_documented_ones():
    """AR(1) sampled at unit interval: the trapezoid sum C(0)/2 + sum_k a^k = (1 + a)/(2(1 - a))
    exactly (19.5 at a = 0.95). Over 200 runs of 40000 samples (seed 17, not the documenting
    seeds): the relative bias is the documented one within 3 of its standard errors, and so is
    the ratio of the reported error to the runs' scatter (its standard error 1/sqrt(2(n-1)))."""
    a, n, runs = 0.95, 40_000, 200
    exact = (1 + a) / (2 * (1 - a))
    rng = np.random.default_rng(17)
    etas, errs, tails, results = [], [], [], []
    for _ in range(runs):
        q = new_correlator(16, 2, 14)
        feed(q, ar1(a, n, rng), 0, 10**9)
        r = correlator_result(q)
        results.append({**r, "inv_area": 1.0})
        g = green_kubo(r["lag"].astype(float), r["C"], float(n), 1.0, 1.0)
        etas.append(g.eta)
        errs.append(g.eta_err)
        tails.append(g.tail)
    etas = np.array(etas)
    scatter = etas.std(ddof=1)
    bias, bias_err = etas.mean() / exact - 1, scatter / math.sqrt(runs) / exact
    assert abs(bias - AR1_BIAS) < 3 * bias_err, (bias, bias_err)
    coverage = math.sqrt(np.mean(np.square(errs))) / scatter
    assert abs(coverage - AR1_ERROR_OVER_SCATTER) < 3 * coverage / math.sqrt(2 * (runs - 1)), coverage
    assert np.mean(tails) > 0  # the exponential tail beyond the cut-off is added
    # the runs pooled: one estimate with the error of the whole length
    pooled = pooled_result(results)
    g = green_kubo(pooled["lag"].astype(float), pooled["C"], float(n * runs), 1.0, 1.0)
    assert abs(g.eta - exact * (1 + AR1_BIAS)) < 3 * math.hypot(g.eta_err, bias_err * exact), (g.eta, g.eta_err)
    # the pooled error against the scatter of the mean of the runs: two-sided, with the same shortfall
    assert abs(g.eta_err / (scatter / math.sqrt(runs)) - AR1_ERROR_OVER_SCATTER) < 3 / math.sqrt(2 * (runs - 1)) + 0.1
    assert g.G_inf == pytest.approx(1.0, abs=5 * g.G_inf_err)
    # equal error: cost scales as err^2
    assert cost_at_equal_error(1.0, 10.0, 2.0, 10.0) == pytest.approx(4.0)
    with pytest.raises(ValueError, match="start at 0"):
        green_kubo([1.0, 2.0, 3.0], [1.0, 0.5, 0.1], 10.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="kT > 0"):
        green_kubo([0.0, 1.0, 2.0], [1.0, 0.5, 0.1], 10.0, 1.0, 0.0)


def _scene(chunk: int, every: int = 5) -> dict:
    return {"system": {"n": 100, "phi": 0.6, "kT": 1.0, "Pe": 0.0, "seed": 4},
            "potentials": [{"kind": "harmonic", "kn": 3.4e4}], "noise": {"kind": "brownian"},
            "boundary": {"kind": "lees_edwards"},
            "observers": [{"kind": "stress_correlation", "every": every, "levels": 16},
                          {"kind": "stress", "every": every}],
            "run": {"steps": 1, "chunk": chunk, "progress": False}}


def test_short_green_kubo_run_is_the_stress_series_and_independent_of_chunking():
    """N = 100 at phi = 0.6 for 3 time units: the correlator is the autocorrelation of the stress
    observer's own S_xy samples (to rounding), the same for chunks of 7001 and 50000 steps (to the
    bit), and keeps no rows; the Dataset's G_inf = (A/kT) C(0) and eta_gk = (A/kT) int C."""
    sims = []
    for chunk in (50_000, 7001):
        sim = rheosim.Simulation(_scene(chunk))
        sim.run(steps=20_000, record=False)
        sim.run(steps=100_000)
        sims.append(sim)
    a, b = sims
    work = slice(0, HEADER + int(a.observer_params[0][3]))  # the working block (the committed one is per chunk)
    np.testing.assert_array_equal(a.observer_params[0][work], b.observer_params[0][work])
    res = correlator_result(a.observer_params[0])
    x = a.samples["stress"].values[:, 1]
    assert res["n"] == x.size == 20_000 and a.samples["stress_correlation"].values.shape[0] == 0
    for j in (0, 1, 7, 15):
        assert res["C"][j] == pytest.approx(np.mean(x[j:] * x[: x.size - j]), rel=1e-10)
    ds = rheosim.results_dataset(a)
    area = a.state.Lx * a.state.Ly
    assert res["inv_area"] == pytest.approx(1.0 / area, rel=1e-12)
    assert float(ds.G_inf.squeeze()) == pytest.approx(area * np.mean(x * x), rel=1e-10)
    lag_t = ds.gk_lag.values
    assert lag_t[1] == pytest.approx(5 * a.dt) and ds.gk_lag.attrs["units"] == "eta_f d^3/E"
    run = ds.gk_eta_running.values.ravel()
    eta, err = float(ds.eta_gk.squeeze()), float(ds.eta_gk_err.squeeze())
    assert 0 < err < eta and run[1] == pytest.approx(area * 0.5 * (res["C"][0] + res["C"][1]) * 5 * a.dt)
    assert np.isnan(float(ds.eta.squeeze()))  # the sheared route is undefined at Pe = 0
    # read back from the Dataset (how replicas are pooled: recipes/figure_data.pooled_gk), the
    # correlator gives the observer's own eta_gk, G_inf and cut-off again, to rounding
    back = correlator_from_dataset(ds, 1.0)
    assert back["n"] == res["n"] and np.array_equal(back["lag"], res["lag"])
    assert back["inv_area"] == pytest.approx(res["inv_area"], rel=1e-12)
    one = pooled_result([back])
    g = green_kubo(one["lag"] * back["tau_s"], one["C"], one["n"] * back["tau_s"], 1.0, back["kT"])
    assert g.eta == pytest.approx(eta, rel=1e-10) and g.eta_err == pytest.approx(err, rel=1e-10)
    assert g.G_inf == pytest.approx(float(ds.G_inf.squeeze()), rel=1e-10) and g.t_cut == float(ds.t_gk.squeeze())


def test_green_kubo_is_refused_where_it_does_not_hold():
    scene = _scene(50_000)
    scene["system"]["Pe"] = 0.1
    sim = rheosim.Simulation(scene)
    sim.run(steps=2000)
    ds = rheosim.results_dataset(sim)
    assert np.isnan(float(ds.eta_gk.squeeze())) and "unsheared" in ds.eta_gk.attrs["note"]
    bad = _scene(50_000)
    bad["observers"][0].update(points=10, average=4)
    with pytest.raises(rheosim.SpecError, match=r"observers\[0\].*multiple of average"):
        rheosim.Simulation(bad)


def _driver():
    spec = importlib.util.spec_from_file_location("make_validation_gk", DRIVER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")
def test_long_green_kubo_against_the_sheared_plateau(tmp_path):
    """The protocol of docs/validation.md (~30 min of one core): at phi = 0.60 and 0.67 the pooled
    Green-Kubo eta_B agrees with the sheared plateau (Pe = 0.01, 0.03) within 3 combined standard
    errors, and the four replicas scatter as the reported error says (within a factor 2.5)."""
    drv = _driver()
    out = tmp_path / "validation_gk.json"
    drv.run(out)
    an = drv.analyse(drv._load(out))
    assert set(an) == {"0.60", "0.67"}
    for key, a in an.items():
        assert abs(a["deviation"]) < 3, (key, a["gk"].eta, a["plateau"])
        per_err = np.mean([g.eta_err for g in a["per_replica"]]) / math.sqrt(len(a["per_replica"]))
        assert 0.4 < a["replica_scatter"] / per_err < 2.5, (key, a["replica_scatter"], per_err)


def test_block_running_integrals_are_the_ar1_sums_and_their_scatter_is_their_error():
    """AR(1), C(k) = a^k sampled at unit interval: the trapezoid integral to lag K is
    sum_{k<=K} a^k - 1/2 - a^K/2 exactly. Over 8 blocks of 20000 samples (a = 0.9), each cut's
    block mean lies within 3 standard errors (block scatter / sqrt 8) of it; the difference of two
    cuts too; a white part added to the samples moves only lag 0, so the difference is unchanged."""
    from rheosim.analysis.green_kubo import block_running_integrals
    a, n, nb = 0.9, 160_000, 8
    x = ar1(a, n, np.random.default_rng(5))
    cuts = np.array([0.0, 1.0, 5.0, 20.0, 60.0])
    exact = np.array([sum(a**k for k in range(int(K) + 1)) - 0.5 - 0.5 * a**K for K in cuts])
    r = block_running_integrals(x, 1.0, cuts, nb)
    assert r.shape == (nb, cuts.size)
    sem = r.std(axis=0, ddof=1) / math.sqrt(nb)
    assert r[:, 0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.abs(r.mean(axis=0)[1:] - exact[1:]) < 3 * sem[1:]), (r.mean(axis=0), exact, sem)
    d = r[:, 4] - r[:, 2]
    assert abs(d.mean() - (exact[4] - exact[2])) < 3 * d.std(ddof=1) / math.sqrt(nb)
    white = block_running_integrals(x + 3.0 * np.random.default_rng(6).standard_normal(n), 1.0, cuts, nb)
    assert np.all(white[:, 1] > r[:, 1] + 2.0)  # lag 0 holds the white variance 9 (half of it in the trapezoid)
    dw = white[:, 4] - white[:, 2]
    assert abs(dw.mean() - d.mean()) < 3 * dw.std(ddof=1) / math.sqrt(nb)
    with pytest.raises(ValueError, match="longer than twice"):
        block_running_integrals(x[:100], 1.0, cuts, nb)
    with pytest.raises(ValueError, match="whole multiples"):
        block_running_integrals(x, 1.0, [0.4], nb)
    with pytest.raises(ValueError, match="h > 0"):
        block_running_integrals(x, 0.0, cuts, nb)


def test_block_running_integrals_are_the_direct_sums():
    """On a short series at h = 0.05: each block's integral equals the direct trapezoid sum of
    its unbiased lagged products, h (C_0/2 + C_1 + ... + C_{K-1} + C_K/2), to rounding; with
    mean=None each block is centred on its own mean first."""
    from rheosim.analysis.green_kubo import block_running_integrals
    rng = np.random.default_rng(8)
    x, h, nb = ar1(0.7, 600, rng) + 0.2, 0.05, 3
    cuts = np.array([0.05, 0.25, 1.0])
    for mean in (0.0, None):
        r = block_running_integrals(x, h, cuts, nb, mean=mean)
        for j, b in enumerate(np.array_split(x, nb)):
            y = b - (b.mean() if mean is None else mean)
            c = np.array([np.dot(y[: y.size - k], y[k:]) / (y.size - k) for k in range(21)])
            for i, K in enumerate((1, 5, 20)):
                direct = h * (0.5 * c[0] + c[1:K].sum() + 0.5 * c[K])
                assert r[j, i] == pytest.approx(direct, rel=1e-10, abs=1e-13), (mean, j, K)
