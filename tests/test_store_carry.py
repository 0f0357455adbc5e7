"""A sweep store carried to a fresh machine (rheosim.results.store_carry): a sweep packed half done,
unpacked into a new store and resumed there, ends bit for bit as the sweep that never moved, both
where the next point continues from a carried final state and where a point resumes from a carried
checkpoint; the carry file is small (no time series); unpacking never writes over a point."""
from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from rheosim.results.store import FINAL_STATE, SweepStore, StoreError
from rheosim.results.store_carry import pack, read_meta, unpack
from rheosim.scene.specs import parse_scene
from rheosim.scene.sweep import parse_sweep
from rheosim.sweeps.runner import run_sweep

HEAD, TAIL = "system=brownian__Pe=3", "system=brownian__Pe=1"


def _sweep(name="carried"):
    return parse_sweep({
        "name": name,
        "base": {"system": {"n": 160, "phi": 0.72, "kT": 1.0, "Pe": 1.0, "seed": 3},
                 "potentials": [{"kind": "harmonic", "kn": 2000.0}], "noise": {"kind": "brownian"},
                 "observers": [{"kind": "stress", "every": 20}],
                 "run": {"equilibration_strain": 0.5, "strain": 3.0, "chunk": 200, "checkpoint_every": 400}},
        "grid": {"system.Pe": [3.0, 1.0]},
        "continuation": {"axis": "system.Pe", "order": "descending"}})


def _grid(path, names=("tau", "P", "mu", "J", "eta", "tau_err", "P_err", "steps")):
    ds = SweepStore.open(path).dataset()
    return {n: ds[n].values.copy() for n in names}


