"""The zero-shear pressure of Fig. 5 (docs/validation.md, "The zero-shear pressure of Fig. 5"): a
short form in CI, the recorded protocol of docs/examples/make_validation_zero_shear.py, and its
rerun (slow; RHEOSIM_FULL=1).
"""
from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path

import pytest

FULL = os.environ.get("RHEOSIM_FULL") == "1"
ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"
RECORD = ROOT / "docs" / "validation_zero_shear.json"


def _driver():
    sys.path.insert(0, str(EXAMPLES))  # it imports the equation-of-state and eps_c drivers
    try:
        spec = importlib.util.spec_from_file_location("make_validation_zero_shear", EXAMPLES / "make_validation_zero_shear.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(EXAMPLES))
    return mod


def test_the_fluid_equation_of_state_does_not_diverge_near_0_85():
    """The hard-disk fluid (SHY mixture for the default sizes) fitted with the paper's inset law
    A (phi_J - phi)^-2 over phi = 0.60-0.82 puts phi_J at 0.926 (SHY's own Z_s, diverging at
    hexagonal close packing) or 0.942 (Henderson's): a fluid equation of state read through that
    law cannot give the paper's 0.85."""
    drv = _driver()
    fits = drv.analyse({"points": {}})["fits"]
    phis = sorted(f["phi_J"] for f in fits.values())
    assert phis[0] == pytest.approx(0.926, abs=0.003) and phis[1] == pytest.approx(0.942, abs=0.003)


def test_short_unsheared_pressure_follows_the_fluid():
    """N = 100 at phi = 0.76, k_n = 1e5 kT/d^2, from a fresh packing, 1 + 1 tau_B: the contact
    pressure of the second tau_B lies within 3 of its standard errors of the SHY fluid at the
    Barker-Henderson diameters of that k_n (Henderson's Z_s), an error resolved to better than
    2 % (measured: +1.3 %, +1.0 sigma; the 8 % band this replaced was 6 sigma wide). The long
    protocol (N = 256, up to 10 tau_B) finds the same up to phi = 0.79 (docs/validation.md)."""
    drv = _driver()
    res = drv.run_unsheared(0.76, n=100, time_tau=2.0)
    last = res["windows"][-1]
    ref = drv.shy_pressure(0.76, res["m1"], res["m2"], res["kn"])
    assert last["P_err"] < 0.02 * last["P"], last
    assert abs(last["P"] - ref) < 3 * last["P_err"], (last, ref)


def _check_verdict(an: dict) -> None:
    """The numbers docs/validation.md quotes from the recorded protocol."""
    rest = {round(q["phi"], 2): q for q in an["unsheared"]}
    shear = {round(q["phi"], 2): q for q in an["sheared"]}
    assert set(rest) == {0.70, 0.73, 0.76, 0.79, 0.82} and set(shear) == {0.60, 0.67, 0.73, 0.76, 0.79, 0.82}
    # unsheared: within 6 % of the SHY fluid at the Barker-Henderson diameters up to phi = 0.79
    # (measured 0.952-1.015), at 0.82 more than 25 % above it (1.338) without ageing over the
    # last two windows (1-3 and 3-10 tau_B: -0.2 sigma)
    for phi in (0.70, 0.73, 0.76, 0.79):
        assert abs(rest[phi]["P"] / rest[phi]["shy_soft"] - 1) < 0.06, rest[phi]
    assert rest[0.82]["P"] > 1.25 * rest[0.82]["shy_soft"] and abs(rest[0.82]["drift_sigma"]) < 2
    # sheared at Pe = 0.01: above the unsheared pressure from phi = 0.79 (+29 %, +61 %), and its
    # dense part (phi >= 0.73) diverging at phi_J = 0.856 +- 0.008 with beta = 1.35 +- 0.15
    for phi in (0.79, 0.82):
        assert shear[phi]["P"] > 1.2 * rest[phi]["P"], (phi, shear[phi], rest[phi])
    f = an["fits"]["sheared, Pe = 0.01, phi >= 0.73, beta free"]
    assert 0.84 < f["phi_J"] < 0.87 and 1.0 < f["beta"] < 1.7, f
    # the fluid-like unsheared points, read through the paper's law, give the fluid's phi_J
    assert an["fits"]["unsheared P0, last window, phi <= 0.79"]["phi_J"] > 0.92


def test_record_regression_the_analysis_of_the_fixed_record_gives_its_verdict():
    """A regression test of the analysis on a fixed record, not a physics check: the analysis of
    docs/validation_zero_shear.json gives the verdict of docs/validation.md (cheap: it reads the
    record; the long form below replicates it on another seed)."""
    drv = _driver()
    _check_verdict(drv.analyse(json.loads(RECORD.read_text())))


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1 (about 40 min of one core)")
def test_long_protocol_rerun(tmp_path):
    drv = _driver()
    out = tmp_path / "zero_shear.json"
    drv.run(out, seed=drv.SEED + 1)  # another seed: a replication, not a replay of the record
    _check_verdict(drv.analyse(json.loads(out.read_text())))
