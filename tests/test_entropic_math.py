"""Tests of the generalized / pure entropic force kernels against the definition.

f(r) = kT [exp(-U(r)/kT)/Z(r) - 1/r], U = kn (dij - r)^2/2 for r < dij, Z = int_0^r e^{-U/kT}.
Units d = 1. The reference is an mpmath quadrature of the definition at 40 digits.
"""

import math

import mpmath as mp
import numpy as np
import pytest

from rheosim.plugins.potentials.entropic_math import (
    contact_length,
    erfcx,
    generalized_entropic_force,
    generalized_entropic_force_s0,
    pure_entropic_force,
)

STIFFNESS = [1e2, 1e4, 1e6, 1e8]  # kn d^2 / kT
DIAMETERS = [0.5, 1.0, 1.5]
# kT varies across stiffness values so the absolute scales (kT from 1e-6 to 1) are exercised
KT_FOR = {1e2: 1.0, 1e4: 1e-3, 1e6: 1e-6, 1e8: 1e-2}


def _scaled_z_quad(r, dij, kT, kn):
    """Z(r) exp(U(t)/kT), t = min(r, dij), by tanh-sinh quadrature of the definition
    (mpmath numbers). mp.quad's convergence test is absolute, so the integrand is divided
    by its peak value exp(-U(t)/kT) (down to 1e-1000 in deep overlap) to keep it O(1); the
    interval is split geometrically below the peak on the integrand's local decay length."""
    c = kn / (2 * kT)
    top = min(r, dij)
    u_top = c * (dij - top) ** 2

    def integrand(s):
        return mp.exp(u_top - c * (dij - s) ** 2)

    # decay length at the upper end: exponential 1/(2c(dij-t)) in deep overlap,
    # Gaussian 1/sqrt(c) near contact
    width = 1 / (2 * c * (dij - top) + mp.sqrt(c))
    pts = [top]
    step = width
    tiny = mp.mpf(10) ** -45
    while top - step > 0 and integrand(top - step) > tiny:
        pts.append(top - step)
        step *= 2
    pts.append(mp.mpf(0))
    z = mp.quad(integrand, pts[::-1])
    if r > dij:
        z += r - dij
    return z


def reference_force(r, dij, kT, kn):
    """f(r) from the definition, 40 digits; the quadrature is cross-checked against the
    closed form with mpmath's erfc so that an unresolved quadrature cannot pass."""
    with mp.workdps(40):
        r, dij, kT, kn = (mp.mpf(v) for v in (r, dij, kT, kn))
        c = kn / (2 * kT)
        a = mp.sqrt(c)
        z_scaled = _scaled_z_quad(r, dij, kT, kn)  # = Z(r) exp(U(r)/kT)
        u_r = c * (dij - r) ** 2 if r < dij else mp.mpf(0)
        z_closed = mp.sqrt(mp.pi) / (2 * a) * (mp.erfc(a * max(dij - r, 0)) - mp.erfc(a * dij))
        z_closed += max(r - dij, 0)
        assert abs(z_scaled / (z_closed * mp.exp(u_r)) - 1) < mp.mpf(10) ** -30, \
            "reference quadrature unresolved"
        return kT * (1 / z_scaled - 1 / r)


def _radii(dij, s0):
    """Deep overlap, both sides of contact (in units of s0 and of dij), gaps up to 0.5."""
    rs = [dij * f for f in (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)]
    rs += [dij - m * s0 for m in (30.0, 10.0, 3.0, 1.0, 0.3, 0.1, 1e-2, 1e-4, 1e-7)]
    rs += [dij]
    rs += [dij + m * s0 for m in (1e-7, 1e-4, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0)]
    rs += [dij + h for h in (1e-3, 1e-2, 0.05, 0.1, 0.2, 0.3, 0.5)]
    return sorted({r for r in rs if 0.3 * dij <= r <= dij + 0.5})


