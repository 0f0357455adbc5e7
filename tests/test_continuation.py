"""Continuation along a sweep axis (SweepSpec.continuation): each point of a Pe chain starts
from its neighbour's committed final state. The results do not depend on scheduling (one
process, a pool, an interrupted and resumed sweep: the same bits), the provenance is recorded,
and a continued point reaches the fresh start's steady state within errors."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from rheosim.scene.specs import SpecError
from rheosim.results.store import SweepStore
from rheosim.scene.sweep import expand, parse_sweep
from rheosim.sweeps.runner import run_sweep

PES = [3.0, 1.0, 0.3]


def _sweep(continuation=True, seeds=(1,), eq=None):
    spec = {"name": "chain",
            "base": {"system": {"n": 160, "phi": 0.72, "kT": 1.0, "Pe": 1.0, "seed": 1},
                     "potentials": [{"kind": "harmonic", "kn": 2000.0}], "noise": {"kind": "brownian"},
                     "observers": [{"kind": "stress", "every": 20}],
                     "run": {"equilibration_strain": 0.5, "strain": 6.0, "chunk": 20000}},
            "grid": {"system.seed": list(seeds), "system.Pe": PES}}
    if continuation:
        spec["continuation"] = {"axis": "system.Pe", "order": "descending"}
        if eq is not None:
            spec["continuation"]["equilibration_strain"] = eq
    return parse_sweep(spec)


def _values(path, names=("tau", "P", "mu", "steps")):
    ds = SweepStore.open(path).dataset()
    return {n: ds[n].values.copy() for n in names}


def test_chains_and_refusals():
    sw = _sweep(seeds=(1, 2))
    preds = sw.predecessors(expand(sw))
    assert sum(v is None for v in preds.values()) == 2  # one head per seed: Pe = 3
    by = {k: v for k, v in preds.items()}
    assert by["system=brownian__seed=1__Pe=1"] == "system=brownian__seed=1__Pe=3"
    assert by["system=brownian__seed=2__Pe=0.3"] == "system=brownian__seed=2__Pe=1"
    assert _sweep(continuation=False).digest() != sw.digest()
    base = _sweep().model_dump()
    with pytest.raises(SpecError, match="continuation.axis: 'system.phi' is not a grid path"):
        parse_sweep({**base, "continuation": {"axis": "system.phi"}})
    with pytest.raises(SpecError, match="changes the packing"):
        parse_sweep({**base, "grid": {"system.phi": [0.7, 0.72]}, "continuation": {"axis": "system.phi"}})


def test_digest_of_a_sweep_without_continuation_is_unchanged():
    """Stores made before continuation existed still resume (their digest did not move)."""
    import hashlib
    import json

    sw = _sweep(continuation=False)
    old = hashlib.sha256(json.dumps(sw.model_dump(mode="json", exclude={"retry_failed", "continuation"}))
                         .encode()).hexdigest()[:16]
    assert sw.digest() == old


@pytest.fixture(scope="module")
def serial_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("cont") / "serial.zarr"
    rep = run_sweep(_sweep(), path, workers=1)
    assert rep.ran == 3 and not rep.failed
    return path


def test_provenance_is_recorded(serial_store):
    store = SweepStore.open(serial_store)
    head = store.run_dataset("system=brownian__seed=1__Pe=3").attrs
    mid = store.run_dataset("system=brownian__seed=1__Pe=1").attrs
    assert head["start"] == "fresh" and "continued_from" not in head
    assert mid["start"] == "continued" and mid["continued_from"] == "system=brownian__seed=1__Pe=3"
    # it started where its predecessor ended
    end = store.final_state("system=brownian__seed=1__Pe=3")
    assert mid["continued_from_step"] == end.step > 0
    assert store.final_state("system=brownian__seed=1__Pe=1").step > end.step


def test_same_bits_in_a_pool_and_after_an_interruption(serial_store, tmp_path):
    pooled = tmp_path / "pool.zarr"
    run_sweep(_sweep(), pooled, workers=2)
    a, b = _values(serial_store), _values(pooled)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    # interrupted after the first two points: the last one's run group gone, then resumed
    resumed = tmp_path / "resumed.zarr"
    shutil.copytree(serial_store, resumed)
    shutil.rmtree(resumed / "runs" / "system=brownian__seed=1__Pe=0.3")
    rep = run_sweep(_sweep(), resumed, workers=1)
    assert rep.ran == 1 and rep.done_before == 2
    c = _values(resumed)
    assert all(np.array_equal(a[k], c[k], equal_nan=True) for k in a)


@pytest.mark.parametrize("eq", [None, 0.1])
def test_a_continued_point_reaches_the_fresh_steady_state(serial_store, tmp_path, eq):
    """With the scene's 0.5 strain of equilibration, and with 0.1 (continuation.equilibration_strain)."""
    fresh = tmp_path / "fresh.zarr"
    run_sweep(_sweep(continuation=False), fresh, workers=1)
    if eq is not None:
        serial_store = tmp_path / "short.zarr"
        run_sweep(_sweep(eq=eq), serial_store, workers=1)
        attrs = SweepStore.open(serial_store).run_dataset("system=brownian__seed=1__Pe=0.3").attrs
        assert attrs["equilibration_strain"] == eq and attrs["start"] == "continued"
        assert attrs["continuation_warning"] == ""
    cont, new = SweepStore.open(serial_store).dataset(), SweepStore.open(fresh).dataset()
    for name in ("tau", "P"):
        x, y = cont[name].values.ravel(), new[name].values.ravel()
        ex, ey = cont[f"{name}_err"].values.ravel(), new[f"{name}_err"].values.ravel()
        z = (x - y) / np.hypot(ex, ey)
        assert np.all(np.abs(z) < 3.0), (name, x, y, z)
        assert np.all(ex / x < 0.1)  # the comparison resolves 10 % differences at least
    # the chain heads are the same runs: identical bits
    assert cont["P"].sel(Pe=3.0).values.item() == new["P"].sel(Pe=3.0).values.item()


