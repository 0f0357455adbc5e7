"""The empty grid of a sweep's store, written once: the summary variables its observers declare
(with their _err twins, and _sys twins where the stiffness study gives a systematic error), the per-point bookkeeping, the status flags and labelled coordinates."""
from __future__ import annotations

import json
import re
import time

import numpy as np
import xarray as xr

from rheosim.results.accessor import COORD_ATTRS
from rheosim.analysis.stiffness_systematics import OBSERVABLES as SYSTEMATIC
from rheosim.scene.spec_errors import model_at
from rheosim.scene.specs import parse_scene, scene_model
from rheosim.scene.sweep import BOOKKEEPING, Point, SweepSpec
from rheosim.core.version import __version__


def summary_variables(scene) -> list[tuple[str, str, str]]:
    """(name, units, long_name) of the scalar summaries a scene's run produces (without the _err
    twins): what its observers declare (Observer.summaries)."""
    out = []
    for obs in scene.observers:
        out += obs.summaries()
    return out


def _coord_attrs(sweep: SweepSpec, dim: str, scene: dict) -> dict:
    """long_name and units of a coordinate: the fixed ones (phi, Pe, system), else from the
    description of the spec field its grid path sets ("contact stiffness k_n [E/d^2]...")."""
    if dim in COORD_ATTRS:
        long, units = COORD_ATTRS[dim]
        return {"long_name": long, "units": units}
    path = next((p for p in sweep.grid if sweep.axis_name(p) == dim), dim)
    keys = [int(k) if k.isdigit() else k for k in path.split(".")]
    model = model_at(scene_model(), scene, keys[:-1])
    info = model.model_fields.get(keys[-1]) if model is not None else None
    match = re.match(r"^(.*?)\s*\[([^\]]*)\]", info.description or "") if info is not None else None
    if match is None:
        return {"long_name": path, "units": ""}
    units = match.group(2).split(",")[0].strip()
    return {"long_name": f"{match.group(1)} ({path})", "units": "1" if units == "-" else units}


def template(sweep: SweepSpec, points: list[Point]) -> xr.Dataset:
    """NaN-filled grid with one chunk per point, coordinates and the sweep in the attrs."""
    axes = sweep.axes()
    dims = list(axes)
    shape = tuple(len(v) for v in axes.values())
    names: dict[str, tuple[str, str]] = {}
    for p in points:
        for name, units, long in summary_variables(parse_scene(p.scene)):
            names[name] = (units, long)
    data = {}
    for name, (units, long) in names.items():
        data[name] = (dims, np.full(shape, np.nan), {"long_name": long, "units": units})
        data[f"{name}_err"] = (dims, np.full(shape, np.nan), {"long_name": f"standard error of {name}", "units": units})
        if name in SYSTEMATIC:
            data[f"{name}_sys"] = (dims, np.full(shape, np.nan), {
                "long_name": f"systematic error of {name} from the contact stiffness (estimate)", "units": units})
    for name, (long, units) in BOOKKEEPING.items():
        data[name] = (dims, np.full(shape, np.nan), {"long_name": long, "units": units})
    data["status"] = (dims, np.zeros(shape, dtype=np.int8),
                      {"long_name": "point status", "flag_values": [0, 1, 2],
                       "flag_meanings": "pending done failed"})
    coords = {}
    for dim, values in axes.items():
        arr = np.array(values, dtype=object) if any(isinstance(v, str) for v in values) else np.array(values)
        coords[dim] = (dim, arr, _coord_attrs(sweep, dim, points[0].scene if points else {}))
    ds = xr.Dataset(data, coords=coords, attrs={
        "sweep": json.dumps(sweep.model_dump(mode="json")),  # key order kept: it is the axis order
        "sweep_name": sweep.name,
        "sweep_digest": sweep.digest(),
        "rheosim_version": __version__,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "n_points": len(points),
        "Conventions": "CF-1.10",
        "note": "one region per point; status 1 = done (its full Dataset under runs/<key>), 2 = failed",
    })
    for name in ds.data_vars:  # one chunk (one file per variable) per point
        ds[name].encoding["chunks"] = (1,) * len(dims)
    return ds


