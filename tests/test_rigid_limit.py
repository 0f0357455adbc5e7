"""The rigid-limit fit (rheosim.analysis.rigid_limit) on synthetic data of known law: it recovers
q_inf within its error bars over many noise draws (pull mean 0, width 1), its chi^2 is
distributed as it should be, and a wrong law is caught by its chi^2 or by the free exponent."""
from __future__ import annotations

import numpy as np
import pytest

from rheosim.analysis.rigid_limit import fit_rigid_limit

K = np.array([1e3, 3e3, 1e4, 3e4, 1e5])


@pytest.mark.parametrize("law, a", [("sqrt", 0.5), ("inverse", 1.0)])
def test_pulls_of_q_inf_are_standard_normal(law, a):
    rng = np.random.default_rng(7)
    q_inf, c, s = 100.0, -400.0 if a == 0.5 else -2e4, 1.5
    pulls, chi2 = [], []
    for _ in range(400):
        q = q_inf + c * K ** -a + rng.normal(0.0, s, K.size)
        fit = fit_rigid_limit(K, q, np.full(K.size, s), law)
        pulls.append((fit.q_inf - q_inf) / fit.q_inf_err)
        chi2.append(fit.chi2)
    pulls = np.array(pulls)
    assert abs(pulls.mean()) < 3 / np.sqrt(400)
    assert abs(pulls.std(ddof=1) - 1.0) < 3 / np.sqrt(2 * 399)
    assert abs(np.mean(chi2) - (K.size - 2)) < 3 * np.sqrt(2 * (K.size - 2) / 400)


def test_shift_is_the_law_at_k_with_its_error():
    q = 100.0 - 400.0 * K ** -0.5
    fit = fit_rigid_limit(K, q, np.full(K.size, 0.01), "sqrt")
    d, de = fit.shift(1e4)
    assert d == pytest.approx(-4.0, rel=1e-6) and 0 < de < 0.01
    rel, rel_e = fit.relative_shift(1e4)
    assert rel == pytest.approx(-0.04, rel=1e-5)


def test_a_wrong_law_is_caught():
    """Data of the inverse law, fitted with the sqrt law: chi^2 fails; the free exponent finds 1."""
    rng = np.random.default_rng(3)
    k = np.array([1e2, 3e2, 1e3, 3e3, 1e4, 3e4])
    q = 50.0 * (1 - 30.0 / k) + rng.normal(0, 0.05, k.size)
    bad = fit_rigid_limit(k, q, np.full(k.size, 0.05), "sqrt")
    assert bad.p_value < 1e-3
    free = fit_rigid_limit(k, q, np.full(k.size, 0.05), "power")
    assert abs(free.exponent - 1.0) < 3 * free.exponent_err and free.exponent_err < 0.2
    assert abs(free.q_inf - 50.0) < 3 * free.q_inf_err


def test_too_few_points_refused():
    with pytest.raises(ValueError, match="at least 3 points"):
        fit_rigid_limit([1e3, 1e4], [1.0, 2.0], [0.1, 0.1], "power")
