"""A run's trajectory (the ``trajectory`` observer's frames) as a GSD (HOOMD schema) or extended XYZ file.

rheosim's cell is [-Lx/2, Lx/2) x [-Ly/2, Ly/2) with the Lees-Edwards image above shifted by the
offset (strain Ly wrapped to |offset| <= Lx/2). HOOMD's triclinic box [Lx, Ly, Lz, xy, xz, yz]
has the second lattice vector (xy Ly, Ly, 0): its minimum image subtracts xy Ly in x when it
subtracts Ly in y, which is the Lees-Edwards image for **xy = offset / Ly** (|xy| <= Lx/(2 Ly)).
Each frame is written with its own tilt and the positions mapped into that tilted cell
(x -> x - Lx round((x - xy y)/Lx), the same point of the periodic system), z = 0, Lz = 1,
``dimensions = 2``. Disks: ``particles/diameter``, ``particles/typeid`` 0 with types
``['mobile', 'wall']`` (the trajectory holds only the mobile disks, so type 'wall' is unused);
``configuration/step`` the step of the frame; ``log/rheosim/{time,strain,offset}`` per frame.

Walls scenes (not periodic in y) are written with xy = 0 and a box tall enough for the walls:
Ly_box = max(Ly, 2 max|y| + d_max) + 2 wall_layer (the wall layers outside y = +-Ly/2 included,
so that no disk sits near the box's y faces, which GSD readers treat as periodic).

Extended XYZ (ASE, OVITO): one block per frame with ``Lattice`` = the three cell vectors (the
tilt in the second), ``Properties=type:S:1:pos:R:3:radius:R:1``, ``pbc``, ``Step``, ``Time``,
``Strain``; the positions are shifted by half a cell so that the cell's corner is the origin
(ASE's convention), i.e. r_xyz = r_gsd + (a1 + a2 + a3)/2.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rheosim.results.inputs import InputError, check_store

FORMATS = ("gsd", "xyz")
TYPES = ["mobile", "wall"]


@dataclass
class Frames:
    """The trajectory of one run: positions (frame, disk, 2) [d], y from the mid-plane."""

    positions: np.ndarray
    diameters: np.ndarray
    steps: np.ndarray
    time: np.ndarray
    strain: np.ndarray
    offset: np.ndarray
    Lx: float
    Ly: float
    periodic_y: bool
    wall_layer: float = 0.0

    def boxes(self) -> np.ndarray:
        """(frame, 6) HOOMD boxes [Lx, Ly, 1, xy, 0, 0] (see the module docstring)."""
        f = len(self.steps)
        out = np.zeros((f, 6))
        out[:, 0] = self.Lx
        out[:, 2] = 1.0
        if self.periodic_y:
            out[:, 1] = self.Ly
            out[:, 3] = self.offset / self.Ly
        else:
            reach = 2 * np.abs(self.positions[..., 1]).max() + self.diameters.max() if f else 0.0
            out[:, 1] = max(self.Ly, float(reach)) + 2 * self.wall_layer
        return out

    def tilted(self, k: int) -> np.ndarray:
        """Frame k's positions (disk, 3) mapped into its tilted cell, z = 0."""
        box = self.boxes()[k]
        x, y = self.positions[k, :, 0], self.positions[k, :, 1]
        lx, _, _, xy, _, _ = box  # a HOOMD box (not the loop's): [Lx, Ly, Lz, xy, xz, yz]
        x = x - lx * np.floor((x - xy * y) / lx + 0.5)
        return np.stack([x, y, np.zeros_like(x)], axis=1)


def _periodic_y(spec: dict) -> bool:
    from rheosim.core.registry import components, load_plugins

    load_plugins()
    cls = components("boundary").get(spec["boundary"]["kind"])  # the stored spec names its boundary
    if cls is None:
        raise InputError(f"the run's boundary {spec['boundary']['kind']!r} is not registered here: install its "
                         "plugin to export the run")
    return bool(cls.periodic_y)


def frames_of(ds, where: str) -> Frames:
    """The Frames of a run's Dataset (InputError, naming ``where``, if it holds no trajectory)."""
    if ds.attrs.get("status") == "failed":
        msg = str(ds.attrs.get("message", "")).splitlines()
        raise InputError(f"{where}: this point failed ({msg[0] if msg else 'no message'}); it has no trajectory")
    if "positions" not in ds or "frame" not in ds["positions"].dims:
        raise InputError(f"{where}: has no trajectory; add [[observers]] kind = \"trajectory\" (every = ...) "
                         "to the scene and run it again")
    spec = json.loads(ds.attrs["spec"])
    pos = np.asarray(ds["positions"].values)[0, 0]
    if pos.shape[0] == 0:
        raise InputError(f"{where}: the trajectory has no frames (the run was shorter than its 'every')")
    dt = float(ds.attrs["dt"])
    time = np.asarray(ds["frame_time"].values, dtype=float)
    return Frames(positions=pos, diameters=np.asarray(ds["diameters"].values)[0, 0],
                  steps=np.rint(time / dt).astype(np.int64), time=time,
                  strain=np.asarray(ds["frame_strain"].values, dtype=float),
                  offset=np.asarray(ds["frame_offset"].values, dtype=float),
                  Lx=float(ds.attrs["Lx"]), Ly=float(ds.attrs["Ly"]), periodic_y=_periodic_y(spec),
                  wall_layer=float(spec.get("boundary", {}).get("wall_layer", 1.5)))


