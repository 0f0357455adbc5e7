"""docs/examples/paper_settings_cost.py: its model of a run at the paper's settings (dt = 0.05 zeta/k_n,
zeta = 3 pi eta_f d/(1 - phi), k_n = 1e4 P) is what the full mode's own soft runs did, point by
point, from their records; its table counts each point once."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _module():
    spec = importlib.util.spec_from_file_location("paper_settings_cost", DOCS / "examples" / "paper_settings_cost.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("key", ["brownian_pair_highpe", "rigid"])
def test_the_paper_run_model_is_what_the_soft_runs_did(key):
    """The runs' time step is the model's at their calibrated k_n; and a continued point, whose
    calibration starts from its predecessor's steady state, ran the model's steps at k_n = 1e4 x
    its own measured P within the calibration's spread: its 5 % tolerance on a P measured over
    0.5 strain, whose statistical error is about sqrt(8) times the production's (1-2 %), so 15 %."""
    mod = _module()
    rec = json.loads((DOCS / "figure_pieces" / f"fig4_full_{key}.json").read_text())
    continued = 0
    for r in rec["points"]:
        assert r["dt"] == pytest.approx(0.05 * mod.zeta(r["phi"]) / r["kn"], rel=1e-12), r["key"]
        if r.get("start") == "continued":
            continued += 1
            strain = r["steps"] * r["dt"] * r["Pe"]
            assert mod.paper_steps(strain, r["P"], r["phi"], r["Pe"]) == pytest.approx(r["steps"], rel=0.15), r["key"]
    assert continued >= (5 if key == "brownian_pair_highpe" else 0)


def test_the_cost_table_counts_every_recorded_point_once():
    mod = _module()
    records = mod.load(DOCS / "figure_pieces", "fig4")
    res = mod.costs(records, 1000)
    hard = {(p["phi"], p["Pe"]) for k, r in records.items() if "_lowpe_hd" in k for p in r["points"]}
    soft = sum(len(r["points"]) for k, r in records.items() if "_lowpe_hd" not in k)
    assert res["total"]["points"] == len(hard) + soft
    assert sum(len(g["kn_over_rule"]) for g in res["groups"].values()) == sum(
        1 for k, r in records.items() if k not in ("rigid_pressure",) for p in r["points"]
        if p.get("kn") == p.get("kn") and p.get("kn"))
