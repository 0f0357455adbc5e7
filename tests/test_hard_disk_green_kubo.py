"""Green-Kubo eta_B of Brownian hard disks (heyes_melrose_bridge, the stress correlator sampled at
every step) against the sheared hard-disk plateau of the same model (docs/validation.md,
"Green-Kubo with hard disks"; docs/examples/hard_disk_green_kubo.py, record
docs/hard_disk_green_kubo.json). CI: a short run at phi = 0.5.
"""
from __future__ import annotations

import importlib.util
import json
import math
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "hard_disk_green_kubo.json"
FULL = os.environ.get("RHEOSIM_FULL") == "1"


def _driver():
    spec = importlib.util.spec_from_file_location("hard_disk_green_kubo", ROOT / "docs" / "examples" / "hard_disk_green_kubo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_short_hard_disk_green_kubo_gives_the_sheared_plateau():
    """N = 100 hard disks at phi = 0.5, dt = 2e-3, 50 time units discarded and 3000 recorded (about
    13 s): eta_B within 3 combined standard errors of the full mode's sheared hard-disk plateau,
    eta_B = 2.36 +- 0.08 (N = 1000), with an error below 15 %; P within 2 % of the Monte Carlo's
    (Z = 3.943 +- 0.012 at phi = 0.5, docs/hard_disk_bridge.json). Measured: 2.07 +- 0.16 (-1.6
    sigma; at dt = 1e-3: 2.07 +- 0.20). The length matters more than N or dt: 600 recorded gave
    1.48 +- 0.18 at dt = 1e-3, the integral cut at a noise floor five times higher in variance
    (the estimator's error does not count that)."""
    drv = _driver()
    r = drv.run_one(0.5, 100, 2e-3, 3000.0)
    p, e = drv.REFERENCES["0.5"]["plateau_1_plus_eta_B"]
    assert r["eta_gk_err"] / r["eta_gk"] < 0.15, r
    assert abs(r["eta_gk"] - (p - 1)) < 3 * math.hypot(r["eta_gk_err"], e), r
    mc = json.loads((ROOT / "docs" / "hard_disk_bridge.json").read_text())["eos"]["0.5"]["mc"]
    n = 4 * 0.5 / (math.pi * 13.0 / 12.0)  # the number density of the default sizes (<d^2> = 13/12)
    assert abs(r["P"] / ((mc["Z"] - 1) * n) - 1) < 0.02, (r["P"], mc)


def test_record_agrees_with_the_sheared_plateau_where_it_resolves_it():
    """The record (N = 400, 3000 time units, dt = 1e-3 and 5e-4): at phi = 0.5, 0.6 and 0.73 every
    run within 3 combined standard errors of the sheared hard-disk plateau it names, and its P
    within 1 % of the other dt's; at 0.82 the estimator says the run is too short (its cut-off is
    a seventh of the run or more) and the error exceeds half the value: the route does not resolve
    eta_B there at this length, which the record keeps as a finding, not a point."""
    rec = json.loads(RECORD.read_text())
    by_phi: dict[float, list] = {}
    for r in rec["runs"].values():
        by_phi.setdefault(r["phi"], []).append(r)
    assert sorted(by_phi) == [0.5, 0.6, 0.73, 0.82] and all(len(v) == 2 for v in by_phi.values())
    for phi in (0.5, 0.6, 0.73):
        p, e = rec["references"][f"{phi:g}"]["plateau_1_plus_eta_B"]
        for r in by_phi[phi]:
            assert abs(r["eta_gk"] - (p - 1)) < 3 * math.hypot(r["eta_gk_err"], e), r
        a, b = by_phi[phi]
        assert abs(a["P"] / b["P"] - 1) < 0.01, (a, b)
    for r in by_phi[0.82]:
        assert "lengthen" in r["warning"] and r["eta_gk_err"] > 0.5 * r["eta_gk"], r


@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")
def test_long_rerun_of_a_recorded_run_gives_its_numbers():
    """phi = 0.5, N = 400, dt = 1e-3, 3000 time units (about 90 s): the record's eta_gk, its
    error and P again (the serial loop is deterministic: to rounding)."""
    drv = _driver()
    r = drv.run_one(0.5, 400, 1e-3, 3000.0)
    old = json.loads(RECORD.read_text())["runs"]["0.5/400/0.001/3000"]
    for k in ("eta_gk", "eta_gk_err", "P", "t_gk", "G_inf"):
        assert r[k] == pytest.approx(old[k], rel=1e-9), (k, r[k], old[k])