@pytest.mark.parametrize("dij", DIAMETERS)
@pytest.mark.parametrize("stiff", STIFFNESS)
def test_matches_high_precision_quadrature(stiff, dij):
    kT = KT_FOR[stiff]
    kn = stiff * kT
    s0 = contact_length(dij, kT, kn)
    worst = 0.0
    for r in _radii(dij, s0):
        ref = reference_force(r, dij, kT, kn)
        got = generalized_entropic_force(r, dij, kT, kn)
        got_s0 = generalized_entropic_force_s0(r, dij, kT, kn, s0)
        assert math.isfinite(got) and got > 0.0
        rel = float(abs((mp.mpf(got) - ref) / ref))
        rel_s0 = float(abs((mp.mpf(got_s0) - ref) / ref))
        worst = max(worst, rel, rel_s0)
        assert rel < 1e-9, (r, got, ref, rel)
        assert rel_s0 < 1e-9, (r, got_s0, ref, rel_s0)
    # the kernel is meant to be near machine precision, not just under the bound
    assert worst < 1e-12, worst


def test_erfcx_against_mpmath():
    xs = np.concatenate([np.linspace(0.0, 40.0, 401), np.geomspace(1e-10, 1e8, 90), [26.0]])
    with mp.workdps(40):
        for x in xs:
            ref = mp.erfc(mp.mpf(x)) * mp.exp(mp.mpf(x) ** 2)
            assert float(abs((erfcx(x) - ref) / ref)) < 2e-15, x


def test_contact_length_is_the_integral_and_its_limit():
    for dij, stiff in [(1.0, 1e4), (0.5, 1e2), (1.0, 1.0), (1.0, 0.1)]:
        kT = 0.3
        kn = stiff * kT
        with mp.workdps(40):
            c = mp.mpf(kn) / (2 * mp.mpf(kT))
            ref = mp.quad(lambda s: mp.exp(-c * (dij - s) ** 2), [0, dij - 1 / mp.sqrt(c), dij])
            erfc_x0 = mp.erfc(mp.sqrt(c) * dij)
        s0 = contact_length(dij, kT, kn)
        assert abs(s0 / float(ref) - 1) < 1e-14
        # s0 = sqrt(pi kT/(2 kn)) (1 - erfc(a dij)): the large-a limit, corrected when soft
        limit = math.sqrt(math.pi * kT / (2 * kn))
        assert abs(s0 / limit - (1 - float(erfc_x0))) < 1e-15
        if math.sqrt(kn / (2 * kT)) * dij > 7:  # erfc(7) = 4e-23: the limit is exact
            assert abs(s0 / limit - 1) < 1e-15


@pytest.mark.parametrize("stiff", [1e4, 1e6, 1e8])
@pytest.mark.parametrize("dij", DIAMETERS)
def test_deep_overlap_tends_to_harmonic(stiff, dij):
    """With delta = dij - r and x = a delta >> 1, erfcx(x) ~ (1 - 1/(2x^2) + 3/(4x^4)
    - 15/(8x^6))/(x sqrt(pi)) gives
        f = kn delta + kT/delta - kT/r + R,  R ~ -2 kT^2/(kn delta^3) (1 + O(x^-2)),
    (the erfcx(a dij) term is down by exp(-a^2 r (2dij - r)) < e^-600 here). Hence, with
    r >= r_min = 0.3 dij, |f/(kn delta) - 1| <= kT/(kn delta) max(1/delta, 1/r_min)
    + 1.2 |R|/(kn delta): a bound that decreases as the overlap delta grows."""
    kT = 1e-2
    kn = stiff * kT
    a = math.sqrt(kn / (2 * kT))
    prev_bound = math.inf
    n_tested = 0
    for r in np.linspace(0.99 * dij, 0.3 * dij, 60):
        delta = dij - r
        x = a * delta
        if x < 5.0:
            continue
        f = generalized_entropic_force(r, dij, kT, kn)
        harm = kn * delta
        remainder = 2 * kT**2 / (kn * delta**3)
        bound = kT / (kn * delta) * max(1 / delta, 1 / (0.3 * dij)) + 1.2 * remainder / harm
        assert abs(f / harm - 1) <= bound + 1e-14
        assert bound < prev_bound  # the bound shrinks as the overlap grows
        prev_bound = bound
        n_tested += 1
        two_term = harm + kT / delta - kT / r
        # remainder: -2 kT^2/(kn delta^3) times (1 + 5/(2x^2) + ...), i.e. within 20 % for x >= 5
        assert abs((f - two_term) + remainder) <= 0.2 * remainder + 4e-16 * 8 * harm
    assert n_tested >= 40
    # deepest point, delta = 0.7 dij: bound ~ kT/(kn 0.7 dij 0.3 dij) = 1/(0.21 stiff dij^2)
    assert prev_bound < 5.0 / (stiff * dij**2)


