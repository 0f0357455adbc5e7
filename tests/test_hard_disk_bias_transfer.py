"""The hard disks' relative dt bias against Pe (docs/hard_disk_bias_transfer.json, rerun by
docs/examples/hard_disk_bias_transfer.py, about 2 h of one core: record-only here).

The full mode's ladder of time steps stops at Pe = 0.01; the points below take the relative bias
r(dt = 1e-3) = 1 - q(1e-3)/q(0) of their phi's Pe = 0.01 point (recipes/figure_data.py,
_transfer_bias). These tests hold the recorded measurement to that use: at every sheared Pe below
0.01 the recorded r of P agrees with Pe = 0.01's within 2 sigma, and the systematic error the
recipes store for the transfer is at least the recorded difference (or its error) carried into
q_0. The ratio's algebra is checked on exact data."""
from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rheosim.recipes import figure_data

DOCS = Path(__file__).resolve().parents[1] / "docs"
RECORD = json.loads((DOCS / "hard_disk_bias_transfer.json").read_text())


def _script():
    spec = importlib.util.spec_from_file_location("bias_transfer", DOCS / "examples" / "hard_disk_bias_transfer.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _entry(phi, pe, observable="P"):
    hits = [e for e in RECORD["entries"] if (e["phi"], e["Pe"], e["observable"]) == (phi, pe, observable)]
    assert len(hits) == 1, (phi, pe, observable)
    return hits[0]


def test_the_relative_bias_is_recovered_from_exact_runs():
    """q = q0 (1 - r (dt/1e-3)^(1/2)) at three dt: r and q0 exact, chi^2 zero."""
    rel = _script().relative_bias
    dts = np.array([1e-3, 2.5e-4, 6.25e-5])
    out = rel(dts, 50.0 * (1 - 0.16 * np.sqrt(dts / 1e-3)), [0.5, 0.5, 0.5])
    assert out["r"] == pytest.approx(0.16, rel=1e-12) and out["q0"] == pytest.approx(50.0, rel=1e-12)
    assert out["chi2"] == pytest.approx(0.0, abs=1e-18) and out["r_err"] > 0


@pytest.mark.parametrize("phi", [0.73, 0.82])
def test_below_pe_001_the_bias_is_that_of_pe_001(phi):
    ref = _entry(phi, 0.01)
    below = sorted({e["Pe"] for e in RECORD["entries"] if e["phi"] == phi and 0 < e["Pe"] < 0.01})
    assert below, "the record holds no sheared Pe below 0.01"
    for pe in below:
        e = _entry(phi, pe)
        diff, err = e["r"] - ref["r"], math.hypot(e["r_err"], ref["r_err"])
        assert abs(diff) <= 2 * err, (phi, pe, diff, err)
        # the stored systematic covers the difference, or its error where that is larger
        assert figure_data.TRANSFER_SYS >= max(abs(diff), err) / (1 - ref["r"]) - 1e-3, (phi, pe)
