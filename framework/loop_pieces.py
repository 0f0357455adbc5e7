"""The pieces of loop text every loop variant shares, each written once: the pair force, the
blow-up bound of a move, the list's displacement record (advection relative to the affine flow)
and the skin criterion. The serial, near-list, parallel, adaptive, GPU one-block and GPU large
loops and the wall boundaries assemble their text from these, so a fix made here reaches all.
Index expressions are parameters (``"i"``, or ``"s, i"`` for the GPU's per-system arrays)."""
from __future__ import annotations


def pair_force(force_expr: str) -> str:
    """The force of a pair at separation (dx, dy), distance r: ``f`` along the line of centres
    [E/d], and its components ``fx``, ``fy`` on the first disk."""
    return f"f = {force_expr}\nfr = f / r\nfx = fr * dx\nfy = fr * dy"


# a move (ddx, ddy) of a disk at height y stays within run.max_step relative to the affine flow
MOVE_IN_BOUNDS = "abs(ddx - gdot * y * dt) < max_step and abs(ddy) < max_step"


def record_displacement_x(index: str = "i") -> str:
    """Add the move ddx to the disk's x displacement since the list build, relative to the affine
    motion of its height at the build (``ref_y``): the line of a wall disk, which moves in x only."""
    return f"delta[{index}, 0] += {_move_x(index)}"


def record_displacement(index: str = "i") -> str:
    """Add the move (ddx, ddy) to the disk's displacement since the list build, relative to the
    affine motion of its height at the build (``ref_y``)."""
    return f"{record_displacement_x(index)}\ndelta[{index}, 1] += ddy"


def _move_x(index: str) -> str:
    """The move in x relative to the affine flow at the disk's build-time height."""
    return f"ddx - gdot * ref_y[{index}] * dt"


def advected_x(index: str = "i") -> str:
    """The x displacement the move would give (a predictor's look-ahead), as an expression."""
    return f"delta[{index}, 0] + {_move_x(index)}"


def skin_margin(maxd2: str = "maxd2", strain: str = "strain", build: str = "strain_build") -> str:
    """How far the list's pairs may have come: 2 max|delta| + r_list (1 - sigma_min(strain since
    the build)); the list serves while this stays below the skin."""
    return f"2.0 * math.sqrt({maxd2}) + r_list * (1.0 - sigma_min({strain} - {build}))"


def skin_covers(maxd2: str = "maxd2", strain: str = "strain", build: str = "strain_build") -> str:
    """The condition under which the list still serves."""
    return f"{skin_margin(maxd2, strain, build)} < skin"


def skin_spent(maxd2: str = "maxd2", strain: str = "strain", build: str = "strain_build") -> str:
    """The condition under which the list must be rebuilt."""
    return f"{skin_margin(maxd2, strain, build)} >= skin"
