"""The loop interface (rheosim.core.loop_interface): box fields by name, stop codes from one table."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from rheosim.core.loop_interface import FATAL, STOPS, Box, Stop, box_loads, box_stores, new_box
from rheosim.runtime.stops import STATUS_MESSAGES

ROOT = Path(__file__).resolve().parents[1]


def test_new_box_places_each_field_at_its_index():
    values = {f.name: 10.0 + int(f) for f in Box}
    box = new_box(**values)
    assert box.shape == (len(Box),)
    assert all(box[f] == 10.0 + int(f) for f in Box)
    with pytest.raises(ValueError, match="missing"):
        new_box(Lx=1.0)
    with pytest.raises(ValueError, match="unknown"):
        new_box(**values, Lz=1.0)


def test_box_text_round_trips_through_the_loop_locals():
    """The generated unpack and store lines, executed, read and write the named fields."""
    box = new_box(**{f.name: float(int(f)) for f in Box})
    ns = {"box": box}
    exec(box_loads(*(f.name for f in Box)), ns)
    assert all(ns[f.name] == float(int(f)) for f in Box)
    ns["Ly"], ns["V"] = 42.0, -1.0
    exec(box_stores("Ly", "V"), ns)
    assert box[Box.Ly] == 42.0 and box[Box.V] == -1.0 and box[Box.off] == 2.0
    rows = np.zeros((2, len(Box)))
    ns = {"box": rows, "s": 1, "strain": 3.5}
    exec(box_stores("strain", row="s"), ns)
    assert rows[1, Box.strain] == 3.5 and rows[0, Box.strain] == 0.0


def test_every_stop_has_a_message_and_a_raiser():
    assert set(STOPS) == set(Stop) - {Stop.OK}
    assert set(STATUS_MESSAGES) == set(FATAL) == set(range(2, 9))
    assert all(info.raised_by and info.summary for info in STOPS.values())


def _sources():
    for folder in ("framework", "plugins"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if path.name != "loop_interface.py":
                yield path, path.read_text()


def test_no_bare_box_index_or_status_code_in_the_sources():
    """The box is indexed and the status set only through rheosim.core.loop_interface."""
    bare_box = re.compile(r"\bbox\[(?:s, )?\d\]")
    bare_status = re.compile(r"^\s*status = [1-9]\s*$|ctl\[1\] = \d\.0", re.M)
    found = [f"{p.relative_to(ROOT)}: {m.group(0).strip()}" for p, text in _sources()
             for rx in (bare_box, bare_status) for m in rx.finditer(text)]
    assert not found, found


def _boundary_plan(**fragments):
    """A Plan whose boundary is Lees-Edwards with the given fragments replaced."""
    from rheosim.compose.plan import Plan
    from rheosim.scene.specs import parse_scene

    spec = parse_scene({"system": {"n": 16, "phi": 0.5, "Pe": 1.0, "seed": 1},
                        "potentials": [{"kind": "harmonic", "kn": 100.0}], "run": {"steps": 10}})
    cls = type(spec.boundary)
    odd = type("OddBoundary", (cls,), {"__module__": __name__, **fragments})
    b = odd.model_construct(**spec.boundary.model_dump())
    return Plan(list(spec.potentials), None, b, spec.integrator, list(spec.observers))


def test_boundary_fragments_are_checked_like_the_others():
    from rheosim.compose.boundaries import boundary_code
    from rheosim.compose.names import FragmentError

    boundary_code(_boundary_plan())  # Lees-Edwards as it is
    with pytest.raises(FragmentError, match=r"box_advance fragment reads 'strainn'"):
        boundary_code(_boundary_plan(box_advance="off = strainn * Ly"))
    with pytest.raises(FragmentError, match=r"after_step fragment assigns 'Lx'.*may assign 'Ly', 'V', 'band_half'"):
        boundary_code(_boundary_plan(after_step="Lx = 2.0 * Lx"))
    with pytest.raises(FragmentError, match=r"image_next fragment assigns 'status'"):
        boundary_code(_boundary_plan(image_next="off_next = off\nstatus = 2"))
    # a name one fragment assigns is the boundary's own state, readable by its other fragments
    boundary_code(_boundary_plan(chunk_init="twice = 2.0", box_advance="off = off + twice * 0.0"))


def test_shared_loop_pieces_are_written_once():
    """The pair force, the move's bound, the displacement record and the skin criterion are
    written in rheosim.core.loop_pieces only: no loop variant or boundary spells them out again."""
    spelled = {"pair force": re.compile(r"\bfr = f / r\b"),
               "move bound": re.compile(r"< max_step and abs\(ddy\)"),
               "displacement record": re.compile(r"gdot \* ref_y\["),
               "skin criterion": re.compile(r"r_list \* \(1\.0 - sigma_min\(")}
    found = [f"{p.relative_to(ROOT)}: {what}" for p, text in _sources() if p.name != "loop_pieces.py"
             for what, rx in spelled.items() if rx.search(text)]
    assert not found, found
