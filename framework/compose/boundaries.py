"""The boundary's part of the step loop: its declared fragments (``Boundary.image_next``,
``box_advance``, ``wall_motion``, ``after_step``, ``chunk_init``, ``chunk_end``), each headed by a
comment naming the boundary."""
from __future__ import annotations

import textwrap
from dataclasses import dataclass

from rheosim.core.capabilities import features, refusal
from rheosim.compose.names import BOUNDARY_SLOTS, check_fragment, fill_fragment, own_names
from rheosim.compose.plan import label
from rheosim.core.source_text import indent


@dataclass
class BoundaryCode:
    off_next: str
    box_code: str
    walls_code: str
    wall_update: str
    wall_init: str
    wall_end: str


def boundary_code(plan) -> BoundaryCode:
    b = plan.boundary
    why = refusal("adaptive_loop", features(boundary=b, potentials=plan.potentials)) if plan.adaptive else None
    if plan.collisions and not why:
        why = refusal("collision_step", features(boundary=b, potentials=plan.potentials))
    if why:
        raise ValueError(why)

    texts = {slot: fill_fragment(textwrap.dedent(getattr(b, slot)).strip("\n"), {"wrap": plan.wrap}, b, slot)
             for slot in BOUNDARY_SLOTS}
    own = set().union(*(own_names(t) for t in texts.values() if t.strip()))
    for slot, text in texts.items():
        if text.strip():
            check_fragment(text, b, slot, extra=own | {plan.wrap} | {a.name for a in plan.args},
                           provided=set(b.provides))

    def frag(slot: str) -> str:
        text = texts[slot]
        return f"# {label(b)}: {slot}\n" + text if text.strip() else ""

    def chunk_level(slot: str) -> str:  # appended to a line of the chunk's head or end
        text = frag(slot)
        return "\n" + indent(text, 1) if text else ""

    return BoundaryCode(off_next=frag("image_next"), box_code=frag("box_advance"), walls_code=frag("wall_motion"),
                        wall_update=frag("after_step"), wall_init=chunk_level("chunk_init"),
                        wall_end=chunk_level("chunk_end"))
