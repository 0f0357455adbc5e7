"""Error bars for means of correlated time series (numpy only).

Conventions
-----------
* ``stderr`` is the standard error of the sample mean, i.e. an estimate of
  ``sqrt(Var(mean(x)))`` for the process that generated ``x``.
* ``tau_int`` is the integrated autocorrelation time in samples, in the
  convention ``tau_int = 1/2 + sum_{t>=1} rho(t)``, so that
  ``Var(mean) = 2 tau_int s^2 / n`` with ``s^2`` the sample variance
  (``ddof=1``).  Uncorrelated samples have ``tau_int = 1/2``; an AR(1)
  process ``x_t = a x_{t-1} + noise`` has ``tau_int = (1 + a) / (2 (1 - a))``.
* ``n_eff = n / (2 tau_int)``: effective number of independent samples
  (``= n`` for white noise).
* ``method`` starts with ``"blocking"`` or ``"autocorrelation"``; a suffix
  flags an estimate that should not be trusted blindly:

  ``:too-few-samples``        not enough data for the method (blocking needs
                              ``2 * min_blocks``, autocorrelation 2); ``stderr`` is nan.
  ``:unconverged``            (blocking) no blocking level passed the
                              decorrelation test before the blocks ran out:
                              ``stderr`` is a lower bound.
  ``:window-not-converged``   (autocorrelation) no window ``M >= c tau(M)``
                              exists below ``n``: ``tau_int`` is a lower bound.

* A constant series has ``stderr = 0`` and ``tau_int = n_eff = nan`` (no
  fluctuations to correlate).
* NaN anywhere in the input raises ``ValueError`` (so does +-inf): drop or
  fix such samples explicitly before estimating errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MeanEstimate", "block_average", "autocorr_estimate", "mean_with_error", "ratio_with_error"]


@dataclass(frozen=True)
class MeanEstimate:
    """Mean of a time series with its error bar (see the module docstring for conventions).

    For ``mean_with_error`` on a multi-dimensional array, ``mean``, ``stderr``,
    ``tau_int`` and ``n_eff`` are arrays over the non-reduced axes.
    """

    mean: float
    stderr: float  # standard error of the mean
    tau_int: float  # integrated autocorrelation time in samples (1/2 for white noise)
    n_eff: float  # n / (2 tau_int)
    n: int
    method: str  # "blocking" or "autocorrelation", optionally with a ":flag" suffix


# the error bar is the largest estimate over the chosen blocking level and this many coarser ones
# (blocks up to 4 times as long), as long as they keep envelope_blocks blocks (see block_average)
ENVELOPE_LEVELS = 2

# chi^2 99 % quantiles for 1..64 degrees of freedom (scipy.stats.chi2.ppf(0.99, k))
_CHI2_99 = np.array([
    6.634897, 9.210340, 11.344867, 13.276704, 15.086272, 16.811894, 18.475307, 20.090235,
    21.665994, 23.209251, 24.724970, 26.216967, 27.688250, 29.141238, 30.577914, 31.999927,
    33.408664, 34.805306, 36.190869, 37.566235, 38.932173, 40.289360, 41.638398, 42.979820,
    44.314105, 45.641683, 46.962942, 48.278236, 49.587884, 50.892181, 52.191395, 53.485772,
    54.775540, 56.060909, 57.342073, 58.619215, 59.892500, 61.162087, 62.428121, 63.690740,
    64.950071, 66.206236, 67.459348, 68.709513, 69.956832, 71.201400, 72.443307, 73.682639,
    74.919474, 76.153891, 77.385962, 78.615756, 79.843338, 81.068772, 82.292117, 83.513430,
    84.732766, 85.950176, 87.165711, 88.379419, 89.591344, 90.801532, 92.010024, 93.216860,
])


def _as_series(x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"expected a 1-D series, got shape {a.shape} (use mean_with_error(x, axis=...))")
    _check_finite(a)
    return a


def _check_finite(a: np.ndarray) -> None:
    n_nan = int(np.count_nonzero(np.isnan(a)))
    if n_nan:
        raise ValueError(f"input contains {n_nan} NaN value(s) out of {a.size}; "
                         "remove or fill them before estimating errors")
    n_inf = int(np.count_nonzero(np.isinf(a)))
    if n_inf:
        raise ValueError(f"input contains {n_inf} infinite value(s) out of {a.size}")


def _degenerate(a: np.ndarray, method: str) -> MeanEstimate | None:
    """Estimates for empty, single-sample and constant series, else None."""
    n = a.size
    if n < 2:
        mean = float(a[0]) if n else np.nan
        return MeanEstimate(mean, np.nan, np.nan, np.nan, n, method + ":too-few-samples")
    if a.min() == a.max():
        return MeanEstimate(float(a[0]), 0.0, np.nan, np.nan, n, method)
    return None


def _finish(mean, var_mean, var, n, method) -> MeanEstimate:
    """Assemble an estimate from Var(mean) and the sample variance (ddof=1)."""
    var_mean = max(float(var_mean), 0.0)
    tau = var_mean * n / (2.0 * var)
    n_eff = n / (2.0 * tau) if tau > 0 else np.inf
    return MeanEstimate(float(mean), float(np.sqrt(var_mean)), float(tau), float(n_eff), int(n), method)


def block_average(x, min_blocks: int = 16, envelope_blocks: int | None = 8) -> MeanEstimate:
    """Flyvbjerg-Petersen blocking with Jonsson's automatic choice of level.

    The series is repeatedly halved by averaging neighbouring pairs (an odd
    trailing sample is dropped at each level); only levels with at least
    ``min_blocks`` blocks are used.  At level k there are ``n_k`` blocks of
    ``b = 2**k`` samples, with variance ``s_k^2`` (ddof=0) and lag-1
    autocovariance ``g_k``.  The level chosen is the first k for which

        M_k = sum_{j >= k} n_j (g_j / s_j^2 + (n_j - 1) / n_j^2)^2

    is below the 99 % quantile of chi^2 with (number of levels - k) degrees
    of freedom, i.e. the block means are consistent with being uncorrelated
    at that and every coarser level (M. Jonsson, Phys. Rev. E 98, 043304
    (2018), with the bias-corrected autocovariance; the degrees of freedom
    are the number of terms in M_k).  There

        Var(mean) = (s_k^2 + 2 g_k) / (n_k - 3)

    rescaled by (samples used at level k) / n.  The lag-1 term removes the
    O(tau_int / b) underestimate that the plain ``s_k^2 / (n_k - 1)`` still
    has at the chosen level (adjacent block means keep a correlation
    ~ tau_int / b); ``n_k - 3`` makes it unbiased for uncorrelated blocks.
    ``tau_int = stderr^2 n / (2 s^2)``, ``s^2`` the sample variance (ddof=1).

    The error bar is then the upper envelope of the plateau: the largest of these estimates over
    the chosen level and the ``ENVELOPE_LEVELS`` = 2 coarser ones (blocks up to 4 times as long)
    that still have ``envelope_blocks`` blocks (8 by default; None: the chosen level alone,
    Jonsson's estimator as published). A stress series of
    a dense suspension carries slow, intermittent excursions (several strain units) on top of
    its fast decorrelation; the test at >= 16 blocks cannot see them, the coarser blocks can.
    Over 64 seeds of sheared scenes this raised the error bars from 0.68-0.95 of the
    seed-to-seed scatter to 0.79-1.06 (docs/accuracy.md, "Are the error bars honest?"); for an
    AR(1) series it gives 1.03-1.10 of the exact error (the maximum of noisy estimates is
    slightly conservative).

    Fewer than ``2 * min_blocks`` samples: ``stderr`` nan and method
    ``"blocking:too-few-samples"``.  If no level passes, or only the deepest
    one does (so the plateau cannot be confirmed), the deepest level's
    estimate is returned with method ``"blocking:unconverged"``.
    ``min_blocks`` must be >= 4.
    """
    if min_blocks < 4:
        raise ValueError(f"min_blocks must be >= 4, got {min_blocks}")
    floor = min_blocks if envelope_blocks is None else envelope_blocks
    if not 4 <= floor <= min_blocks:
        raise ValueError(f"envelope_blocks must lie in [4, min_blocks = {min_blocks}], got {envelope_blocks}")
    a = _as_series(x)
    deg = _degenerate(a, "blocking")
    if deg is not None:
        return deg
    n = a.size
    mean = a.mean()
    if n < 2 * min_blocks:
        return MeanEstimate(float(mean), np.nan, np.nan, np.nan, n, "blocking:too-few-samples")

    y = a - mean
    s2, g, nk = [], [], []
    while y.size >= floor:
        m = y.size
        d = y - y.mean()
        s2.append(float(np.dot(d, d)) / m)
        g.append(float(np.dot(d[:-1], d[1:])) / m)
        nk.append(m)
        m2 = m - (m % 2)
        y = 0.5 * (y[0:m2:2] + y[1:m2:2])
    s2 = np.array(s2)
    g = np.array(g)
    nk = np.array(nk, dtype=np.float64)
    used = nk * 2.0 ** np.arange(len(nk))  # original samples entering level k
    var_levels = (s2 + 2.0 * g) / (nk - 3.0) * used / n  # Var(mean) read at each level
    levels = int(np.count_nonzero(nk >= min_blocks))  # the levels the decorrelation test sees
    s2, g, nk = s2[:levels], g[:levels], nk[:levels]

    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(s2 > 0, g / s2 + (nk - 1) / nk**2, 0.0)
    m_stat = np.cumsum((nk * r**2)[::-1])[::-1]  # M_k = sum_{j >= k}
    dof = levels - np.arange(levels)
    passed = m_stat < _CHI2_99[dof - 1]

    method = "blocking"
    k = int(np.argmax(passed)) if passed.any() else levels - 1
    if not passed.any() or (k == levels - 1 and levels > 1):
        method = "blocking:unconverged"
    var_mean = float(np.max(var_levels[k:k + ENVELOPE_LEVELS + 1]))
    return _finish(mean, var_mean, a.var(ddof=1), n, method)


def lagged_products(y: np.ndarray, m: int) -> np.ndarray:
    """sum_i y_i y_{i+k} for lags k = 0..m-1 (m <= n) of a 1-D series (FFT, zero padded to a power of
    two >= 2n - 1, so that no product wraps around); divide by n - k for the unbiased covariance."""
    n = y.size
    nfft = 1 << int(2 * n - 1).bit_length()
    f = np.fft.rfft(y, nfft)
    return np.fft.irfft(f * np.conj(f), nfft)[:m]


def _autocorrelation(y: np.ndarray) -> np.ndarray:
    """Normalised autocorrelation rho(t), t = 0..n-1, of a centred series (FFT, zero padded)."""
    acov = lagged_products(y, y.size)
    return acov / acov[0]


def autocorr_estimate(x, c: float = 5.0) -> MeanEstimate:
    """Integrated autocorrelation time with Sokal's automatic window.

    ``rho(t)`` is the FFT autocorrelation (biased estimator, normalised by
    ``rho(0) = 1``); ``tau(M) = 1/2 + sum_{t=1}^{M} rho(t)`` and the window
    is the smallest ``M`` with ``M >= c tau(M)`` (A. D. Sokal, "Monte Carlo
    methods in statistical mechanics", 1996; ``c`` of 4-6 is usual, 5 by
    default).  ``stderr = sqrt(2 tau_int s^2 / n)``, ``s^2`` the sample
    variance (ddof=1).  If no such window exists below ``n`` the largest is
    used and the method says ``":window-not-converged"`` (``tau_int`` is then
    a lower bound).  Needs at least 2 samples.
    """
    if not c > 0:
        raise ValueError(f"c must be > 0, got {c}")
    a = _as_series(x)
    deg = _degenerate(a, "autocorrelation")
    if deg is not None:
        return deg
    n = a.size
    mean = a.mean()
    rho = _autocorrelation(a - mean)
    tau_m = 0.5 + np.cumsum(rho[1:])  # tau(M) for M = 1..n-1
    windows = np.arange(1, n)
    ok = windows >= c * tau_m
    method = "autocorrelation"
    if ok.any():
        m_idx = int(np.argmax(ok))
    else:
        m_idx = n - 2
        method = "autocorrelation:window-not-converged"
    tau = float(tau_m[m_idx])
    var = a.var(ddof=1)
    var_mean = max(2.0 * tau * var / n, 0.0)
    n_eff = n / (2.0 * tau) if tau > 0 else np.inf
    return MeanEstimate(float(mean), float(np.sqrt(var_mean)), tau, float(n_eff), n, method)


def _mean_with_error_1d(a: np.ndarray, envelope_blocks: int | None = 8) -> MeanEstimate:
    est = block_average(a, envelope_blocks=envelope_blocks)
    if est.method == "blocking:too-few-samples":
        if a.size < 2:
            return est
        # too short for blocking: Sokal's window, but never claiming better than
        # independent samples (a short series' rho(t) is too noisy to trust tau < 1/2)
        alt = autocorr_estimate(a)
        if alt.tau_int < 0.5:
            alt = _finish(alt.mean, a.var(ddof=1) / a.size, a.var(ddof=1), a.size, alt.method)
        return alt
    if est.method == "blocking:unconverged":
        # blocking ran out of blocks: be conservative, take the larger error bar
        alt = autocorr_estimate(a)
        if alt.stderr > est.stderr:
            return alt
    return est


def mean_with_error(x, axis: int = -1) -> MeanEstimate:
    """Mean and error bar along ``axis``: the default estimator used throughout rheosim.

    Blocking (``block_average``, default ``min_blocks``) first.  If the series
    is too short for blocking (< 32 samples), Sokal's autocorrelation estimate
    instead, with ``tau_int`` floored at 1/2; if blocking did not converge,
    whichever of the two gives the larger error bar (both carry their flags in
    ``method``).  Fewer than 2 samples: ``stderr`` nan.

    A 1-D input gives float fields.  For an N-D input the series along
    ``axis`` are treated independently and ``mean``, ``stderr``, ``tau_int``,
    ``n_eff`` are arrays over the remaining axes; ``method`` is the common
    method, or ``"mixed:"`` followed by the sorted distinct methods.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 0:
        raise ValueError("expected an array with at least one dimension")
    _check_finite(a)
    if a.ndim == 1:
        return _mean_with_error_1d(a)
    a = np.moveaxis(a, axis, -1)
    shape = a.shape[:-1]
    flat = a.reshape(-1, a.shape[-1])
    ests = [_mean_with_error_1d(row) for row in flat]
    methods = sorted({e.method for e in ests})
    method = methods[0] if len(methods) == 1 else "mixed:" + ",".join(methods)

    def field(name):
        return np.array([getattr(e, name) for e in ests], dtype=np.float64).reshape(shape)

    return MeanEstimate(field("mean"), field("stderr"), field("tau_int"), field("n_eff"),
                        int(a.shape[-1]), method)


def ratio_with_error(num, den) -> MeanEstimate:
    """R = mean(num)/mean(den) of two correlated series (e.g. mu = tau/P) as ``mean``, with the
    standard error of the linearised series num - R den over |mean(den)| (the delta method,
    which keeps the correlation of num and den); tau_int, n_eff and method are that series'.

    The linearised series is blocked with Jonsson's level alone, without the envelope over
    coarser blocks that :func:`block_average` adds for a stress series: the slow excursions that
    the envelope is there for move tau and P together and cancel in num - R den. With the
    envelope, mu's error bars were 1.27-1.41 times the seed-to-seed scatter of mu in three of
    five sheared scenes (32-64 seeds each; tau's and P's errors 0.80-1.15 of theirs); without
    it 0.91-1.28 (docs/accuracy.md, "Are the error bars honest?").
    """
    num = np.asarray(num, dtype=np.float64)
    den = np.asarray(den, dtype=np.float64)
    r = float(num.mean() / den.mean())
    if num.ndim != 1 or num.shape != den.shape:
        raise ValueError(f"ratio_with_error: expected two 1-D series of one length, got {num.shape} and {den.shape}")
    lin = num - r * den
    _check_finite(lin)
    est = _mean_with_error_1d(lin, envelope_blocks=None)
    return MeanEstimate(r, float(est.stderr) / abs(float(den.mean())), est.tau_int, est.n_eff, est.n, est.method)
