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


# the start of a force pass: every disk's force zeroed (n = pos.shape[0])
ZERO_FORCES = "for i in range(n):\n    force[i, 0] = 0.0\n    force[i, 1] = 0.0"

# the start of disk i's row of the pair list: its coordinates and diameter, read once for the row
ROW_START = "xi = pos[i, 0]\nyi = pos[i, 1]\ndi = diam[i]"

# ... and, for the passes that sum the row's forces as they go, the row's running sums zeroed
ROW_SUMS_START = ROW_START + "\nfxi = 0.0\nfyi = 0.0"


def pair_separation(mi: str, xj: str, yj: str, dj: str) -> str:
    """A listed pair seen from disk i (``xi``, ``yi``, ``di`` in scope) with partner coordinates
    ``xj``, ``yj`` and diameter ``dj`` (index expressions): the boundary's minimum image ``mi`` of
    the separation (dx, dy), and d_ij."""
    return f"dx, dy = {mi}(xi - {xj}, yi - {yj}, Lx, Ly, off)\ndij = 0.5 * (di + {dj})"


def pair_geometry(mi: str, xj: str, yj: str, dj: str, rmin: str = "rmin") -> str:
    """:func:`pair_separation`, then the distance r and the smallest r / d_ij so far in ``rmin``."""
    return (f"{pair_separation(mi, xj, yj, dj)}\n"
            f"r = math.sqrt(dx * dx + dy * dy)\nif r < {rmin} * dij:\n    {rmin} = r / dij")


def gather_pair(slot: str, hit: str, extra: str = "") -> str:
    """Keep pair (i, j) at separation (dx, dy), d_ij, in the fast passes' list of pairs in range:
    written always at ``slot`` (``sel``: i and j; ``scratch``: dx, dy, d_ij, r^2), kept by
    advancing ``m`` on ``hit`` (an int expression of r2, dij and rc = dij + reach): no branch to
    mispredict. ``extra``: lines after the scratch row (the gap history's)."""
    extra = "\n" + extra.strip("\n") if extra.strip() else ""
    return (f"rc = dij + reach\nr2 = dx * dx + dy * dy\nsel[{slot}, 0] = i\nsel[{slot}, 1] = j\n"
            f"scratch[{slot}, 0] = dx\nscratch[{slot}, 1] = dy\nscratch[{slot}, 2] = dij\n"
            f"scratch[{slot}, 3] = r2{extra}\nm += {hit}")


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


def list_adoption(scratch_cols: int, strain: str, grow: str = "", after_owners: str = "", after_refs: str = "") -> str:
    """Adopting a freshly built list (``count`` pairs in ``start``/``nbr``): the pair arrays grown
    to hold it, its owners, the strain of the build (``strain``, an expression) and every disk's
    displacement record reset to the build. ``grow``, ``after_owners``, ``after_refs``: text
    appended to the arrays' growth, after the owners and after the records (the rebuild at a
    step's start adds the second list, the history reset and the strips; the collision step's
    in-step rebuild adds nothing)."""
    return f"""if count > owner.size:
    cap = count + count // 4 + 64
    owner = np.empty(cap, dtype=np.int64)
    sel = np.empty((cap, 2), dtype=np.int64)
    scratch = np.empty((cap, {scratch_cols})){grow}
pair_owners(start, n, owner)
npairs = count{after_owners}
strain_build = {strain}
for i in range(n):
    delta[i, 0] = 0.0
    delta[i, 1] = 0.0
    ref_y[i] = pos[i, 1]{after_refs}"""