def test_full_mode_pe_scans_continue_and_stop_at_their_target():
    from rheosim.recipes import shared

    for key, sw in shared.brownian_pair("full").items():
        assert sw.continuation.axis == "system.Pe" and sw.continuation.order == "descending"
        assert sw.base["precision"]["rel_error"] == 0.02 and sw.base["run"]["strain"] == 4.0
    for mode in ("quick", "smoke"):  # these keep fresh starts and fixed strains
        for sw in shared.brownian_pair(mode).values():
            assert sw.continuation is None and "precision" not in sw.base


def test_a_second_process_leaves_a_chain_held_elsewhere_alone(serial_store, tmp_path):
    """Two sweep processes on one store. While another live process holds a chain's head, a second
    runner starts none of the chain (its middle point would otherwise begin afresh: its result
    would depend on the scheduling); once the head is committed the chain runs continued and
    ends with the bits of the sweep run in one process."""
    import json
    import subprocess
    import sys

    path = tmp_path / "two.zarr"
    store = SweepStore.create_or_open(path, _sweep())
    head, mid, tail = (f"system=brownian__seed=1__Pe={pe:g}" for pe in PES)
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        claim = {"host": __import__("socket").gethostname(), "pid": other.pid, "started": 0.0, "token": "x"}
        store._claim_path(head).write_text(json.dumps(claim))
        rep = run_sweep(_sweep(), path, workers=1)
        assert rep.ran == 0 and sorted(rep.skipped) == sorted([mid, tail])
        states = {st.key: st.state for st in store.statuses()}
        assert states == {head: "running", mid: "pending", tail: "pending"}
    finally:
        other.kill()
        other.wait()
    # the holder is gone (its claim abandoned): the whole chain runs here, continued
    rep = run_sweep(_sweep(), path, workers=1)
    assert rep.ran == 3
    assert store.run_dataset(tail).attrs["continued_from"] == mid
    a, b = _values(serial_store), _values(path)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
