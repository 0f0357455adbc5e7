"""The analogue's cut-off eps_c against the Brownian system (docs/validation.md, "The analogue's
cut-off"): a short scan in CI, and the recorded long scan of docs/examples/make_validation_epsc.py
(slow; rerun with RHEOSIM_FULL=1).
"""
from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import pytest

FULL = os.environ.get("RHEOSIM_FULL") == "1"
ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "docs" / "examples" / "make_validation_epsc.py"
RECORD = ROOT / "docs" / "validation_epsc.json"


def _driver():
    spec = importlib.util.spec_from_file_location("make_validation_epsc", DRIVER)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_short_pressure_orders_with_eps_c_at_low_pe():
    """N = 100, phi = 0.73, Pe = 0.1 (the recipes' quick scene and strains): the analogue's P
    rises with eps_c and the Brownian P lies between eps_c = 0.055 d and 0.15 d, each gap more than
    3 paired standard errors. The long scan (N = 400) shows this ordering at phi = 0.73 from
    Pe = 0.1 down (docs/validation.md); at N = 100 the gaps measured -4.9 and +7.6 sigma (seed 1).
    A cut-off that did nothing (the analogue's force not cut at eps_c) or a sign slip in the
    entropic force would break the ordering."""
    drv = _driver()
    b = drv.run_point("brownian", None, 0.73, 0.1, n=100)
    low = drv.run_point("analogue", 0.055, 0.73, 0.1, n=100)
    mid = drv.run_point("analogue", 0.15, 0.73, 0.1, n=100)
    below, above = drv.paired(low, b, "P"), drv.paired(mid, b, "P")
    assert below["paired_sigma"] < -3, (low["P"], b["P"], below)
    assert above["paired_sigma"] > 3, (mid["P"], b["P"], above)
    # the scene is the recipes' own: the k_n = 1e4 P rule held at every point
    for p in (b, low, mid):
        assert p["kn"] == pytest.approx(1e4 * p["P"], rel=0.3), p
        assert p["n"] == 100


def _check_verdict(an: dict, drv) -> None:
    """The numbers the verdict of docs/validation.md quotes from the long scan."""
    rows = {(r["phi"], r["Pe"]): r for r in an["rows"]}
    assert {(0.73, 0.01), (0.73, 0.1), (0.73, 1.0), (0.82, 0.1)} <= set(rows)
    for (phi, pe), r in rows.items():
        if pe >= 10:  # every eps_c within 10.3 % of the Brownian P and eta
            for e, d in r["analogue"].items():
                assert abs(d["P"]["rel"]) < 0.11 and abs(d["eta"]["rel"]) < 0.11, (phi, pe, e, d)
    # one criterion for "independent of eps_c > d/10": every pair of those curves within 3 paired
    # sigma in P and eta. It holds at Pe >= 10 (phi = 0.73) and at phi = 0.82, Pe = 0.1 ...
    def independent(r) -> bool:
        return all(abs(pr[q]["paired_sigma"]) < 3 for pr in r["pairs_above"].values() for q in ("P", "eta"))

    for key in ((0.73, 10.0), (0.73, 100.0), (0.82, 0.1)):
        assert rows[key]["pairs_above"] and independent(rows[key]), (key, rows[key]["pairs_above"])
    # ... and not at phi = 0.73, Pe <= 1 (at Pe = 1 a 4 % trend at 8.6 paired sigma)
    for pe in (0.01, 0.1, 1.0):
        assert not independent(rows[(0.73, pe)]), (pe, rows[(0.73, pe)]["pairs_above"])
    for pe in (0.01, 0.1):
        pr = rows[(0.73, pe)]["pairs_above"]["0.3-0.15"]
        assert pr["P"]["paired_sigma"] > 4 and pr["eta"]["paired_sigma"] < -4, (pe, pr)
    # the choice: eps_c = 0.1 d within 7 % of the Brownian P at every Pe <= 1; 0.15 d over 10 % high
    # at phi = 0.73, Pe <= 0.1
    for (phi, pe), r in rows.items():
        if pe <= 1 and "0.1" in r["analogue"]:
            assert abs(r["analogue"]["0.1"]["P"]["rel"]) < 0.07, (phi, pe, r["analogue"]["0.1"])
    for pe in (0.01, 0.1):
        assert rows[(0.73, pe)]["analogue"]["0.15"]["P"]["rel"] > 0.10
    # phi = 0.73, Pe = 0.1: P(0.055) < P_Brownian < P(0.15), each by more than 3 paired sigma (the CI form)
    r = rows[(0.73, 0.1)]
    assert r["analogue"]["0.055"]["P"]["paired_sigma"] < -3
    assert r["analogue"]["0.15"]["P"]["paired_sigma"] > 3


def test_record_regression_the_held_apart_records_confirm_the_choice():
    """eps_c = 0.1 d was chosen on the default record (N = 400, seed 1); the records of seed 2 and
    of N = 800 (docs/validation_epsc_seed2.json, _n800.json) did not choose it. In both, its P is
    the Brownian one within 3 paired sigma at phi = 0.73, Pe = 0.1 and 1, and at phi = 0.82,
    Pe = 0.1; and below it beyond 3 paired sigma at phi = 0.73, Pe = 0.01, as in the choosing
    record. A regression test of the analysis on fixed records."""
    drv = _driver()
    rows = drv.confirm([ROOT / "docs" / "validation_epsc_seed2.json", ROOT / "docs" / "validation_epsc_n800.json"])
    held = [r for r in rows if not r["chose"]]
    assert {(r["n"], r["seed"]) for r in held} == {(400, 2), (800, 1)}
    assert len(held) == 8
    for r in held:
        sigma = r["P"]["paired_sigma"]
        if (r["phi"], r["Pe"]) == (0.73, 0.01):
            assert sigma < -3, r
        else:
            assert abs(sigma) < 3, r


@pytest.mark.slow
def test_record_regression_the_analysis_of_the_fixed_scan_gives_its_verdict():
    """A regression test of the analysis on a fixed record, not a physics check: the analysis of
    docs/validation_epsc.json gives the verdict of docs/validation.md (the long form below
    replicates it on another seed)."""
    drv = _driver()
    data = json.loads(RECORD.read_text())
    assert data["protocol"]["n"] == drv.N
    assert all(p["n"] == drv.N for p in data["points"].values())
    _check_verdict(drv.analyse(data), drv)


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")
def test_long_scan_rerun(tmp_path):
    """The whole scan rerun (~35 min of one core for the points recorded; the whole grid more), then the same verdict."""
    drv = _driver()
    out = tmp_path / "validation_epsc.json"
    drv.run(out, seed=drv.SEED + 1)  # another seed: a replication, not a replay of the record
    an = drv.report(out, tmp_path / "validation_epsc.png")
    _check_verdict(an, drv)
