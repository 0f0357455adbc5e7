"""The rigid limit at low J under an imposed pressure (docs/validation.md, "The rigid limit at low
J"): a short form in CI, and the recorded long protocol of docs/examples/make_validation_rigid.py
(slow; rerun with RHEOSIM_FULL=1).
"""
from __future__ import annotations

import importlib.util
import json
import math
import os
from pathlib import Path

import pytest

FULL = os.environ.get("RHEOSIM_FULL") == "1"
ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "docs" / "examples" / "make_validation_rigid.py"
RECORD = ROOT / "docs" / "validation_rigid.json"


def _driver():
    spec = importlib.util.spec_from_file_location("make_validation_rigid", DRIVER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_short_points_settle_dilate_and_reproduce_the_record():
    """N = 100 under P = 1 at J = 1e-2 and 3e-3, short strains: the gap settles (band pressure
    the imposed one), the packing dilates with J (phi lower at 1e-2 by far more than its errors:
    0.026 in the record) and mu rises with J, and each point agrees with the recorded long run
    at the same dt (1 + 6 and 0.5 + 6 strains) within three combined standard errors. A wall load of the wrong
    sign or size, a drag law not relative to the affine flow, or a stress in the wrong units
    breaks one of these."""
    drv = _driver()
    rec = json.loads(RECORD.read_text())["points"]
    # at the recipe's dt = 0.2 zeta/k_n (a quarter of the steps), against the records at that dt
    hi = drv.run_point(100, 1e-2, drv.FAST_DT, strains=(1.0, 0.6))
    lo = drv.run_point(100, 3e-3, drv.FAST_DT, strains=(0.3, 0.6))
    for p in (hi, lo):
        assert drv.settled(p), p
        r = rec[drv.key(100, p["J_nominal"], drv.FAST_DT)]
        for q in ("mu", "phi_measured"):
            assert abs(p[q] - r[q]) < 3 * math.hypot(p[f"{q}_err"], r[f"{q}_err"]), (q, p[q], r[q])
    dphi = lo["phi_measured"] - hi["phi_measured"]
    assert dphi > 3 * math.hypot(lo["phi_measured_err"], hi["phi_measured_err"]), (lo, hi)
    assert hi["mu"] - lo["mu"] > 2 * math.hypot(hi["mu_err"], lo["mu_err"]), (hi["mu"], lo["mu"])


def _check_verdict(an: dict) -> None:
    """The numbers docs/validation.md quotes from the recorded protocol."""
    sizes = an["sizes"]
    assert set(sizes) == {"100", "400"}
    js = {n: sorted(p["J_nominal"] for p in b["points"]) for n, b in sizes.items()}
    assert js["100"][0] == pytest.approx(1e-5) and js["400"][0] == pytest.approx(1e-4)
    for b in sizes.values():
        assert all(p["settled"] for p in b["points"]), [(p["J_nominal"], p["P"]) for p in b["points"]]
    # the fast time step agrees with the recipes' within 3 combined standard errors, in mu and phi,
    # at every J where both ran (1e-2 ... 3e-4)
    assert len(an["dt_checks"]) >= 4
    for c in an["dt_checks"]:
        assert abs(c["sigma_mu"]) < 3 and abs(c["sigma_phi"]) < 3, c
    # the fits the verdict quotes (N = 100), with room for a rerun of about 2 of their errors:
    # nu free over all J 0.084 +- 0.016 and 0.33 +- 0.05; nu = 1/2 where it holds (J <= 3e-3)
    # 0.109 +- 0.005, above the paper's 0.09; nu = 1/2 over all J rejected (chi2 14.7/5)
    f = an["sizes"]["100"]["fits"]
    free, half = f["J<=0.011 nu free"], f["J<=0.0035 nu=1/2"]
    assert abs(free["mu_c"] - 0.084) < 0.035 and abs(free["nu"] - 0.33) < 0.1, free
    assert 0.099 < half["mu_c"] < 0.12 and half["chi2"] / half["dof"] < 2, half
    assert half["mu_c"] - 0.09 > 2 * half["mu_c_err"], half
    assert f["J<=0.011 nu=1/2"]["chi2"] / f["J<=0.011 nu=1/2"]["dof"] > 2
    # mu falls with J at both sizes, and phi rises (dilatancy)
    for b in sizes.values():
        pts = sorted(b["points"], key=lambda p: p["J"])
        assert pts[0]["mu"] < pts[-1]["mu"] and pts[0]["phi_measured"] > pts[-1]["phi_measured"]


def test_record_regression_the_analysis_of_the_fixed_record_gives_its_verdict():
    """A regression test of the analysis on a fixed record, not a physics check: the analysis of
    docs/validation_rigid.json gives the verdict of docs/validation.md (cheap: it reads the
    record; the long form below replicates it on another seed)."""
    drv = _driver()
    _check_verdict(drv.analyse(json.loads(RECORD.read_text())))


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1 (about 3 h of one core)")
def test_long_protocol_rerun(tmp_path):
    """The whole protocol from scratch on another seed (a replication, not a replay of the
    deterministic record), then the same verdict."""
    drv = _driver()
    out = tmp_path / "rigid.json"
    drv.run(out, seed=drv.SEED + 1)
    _check_verdict(drv.analyse(json.loads(out.read_text())))
