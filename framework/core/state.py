"""The simulation state (a snapshot): positions, diameters, walls, cell, strain and step."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np


@dataclass
class State:
    """Positions (N, 2) [d] with y from the mid-plane; mobile disks first, then wall disks.

    ``wall``: 0 mobile, +1 top wall, -1 bottom wall. ``offset``: Lees-Edwards x-shift of the
    image above [d], kept in [-Lx/2, Lx/2). ``strain``: accumulated shear strain. ``step``:
    steps taken since the start (the noise counter). ``area``: the area over which phi is
    counted, default Lx * Ly (a wall packing passes the band between the walls less the part
    of the wall disks inside it). ``integrator``: what an adaptive integrator carries from one
    run to the next (JSON scalars: the proposed sub-step ``dt_next``, the noise ``draws`` counter,
    the counts of ``accepted`` and ``rejected`` attempts); None for the fixed-step integrators.
    """

    positions: np.ndarray
    diameters: np.ndarray
    Lx: float
    Ly: float
    wall: np.ndarray = field(default=None)
    strain: float = 0.0
    offset: float = 0.0
    step: int = 0
    area: float | None = None  # area phi is counted over (walls: the band less the wall disks)
    integrator: dict | None = None  # an adaptive integrator's carried state (JSON scalars)

    def __post_init__(self):
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64)
        self.diameters = np.ascontiguousarray(self.diameters, dtype=np.float64)
        n = self.diameters.shape[0]
        if self.wall is None:
            self.wall = np.zeros(n, dtype=np.int8)
        self.wall = np.ascontiguousarray(self.wall, dtype=np.int8)
        if self.positions.shape != (n, 2):
            raise ValueError(f"positions must have shape ({n}, 2), got {self.positions.shape}")
        if self.wall.shape != (n,):
            raise ValueError(f"wall must have shape ({n},), got {self.wall.shape}")
        if not (self.Lx > 0 and self.Ly > 0):
            raise ValueError(f"box must be positive, got Lx={self.Lx}, Ly={self.Ly}")
        if np.any(self.diameters <= 0):
            raise ValueError("diameters must be positive")
        if not np.all(np.isfinite(self.positions)):
            raise ValueError("positions contain NaN or inf")
        mobile = self.wall == 0
        if mobile.any() and not mobile[: mobile.sum()].all():
            raise ValueError("mobile disks (wall == 0) must come before wall disks")

    @property
    def n_mobile(self) -> int:
        return int(np.count_nonzero(self.wall == 0))

    @property
    def phi(self) -> float:
        """Area fraction of mobile disks over Lx * Ly."""
        d = self.diameters[self.wall == 0]
        area = self.area if self.area is not None else self.Lx * self.Ly
        return float(np.pi / 4 * np.sum(d * d) / area)

    def copy(self) -> "State":
        return replace(self, positions=self.positions.copy(), diameters=self.diameters.copy(),
                       wall=self.wall.copy(), integrator=dict(self.integrator) if self.integrator else None)

    def save(self, path: str | Path, spec_json: str = "") -> None:
        """Write the snapshot (and the spec that made it) to an .npz file atomically."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, positions=self.positions, diameters=self.diameters, wall=self.wall,
                 box=np.array([self.Lx, self.Ly, self.strain, self.offset,
                               np.nan if self.area is None else self.area]),
                 step=np.array(self.step), spec=np.array(spec_json),
                 integrator=np.array(json.dumps(self.integrator) if self.integrator else ""))
        tmp.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> "State":
        """Read a snapshot written by :meth:`save`."""
        with np.load(path) as f:
            Lx, Ly, strain, offset, area = (float(v) for v in f["box"])
            integ = str(f["integrator"]) if "integrator" in f.files else ""
            return cls(positions=f["positions"], diameters=f["diameters"], wall=f["wall"],
                       Lx=Lx, Ly=Ly, strain=strain, offset=offset, step=int(f["step"]),
                       area=None if np.isnan(area) else area, integrator=json.loads(integ) if integ else None)

    @staticmethod
    def load_spec_json(path: str | Path) -> dict:
        with np.load(path) as f:
            text = str(f["spec"])
        return json.loads(text) if text else {}
