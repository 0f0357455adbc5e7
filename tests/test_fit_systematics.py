"""The systematic error of a fitted parameter from the points' own (analysis.fits.with_systematic)
against exact results of the Herschel-Bulkley law mu = mu_c + a J^(1/2): a common shift delta of
every mu moves mu_c by exactly delta and leaves a; a common factor (1 +- eps) on every J leaves
mu_c and moves a to a/sqrt(1 +- eps). Stored and read back with the fits; and the comparison
with the paper's numbers (recipes/paper.py): deviation = (ours - paper)/hypot(stat, sys, paper's)."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from rheosim.analysis.fits import fits_dataset, fits_from, try_fit, with_systematic
from rheosim.analysis.rheology import herschel_bulkley
from rheosim.recipes import paper

J = np.geomspace(1e-4, 1e-1, 9)
MU_C, A = 0.05, 1.3
MU = MU_C + A * np.sqrt(J)
ERR = np.full(J.size, 0.004)


def _half(J, mu):
    return try_fit("hb nu = 1/2: test", "herschel_bulkley", herschel_bulkley, J, mu, ERR, nu=0.5)


def test_a_common_shift_of_mu_moves_mu_c_by_the_shift_and_leaves_a():
    f = with_systematic(_half(J, MU), _half, {"J": (J, np.zeros_like(J)), "mu": (MU, np.full(J.size, 0.003))})
    assert f.params["mu_c"] == pytest.approx(MU_C, abs=1e-12)
    assert f.systematic["mu_c"] == pytest.approx(0.003, rel=1e-9)
    assert f.systematic["a"] == pytest.approx(0.0, abs=1e-10)
    assert f.systematic["nu"] == 0.0  # fixed


def test_a_common_factor_on_j_moves_a_as_its_square_root():
    eps = 0.04
    f = with_systematic(_half(J, MU), _half, {"J": (J, eps * J), "mu": (MU, np.zeros_like(J))})
    assert f.systematic["a"] == pytest.approx(A * (1 / math.sqrt(1 - eps) - 1), rel=1e-8)
    assert f.systematic["mu_c"] == pytest.approx(0.0, abs=1e-10)


def test_no_estimate_is_not_a_zero_and_a_partial_one_says_so():
    none = np.full(J.size, np.nan)
    f = with_systematic(_half(J, MU), _half, {"J": (J, none), "mu": (MU, none)})
    assert f.systematic == {}
    part = np.where(np.arange(J.size) < 3, np.nan, 0.002)
    g = with_systematic(_half(J, MU), _half, {"J": (J, np.zeros_like(J)), "mu": (MU, part)})
    assert "3 input value(s) without an estimate" in g.message
    # the six points moved by 0.002 move mu_c by less than 0.002, more than none
    assert 0.0 < g.systematic["mu_c"] < 0.002


def test_the_systematic_is_stored_and_read_back_with_the_fit():
    f = with_systematic(_half(J, MU), _half, {"J": (J, np.zeros_like(J)), "mu": (MU, np.full(J.size, 0.003))})
    plain = replace(_half(J, MU), label="plain")
    back = {g.label: g for g in fits_from(fits_dataset([f, plain]))}
    assert back[f.label].systematic["mu_c"] == pytest.approx(0.003, rel=1e-9)
    assert back["plain"].systematic == {}


def _quoted_dataset():
    mu = 0.05 + 1.3 * np.sqrt(J)
    def fit(J, mu):
        return try_fit("hb shared mu_c, nu = 1/2: brownian", "herschel_bulkley", herschel_bulkley, J, mu, ERR, nu=0.5)
    f = with_systematic(fit(J, mu), fit, {"J": (J, np.zeros_like(J)), "mu": (mu, np.full(J.size, 0.002))})
    return fits_dataset([f]), f


def test_the_paper_rows_give_the_deviation_in_combined_sigma():
    ds, f = _quoted_dataset()
    rows = {r.quoted.name: r for r in paper.rows(ds, "fig4")}
    r = rows["mu_c, Brownian"]
    assert r.value == pytest.approx(0.05, abs=1e-12) and r.systematic == pytest.approx(0.002, rel=1e-9)
    assert r.deviation == pytest.approx((0.05 - 0.04) / math.hypot(f.errors["mu_c"], 0.002), rel=1e-9)
    assert math.isnan(rows["mu_c, analogue"].value) and rows["mu_c, analogue"].why == "not fitted"
    text = "\n".join(paper.lines(ds, "fig4"))
    assert "mu_c, Brownian" in text and "sigma" in text and "missing (not fitted)" in text


def test_the_papers_own_uncertainty_enters_the_deviation():
    from rheosim.analysis.rheology import FitResult

    f = FitResult(params={"A": 1.0, "phi_J": 0.9, "beta": 2.6}, errors={"A": 0.1, "phi_J": 0.01, "beta": 0.3},
                  label="eta_H divergence (beta free)", model="viscosity_divergence", systematic={"beta": 0.1})
    (r,) = [r for r in paper.rows(fits_dataset([f]), "fig3") if r.quoted.param == "beta"]
    assert r.deviation == pytest.approx(0.6 / math.hypot(0.3, 0.1, 0.5), rel=1e-12)
    (j,) = [r for r in paper.rows(fits_dataset([f]), "fig3") if r.quoted.param == "phi_J"]
    assert math.isnan(j.value)  # that label is the beta = 2 fit: not stored here
