"""The Green-Kubo zero-shear viscosity eta_B = (A/kT) int_0^inf C(t) dt from a stress
autocorrelation C(t) = <S_xy(0) S_xy(t)> on (log-spaced) lags, with its error.

Why it holds for rheosim's model, and the 2D normalisation: docs/validation.md, section
"Green-Kubo viscosity". In short: the shear rate enters the overdamped equation of motion only
through the drift gamma_dot y_i e_x of the drag relative to the affine flow, whose action on the
equilibrium distribution is -(gamma_dot A/kT) S_xy; linear response then gives
<S_xy> = -(gamma_dot A/kT) int_0^inf C, i.e. eta = tau/gamma_dot = (A/kT) int C with A the area of
the stress region [d^2], S in E/d^2, t in eta_f d^3/E, so eta in eta_f d (reported as eta/eta_f).

The integral. Trapezoid rule on the lags (exact for the discrete chain sampled every step: the
sum C(0)/2 + sum_k C(k) over sample intervals). Cut-off: the first lag t_c at which C falls
below ``noise_sigmas`` standard errors of C, sigma_C(t)^2 = (2/T) int_0^t C(s)^2 ds (Zwanzig and
Ailawadi, Phys. Rev. 182, 280 (1969): the variance of a correlation estimate from a run of length
T, at lags beyond the decay). The integral runs to the last lag above that floor, t_b, and
an exponential continuation C(t_b) e^{-(t - t_b) lambda}, lambda from the decay between t_b/2
and t_b (its decay time capped at t_b), adds the tail (reported as ``tail``; zero when C does not decrease there).

The error. For a Gaussian stationary process the running integral I(t) = int_0^t C has
Var I(t) = (4 t / T) I_inf^2 for t beyond the decay (the same covariance formula; Jones and
Mandadapu, J. Chem. Phys. 136, 154102 (2012), use it to pick the cut-off): the statistical error
is 2 |I| (t_e / T)^(1/2), t_e = t_b + 1/lambda the effective end of the integral. Half the
tail is added in quadrature as its own uncertainty. ``tests/test_green_kubo.py`` checks bias and
coverage on AR(1) series of known integral.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GreenKubo:
    """eta = (A/kT) int C dt [eta_f d] with its error; ``running`` (A/kT) int_0^t C at each lag;
    ``noise`` the standard error sigma_C(t) of C at each lag; G_inf = (A/kT) C(0) [E/d^2];
    ``t_eff`` the integral's effective end t_b + 1/lambda [time] (its error is 2|I|(t_eff/T)^1/2)."""

    eta: float
    eta_err: float
    stat_err: float
    tail: float
    t_cut: float
    t_eff: float
    G_inf: float
    G_inf_err: float
    running: np.ndarray
    noise: np.ndarray
    method: str
    note: str
    warning: str


