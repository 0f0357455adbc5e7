"""The capability table (rheosim.core.capabilities): every refusal of a loop mode comes from it, is
triggered by what a component declares, and names the component."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from rheosim.core.capabilities import FEATURES, REFUSES, features, refusal, refused_text, refuses
from rheosim.core.registry import components, load_plugins

ROOT = Path(__file__).resolve().parents[1]


def test_every_refused_feature_is_declared_and_says_who():
    for mode, table in REFUSES.items():
        for feature, why in table.items():
            assert feature in FEATURES, (mode, feature)
            msg = refusal(mode, {feature: "integrator 'x'"})
            assert msg and ("integrator 'x'" in msg or "{who}" not in why), (mode, feature, msg)
        assert refusal(mode, {}) is None
        assert refused_text(mode)


def test_features_come_from_declarations_not_names():
    """A renamed copy of a built-in component brings the same features."""
    load_plugins()
    integ, bnd = components("integrator"), components("boundary")
    heun, walls = integ["heun"](), bnd["pressure_walls"](pressure=1.0)
    twin_i = type("TwinHeun", (type(heun),), {})()
    twin_b = type("TwinWalls", (type(walls),), {}).model_construct(**walls.model_dump())
    f1, f2 = features(heun, walls), features(twin_i, twin_b)
    assert set(f1) == set(f2) == {"two_stage", "walls", "moving_walls", "aperiodic_y"}
    assert "adaptive" in features(integ["adaptive_heun"](tolerance=1e-3))
    assert features(integ["euler_maruyama"](), bnd["lees_edwards"]()) == {}


@pytest.mark.parametrize("mode, feature", [("near", "two_stage"), ("parallel", "moving_walls"),
                                           ("cuda", "walls"), ("cuda_large", "gap_check"),
                                           ("cuda_large", "moving_walls"), ("sort", "adaptive")])
def test_table_refusals_hold_through_implications(mode, feature):
    assert refuses(mode, feature)


def test_no_check_branches_on_a_component_name():
    """The modes' checks read the table, not component kinds (no `.kind ==` or `kind in (` tests)."""
    files = ["framework/compose/near.py", "framework/compose/parallel.py", "framework/compose/sort.py",
             "framework/gpu/backend.py", "framework/gpu/large.py", "framework/runtime/parallel_mode.py",
             "framework/geometry/spatial_sort.py", "framework/compose/boundaries.py", "framework/core/capabilities.py"]
    rx = re.compile(r"\.kind\s*(==|!=|in\s*\()")
    found = [f for f in files if rx.search((ROOT / f).read_text())]
    assert not found, found
