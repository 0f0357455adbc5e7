"""The start state of a scene: a random packing for its system and boundary."""
from __future__ import annotations

import numpy as np

from rheosim.geometry.packing import periodic_packing, wall_packing
from rheosim.scene.specs import SpecError
from rheosim.core.state import State


# the packing's parameter names -> the scene fields they come from
_PACKING_FIELDS = {"phi": "system.phi", "n": "system.n", "aspect": "system.aspect", "dmin": "system.d_min",
                   "dmax": "system.d_max", "wall_layer": "boundary.wall_layer"}


# a potential unbounded at contact (Potential.unbounded_at_contact) starts from a packing with every
# contact open: packed at phi (1 + OPEN_MARGIN)^2 with overlaps below OPEN_MARGIN/2, then every
# length but the diameters stretched by 1 + OPEN_MARGIN, so that phi is the scene's and each gap is
# at least about OPEN_MARGIN/2 d_ij
OPEN_MARGIN = 2.0e-3


def initial_state(spec) -> State:
    """A random packing for the scene's system and boundary, reproducible from system.seed; with
    every contact open (gaps >= ~1e-3 d_ij) when a potential is unbounded at contact (periodic boxes).

    A packing that cannot be built (phi above jamming, too few disks for the box) is refused as a
    SpecError naming the scene field."""
    s = spec.system
    open_contacts = any(pot.unbounded_at_contact for pot in spec.potentials) and not spec.boundary.walls()
    try:
        if spec.boundary.walls():
            p = wall_packing(s.n, s.phi, s.seed, dmin=s.d_min, dmax=s.d_max, aspect=s.aspect,
                             wall_layer=spec.boundary.wall_layer, sizes=s.sizes)
        elif open_contacts:
            p = periodic_packing(s.n, s.phi * (1.0 + OPEN_MARGIN) ** 2, s.seed, dmin=s.d_min, dmax=s.d_max,
                                 aspect=s.aspect, sizes=s.sizes, max_overlap=0.5 * OPEN_MARGIN)
        else:
            p = periodic_packing(s.n, s.phi, s.seed, dmin=s.d_min, dmax=s.d_max, aspect=s.aspect, sizes=s.sizes)
    except ValueError as err:
        name, _, rest = str(err).partition(": ")
        if name in _PACKING_FIELDS:  # (the packing's own max_overlap is not a scene field)
            rest = rest.replace("; lower phi or raise max_overlap", "; lower system.phi, or pass a State")
            if open_contacts and name == "phi":
                rest = (f"system.phi = {s.phi} with every contact open (a potential unbounded at contact: packed at "
                        f"phi (1 + {OPEN_MARGIN:g})^2 = {s.phi * (1 + OPEN_MARGIN) ** 2:.4g} with overlaps below "
                        f"{0.5 * OPEN_MARGIN:g}, then stretched) failed: {rest}; or pass a State without overlaps")
            raise SpecError(f"{_PACKING_FIELDS[name]}: {rest}") from None
        raise SpecError(f"system: the initial packing failed: {err}") from None
    positions = np.array(p.positions)
    Lx, Ly, area = p.Lx, p.Ly, p.area
    if open_contacts:  # stretch: the gaps open by OPEN_MARGIN d_ij, phi back to the scene's
        stretch = 1.0 + OPEN_MARGIN
        positions *= stretch
        Lx, Ly, area = Lx * stretch, Ly * stretch, area * stretch ** 2
    if any(pot.bonded for pot in spec.potentials):
        positions = _partners_side_by_side(positions, Lx)
    return State(positions=positions, diameters=np.array(p.diameters), wall=np.array(p.wall),
                 Lx=Lx, Ly=Ly, area=area)


def _partners_side_by_side(positions: np.ndarray, Lx: float) -> np.ndarray:
    """Bonded scenes (Potential.bonded): each partner 2k + 1 starts 0.5 d to the right of disk
    2k, not where the packing put it (about L/2 away, which would stretch every bond to the box
    size and blow the first steps up); a bonded potential has no pair force, so overlaps do not
    matter. The bonds then relax from a length of 0.5 d."""
    out = positions.copy()
    n = out.shape[0] // 2 * 2
    out[1:n:2, 0] = (out[0:n:2, 0] + 0.5 + 0.5 * Lx) % Lx - 0.5 * Lx
    out[1:n:2, 1] = out[0:n:2, 1]
    return out
