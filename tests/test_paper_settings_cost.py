"""docs/examples/paper_settings_cost.py: its model of a run at the paper's settings (dt = 0.05 zeta/k_n,
zeta = 3 pi eta_f d/(1 - phi)) is the time step that the full mode's own soft runs took, point by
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
def test_the_paper_run_model_has_the_soft_runs_own_time_step(key):
    mod = _module()
    rec = json.loads((DOCS / "figure_pieces" / f"fig4_full_{key}.json").read_text())
    for r in rec["points"]:
        assert r["dt"] == pytest.approx(0.05 * mod.zeta(r["phi"]) / r["kn"], rel=1e-12), r["key"]
        # one strain at the calibrated k_n (k_n = 1e4 P_cal): 1/(Pe dt) steps
        assert mod.paper_steps(1.0, r["kn"] / 1.0e4, r["phi"], r["Pe"]) == pytest.approx(1 / (r["Pe"] * r["dt"]))


def test_the_cost_table_counts_every_recorded_point_once():
    mod = _module()
    records = mod.load(DOCS / "figure_pieces", "fig4")
    res = mod.costs(records, 1000)
    hard = {(p["phi"], p["Pe"]) for k, r in records.items() if "_lowpe_hd" in k for p in r["points"]}
    soft = sum(len(r["points"]) for k, r in records.items() if "_lowpe_hd" not in k)
    assert res["total"]["points"] == len(hard) + soft
    # a soft point at the paper's rule costs the same either way; a hard or limit point costs more at it
    for name, g in res["groups"].items():
        if "as run" in g["paper_from"]:
            assert g["paper_hours"] == pytest.approx(g["ours_hours"])
        else:
            assert g["paper_hours"] > g["ours_hours"]
