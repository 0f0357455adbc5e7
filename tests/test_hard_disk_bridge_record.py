"""The bridge's validation record (docs/hard_disk_bridge.json, docs/examples/hard_disk_bridge.py):
the numbers docs/validation.md quotes, held to the exact ones they are compared with. Record-only:
the runs are the long form (about 50 min of one core); the CI forms of the physics are in
test_hard_disk_bridge.py."""
from __future__ import annotations

import json
import math
from pathlib import Path

RECORD = Path(__file__).resolve().parents[1] / "docs" / "hard_disk_bridge.json"


def _record() -> dict:
    return json.loads(RECORD.read_text())


def test_record_regression_two_disks_and_the_equation_of_state_at_single_dt():
    """Two disks: every dt (up to 4e-3) within 3 sigma + 0.5 % of the exact pressure. At rest,
    against the Monte Carlo of the same mixture (SHY at phi = 0.3): within 1.5 % at dt = 4e-4 and
    within 2 sigma + 0.3 % at 1e-4, at every phi up to 0.75, where the plain step at the same dt is
    1.8-16 % low (resolved by more than 5 sigma)."""
    rec = _record()
    two = rec["two_disks"]
    assert len(two["runs"]) == 3
    for r in two["runs"]:
        assert abs(r["PcA_over_kT"] - two["exact"]) < 3 * r["err"] + 0.005 * two["exact"], r
    assert set(rec["eos"]) == {"0.3", "0.5", "0.6", "0.7", "0.75"}
    for e in rec["eos"].values():
        ref, ref_err = (e["mc"]["Z"], e["mc"]["Z_err"]) if e["mc"] else (e["shy"], 0.0)
        plain = {r["dt"]: r for r in e["plain_runs"]}
        for r in e["runs"]:
            sigma = math.hypot(r["err"], ref_err)
            if r["dt"] == 4e-4:
                assert abs(r["Z"] / ref - 1) < 0.015, (e["phi"], r)
            else:
                assert abs(r["Z"] - ref) < 2 * sigma + 0.003 * ref, (e["phi"], r)
            p = plain[r["dt"]]
            assert ref - p["Z"] > 5 * math.hypot(p["err"], ref_err) and ref - p["Z"] > 0.015 * ref, (e["phi"], p)


def test_record_regression_under_shear_the_bridge_agrees_with_the_plain_limits():
    """Every corner's P, mu and eta at each of its two dt within 3 sigma of the plain step's
    three-dt limit; at Pe = 0.01 P within 2 sigma at both phi (the bridge's best case: the
    plain step at the same dt is 16 % low at phi = 0.82)."""
    shear = _record()["shear"]
    assert len(shear) == 6
    for key, corner in shear.items():
        for r in corner["runs"]:
            for name in ("P", "mu", "eta"):
                assert abs(r[f"{name}_vs_plain_limit_sigma"]) < 3.0, (key, r["dt"], name)
            if corner["Pe"] == 0.01:
                assert abs(r["P_vs_plain_limit_sigma"]) < 2.0, (key, r["dt"])
