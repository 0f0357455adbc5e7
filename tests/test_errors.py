"""Error-bar estimators against the exactly known AR(1) process.

For x_t = a x_{t-1} + sqrt(1 - a^2) eps_t (stationary, unit variance) the autocorrelation is
rho(t) = a^|t|, so

    Var(mean) = (1/n) [1 + 2 sum_{t=1}^{n-1} (1 - t/n) a^t]
              = (1/n) [(1 + a)/(1 - a) - 2 a (1 - a^n) / (n (1 - a)^2)]

and tau_int = 1/2 + sum_{t>=1} a^t = (1 + a) / (2 (1 - a)).
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from rheosim.core.statistics import MeanEstimate, autocorr_estimate, block_average, mean_with_error

N = 2**17
SEEDS = range(16)  # averaged over seeds: a single a = 0.99 series has ~10 % scatter in stderr
A_VALUES = [0.0, 0.5, 0.9, 0.99]


def ar1(a: float, n: int, seed: int) -> np.ndarray:
    """Stationary AR(1) with unit variance: x_0 ~ N(0, 1), then the recursion."""
    eps = np.random.default_rng(seed).standard_normal(n)
    s = math.sqrt(1.0 - a * a)
    eps[0] /= s  # so that x_0 = eps_0 ~ N(0, 1)
    return lfilter([s], [1.0, -a], eps)


def exact_stderr(a: float, n: int) -> float:
    return math.sqrt(((1 + a) / (1 - a) - 2 * a * (1 - a**n) / (n * (1 - a) ** 2)) / n)


def exact_tau(a: float) -> float:
    return (1 + a) / (2 * (1 - a))


@pytest.fixture(scope="module")
def estimates():
    out = {}
    for a in A_VALUES:
        rows = []
        for seed in SEEDS:
            x = ar1(a, N, 1000 * int(100 * a) + seed)
            rows.append((block_average(x), autocorr_estimate(x)))
        out[a] = rows
    return out


@pytest.mark.parametrize("a", A_VALUES)
@pytest.mark.parametrize("which", ["blocking", "autocorrelation"])
def test_ar1_stderr_and_tau(estimates, a, which):
    ests = [row[0 if which == "blocking" else 1] for row in estimates[a]]
    assert all(e.method == which for e in ests), {e.method for e in ests}
    assert all(e.n == N for e in ests)
    # mean of the variance estimates (unbiased), compared on the stderr scale
    stderr = math.sqrt(np.mean([e.stderr**2 for e in ests]))
    assert stderr == pytest.approx(exact_stderr(a, N), rel=0.20)
    tau = float(np.mean([e.tau_int for e in ests]))
    assert tau == pytest.approx(exact_tau(a), rel=0.20)
    for e in ests:  # internal consistency of the conventions
        assert e.n_eff == pytest.approx(e.n / (2 * e.tau_int))


@pytest.mark.parametrize("which", [block_average, autocorr_estimate, mean_with_error])
def test_white_noise(which):
    x = np.random.default_rng(7).normal(3.0, 2.0, N)
    e = which(x)
    naive = x.std(ddof=1) / math.sqrt(x.size)
    assert e.mean == pytest.approx(x.mean())
    assert e.stderr == pytest.approx(naive, rel=0.03)
    assert e.tau_int == pytest.approx(0.5, rel=0.06)
    assert e.n_eff == pytest.approx(x.size, rel=0.06)


def test_non_power_of_two_length():
    n = 100_003
    a = 0.9
    ests = [block_average(ar1(a, n, 50 + s)) for s in range(8)]
    stderr = math.sqrt(np.mean([e.stderr**2 for e in ests]))
    assert stderr == pytest.approx(exact_stderr(a, n), rel=0.20)


@pytest.mark.parametrize("which", [block_average, autocorr_estimate, mean_with_error])
def test_constant_series(which):
    e = which(np.full(1000, 0.1))
    assert e.mean == 0.1
    assert e.stderr == 0.0
    assert math.isnan(e.tau_int)


@pytest.mark.parametrize("which", [block_average, autocorr_estimate, mean_with_error])
def test_nan_refused(which):
    x = np.random.default_rng(0).standard_normal(1000)
    x[[3, 10, 500]] = np.nan
    with pytest.raises(ValueError, match="3 NaN"):
        which(x)


def test_inf_refused():
    x = np.ones(100)
    x[5] = np.inf
    with pytest.raises(ValueError, match="infinite"):
        mean_with_error(x)


def test_too_few_samples():
    x = np.random.default_rng(1).standard_normal(20)
    e = block_average(x, min_blocks=16)
    assert math.isnan(e.stderr) and e.method == "blocking:too-few-samples"
    assert e.mean == pytest.approx(x.mean())
    # the default estimator falls back to the autocorrelation method, floored at white noise
    f = mean_with_error(x)
    assert f.method.startswith("autocorrelation")
    assert f.stderr >= x.std(ddof=1) / math.sqrt(x.size) * (1 - 1e-12)
    g = mean_with_error([1.5])
    assert g.mean == 1.5 and math.isnan(g.stderr)


def test_unconverged_blocking_is_flagged_and_mean_with_error_is_conservative():
    # a random walk has no finite tau_int: blocking cannot find a plateau
    x = np.cumsum(np.random.default_rng(2).standard_normal(4096))
    b = block_average(x)
    assert b.method == "blocking:unconverged"
    m = mean_with_error(x)
    assert m.stderr >= b.stderr


def _coverage(x: np.ndarray, **kw) -> float:
    """rms reported stderr over the replica-to-replica scatter of the means (1 if honest)."""
    e = np.array([block_average(row, **kw).stderr for row in x])
    return float(np.sqrt(np.mean(e**2)) / x.mean(axis=1).std(ddof=1))


def _ar1_rows(a: float, n: int, rows: int, seed: int) -> np.ndarray:
    return np.array([ar1(a, n, seed + r) for r in range(rows)])


def test_the_envelope_is_honest_on_short_series():
    # n = 531, tau_int = 19.5: 14 effective samples, like a 2-strain stress series (issue 10).
    # Jonsson's level alone reads the error bar 5 % low here (measured 0.948 over 500 series,
    # +-0.03); the envelope over two coarser levels gives 1.06 (its maximum of noisy estimates is
    # slightly conservative).
    x = _ar1_rows(0.95, 531, 500, 70_000)
    assert 0.97 < _coverage(x) < 1.12
    assert _coverage(x, envelope_blocks=None) < 0.96


def test_the_envelope_sees_a_slow_mode_that_the_decorrelation_test_misses():
    # a fast AR(1) (tau 19.5) plus a slow one (tau 200, amplitude 0.3): in 531 samples the slow
    # part is invisible to the test at >= 16 blocks; the coarser blocks of the envelope see it
    fast = _ar1_rows(0.95, 531, 500, 80_000)
    slow = _ar1_rows(0.995, 531, 500, 90_000)
    x = fast + 0.3 * slow
    assert _coverage(x) > 0.88  # measured 0.91 (+-0.03)
    assert _coverage(x, envelope_blocks=None) < 0.83  # measured 0.79


def test_envelope_blocks_is_checked():
    with pytest.raises(ValueError, match="envelope_blocks"):
        block_average(np.zeros(64), envelope_blocks=32)


def test_mean_with_error_axis():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((3, 2048, 2))
    e = mean_with_error(x, axis=1)
    assert e.mean.shape == (3, 2) and e.stderr.shape == (3, 2) and e.n == 2048
    for i in range(3):
        for j in range(2):
            ref = mean_with_error(x[i, :, j])
            assert e.mean[i, j] == ref.mean and e.stderr[i, j] == ref.stderr
            assert e.tau_int[i, j] == ref.tau_int
    assert e.method == "blocking" or e.method.startswith("mixed:")


def test_mean_estimate_is_frozen():
    e = mean_with_error(np.arange(100.0))
    assert isinstance(e, MeanEstimate)
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.mean = 0.0


def test_ratio_error_is_the_delta_method_and_keeps_the_correlation():
    """mu = tau/P of correlated white series: the error equals the delta-method value
    sqrt(var(num - R den)/n)/mean(den), far below the one from independent errors."""
    from rheosim.core.statistics import ratio_with_error

    rng = np.random.default_rng(3)
    common = rng.standard_normal(4096)
    den = 10.0 + common + 0.1 * rng.standard_normal(4096)
    num = 2.0 + 0.2 * common + 0.02 * rng.standard_normal(4096)
    est = ratio_with_error(num, den)
    r = num.mean() / den.mean()
    assert est.mean == pytest.approx(r, rel=1e-14)
    exact = np.std(num - r * den, ddof=1) / np.sqrt(num.size) / den.mean()
    assert est.stderr == pytest.approx(exact, rel=0.2)
    independent = r * np.hypot(np.std(num) / num.mean(), np.std(den) / den.mean()) / np.sqrt(num.size)
    assert est.stderr < 0.3 * independent
