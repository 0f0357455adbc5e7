"""The rigid limit k_n -> infinity (docs/accuracy.md, "The rigid limit"). CI short form: at a cheap
corner (rigid, phi = 0.73, gamma_dot = 1) the athermal overlap law P(k_n) = P_inf + c/k_n holds
over k_n/P = 300 ... 10^4 and the paper's k_n = 10^4 P sits at the limit within its error. The
long form (RHEOSIM_FULL=1) replicates two corners of the recorded study with another seed."""
from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pytest

import rheosim
from rheosim.analysis.rigid_limit import fit_rigid_limit

DOCS = Path(__file__).resolve().parents[1] / "docs"
FULL = os.environ.get("RHEOSIM_FULL") == "1"


def _rigid_point(ratio: float, n: int = 100, strain: float = 16.0, seed: int = 3):
    spec = {"system": {"n": n, "phi": 0.73, "kT": 1.0, "Pe": 1.0, "seed": seed},
            "potentials": [{"kind": "harmonic", "kn": 16.0 * ratio}],
            "observers": [{"kind": "stress", "every": max(5, int(16.0 * ratio * 0.27 / 0.471 / 200))}],
            "stiffness": {"kn_over_P": ratio, "tolerance": 0.05, "max_iterations": 6, "strain": 0.5,
                          "equilibration_strain": 0.3},
            "run": {"equilibration_strain": 1.0, "strain": strain, "chunk": 200_000}}
    sim = rheosim.calibrated_simulation(spec)
    sim.run_scene()
    ds = rheosim.results_dataset(sim)
    return (sim.calibration["kn_calibrated"], float(ds.P.values.ravel()[0]), float(ds.P_err.values.ravel()[0]),
            float(ds.P_sys.values.ravel()[0]))


@pytest.fixture(scope="module")
def rigid_points():
    return [_rigid_point(r) for r in (300.0, 1e3, 3e3, 1e4)]


def test_rigid_overlap_law_at_a_cheap_corner(rigid_points):
    k, p, e, _ = (np.array(v) for v in zip(*rigid_points))
    assert np.all(e / p < 0.1)  # each point resolves 10 % (N = 100, 16 strains)
    fit = fit_rigid_limit(k, p, e, "inverse")
    assert fit.p_value > 1e-3, fit  # the stated law is not refused
    rel, rel_err = fit.relative_shift(k[-1])
    # at the paper's k_n = 1e4 P the athermal overlap shift is small: within 2 sigma of zero and under 3 %
    assert abs(rel) < 2 * rel_err + 0.03, (rel, rel_err)
    assert abs(p[-1] - fit.q_inf) < 3 * np.hypot(e[-1], fit.q_inf_err)


def test_the_stored_systematic_error_predicts_the_distance_to_the_limit(rigid_points):
    """P_sys, the estimate each point stores (from the recorded study: N = 200, seed 1), against
    this run's own distance to its fitted limit (N = 100, seed 3): equal within 3 combined errors
    at k_n/P = 300 and 1000, where the distance is resolved (3.7 sigma each; measured 3.4 +- 0.9 against
    an estimate of 1.9 at k_n/P = 413, 0.97 +- 0.26 against 0.87 at 1173), so the estimate carries
    over to another N and seed; and the soft point's distance is not hidden by its statistical error."""
    k, p, e, s = (np.array(v) for v in zip(*rigid_points))
    fit = fit_rigid_limit(k, p, e, "inverse")
    for i in (0, 1):
        d, d_err = fit.shift(k[i])
        assert abs(d) > 3 * d_err, (i, d, d_err)  # resolved
        assert abs(abs(d) - s[i]) < 3 * np.hypot(d_err, 0.1 * s[i]), (i, d, d_err, s[i])
    assert s[0] > 2 * e[0]  # at k_n/P = 300 the stiffness bias exceeds twice the statistical error
    assert s[-1] < s[0] / 10  # and it falls as 1/k_n: 30 times softer, at least 10 times larger


def _study():
    spec = importlib.util.spec_from_file_location("stiffness_study", DOCS / "examples" / "stiffness_study.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
@pytest.mark.skipif(not FULL, reason="long form: set RHEOSIM_FULL=1")
def test_two_corners_replicate_the_recorded_limits(tmp_path):
    """Rerun the study at two corners with seed 2 (the record used seed 1): each fitted limit of P
    agrees with the recorded one within 3 combined errors."""
    study = _study()
    study.SEED = 2
    recorded = json.loads((DOCS / "stiffness_study.json").read_text())
    for corner in ("rigid_0.73_Pe1", "brownian_0.73_Pe1"):
        study.main(["run", "--out-dir", str(tmp_path), "--only", corner])
    study.main(["summary", "--out-dir", str(tmp_path), "--json", str(tmp_path / "s.json"), "--png", ""])
    new = json.loads((tmp_path / "s.json").read_text())["fits"]
    for f in new:
        if f["observable"] != "P":
            continue
        old = next(g for g in recorded["fits"] if (g["system"], g["phi"], g["Pe"], g["observable"]) ==
                   (f["system"], f["phi"], f["Pe"], "P"))
        assert abs(f["q_inf"] - old["q_inf"]) < 3 * np.hypot(f["q_inf_err"], old["q_inf_err"]), (f, old)