@pytest.mark.parametrize("dij", DIAMETERS)
@pytest.mark.parametrize("stiff", STIFFNESS)
def test_gap_branch_is_log_force_with_contact_length(stiff, dij):
    kT = 0.05
    kn = stiff * kT
    a_dij = math.sqrt(kn / (2 * kT)) * dij
    s0 = math.sqrt(math.pi * kT / (2 * kn))  # the large-a limit
    if a_dij < 7:  # (kn dij^2/kT = 25): the limit is off by erfc(a dij), use the full s0
        s0 *= math.erf(a_dij)
        assert s0 < math.sqrt(math.pi * kT / (2 * kn)) * (1 - 1e-7)
    for h_nominal in np.concatenate([[0.0], np.geomspace(1e-9, 0.5, 40)]):
        r = dij + h_nominal
        h = r - dij  # exact (Sterbenz); differs from h_nominal by the rounding of r
        f = generalized_entropic_force(r, dij, kT, kn)
        expected = kT / (h + s0) - kT / r
        assert abs(f / expected - 1) < 1e-14
        assert abs(generalized_entropic_force_s0(r, dij, kT, kn, s0) / expected - 1) < 1e-14


@pytest.mark.parametrize("dij", DIAMETERS)
@pytest.mark.parametrize("stiff", STIFFNESS)
def test_continuous_at_contact(stiff, dij):
    """Left (overlap branch) and right (gap branch) values at r = dij agree. f and f' are
    both continuous there (f'(dij) = -kT/s0^2 + kT/dij^2 on both sides; f'' jumps by
    kn/s0), so over one ulp the values differ by f' * ulp, which is subtracted."""
    kT = KT_FOR[stiff]
    kn = stiff * kT
    s0 = contact_length(dij, kT, kn)
    slope = -kT / s0**2 + kT / dij**2
    right = generalized_entropic_force(dij, dij, kT, kn)
    assert right == kT / s0 - kT / dij
    for k in (1, 4, 64):
        r_left = dij - k * math.ulp(dij)
        left = generalized_entropic_force(r_left, dij, kT, kn)
        extrapolated = right + slope * (r_left - dij)
        assert abs(left / extrapolated - 1) < 1e-12
    # and a little further out, using the quadratic terms of both one-sided expansions
    eps = 1e-4 * s0
    f_minus = generalized_entropic_force(dij - eps, dij, kT, kn)
    f_plus = generalized_entropic_force(dij + eps, dij, kT, kn)
    rho = 1 / s0
    # rho'' on each side (rho = e^{-U/kT}/Z): left -kn/kT rho + 2 rho^3, right 2 rho^3
    curv_left = kT * (-kn / kT * rho + 2 * rho**3) - 2 * kT / dij**3
    curv_right = kT * (2 * rho**3) - 2 * kT / dij**3
    jump = (f_minus - 0.5 * curv_left * eps**2 + slope * eps) - (
        f_plus - 0.5 * curv_right * eps**2 - slope * eps
    )
    assert abs(jump / right) < 1e-10  # third-order terms ~ (eps/s0)^3 ~ 1e-12


@pytest.mark.parametrize("dij", DIAMETERS)
@pytest.mark.parametrize("stiff", STIFFNESS)
def test_finite_positive_monotone(stiff, dij):
    kT = KT_FOR[stiff]
    kn = stiff * kT
    s0 = contact_length(dij, kT, kn)
    rs = np.unique(np.concatenate([
        np.linspace(0.3 * dij, dij + 0.5, 4001),
        dij + s0 * np.linspace(-30.0, 30.0, 2001),
    ]))
    rs = rs[(rs >= 0.3 * dij) & (rs <= dij + 0.5)]
    f = np.array([generalized_entropic_force(r, dij, kT, kn) for r in rs])
    assert np.all(np.isfinite(f))
    assert np.all(f > 0.0)
    assert np.all(np.diff(f) < 0.0)


