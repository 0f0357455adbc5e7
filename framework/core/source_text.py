"""Text helpers of the composer: named-field filling, indentation, kernel references, and the
templates every loop shares (a disk's start-of-update state, the chunk's head)."""
from __future__ import annotations

import re
import textwrap

from rheosim.core.loop_interface import box_loads

_FIELD = re.compile(r"\{(\w+)\}")


def fill(template: str, values: dict[str, str]) -> str:
    """Replace ``{name}`` fields; unknown names are an error naming the field."""

    def sub(match: re.Match) -> str:
        key = match.group(1)
        if key not in values:
            raise KeyError(f"unknown template field {{{key}}}; known: {sorted(values)}")
        return values[key]

    return _FIELD.sub(sub, template)


def indent(code: str, level: int) -> str:
    """``code`` dedented, stripped of blank edges and indented by ``level`` levels."""
    code = textwrap.dedent(code).strip("\n")
    return textwrap.indent(code, "    " * level) if code else ""


def kernel_ref(func) -> tuple[str, str]:
    """(module, name) of a kernel, through Numba's dispatcher."""
    py = getattr(func, "py_func", func)
    return py.__module__, py.__name__


def step_plus(k: int, step: str = "step") -> str:
    return step if k == 0 else f"{step} + {k}"


# the start of each mobile disk's update in the step loops: its position and the force on it
DISK_STATE = "x = pos[i, 0]\ny = pos[i, 1]\nfx = force[i, 0]\nfy = force[i, 1]\niz = iz_all[i]"

# the start of every run_chunk: the cell and the shear state, unpacked from box (see Simulation)
CHUNK_HEAD = textwrap.indent("\n".join([
    "n = pos.shape[0]", box_loads("Lx", "Ly", "off", "strain", "band_half"),
    "inv_area = 1.0 / (Lx * 2.0 * band_half)", box_loads("V", "strain_build")]), "    ")



def chunk_scratch(cols) -> str:
    """The start of every run_chunk after its head: the status and step count, and the per-pair
    scratch of the fast force path: owner (the i of each listed pair), the pairs in range (``sel``:
    their i and j) and their dx, dy, d_ij, r^2 (``cols`` columns), the owners filled when the list is current."""
    return textwrap.indent(f"""status = 0
done = 0
npairs = start[n]
cap = max(npairs, 64)
owner = np.empty(cap, dtype=np.int64)
sel = np.empty((cap, 2), dtype=np.int64)
scratch = np.empty((cap, {cols}))
if nl[0] == 0:
    pair_owners(start, n, owner)""", "    ")
