"""docs/examples/figure_piece.py, the script that runs the full figures across working periods:
a sweep run, summarised, packed and restored on a "fresh machine" keeps its numbers bit for bit;
a sweep known only from its summary record restores those numbers, and `verify` reruns a point and
finds the record's bits; a record or carry is never renewed from a store with fewer points."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "docs" / "examples"))
import figure_piece  # noqa: E402

from rheosim.results.store import SweepStore  # noqa: E402

NAMES = ("tau", "P", "mu", "J", "eta", "tau_err", "P_err", "mu_err", "J_err", "eta_err")


def _grid(path):
    ds = SweepStore.open(path).dataset()
    return {n: ds[n].values.copy() for n in NAMES}


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    root = tmp_path_factory.mktemp("piece")
    common = ["--recipe", "fig4", "--sweep", "rigid", "--mode", "smoke"]
    figure_piece.main(["run", *common, "--store", str(root / "a.zarr")])
    figure_piece.main(["summary", *common, "--store", str(root / "a.zarr"), "--out", str(root / "records")])
    return root, common


def test_packed_and_restored_elsewhere_the_numbers_are_the_same(ran):
    root, common = ran
    figure_piece.main(["pack", *common, "--store", str(root / "a.zarr"), "--carry", str(root / "carry")])
    figure_piece.main(["restore", *common, "--store", str(root / "b.zarr"), "--carry", str(root / "carry")])
    a, b = (_grid(root / x / "sweeps" / "rigid") for x in ("a.zarr", "b.zarr"))
    assert all(np.array_equal(a[n], b[n], equal_nan=True) for n in NAMES)
    assert np.isfinite(a["P"]).all()


def test_a_summary_record_restores_its_numbers_and_verify_finds_its_bits(ran, capsys):
    root, common = ran
    records = str(root / "records")
    figure_piece.main(["restore", *common, "--store", str(root / "c.zarr"), "--carry", str(root / "none"),
                       "--from-record", "--records", records])
    a, c = (_grid(root / x / "sweeps" / "rigid") for x in ("a.zarr", "c.zarr"))
    assert all(np.array_equal(a[n], c[n], equal_nan=True) for n in NAMES)
    store = SweepStore.open(root / "c.zarr" / "sweeps" / "rigid")
    assert all("summary record" in store.run_dataset(p.key).attrs["carried_from"] for p in store.points)
    figure_piece.main(["verify", *common, "--records", records, "--tmp", str(root)])
    assert "the same bits" in capsys.readouterr().out
    # a record whose number is off by one ulp is caught
    path = Path(records) / "fig4_smoke_rigid.json"
    rec = json.loads(path.read_text())
    bad = root / "bad"
    bad.mkdir()
    for r in rec["points"]:
        r["P"] = float(np.nextafter(r["P"], np.inf))
    (bad / path.name).write_text(json.dumps(rec))
    with pytest.raises(SystemExit):
        figure_piece.main(["verify", *common, "--records", str(bad), "--tmp", str(root)])
    assert "DIFFERENT in ['P']" in capsys.readouterr().out


def test_a_record_or_carry_is_never_renewed_from_a_store_with_fewer_points(ran):
    root, common = ran
    shutil.copytree(root / "a.zarr", root / "d.zarr")
    shutil.rmtree(root / "d.zarr" / "sweeps" / "rigid" / "runs" / SweepStore.open(
        root / "d.zarr" / "sweeps" / "rigid").points[0].key)
    with pytest.raises(SystemExit, match="the store lacks"):
        figure_piece.main(["summary", *common, "--store", str(root / "d.zarr"), "--out", str(root / "records")])
    figure_piece.main(["pack", *common, "--store", str(root / "a.zarr"), "--carry", str(root / "carry2")])
    with pytest.raises(SystemExit, match="the store lacks"):
        figure_piece.main(["pack", *common, "--store", str(root / "d.zarr"), "--carry", str(root / "carry2")])


def test_the_figure_of_the_points_done_so_far(ran, capsys):
    """Fig. 4's analysis on a store where one sweep of eight has run: the others are empty
    templates, their points NaN; the table counts the points and the rigid fit is there."""
    root, _ = ran
    store = root / "f.zarr"
    shutil.copytree(root / "a.zarr", store)
    txt, png = root / "f.txt", root / "f.png"
    figure_piece.main(["figure", "--recipe", "fig4", "--mode", "smoke", "--store", str(store),
                       "--txt", str(txt), "--png", str(png)])
    text = txt.read_text()
    assert "rigid 2/2" in text and "brownian_pair_highpe 0/1" in text and "analogue_pair_lowpe 0/1" in text
    assert "hb nu = 1/2: rigid " in text and png.stat().st_size > 10_000


def test_a_carry_holding_a_checkpoint_is_not_renewed_from_a_store_without_it(ran, tmp_path):
    """A carry with a running point's checkpoint, then `run` on a fresh machine without `restore`:
    `pack` refuses rather than lose the checkpoint."""
    from rheosim.results.store_carry import pack as pack_store
    root, common = ran
    store = tmp_path / "s.zarr"
    shutil.copytree(root / "a.zarr", store)
    sweep = store / "sweeps" / "rigid"
    key = SweepStore.open(sweep).points[0].key
    shutil.rmtree(sweep / "runs" / key)
    (sweep / "states" / f"{key}.resume.npz").write_bytes(b"a checkpoint")
    carry = tmp_path / "carry"
    carry.mkdir()
    pack_store(sweep, carry / "fig4_smoke_rigid.carry.zip")
    (sweep / "states" / f"{key}.resume.npz").unlink()  # the fresh machine's store has no checkpoint
    with pytest.raises(SystemExit, match="points or checkpoints the store lacks"):
        figure_piece.main(["pack", *common, "--store", str(store), "--carry", str(carry)])


def test_a_carry_older_than_its_record_is_filled_from_the_record(ran, tmp_path):
    """A carry packed before a sweep's last point, and the record written after it (a session cut off
    between `summary` and `pack`): `restore --from-record` unpacks the carry and adds the record's
    missing point, summary only, so that every number of the record is in the store."""
    from rheosim.results.store_carry import pack as pack_store
    root, common = ran
    store = tmp_path / "old.zarr"
    shutil.copytree(root / "a.zarr", store)
    sweep = store / "sweeps" / "rigid"
    last = SweepStore.open(sweep).points[-1].key
    shutil.rmtree(sweep / "runs" / last)
    carry = tmp_path / "carry"
    carry.mkdir()
    pack_store(sweep, carry / "fig4_smoke_rigid.carry.zip")
    figure_piece.main(["restore", *common, "--store", str(tmp_path / "new.zarr"), "--carry", str(carry),
                       "--from-record", "--records", str(root / "records")])
    a, new = (_grid(x / "sweeps" / "rigid") for x in (root / "a.zarr", tmp_path / "new.zarr"))
    assert all(np.array_equal(a[n], new[n], equal_nan=True) for n in NAMES)
    restored = SweepStore.open(tmp_path / "new.zarr" / "sweeps" / "rigid")
    kinds = {p.key: "summary record" in restored.run_dataset(p.key).attrs.get("carried_from", "")
             for p in restored.points}
    assert kinds[last] and not any(v for k, v in kinds.items() if k != last)


def test_figure_costs_sum_each_figures_sweeps_and_count_a_shared_sweep_once(tmp_path):
    """docs/examples/figure_costs.py on three synthetic records: a figure's hours are the sum of its
    sweeps' points (wall; CPU only where every point has one), its longest point the largest, a
    sweep two figures share counts in both and once in the total, a sweep without a record is
    'not started', and where two recipes wrote a record of one sweep the fuller one counts."""
    import figure_costs

    def write(name, sweep, walls, total, cpu=None):
        pts = [{"key": f"p{i}", "wall_time_s": w, **({"cpu_time_s": cpu[i]} if cpu else {})} for i, w in enumerate(walls)]
        (tmp_path / name).write_text(json.dumps({"sweep": sweep, "points_done": len(pts), "points_total": total,
                                                 "points": pts}))

    write("fig4_full_shared.json", "shared", [3600.0, 7200.0], 2, cpu=[3000.0, 6000.0])
    write("fig1_full_shared.json", "shared", [3600.0], 2)          # an older, shorter record of it
    write("fig1_full_own.json", "own", [1800.0], 3)
    (tmp_path / "fig4_full_cost.json").write_text(json.dumps({"total": {}}))  # not a sweep record: skipped
    res = figure_costs.costs(tmp_path, {"figA": {"shared": 2, "own": 3}, "figB": {"shared": 2, "none": 4}})
    a, b, everything = res["figures"]["figA"], res["figures"]["figB"], res["all"]
    assert (a["points_done"], a["points"], a["wall_hours"], a["longest_hours"]) == (3, 5, 3.5, 2.0)
    assert a["cpu_hours"] is None and not a["complete"] and a["not_started"] == []
    assert (b["points_done"], b["points"], b["wall_hours"], b["cpu_hours"]) == (2, 6, 3.0, 2.5)
    assert b["not_started"] == ["none"]
    assert (everything["points_done"], everything["points"], everything["wall_hours"]) == (3, 9, 3.5)
    assert "| figA | 3 of 5 |" in figure_costs.markdown(res)
