"""Initial states: random polydisperse packings of disks, periodic or between rough walls.

Units: lengths in the mean diameter d = 1 (diameters are drawn in [dmin, dmax], default
[0.5, 1.5]). Positions are measured from the cell's centre, so x is in [-Lx/2, Lx/2) and the
mid-plane is y = 0.

Protocol. Disks are placed uniformly at random and their diameters are grown to full size in
stages (area fraction 0.5 phi ... phi, the steps shrinking towards phi). After each stage the
overlaps are relaxed by FIRE minimisation of the soft harmonic energy
E = sum_pairs (d_ij - r_ij)^2 / 2 (unit stiffness and mass) with a cell list, until the
largest relative overlap (d_ij - r_ij)/d_ij, d_ij = (d_i + d_j)/2, is below ``max_overlap``.
Everything is deterministic: the same arguments give bitwise the same Packing on one machine.

Above random close packing (phi_J ~ 0.84-0.85 in 2D for this size law) the disks jam with
finite overlaps; the builder then raises a ValueError naming phi.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
from rheosim.geometry.fire import MAX_STEPS, relax

__all__ = ["Packing", "draw_diameters", "periodic_packing", "wall_packing"]

PHI_MAX = 0.9

_WALL_GAP = 0.2


@dataclass(frozen=True, eq=False)
class Packing:
    """A packing of disks (lengths in d = 1; arrays are read-only).

    positions: (n_total, 2) centres, x in [-Lx/2, Lx/2), y from the mid-plane.
    diameters: (n_total,).
    wall: (n_total,) int8, 0 mobile, +1 top-wall disk, -1 bottom-wall disk. Mobile disks first.
    Lx, Ly: cell size; for walls Ly is the distance between the wall planes y = +-Ly/2 on which
        the innermost wall disks' centres lie.
    area: the area over which phi is counted: Lx*Ly (periodic), or for walls the part of the
        band |y| < Ly/2 not covered by wall disks, Lx*Ly - sum_inner_row pi d_w^2/8.
    phi: achieved area fraction of the mobile disks, sum_mobile pi d_i^2/4 / area.
    """

    positions: np.ndarray
    diameters: np.ndarray
    wall: np.ndarray
    Lx: float
    Ly: float
    area: float
    phi: float

    @property
    def n_mobile(self) -> int:
        """Number of mobile disks."""
        return int(np.count_nonzero(self.wall == 0))


# ----------------------------------------------------------------------------- validation


def _check_int(name, value, lo):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}: must be an integer, got {value!r}")
    if value < lo:
        raise ValueError(f"{name}: must be >= {lo}, got {value}")
    return int(value)


def _check_real(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name}: must be a finite real number, got {value!r}")
    return float(value)


def _check_sizes(dmin, dmax):
    dmin = _check_real("dmin", dmin)
    dmax = _check_real("dmax", dmax)
    if dmin <= 0.0:
        raise ValueError(f"dmin: must be > 0, got {dmin}")
    if dmin > dmax:
        raise ValueError(f"dmin: must be <= dmax, got dmin={dmin} > dmax={dmax}")
    return dmin, dmax


def _check_common(n, phi, seed, dmin, dmax, aspect, max_overlap):
    n = _check_int("n", n, 2)
    phi = _check_real("phi", phi)
    if not 0.0 < phi < PHI_MAX:
        raise ValueError(f"phi: must lie in (0, {PHI_MAX}), got {phi}")
    seed = _check_int("seed", seed, 0)
    dmin, dmax = _check_sizes(dmin, dmax)
    aspect = _check_real("aspect", aspect)
    if aspect <= 0.0:
        raise ValueError(f"aspect: must be > 0, got {aspect}")
    max_overlap = _check_real("max_overlap", max_overlap)
    if not 0.0 < max_overlap < 1.0:
        raise ValueError(f"max_overlap: must lie in (0, 1), got {max_overlap}")
    return n, phi, seed, dmin, dmax, aspect, max_overlap


SIZE_SAMPLING = ("stratified", "independent")


def draw_diameters(n: int, rng: np.random.Generator, dmin: float = 0.5, dmax: float = 1.5,
                   sizes: str = "stratified") -> np.ndarray:
    """Draw n diameters, each uniform in [dmin, dmax] (units of the mean diameter d).

    ``"independent"``: n independent draws; the sample's mean diameter then scatters by
    (dmax - dmin)/sqrt(12 n) around 1 (2 % at n = 200), and with it every stress in units of d.
    ``"stratified"`` (default): one draw in each of n equal slices of [dmin, dmax], in random
    order (Latin-hypercube sampling): each d_i is still uniform, but the sample's moments match the
    distribution's to O(1/n) (mean within (dmax - dmin)/sqrt(12 n^3)), so seeds differ in their
    arrangement and noise, not in their size distribution.
    """
    n = _check_int("n", n, 0)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng: must be a numpy.random.Generator, got {type(rng).__name__}")
    dmin, dmax = _check_sizes(dmin, dmax)
    if sizes == "independent":
        return rng.uniform(dmin, dmax, n)
    if sizes != "stratified":
        raise ValueError(f"sizes: must be one of {SIZE_SAMPLING}, got {sizes!r}")
    slot = rng.permutation(n) + rng.uniform(0.0, 1.0, n)
    return dmin + (dmax - dmin) * slot / max(n, 1)


# ----------------------------------------------------------------------------- kernels


def _schedule(phi):
    """Area fractions of the growth stages: 0.5 phi, then halving the distance to phi."""
    stages = []
    p = 0.5 * phi
    while phi - p > 0.004:
        stages.append(p)
        p += max(0.5 * (phi - p), 0.004)
    stages.append(phi)
    return stages


def _grow(pos, diam_mob, wall_diam, Lx, Ly, periodic_y, ylo, height, plane, phi, max_overlap):
    """Grow the mobile diameters to full size in stages, relaxing each; fill ``pos`` in place."""
    n_mob = diam_mob.size
    full = np.concatenate((diam_mob, wall_diam))
    tol = max_overlap * (1.0 - 1e-9)  # a margin for other codes' rounding of the same overlap
    for p in _schedule(phi):
        scaled = full.copy()
        scaled[:n_mob] *= math.sqrt(p / phi)
        steps, worst, jammed = relax(pos, scaled, n_mob, Lx, Ly, periodic_y, ylo, height, plane,
                                      tol, MAX_STEPS)
        if jammed:
            raise ValueError(
                f"phi: could not relax overlaps below max_overlap={max_overlap} at area fraction "
                f"{p:.4f} of the requested phi={phi} (largest relative overlap {worst:.3g} after "
                f"{steps} FIRE steps): the disks jam near random close packing, phi_J ~ 0.84-0.85 "
                "in 2D for polydisperse disks (rough walls lower it in narrow cells); lower phi or "
                "raise max_overlap")


def _box_check(Lx, Ly, dmax_drawn, periodic_y):
    small = min(Lx, Ly) if periodic_y else Lx
    if small <= 2.0 * dmax_drawn:
        raise ValueError(
            f"n: too few disks for this phi and aspect: the periodic box side {small:.3g} d must exceed "
            f"twice the largest diameter ({2 * dmax_drawn:.3g} d) for the minimum image to be unique")


def _freeze(pos, diam, wall, Lx, Ly, area, phi):
    for a in (pos, diam, wall):
        a.setflags(write=False)
    return Packing(positions=pos, diameters=diam, wall=wall, Lx=float(Lx), Ly=float(Ly),
                   area=float(area), phi=float(phi))


def periodic_packing(n: int, phi: float, seed: int, dmin: float = 0.5, dmax: float = 1.5,
                     aspect: float = 1.0, max_overlap: float = 0.01, sizes: str = "stratified") -> Packing:
    """Random packing of n polydisperse disks, periodic in x and y, at area fraction phi.

    Diameters are uniform in [dmin, dmax] (units of d; ``sizes`` as in draw_diameters); the box, Ly = aspect * Lx, is sized from
    the drawn diameters so that sum(pi d_i^2/4) / (Lx Ly) = phi (to rounding). Overlaps are relaxed
    until the largest (d_ij - r_ij)/d_ij < max_overlap. Raises ValueError on bad input, and for
    phi above jamming (~0.84-0.85) where max_overlap cannot be reached.
    """
    n, phi, seed, dmin, dmax, aspect, max_overlap = _check_common(n, phi, seed, dmin, dmax, aspect,
                                                                  max_overlap)
    rng = np.random.default_rng(seed)
    diam = draw_diameters(n, rng, dmin, dmax, sizes)
    area = float(np.sum(np.pi * diam * diam / 4.0)) / phi
    Lx = math.sqrt(area / aspect)
    Ly = aspect * Lx
    _box_check(Lx, Ly, float(diam.max()), True)
    pos = np.empty((n, 2))
    pos[:, 0] = rng.uniform(-0.5 * Lx, 0.5 * Lx, n)
    pos[:, 1] = rng.uniform(-0.5 * Ly, 0.5 * Ly, n)
    _grow(pos, diam, np.empty(0), Lx, Ly, True, -0.5 * Ly, Ly, 0.5 * Ly, phi, max_overlap)
    achieved = float(np.sum(np.pi * diam * diam / 4.0)) / (Lx * Ly)
    return _freeze(pos, diam, np.zeros(n, np.int8), Lx, Ly, Lx * Ly, achieved)


def _lens(r1, r2, c):
    """Area of the intersection of two disks of radii r1, r2 whose centres are c apart."""
    if c >= r1 + r2:
        return 0.0
    if c <= abs(r1 - r2):
        return math.pi * min(r1, r2) ** 2
    a1 = r1 * r1 * math.acos((c * c + r1 * r1 - r2 * r2) / (2.0 * c * r1))
    a2 = r2 * r2 * math.acos((c * c + r2 * r2 - r1 * r1) / (2.0 * c * r2))
    tri = 0.5 * math.sqrt(max((-c + r1 + r2) * (c + r1 - r2) * (c - r1 + r2) * (c + r1 + r2), 0.0))
    return a1 + a2 - tri


def _wall_row(Lx, rng, dmin, dmax):
    """One periodic row of wall disks along x: (diameters, x centres, area of the half disks).

    Disks are laid edge to edge from x = -Lx/2 until the next one does not fit; the slack is
    shared equally among the gaps, or, if that gap would exceed 0.2 dmin, the next disk is added
    and the (then negative) gap shared, the disks overlapping slightly. If neither keeps
    |gap| <= 0.2 dmin the row is redrawn. The area returned is that of the row on one side of
    its line, lens overlaps between neighbours counted once.
    """
    limit = _WALL_GAP * dmin
    for _ in range(10_000):
        ds = []
        total = 0.0
        while True:
            d = float(rng.uniform(dmin, dmax))
            if total + d > Lx:
                break
            ds.append(d)
            total += d
        if len(ds) >= 2 and (Lx - total) / len(ds) <= limit:
            gap = (Lx - total) / len(ds)
        elif len(ds) >= 1 and (total + d - Lx) / (len(ds) + 1) <= limit:
            ds.append(d)
            gap = (Lx - total - d) / len(ds)
        else:
            continue
        ds = np.array(ds)
        left = np.concatenate(([0.0], np.cumsum(ds[:-1] + gap)))
        x = -0.5 * Lx + left + 0.5 * ds
        half = float(np.sum(np.pi * ds * ds / 8.0))
        if gap < 0.0:  # each lens is cut in half by the row's line
            nxt = np.roll(ds, -1)
            half -= 0.5 * sum(_lens(0.5 * a, 0.5 * b, 0.5 * (a + b) + gap) for a, b in zip(ds, nxt))
        return ds, x, half
    raise ValueError(f"n: could not build a closed wall row of length Lx={Lx:.3g} d")


def _walls(Lx, seed, dmin, dmax, wall_layer):
    """Wall disks of both walls for a cell of width Lx.

    Returns diameters, x, depth (distance of the centre beyond its wall plane), flag (+1 top,
    -1 bottom) and the wall area inside the band (half of each innermost-row disk). Each row
    draws from its own generator keyed by (seed, side, row), so the rows are a deterministic
    function of Lx.
    """
    dmean = 0.5 * (dmin + dmax)
    rows = 1 + max(0, int(math.floor((wall_layer - dmax) / dmean + 1e-9)))
    diams, xs, depths, flags = [], [], [], []
    inside = 0.0
    for s, side in enumerate((+1, -1)):
        for k in range(rows):
            rng = np.random.default_rng([seed, 1 + s, k])
            ds, x, half = _wall_row(Lx, rng, dmin, dmax)
            if k == 0:
                inside += half
            else:  # stagger the rows behind the first
                x = x + rng.uniform(0.0, Lx)
                x = x - Lx * np.floor(x / Lx + 0.5)
            diams.append(ds)
            xs.append(x)
            depths.append(np.full(ds.size, k * dmean))
            flags.append(np.full(ds.size, side, np.int8))
    return (np.concatenate(diams), np.concatenate(xs), np.concatenate(depths), np.concatenate(flags),
            inside)


def wall_packing(n: int, phi: float, seed: int, dmin: float = 0.5, dmax: float = 1.5,
                 aspect: float = 1.0, max_overlap: float = 0.01, wall_layer: float = 1.5,
                 sizes: str = "stratified") -> Packing:
    """Random packing of n mobile disks between two rough walls, periodic in x only (the mobile
    diameters drawn with ``sizes`` as in draw_diameters).

    Each wall is a row of glued disks of the same size law (uniform in [dmin, dmax], units of d)
    whose centres lie on the wall plane y = +Ly/2 or -Ly/2, with edge-to-edge gaps of at most
    0.2 dmin, so no mobile disk can pass; further staggered rows are stacked outward every mean
    diameter while the layer thickness dmax + (rows - 1) * dmean stays within ``wall_layer``
    (the default 1.5 d gives one row). Mobile centres lie in |y| < Ly/2.

    phi counts mobile disks only, over the free area of the band between the wall planes,
    area = Lx*Ly - (wall area inside |y| < Ly/2) = Lx*Ly - sum_inner_row pi d_w^2/8 (the planes
    cut the innermost wall disks in half), so sum_mobile pi d_i^2/4 / area = phi to rounding.
    Lx*Ly alone would count ~0.85 d * Lx of wall as free space (phi 0.82 would pack like 0.84 at
    n = 1000). Ly = aspect * Lx (for ~2 % of seeds the wall rows' disk count has no fixed point
    in Lx, and Ly/Lx is then within ~d^2/Lx^2 of aspect). Walls are fixed during relaxation;
    mobile-mobile and mobile-wall relative overlaps end below max_overlap. Raises ValueError on
    bad input and when the disks jam.
    """
    n, phi, seed, dmin, dmax, aspect, max_overlap = _check_common(n, phi, seed, dmin, dmax, aspect,
                                                                  max_overlap)
    wall_layer = _check_real("wall_layer", wall_layer)
    if wall_layer <= 0.0:
        raise ValueError(f"wall_layer: must be > 0, got {wall_layer}")
    rng = np.random.default_rng(seed)
    diam = draw_diameters(n, rng, dmin, dmax, sizes)
    free = float(np.sum(np.pi * diam * diam / 4.0)) / phi
    # Lx solves aspect Lx^2 - inside(Lx) = free; inside changes only when a row gains or loses
    # a disk, so the iteration reaches an exact fixed point within a few steps.
    # If the disk count cycles instead (~2 % of seeds), Ly is set from the area, off aspect by ~d^2/Lx^2.
    Lx = math.sqrt(free / aspect)
    for _ in range(20):
        _box_check(Lx, aspect * Lx, float(diam.max()), False)
        wd, wx, depth, wflag, inside = _walls(Lx, seed, dmin, dmax, wall_layer)
        new = math.sqrt((free + inside) / aspect)
        if new == Lx:
            Ly = aspect * Lx
            break
        Lx = new
    else:
        _box_check(Lx, aspect * Lx, float(diam.max()), False)
        wd, wx, depth, wflag, inside = _walls(Lx, seed, dmin, dmax, wall_layer)
        Ly = (free + inside) / Lx
    if Ly <= 2.0 * dmax:
        raise ValueError(f"n: too few disks for this phi and aspect: wall gap Ly={Ly:.3g} d")
    wy = wflag * (0.5 * Ly + depth)
    # mobile centres start clear of the wall disks (|y| < Ly/2 - max d_w/2)
    reach = 0.5 * Ly - 0.5 * float(wd.max())
    nw = wd.size
    pos = np.empty((n + nw, 2))
    pos[:n, 0] = rng.uniform(-0.5 * Lx, 0.5 * Lx, n)
    pos[:n, 1] = rng.uniform(-reach, reach, n)
    pos[n:, 0] = wx
    pos[n:, 1] = wy
    ylo = float(wy.min()) - float(wd.max())
    height = float(wy.max()) + float(wd.max()) - ylo
    plane = 0.5 * Ly - 0.1 * dmin
    _grow(pos, diam, wd, Lx, Ly, False, ylo, height, plane, phi, max_overlap)
    if np.any(np.abs(pos[:n, 1]) >= 0.5 * Ly):
        raise ValueError("phi: a mobile disk left the band |y| < Ly/2 during relaxation")
    area = Lx * Ly - inside
    achieved = float(np.sum(np.pi * diam * diam / 4.0)) / area
    diameters = np.concatenate((diam, wd))
    wall = np.concatenate((np.zeros(n, np.int8), wflag))
    return _freeze(pos, diameters, wall, Lx, Ly, area, achieved)