def _same_grid(a, b) -> list[str]:
    return [k for k in a if not np.array_equal(a[k], b[k], equal_nan=True)]


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The sweep run start to end in one store (the reference)."""
    path = tmp_path_factory.mktemp("carry") / "whole.zarr"
    rep = run_sweep(_sweep(), path, workers=1)
    assert rep.ran == 2 and not rep.failed
    return path


def test_a_continued_point_resumes_from_a_carried_final_state_bit_for_bit(whole, tmp_path):
    half = tmp_path / "half.zarr"  # the sweep stopped after its head point
    shutil.copytree(whole, half)
    shutil.rmtree(half / "runs" / TAIL)
    (half / "states" / f"{TAIL}{FINAL_STATE}").unlink()
    carry = tmp_path / "half.carry.zip"
    rep = pack(half, carry, max_values=32)  # series longer than 32 samples stay behind
    assert rep.done == [HEAD] and rep.resume == [] and rep.failed == []
    with pytest.raises(FileExistsError, match="overwrite"):
        pack(half, carry)
    dropped = read_meta(carry)["points"][HEAD]["attrs"]["carry_dropped"].split(", ")
    assert {"tau_series", "P_series", "strain", "time"} <= set(dropped) and "tau" not in dropped
    assert carry.stat().st_size < 30_000
    with zipfile.ZipFile(carry) as z:
        assert f"states/{HEAD}{FINAL_STATE}" in z.namelist()

    moved = tmp_path / "elsewhere" / "moved.zarr"
    moved.parent.mkdir()
    assert unpack(carry, moved).done == [HEAD]
    store = SweepStore.open(moved)
    assert "carried_from" in store.run_dataset(HEAD).attrs
    end_a, end_b = SweepStore.open(whole).final_state(HEAD), store.final_state(HEAD)
    assert end_a.step == end_b.step and end_a.integrator == end_b.integrator
    assert all(np.array_equal(getattr(end_a, f), getattr(end_b, f)) for f in ("positions", "diameters", "wall"))
    assert (end_a.Lx, end_a.Ly, end_a.strain, end_a.offset) == (end_b.Lx, end_b.Ly, end_b.strain, end_b.offset)
    rep = run_sweep(_sweep(), moved, workers=1)
    assert rep.ran == 1 and rep.done_before == 1
    assert store.run_dataset(TAIL).attrs["continued_from"] == HEAD
    assert _same_grid(_grid(whole), _grid(moved)) == []


def test_a_point_resumes_from_a_carried_checkpoint_bit_for_bit(whole, tmp_path):
    from rheosim.runtime.calibration import calibrated_simulation

    killed = tmp_path / "killed.zarr"  # the sweep killed while its head point ran
    store = SweepStore.create_or_open(killed, _sweep())
    sim = calibrated_simulation(parse_scene(store.by_key[HEAD].scene))
    sim.checkpoint_to = store.resume_path(HEAD)
    sim.run_scene()  # leaves its last checkpoint (steps before the end), as a kill after it would
    carry = tmp_path / "killed.carry.zip"
    rep = pack(killed, carry)
    assert rep.done == [] and rep.resume == [HEAD]

    moved = tmp_path / "moved.zarr"
    assert read_meta(carry)["points"] == {}
    assert unpack(carry, moved).resume == [HEAD]
    rep = run_sweep(_sweep(), moved, workers=1)
    assert rep.ran == 2
    attrs = SweepStore.open(moved).run_dataset(HEAD).attrs
    assert 0 < attrs["resumed_from_step"] < sim.state.step and attrs["resumed_from_step"] % 400 == 0
    # the point's cost counts both parts: more than its whole run time, of which this process ran a part
    assert attrs["wall_time_before_resume_s"] > 0 and attrs["wall_time_s"] >= attrs["run_wall_time_s"]
    assert attrs["cpu_time_s"] > attrs["cpu_time_before_resume_s"] > 0  # core-seconds, both parts
    assert _same_grid(_grid(whole), _grid(moved)) == []


def test_unpacking_writes_over_nothing_and_refuses_another_sweep(whole, tmp_path):
    carry = tmp_path / "whole.carry.zip"
    pack(whole, carry)
    before = _grid(whole)
    rep = unpack(carry, whole)
    assert sorted(rep.kept) == sorted([HEAD, TAIL]) and rep.done == []
    assert _same_grid(before, _grid(whole)) == []
    other = tmp_path / "other.zarr"
    SweepStore.create_or_open(other, _sweep(name="another"))
    with pytest.raises(StoreError, match="holds sweep 'another'.*unpack into a new path"):
        unpack(carry, other)


def test_the_command_line_packs_unpacks_and_refuses_to_write_over(whole, tmp_path):
    from typer.testing import CliRunner

    from rheosim.cli.main import app

    runner = CliRunner()
    carry = tmp_path / "c.zip"
    res = runner.invoke(app, ["carry", "pack", str(whole), str(carry)])
    assert res.exit_code == 0 and "2 done points, 0 failed points, 0 checkpoints" in res.output
    res = runner.invoke(app, ["carry", "pack", str(whole), str(carry)])
    assert res.exit_code == 2 and "overwrite" in res.output
    res = runner.invoke(app, ["carry", "unpack", str(carry), str(tmp_path / "new.zarr")])
    assert res.exit_code == 0 and "2 done points, 0 failed points and 0 checkpoints added" in res.output
    assert _same_grid(_grid(whole), _grid(tmp_path / "new.zarr")) == []
    res = runner.invoke(app, ["carry", "unpack", str(tmp_path / "none.zip"), str(tmp_path / "x.zarr")])
    assert res.exit_code == 2 and "no such carry file" in res.output
    (tmp_path / "junk.zip").write_text("not a zip")
    res = runner.invoke(app, ["carry", "unpack", str(tmp_path / "junk.zip"), str(tmp_path / "y.zarr")])
    assert res.exit_code == 2 and "not a carry file" in res.output and not (tmp_path / "y.zarr").exists()
    res = runner.invoke(app, ["carry", "pack", str(whole), str(tmp_path / "no" / "c.zip")])
    assert res.exit_code == 2 and "does not exist" in res.output
    res = runner.invoke(app, ["carry", "pack", str(whole), str(tmp_path / "z.zip"), "--max-values", "0"])
    assert res.exit_code == 2 and not (tmp_path / "z.zip").exists()


def test_a_failed_point_travels_failed_and_scalars_always_travel(whole, tmp_path):
    import xarray as xr

    broken = tmp_path / "broken.zarr"  # the tail point blew up
    shutil.copytree(whole, broken)
    shutil.rmtree(broken / "runs" / TAIL)
    (broken / "states" / f"{TAIL}{FINAL_STATE}").unlink()
    store = SweepStore.open(broken)
    store.commit(store.by_key[TAIL], None, {"message": "NaN in positions at step 7", "error_type": "SimulationError"},
                 extra=xr.Dataset({"diameters": (("disk",), np.ones(5))}))
    carry = tmp_path / "broken.zip"
    rep = pack(broken, carry, max_values=1)
    assert rep.done == [HEAD] and rep.failed == [TAIL]
    kept = read_meta(carry)["points"][HEAD]["data_vars"]
    assert {"tau", "P", "mu", "tau_err"} <= set(kept) and "tau_series" not in kept  # scalars travel at any limit
    moved = tmp_path / "moved.zarr"
    assert unpack(carry, moved).failed == [TAIL]
    st = SweepStore.open(moved).point_status(TAIL)
    assert st.state == "failed" and "NaN in positions" in st.message
    assert run_sweep(_sweep(), moved, workers=1).ran == 0  # failed points rerun only with retry_failed
    # a target's own failed point is kept, not replaced by a carried done one
    assert unpack(_packed(whole, tmp_path), moved).kept == [HEAD, TAIL]
    assert SweepStore.open(moved).point_status(TAIL).state == "failed"


def _packed(store, tmp_path):
    out = tmp_path / "packed.zip"
    pack(store, out, overwrite=True)
    return out


def test_a_damaged_carry_file_is_refused_before_anything_is_written(whole, tmp_path):
    carry = tmp_path / "c.zip"
    pack(whole, carry)
    meta = read_meta(carry)
    meta["resume"] = [TAIL]  # a checkpoint listed, its file absent
    damaged = tmp_path / "damaged.zip"
    with zipfile.ZipFile(damaged, "w") as z:
        z.writestr("carry.json", __import__("json").dumps(meta))
    with pytest.raises(StoreError, match="checkpoints listed but absent"):
        unpack(damaged, tmp_path / "t.zarr")
    assert not (tmp_path / "t.zarr").exists()


def test_a_checkpoint_without_its_cpu_time_leaves_the_point_s_cpu_time_unrecorded(tmp_path):
    """A checkpoint written before the CPU time was kept: the resumed point records no cpu_time_s
    (its core-seconds before the checkpoint are unknown) and says why, rather than counting only
    the part after it; its wall time still counts both parts."""
    import json

    from rheosim.runtime.calibration import calibrated_simulation

    killed = tmp_path / "old.zarr"
    store = SweepStore.create_or_open(killed, _sweep())
    sim = calibrated_simulation(parse_scene(store.by_key[HEAD].scene))
    sim.checkpoint_to = store.resume_path(HEAD)
    sim.run_scene()
    path = store.resume_path(HEAD)
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    del meta["cpu_seconds"]
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    run_sweep(_sweep(), killed, workers=1)
    attrs = SweepStore.open(killed).run_dataset(HEAD).attrs
    assert attrs["resumed_from_step"] > 0 and attrs["wall_time_before_resume_s"] > 0
    assert "cpu_time_s" not in attrs and "not recorded" in attrs["cpu_time_note"]
