"""The names a component's fragment may read, slot by slot: the contract of the generated loop.

A fragment may use Python's builtins, ``math`` and ``np``, the names it assigns itself, the names
of its slot below, its filled fields (``{acc0}``, ``{buf}``, ...) and the names its scene's boundary
provides (``Boundary.provides``). Any other name is refused when the source is generated, with a
message naming the component, the slot and the name: a typo surfaces there, not as a Numba
typing error at the first run.
"""
from __future__ import annotations

import ast
import builtins
import re
import textwrap

from rheosim.compose.plan import label
from rheosim.core.source_text import fill

# read everywhere in the step loop
COMMON = {"math", "np", "gdot", "dt", "Lx", "Ly", "off", "strain", "n_mobile", "step", "V", "band_half"}
_STATE = {"i", "x", "y", "fx", "fy", "iz"}
SLOT_NAMES: dict[str, set[str]] = {
    # observers
    "pair_code": {"i", "j", "dx", "dy", "r", "dij", "f", "fx", "fy", "w", "k", "reach", "pos", "diam"},
    "particle_code": _STATE | {"ux", "uy", "disk"},
    "finish_code": {"inv_area"},
    # integrators
    "displacement": _STATE | {"ddx", "ddy"},
    "corrector": _STATE | {"ddx", "ddy", "px", "py", "fx2", "fy2"},
    "error_code": {"i", "ddx", "ddy", "px", "py"},  # adaptive: sets e2 (rheosim.compose.substep_loop)
    "resolve_code": {"i", "j", "dx", "dy", "r", "dij", "ov", "izi", "izj"},  # sets si, sj (compose.collisions)
    "crossing_code": {"i", "j", "h0", "h1", "dij", "izi", "izj", "drel_dt", "e1"},  # sets ov (compose.collisions)
    "noise_update": {"ddx", "ddy"} | {f"{c}{k}" for c in "nxy" for k in range(8)} | {f"n{c}{k}" for c in "xy"
                                                                                        for k in range(8)},
}
# boundaries: each slot's extra names (read and write) beyond COMMON; a boundary's fragments may
# also read the names any of its own fragments assign (its state across slots: pressure_walls'
# p_wall, wall_load, band_frac) and the loop arguments its walls bring
_WALL_STEP = {"pos", "force", "delta", "ref_y", "wall_sign", "n", "maxd2", "max_step", "wall_layer", "status",
              "i", "x", "y", "ddx", "ddy", "d2"}
SLOT_NAMES.update({
    "image_next": {"off_next"},
    "box_advance": set(),
    "wall_motion": _WALL_STEP,
    "after_step": {"inv_area"},
    "chunk_init": {"box"},
    "chunk_end": {"box"},
})
BOUNDARY_SLOTS = ("image_next", "box_advance", "wall_motion", "after_step", "chunk_init", "chunk_end")
# the loop locals a fragment may assign (by slot); assigning another of PROTECTED is refused (an
# observer or integrator fragment may assign none of them, only names of its own)
PROTECTED = COMMON | {"off_next", "status", "maxd2", "inv_area", "box", "pos", "force", "delta", "ref_y", "done",
                      "n", "nsteps", "step0"}
SLOT_WRITES: dict[str, set[str]] = {
    "image_next": {"off_next"},
    "box_advance": {"off"},
    "wall_motion": {"status", "maxd2"},
    "after_step": {"Ly", "band_half", "inv_area", "V"},
    "chunk_init": set(),
    "chunk_end": set(),
}
_BUILTINS = set(dir(builtins))


class FragmentError(ValueError):
    """A component's fragment uses a name it may not read, or is not valid Python."""


def fill_fragment(template: str, values: dict[str, str], component, slot: str) -> str:
    """``template``'s ``{name}`` fields filled from ``values``; a field it does not have is a
    FragmentError naming the component, the slot and the field (a ``{bufff}`` typo)."""
    try:
        return fill(template, values)
    except KeyError as err:
        field = re.search(r"\{(\w+)\}", str(err)).group(1)
        raise FragmentError(f"{label(component)}: its {slot} fragment uses the field {{{field}}}, which is not "
                            f"one of its fields ({', '.join('{' + k + '}' for k in sorted(values))})") from None


def own_names(code: str | ast.AST) -> set[str]:
    """The names ``code`` (source or a parsed tree) assigns: its own variables."""
    tree = ast.parse(code) if isinstance(code, str) else code
    return {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}


def check_fragment(code: str, component, slot: str, extra: set[str] = frozenset(),
                   provided: set[str] = frozenset()) -> None:
    """Refuse ``code`` (the fragment of ``slot``, its fields filled) if it reads an undeclared name."""
    try:
        tree = ast.parse(code)
    except SyntaxError as err:
        raise FragmentError(f"{label(component)}: its {slot} fragment is not valid Python "
                            f"(line {err.lineno}: {err.msg}):\n{code}") from None
    assigned = own_names(tree)
    clobbered = sorted((assigned & PROTECTED) - SLOT_WRITES.get(slot, set()))
    if clobbered:
        may = sorted(SLOT_WRITES.get(slot, set()))
        raise FragmentError(
            f"{label(component)}: its {slot} fragment assigns {', '.join(map(repr, clobbered))}, a loop variable "
            f"it may not change there; a {slot} fragment may assign {', '.join(map(repr, may)) or 'no loop variable'}"
            " and names of its own (see docs/plugin-guide.md)")
    allowed = COMMON | SLOT_NAMES[slot] | set(extra) | set(provided) | assigned | _BUILTINS
    unknown = sorted({n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
                     - allowed)
    if unknown:
        raise FragmentError(
            f"{label(component)}: its {slot} fragment reads {', '.join(map(repr, unknown))}, which the loop "
            f"does not provide there; a {slot} fragment may read {', '.join(sorted(SLOT_NAMES[slot] | COMMON))}"
            + (f", the boundary's {', '.join(sorted(provided))}" if provided else "")
            + " and the names it assigns itself (see docs/plugin-guide.md)")


def must_set_fragment(component, slot: str, must_set: dict[str, str], where: str) -> str:
    """The component's ``slot`` code, dedented and checked (``check_fragment``), refused unless it
    assigns every name of ``must_set`` (name -> what it means, for the message); returned with a
    comment line naming its component and slot. ``where`` is the module whose docstring says more."""
    code = textwrap.dedent(getattr(component, slot)).strip("\n")
    check_fragment(code, component, slot)
    missing = sorted(set(must_set) - own_names(code))
    if missing:
        raise FragmentError(f"{label(component)}: its {slot} fragment must set {' and '.join(missing)}, "
                            f"{'; '.join(must_set[n] for n in missing)} (see {where})")
    return f"# {label(component)}: {slot}\n{code}"