def open_run(path: str | Path, point: str | None = None):
    """(Dataset, label) of a single-run store, a sweep point's ``runs/<key>``, or a sweep store
    with ``point``; InputError naming the path otherwise."""
    import xarray as xr

    from rheosim.results.store import SweepStore

    path = Path(path)
    kind = check_store(path, ("run", "sweep"), "export")
    if kind == "sweep":
        st = SweepStore.open(path)
        done = [s.key for s in st.statuses() if s.state == "done"]
        if point is None:
            listing = ", ".join(done[:5]) + (", ..." if len(done) > 5 else "") if done else "none is done yet"
            raise InputError(f"{path}: is a sweep store; name one of its points with --point KEY (done: {listing})")
        if point not in st.by_key:
            raise InputError(f"{path}: has no point {point!r}; `rheosim status {path} --all` lists them")
        if point not in done:
            state = st.point_status(point).state
            raise InputError(f"{path}: point {point!r} is {state}, not done; it has no trajectory")
        return st.run_dataset(point), f"{path}/runs/{point}"
    if point is not None:
        raise InputError(f"--point {point}: {path} is a single run's store; --point is for a sweep store")
    return xr.open_zarr(path, consolidated=False, chunks=None), str(path)


def write_gsd(frames: Frames, path: str | Path) -> None:
    """Every frame to a GSD file in HOOMD's schema (see the module docstring)."""
    import gsd.hoomd

    boxes = frames.boxes()
    n = frames.positions.shape[1]
    with gsd.hoomd.open(str(path), mode="w") as f:
        for k in range(len(frames.steps)):
            fr = gsd.hoomd.Frame()
            fr.configuration.step = int(frames.steps[k])
            fr.configuration.dimensions = 2
            fr.configuration.box = boxes[k].tolist()
            fr.particles.N = n
            fr.particles.types = list(TYPES)
            fr.particles.typeid = np.zeros(n, dtype=np.uint32)
            fr.particles.diameter = frames.diameters.astype(np.float32)
            fr.particles.position = frames.tilted(k).astype(np.float32)
            fr.log["rheosim/time"] = np.array([frames.time[k]])
            fr.log["rheosim/strain"] = np.array([frames.strain[k]])
            fr.log["rheosim/offset"] = np.array([frames.offset[k]])
            f.append(fr)


def write_xyz(frames: Frames, path: str | Path) -> None:
    """Every frame to an extended XYZ file (see the module docstring)."""
    boxes = frames.boxes()
    n = frames.positions.shape[1]
    pbc = "T T F" if frames.periodic_y else "T F F"
    with open(path, "w") as f:
        for k in range(len(frames.steps)):
            Lx, Ly, Lz, xy = boxes[k, :4]
            lattice = f"{Lx:.17g} 0 0 {xy * Ly:.17g} {Ly:.17g} 0 0 0 {Lz:.17g}"
            shift = np.array([0.5 * (Lx + xy * Ly), 0.5 * Ly, 0.5 * Lz])
            r = frames.tilted(k) + shift
            f.write(f"{n}\nLattice=\"{lattice}\" Properties=type:S:1:pos:R:3:radius:R:1 pbc=\"{pbc}\" "
                    f"Step={int(frames.steps[k])} Time={frames.time[k]:.17g} Strain={frames.strain[k]:.17g}\n")
            for (x, y, z), d in zip(r, frames.diameters):
                f.write(f"mobile {x:.10g} {y:.10g} {z:.10g} {0.5 * d:.10g}\n")


def writer(fmt: str):
    """The writer of format ``fmt`` (InputError if unknown or if its package is missing)."""
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt}: choose one of {', '.join(FORMATS)}")
    if fmt == "gsd":
        try:
            import gsd.hoomd  # noqa: F401
        except ImportError:
            raise InputError("--format gsd needs the package gsd: pip install 'rheosim[gsd]' "
                             "(or pip install gsd)") from None
        return write_gsd
    return write_xyz


__all__ = ["FORMATS", "Frames", "frames_of", "open_run", "write_gsd", "write_xyz", "writer"]
