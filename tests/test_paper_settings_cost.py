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


def test_a_point_at_rest_is_priced_as_a_soft_run_of_its_time_at_the_rate_at_its_phi():
    """At Pe = 0 a point is priced as a soft run of the same time T at k_n = 1e4 P: T k_n / (0.05
    zeta) steps of N disks at the soft rate at rest, log-linear in phi between the measured ones
    (13.1 and 18.5 ns at phi = 0.5 and 0.6, the benchmark's 28.64 at 0.8). Checked by hand on a
    zero-shear point of Fig. 5 at phi = 0.7 (between the tabulated phi), and on the soft Green-Kubo
    runs themselves, whose price is then their own CPU time times 1e4 P / k_n (their k_n was
    1e4 P0 of shared.P_ZERO_SHEAR, within 5 % of 1e4 their own P)."""
    import math

    mod = _module()
    pieces = DOCS / "figure_pieces"
    rates = mod.rest_rate_ns(pieces)
    assert sorted(rates) == [0.5, 0.6, 0.8] and rates[0.8] == mod.RATE_BROWNIAN_NS
    assert rates[0.5] < rates[0.6] < rates[0.8]
    want = math.exp(math.log(rates[0.6]) + 0.5 * (math.log(rates[0.8]) - math.log(rates[0.6])))
    assert mod.rate_at(rates, 0.7) == pytest.approx(want, rel=1e-12)
    rec = json.loads((pieces / "fig5_full_zero_shear.json").read_text())
    r = next(p for p in rec["points"] if p["system"] == "brownian" and p["phi"] == 0.7)
    steps = r["steps"] * r["dt"] * 1e4 * r["P"] / (0.05 * 3 * math.pi / (1 - 0.7))
    res = mod.costs({"zero_shear": {**rec, "points": [r]}}, 1000, rates, rate_analogue_ns=38.6)
    g = res["groups"]["zero_shear brownian"]
    assert g["points"] == 1 and g["paper_hours"] == pytest.approx(steps * 1000 * want * 1e-9 / 3600, rel=1e-12)
    for phi in (0.5, 0.6):
        rec = json.loads((pieces / "soft_green_kubo" / f"fig1_full_brownian_gk_{round(phi * 100)}.json").read_text())
        res = mod.costs({rec["sweep"]: rec}, 1000, rates, rate_analogue_ns=38.6)
        g = res["groups"]["Green-Kubo (Pe = 0)"]
        r = rec["points"][0]
        assert 0.95 < r["kn"] / (1e4 * r["P"]) < 1.05
        cpu = r["cpu_time_s"] / 3600 * 1e4 * r["P"] / r["kn"]
        assert g["points"] == 1 and g["paper_hours"] == pytest.approx(cpu, rel=1e-9), (phi, g, cpu)


def test_every_figure_is_priced_from_the_records_it_shares():
    """--figures: each figure's sweeps done so far, from whichever recipe's record; Fig. 4's row is
    the --recipe fig4 table; the total counts every distinct point once (a hard-disk point once
    over its dt ladder, per family); exactly the points at rest with P <= 0 go unpriced; the
    sweeps with no record are listed as not started."""
    mod = _module()
    res = mod.figures(DOCS / "figure_pieces")
    alone = mod.costs(mod.load(DOCS / "figure_pieces", "fig4"), 1000)
    assert res["fig4"]["total"] == pytest.approx(alone["total"])
    spec = importlib.util.spec_from_file_location("figure_costs", DOCS / "examples" / "figure_costs.py")
    fc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fc)
    recs = fc.records(DOCS / "figure_pieces")
    distinct, at_rest_zero = set(), 0
    for key, rec in recs.items():
        family = key.split("_lowpe_hd")[0]
        for p in rec["points"]:
            distinct.add((family, p["system"], p["phi"], p["Pe"]) if "_lowpe_hd" in key else (key, p["key"]))
            at_rest_zero += p["Pe"] == 0 and not p["P"] > 0
    assert res["all"]["total"]["points"] == len(distinct)
    assert res["all"]["unpriced"] == at_rest_zero and res["all"]["groups"]["unpriced"]["paper_hours"] == 0.0
    assert set(res["all"]["not_started"]).isdisjoint(recs)
    for f in [f for f in res if f != "all"]:
        t = res[f]["total"]
        assert t["paper_hours"] > 0 and t["ours_hours"] > 0