def test_scales_with_kT_at_fixed_stiffness():
    """f/kT depends on kn/kT only (U/kT and Z are functions of kn/kT)."""
    for r in (0.4, 0.9, 0.999, 1.0, 1.001, 1.3):
        base = generalized_entropic_force(r, 1.0, 1.0, 1e6)
        for kT in (1e-6, 1e-3, 0.5):
            scaled = generalized_entropic_force(r, 1.0, kT, 1e6 * kT)
            assert abs(scaled / (kT * base) - 1) < 1e-13


def test_pure_form_and_large_gap_limit():
    kT, dij = 1e-3, 1.0
    kn = 1e6 * kT
    s0 = contact_length(dij, kT, kn)
    assert pure_entropic_force(dij, dij, kT) == math.inf
    assert pure_entropic_force(0.9 * dij, dij, kT) == math.inf
    for h_nominal in np.geomspace(1e-8, 0.5, 30):
        r = dij + h_nominal
        h = r - dij  # exact
        pure = pure_entropic_force(r, dij, kT)
        assert pure == kT / (r - dij)
        gen_log = generalized_entropic_force(r, dij, kT, kn) + kT / r  # strip the -kT/r term
        assert abs(gen_log / (kT / (h + s0)) - 1) < 1e-12
        # kT/h over kT/(h + s0) is 1 + s0/h exactly: the forms merge for h >> s0
        assert abs(pure / gen_log - (1 + s0 / h)) < 1e-12 * (1 + s0 / h)
        if h > 100 * s0:
            assert abs(pure / gen_log - 1) < 1e-2
    # with the -kT/r term the two differ by kT/r (9 % of the force at h = 0.1 d)
    r = dij + 0.1
    frac = (pure_entropic_force(r, dij, kT) - generalized_entropic_force(r, dij, kT, kn)) / (
        pure_entropic_force(r, dij, kT))
    assert abs(frac - (0.1 / 1.1 + s0 / (0.1 + s0))) < 1e-12


def test_the_generalized_form_tends_to_its_hard_core_limit_as_kn_grows():
    """generalized_entropic at k_n -> infinity is kT/(h + s0) - kT/r with s0 = sqrt(pi kT/(2 k_n))
    -> 0: entropic_log's "generalized_limit" form kT/h - kT/r. At k_n = 1e12 kT/d^2 (s0 = 1.25e-6 d)
    the two agree to s0/h over the gaps of the cut-off range, and at a fixed gap the difference
    is kT s0/(h (h + s0)), falling as k_n^-1/2 (the pure form kT/h differs by kT/r, not by s0)."""
    from rheosim.plugins.potentials.entropic import entropic_log_force

    dij = 1.0
    limit = np.array([1.0, 0.2, 1.0])   # kT, eps_c, the -kT/r term on
    pure = np.array([1.0, 0.2, 0.0])
    for h in (1e-3, 1e-2, 0.05, 0.15):
        r = dij + h
        got = generalized_entropic_force(r, dij, 1.0, 1e12)
        want = entropic_log_force(r, dij, limit)
        s0 = math.sqrt(math.pi / 2e12)
        assert abs(got - want) / want < 2 * s0 / h, h
        assert entropic_log_force(r, dij, pure) - want == pytest.approx(1.0 / r, rel=1e-12)
    h = 0.01
    for kn in (1e6, 1e8):  # the difference is exactly kT/h - kT/(h + s0) = kT s0/(h (h + s0)), s0 ~ k_n^-1/2
        s0 = math.sqrt(math.pi / (2 * kn))
        diff = entropic_log_force(dij + h, dij, limit) - generalized_entropic_force(dij + h, dij, 1.0, kn)
        assert diff == pytest.approx(s0 / (h * (h + s0)), rel=1e-6), kn
