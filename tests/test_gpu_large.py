"""The large path of the CUDA backend (one system over many blocks, a device cell list, the disks
reordered by cell on the device: rheosim.gpu.large) against the CPU, in the CUDA simulator
(NUMBA_ENABLE_CUDASIM=1, in a subprocess, tests/gpu_checks/large.py, with LARGE_MIN_N = 0 so that
tiny systems take it): the device list holds exactly the CPU builder's pairs on sheared states
(mapped back to the disks' ids); 200 sheared Brownian Euler-Maruyama steps of 64 disks in 4 x 4
cells (20 list rebuilds, the Lees-Edwards offset wrapping) give the CPU loop's positions and
samples (measured: 5e-17 and 8e-16 relative; required: 1e-10), and so do 40 steps of
Leimkuhler-Matthews and, unsorted, of the athermal entropic analogue without observers (2e-18,
1e-16); two grids give the same run bit for bit; a blow-up stops both at the same step; what the
path cannot run is refused, naming the field."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Literal

import pytest

pytest.importorskip("numba.cuda")

from rheosim.core.components import Observer
from rheosim.gpu.large import large_unsupported
from rheosim.gpu.large_source import combine_rules
from rheosim.plugins.boundaries.lees_edwards import LeesEdwards
from rheosim.plugins.observers.contacts import Contacts
from rheosim.plugins.observers.stress import Stress

CHECKS = Path(__file__).parent / "gpu_checks" / "large.py"
STEPS = 1000 if os.environ.get("RHEOSIM_FULL") == "1" else 200  # of the agreement case (the 1000 in full)


@pytest.fixture(scope="module")
def measured():
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    proc = subprocess.run([sys.executable, str(CHECKS), str(STEPS)], capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_device_cell_list_holds_exactly_the_cpu_builders_pairs(measured):
    r = measured["lists"]
    assert min(r["cells"]) >= 4, r
    assert r["same"] == [True, True, True], r
    assert all(got == want > 0 for got, want, _ in r["pairs"]), r
    assert len({off for _, _, off in r["pairs"]}) == 3, r  # three offsets, 0 and either sign
    assert r["sorted"] and r["rows_equal"] and r["rows_without_repeats"], r  # built sorted, mapped to ids
    width, longest, same = r["grown"]  # from rows of width 2: widened to hold the longest, the same list
    assert width >= longest > 2 and same, r


def test_the_large_path_agrees_with_the_cpu_loop_through_rebuilds_and_image_crossings(measured):
    r = measured["agreement"]
    assert r["step"] == [STEPS, STEPS] and min(r["cells"]) >= 4, r
    assert r["builds"][0] == r["builds"][1] >= 2, r
    assert r["strain"] * r["Ly"] > r["Lx"], r  # the offset wrapped past +-Lx/2 at least once
    assert r["pos"] <= 1e-10 and r["offset"] <= 1e-12, r
    assert r["order"] == [True, True], r  # the disks were reordered by cell on the device
    assert r["stress_rows"] == [-(-STEPS // 5)] * 2 and r["contacts_rows"] == [-(-STEPS // 7)] * 2, r
    assert r["stress"] <= 1e-10 and r["contacts"] <= 1e-10, r


@pytest.mark.parametrize("case", ["lm", "athermal"])
def test_leimkuhler_matthews_and_the_athermal_analogue_without_observers_agree_too(measured, case):
    r = measured[case]
    assert r["step"] == [40, 40] and r["builds"][1] >= 2, r
    assert r["pos"] <= 1e-10 and r["offset"] <= 1e-12, r
    assert ("stress_rows" in r) == (case == "lm"), r
    assert r["order"] == [True, case == "lm"], r  # the athermal case runs unsorted


def test_at_its_real_threshold_the_large_path_is_taken_and_lists_exactly_the_cpu_pairs(measured):
    """Issue 22 item 6: the large path at LARGE_MIN_N = 4096 disks, not forced: taken there and not
    one disk below, and its device list (9154 pairs) the CPU builder's exactly. Only the list: a
    step of 4096 disks costs about 21 s in the simulator (measured), so the runs are of 64."""
    r = measured["threshold"]
    assert r["n"] == 4096 and r["paths"] == ["LargeLoop", "GpuLoop"], r
    assert r["same"] and r["pairs"][0] == r["pairs"][1] > 4000, r


def test_the_large_path_does_not_depend_on_its_grid(measured):
    r = measured["grids"]
    assert r["equal"] and r["builds"][0] == r["builds"][1] >= 2 and r["rows"] == 8, r


def test_a_blow_up_stops_the_cpu_loop_and_the_large_path_at_the_same_step(measured):
    cpu, gpu = measured["blowup"]
    assert cpu is not None and cpu == gpu


def test_too_few_cells_for_the_large_path_are_refused(measured):
    assert measured["refusal"].startswith('run.backend = "cuda": the large path needs at least 3 x 3 cells'), measured
    assert "this cell has 2 x 2" in measured["refusal"]


def test_a_large_system_is_not_run_in_an_ensemble(measured):
    assert measured["ensemble"].startswith("a system on the CUDA backend's large path"), measured


def test_the_accumulators_combine_rules_are_read_from_the_pair_fragments():
    assert combine_rules(["a", "b", "c"], Stress.pair_code.format(acc0="a", acc1="b", acc2="c")) == ["sum"] * 3
    assert combine_rules(["a", "b", "c"], Contacts.pair_code.format(acc0="a", acc1="b", acc2="c")) == ["sum", "max", "sum"]
    assert combine_rules(["a"], "a = max(a, r)") is None
    assert combine_rules(["a"], "a += 1.0\nif r > a:\n    a = r") is None  # summed and maximized


class _Smallest(Observer):
    """An observer whose accumulator is a running minimum (not combinable by the large path)."""

    kind: Literal["smallest_gap"] = "smallest_gap"
    n_accumulators = 1
    pair_code = "{acc0} = min({acc0}, r - dij)\n"
    finish_code = "{buf}[{row}, 0] = {acc0}\n"


def test_an_observer_the_large_path_cannot_combine_is_refused_naming_it():
    spec = SimpleNamespace(boundary=LeesEdwards(), observers=[Stress(), _Smallest()])
    why = large_unsupported(spec)
    assert why is not None and why.startswith("observer 'smallest_gap': the large path combines"), why
    assert large_unsupported(SimpleNamespace(boundary=LeesEdwards(), observers=[Stress(), Contacts()])) is None