def running_trapezoid(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """int_{t_0}^{t_k} y by the trapezoid rule at every t_k (0 at k = 0)."""
    out = np.zeros(len(t))
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def green_kubo(t, C, T: float, area: float, kT: float, noise_sigmas: float = 2.0) -> GreenKubo:
    """Green-Kubo eta from C(t) at lags ``t`` (increasing, t[0] = 0) of a run of length ``T``
    [time], over a stress region of ``area`` [d^2] at temperature ``kT`` [E] (module docstring)."""
    t = np.asarray(t, dtype=float)
    C = np.asarray(C, dtype=float)
    if t.ndim != 1 or t.shape != C.shape or t.size < 3:
        raise ValueError(f"green_kubo: t and C must be 1-D of the same length >= 3, got {t.shape} and {C.shape}")
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise ValueError("green_kubo: the lags t must start at 0 and increase")
    if not (T > 0 and area > 0 and kT > 0):
        raise ValueError(f"green_kubo: need T > 0, area > 0 and kT > 0, got T = {T}, area = {area}, kT = {kT}")
    pref = area / kT
    integral = running_trapezoid(t, C)
    noise = np.sqrt(2.0 * running_trapezoid(t, C * C) / T)
    below = np.nonzero(C[1:] < noise_sigmas * noise[1:])[0]
    warning = ""
    if below.size:
        cut = int(below[0]) + 1
        b = cut - 1  # the last lag above the floor
    else:
        cut = b = t.size - 1
        warning = ("C(t) did not fall into its noise within the largest lag: eta_gk is a lower bound "
                   "(raise the correlator's levels or run longer)")
    tail, lam = 0.0, math.nan
    a = int(np.searchsorted(t, 0.5 * t[b], side="right")) - 1  # the decay over the last half of [0, t_b]
    if 0 <= a < b and C[b] > 0 and C[a] > C[b]:
        # the decay time is capped at t_b: a slower tail is not resolved by the run (a warning below)
        lam = max(math.log(C[a] / C[b]) / (t[b] - t[a]), 1.0 / t[b])
        tail = C[b] / lam
    total = integral[b] + tail
    t_eff = t[b] + (1.0 / lam if tail > 0 else 0.0)
    stat = 2.0 * abs(total) * math.sqrt(t_eff / T)
    err = math.hypot(stat, 0.5 * tail)
    method = "green-kubo: trapezoid to the noise floor + exponential tail; error 2|I|(t/T)^1/2"
    note = (f"C below {noise_sigmas:g} sigma_C from t = {t[cut]:.4g}; integrated to t_b = {t[b]:.4g}, "
            f"tail {pref * tail:.4g} added")
    if t_eff > 0.1 * T and not warning:
        warning = f"the run is only {T / t_eff:.0f} times the integral's range: lengthen it"
    if tail > 2.0 * stat and not warning:
        warning = "the exponential tail beyond the cut-off is over twice the statistical error: run longer"
    g_err = pref * math.sqrt(2.0) * noise[-1]
    return GreenKubo(eta=pref * total, eta_err=pref * err, stat_err=pref * stat, tail=pref * tail,
                     t_cut=float(t[b]), t_eff=float(t_eff), G_inf=pref * float(C[0]), G_inf_err=float(g_err),
                     running=pref * integral, noise=noise, method=method, note=note, warning=warning)


def block_running_integrals(x, h: float, cuts, n_blocks: int, mean: float | None = 0.0) -> np.ndarray:
    """int_0^t C of a series ``x`` sampled every ``h`` [time], separately on each of ``n_blocks``
    consecutive blocks, at each lag t in ``cuts`` [time, whole multiples of h]: shape
    (n_blocks, len(cuts)) [x^2 time].

    C(k h) = <(x_i - mean)(x_{i+k} - mean)> over the pairs inside the block, each lag divided by
    its pair count (rheosim.core.statistics.lagged_products), integrated by the trapezoid rule on
    the lags 0, h, 2h, ... ``mean`` is the known mean (0 for S_xy at rest); None subtracts each
    block's own, which biases C by about -2 tau_int var(x) / block length. The blocks are independent
    estimates when they are long against the correlation time, so their scatter over
    sqrt(n_blocks) is the error of their mean (a Student t with n_blocks - 1 degrees of freedom).
    A series of instantaneous samples of a quantity with a white (per-step) part holds all of that
    part at lag 0, weighted there by h/2 instead of the per-step chain's dt/2: the difference
    between two cuts >= h is free of it, and comparable with a correlator sampled at every step.
    """
    from rheosim.core.statistics import lagged_products

    x = np.asarray(x, dtype=float).ravel()
    cuts = np.atleast_1d(np.asarray(cuts, dtype=float))
    if not (math.isfinite(h) and h > 0 and n_blocks >= 1 and cuts.size and np.all(np.isfinite(cuts))
            and np.all(cuts >= 0)):
        raise ValueError(f"block_running_integrals: need h > 0, finite cuts >= 0 and n_blocks >= 1, got "
                         f"h = {h}, cuts = {cuts.tolist()}, n_blocks = {n_blocks}")
    k = np.rint(cuts / h).astype(int)
    if np.any(np.abs(k * h - cuts) > 1e-9 * np.maximum(cuts, h)):
        raise ValueError(f"block_running_integrals: the cuts {cuts.tolist()} must be whole multiples of h = {h}")
    m = int(k.max()) + 1
    blocks = np.array_split(x, n_blocks)
    if min(b.size for b in blocks) <= 2 * m:
        raise ValueError(f"block_running_integrals: each of the {n_blocks} blocks of {x.size} samples must be "
                         f"longer than twice the largest cut ({m} samples)")
    out = np.empty((n_blocks, cuts.size))
    for j, b in enumerate(blocks):
        y = b - (b.mean() if mean is None else mean)
        c = lagged_products(y, m) / (y.size - np.arange(m))
        integral = h * (np.cumsum(c) - 0.5 * c[0] - 0.5 * c)  # trapezoid from lag 0 to each lag
        out[j] = integral[k]
    return out


def cost_at_equal_error(err_a: float, cost_a: float, err_b: float, cost_b: float) -> float:
    """How many times route b costs route a at the same error (errors fall as cost^(-1/2))."""
    return (cost_b * err_b**2) / (cost_a * err_a**2)
