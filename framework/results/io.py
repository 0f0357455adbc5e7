"""Results as labelled xarray Datasets on zarr: one run -> one Dataset on length-1 (phi, Pe).

Summary variables carry ``<name>_err`` standard errors (block averaging), CF ``units`` and
``long_name``; the time series sit on their own ``sample`` dimension; the attributes hold the
full spec (JSON), seed, package version, steps, wall time and steps/s, so a number can be rerun.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

from rheosim.analysis.stiffness_systematics import point_systematics

from rheosim.core.dataset_parts import STRESS_UNITS, TIME_UNITS, DatasetParts  # noqa: F401 (re-exported)
from rheosim.results.outputs import replace_atomically, save
from rheosim.scene.specs import scene_json
from rheosim.core.version import __version__

ENERGY_NOTE = ("units: d = 1 (mean diameter), eta_f = 1; E is the energy unit in which system.kT is "
               "given (kT = 1: E = kT, so stresses are in kT/d^2 and times in eta_f d^3/kT)")


def results_dataset(sim) -> xr.Dataset:
    """The Dataset of a finished run (see the module docstring)."""
    spec = sim.spec
    system = spec.system
    gdot = sim.gamma_dot
    kT = system.kT
    pe = system.peclet if kT > 0 else math.inf
    coords = {"phi": ("phi", [sim.phi], {"long_name": "packing fraction", "units": "1"}),
              "Pe": ("Pe", [pe], {"long_name": "Peclet number eta_f gammadot d^3/kT", "units": "1"})}
    # each observer writes its own variables (Observer.dataset: summaries, series, coordinates)
    parts = DatasetParts()
    for obs in spec.observers:
        obs.dataset(sim.samples[obs.kind], sim, parts)
    _stiffness_systematics(spec, parts)
    data = parts.data
    coords.update(parts.coords)
    attrs = {
        "spec": scene_json(spec),
        "seed": int(system.seed),
        "rheosim_version": __version__,
        "steps": int(sim.steps_run),
        "production_steps": int(sim.recorded_steps),
        "wall_time_s": float(sim.wall_seconds),
        "compile_time_s": float(sim.compile_seconds),
        "production_wall_time_s": float(getattr(sim, "production_seconds", math.nan)),
        "steps_per_second": float(sim.steps_per_second),
        "reach_checks": int(sim.reach_checks),  # run.check_reach: checks made and their seconds
        "reach_check_seconds": float(sim.reach_check_seconds),
        "dt": float(sim.dt),
        "kT": float(kT),
        "shear_rate": float(gdot),
        "zeta": float(sim.zeta),
        "n_mobile": int(sim.state.n_mobile),
        "Lx": float(sim.state.Lx),
        "Ly": float(sim.state.Ly),
        **({"imposed_pressure": float(spec.boundary.pressure)} if sim.moving_walls else {}),
        "system": system_label(spec),
        "stress_note": "particle-borne stress only: the fluid part eta_f gammadot and the ideal-gas n kT are not included",
        "units_note": ENERGY_NOTE,
        "Conventions": "CF-1.10",
    }
    for name, value in sim.integrator_stats.items():  # an adaptive or a hard-core integrator's counts
        if math.isfinite(value):
            attrs[f"integrator_{name}"] = value
    if getattr(sim, "precision", None) is not None:
        attrs.update(sim.precision.attrs())
    if sim.calibration:  # [stiffness]: the rule, the calibrated k_n and each calibration run
        attrs["stiffness_rule"] = json.dumps(sim.stiffness_rule.model_dump(mode="json"))
        attrs.update(sim.calibration)
    return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)


def _stiffness_systematics(spec, parts: DatasetParts) -> None:
    """``<name>_sys`` beside each summary the stiffness study covers (tau, P, mu, eta, J): the
    estimated distance from the rigid limit at the run's k_n/P (rheosim.analysis.stiffness_systematics)."""
    values = {n: float(np.asarray(parts.data[n][1]).ravel()[0]) for n in parts.data if np.size(parts.data[n][1]) == 1}
    kns = [p.contact_stiffness for p in spec.potentials if p.contact_stiffness is not None]
    for name, (sys_err, note) in point_systematics(spec, values, max(kns) if kns else math.nan).items():
        if f"{name}_err" in parts.data:
            parts.systematic(name, sys_err, note)


def system_label(spec) -> str:
    """"brownian" (a noise), "analogue" (a potential of that family, Potential.family) or "rigid"."""
    from rheosim.core.components import system_label as label

    return label(spec.noise.family if spec.noise is not None else None, (p.family for p in spec.potentials))


def with_object_strings(ds: xr.Dataset) -> xr.Dataset:
    """Fixed-width string arrays as object arrays: zarr v3 stores those as its specified
    variable-length string type (fixed-width unicode has no v3 specification)."""
    out = ds.copy()
    for name, var in list(out.variables.items()):
        if var.dtype.kind == "U":
            out[name] = var.copy(data=var.values.astype(object))
    return out


def write_dataset(ds: xr.Dataset, path: str | Path) -> Path:
    """Write a Dataset to a zarr store atomically (a temporary sibling renamed into place; an
    existing ``path`` is replaced). Checking that ``path`` may be replaced is the caller's job
    (:func:`rheosim.results.outputs.check_output`); :func:`save_dataset` adds the fallback."""
    return replace_atomically(lambda tmp: ds.to_zarr(tmp, mode="w", consolidated=False), path)


def save_dataset(ds: xr.Dataset, path: str | Path) -> tuple[Path, str | None]:
    """:func:`write_dataset`, or if that fails a fallback store (current folder, then $TMPDIR):
    (where it went, None) or (the fallback, a message naming ``path``, the error and the fallback)."""
    return save(lambda tmp: ds.to_zarr(tmp, mode="w", consolidated=False), path)


def open_results(path: str | Path) -> xr.Dataset:
    """Open a store written by rheosim as a Dataset (lazily)."""
    return xr.open_zarr(path, consolidated=False, chunks=None)  # lazy, without dask


def spec_of(ds: xr.Dataset) -> dict:
    """The full scene spec stored with a Dataset."""
    return json.loads(ds.attrs["spec"])
