"""Sweep specs: a base scene, named system variants and a grid over any spec field.

A sweep TOML file::

    name = "pe-scan"
    [base]                       # a whole scene, exactly as in a scene file
    system = { n = 300, phi = 0.8, kT = 1.0, Pe = 0.01, seed = 1 }
    potentials = [ { kind = "generalized_entropic", kn = 1e4, eps_c = 0.1 } ]
    run = { strain = 4.0, equilibration_strain = 1.0 }

    [systems.analogue]           # optional variants: label -> changes to the base
    [systems.brownian]
    set = { noise = { kind = "brownian" }, potentials = [ { kind = "harmonic", kn = 1e4 } ] }

    [grid]                       # the cartesian product of these axes
    "system.phi" = [0.76, 0.80]
    "system.Pe" = { logspace = [-3, 1], num = 5 }

Every point is a full scene (base, then the variant's ``set``/``remove``, then the grid values)
validated before anything runs. Axis names are the last component of the path (``system.Pe``
-> ``Pe``, ``potentials.0.eps_c`` -> ``eps_c``) unless ``names`` renames them. The dimension
``system`` always exists (length 1 when no variants are given).
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, Field, field_validator, model_validator

from rheosim.scene.spec_errors import path_text, show
from rheosim.scene.specs import STRICT, SpecError, parse_scene, read_toml, validate

# the point status codes and the bookkeeping variables every sweep store keeps beside the
# summaries (long name, units): an axis may not take one of these names
STATUS_CODES = {"pending": 0, "done": 1, "failed": 2}
BOOKKEEPING = {
    "wall_time_s": ("wall-clock time of the point", "s"),
    "steps_per_second": ("steps per second of the point", "1/s"),
    "steps": ("steps run (equilibration included)", "1"),
    "dt": ("time step", "eta_f d^3/E"),
    "phi_actual": ("area fraction of the packing", "1"),
    "kn": ("contact stiffness used (after calibration, if any)", "E/d^2"),
}


class _Frozen(BaseModel):
    model_config = STRICT


class Variant(_Frozen):
    """A named system: changes applied to the base scene."""

    set: dict[str, Any] = Field(default_factory=dict, description="fields to set (dotted paths or nested tables); "
                                "a table is merged into the base's, a list or value replaces it")
    remove: list[str] = Field(default_factory=list, description="fields to drop, e.g. ['noise'] for an athermal variant")


class Range(_Frozen):
    """A generated axis: ``linspace = [a, b]`` or ``logspace = [log10 a, log10 b]`` with ``num`` values."""

    linspace: list[float] | None = Field(None, min_length=2, max_length=2, description="[first, last] value")
    logspace: list[float] | None = Field(None, min_length=2, max_length=2, description="[log10 first, log10 last]")
    num: int = Field(..., ge=1, le=100_000)

    @model_validator(mode="after")
    def _one(self):
        if (self.linspace is None) == (self.logspace is None):
            raise ValueError("give exactly one of linspace or logspace")
        return self

    def values(self) -> list[float]:
        if self.linspace is not None:
            return [float(v) for v in np.linspace(*self.linspace, self.num)]
        return [float(v) for v in np.logspace(*self.logspace, self.num)]


# scene paths a continuation may not run along: a start state belongs to its packing
NOT_CONTINUABLE = ("system.n", "system.phi", "system.seed", "system.sizes", "system.polydispersity",
                   "system.drag", "boundary")


class Continuation(_Frozen):
    """Points along one grid axis start from the final state of their neighbour on it.

    The points that share every other coordinate form a chain, ordered along ``axis``; the
    first of each chain starts from the scene's own packing, each later one from the final
    state its predecessor stored (a failed predecessor: a fresh start, recorded). The start's
    memory is discarded as the scene's equilibration. A point runs only once its predecessor is
    committed and reads that commit, so the results do not depend on scheduling."""

    axis: str = Field(..., description="the grid path to continue along, e.g. 'system.Pe'")
    order: str = Field("descending", pattern="^(ascending|descending)$",
                       description="the chain's direction along the axis ('descending': from the largest value)")
    equilibration_strain: float | None = Field(
        None, ge=0, description="the strain a continued point discards instead of run.equilibration_strain "
        "(none: the scene's own); its production's drift check says whether it was enough [-]")


class SweepSpec(_Frozen):
    """A base scene, its system variants and the grid of points."""

    name: str = Field("sweep", description="label stored with the results")
    base: dict[str, Any] = Field(..., description="the base scene (same schema as a scene file)")
    systems: dict[str, Variant] = Field(default_factory=dict, description="system variants, by label; "
                                        "none: one system labelled from the base scene")
    grid: dict[str, list[Any] | Range] = Field(default_factory=dict, description="axes: spec path -> explicit "
                                               "list of values or a linspace/logspace range")
    names: dict[str, str] = Field(default_factory=dict, description="axis names for grid paths (default: last part of the path)")
    retry_failed: bool = Field(False, description="rerun points recorded as failed when the sweep is restarted")
    continuation: Continuation | None = Field(None, description="start points along one axis from their "
                                              "neighbour's final state (none: every point starts fresh)")

    @field_validator("grid")
    @classmethod
    def _axes(cls, grid):
        for path, values in grid.items():
            vals = values.values() if isinstance(values, Range) else values
            if not vals:
                raise ValueError(f"grid.{path}: no values")
            if len(set(map(_hashable, vals))) != len(vals):
                raise ValueError(f"grid.{path}: repeated values {vals}")
        return grid

    @model_validator(mode="after")
    def _names(self):
        dims = [self.axis_name(p) for p in self.grid]
        if len(set(dims)) != len(dims) or "system" in dims:
            raise ValueError(f"grid: axis names {dims} collide (or use 'system'); rename them with names = {{path = name}}")
        for path in self.grid:
            dim = self.axis_name(path)
            if dim in BOOKKEEPING or dim == "status":
                raise ValueError(f"grid.{path}: its axis name {dim!r} is also a variable every sweep store keeps "
                                 f"({BOOKKEEPING.get(dim, ('point status',))[0]}); name the axis otherwise, "
                                 f"e.g. names = {{\"{path}\" = \"{dim}_axis\"}}")
        for path in self.names:
            if path not in self.grid:
                raise ValueError(f"names.{path}: not a grid path")
        if self.continuation is not None:
            axis = self.continuation.axis
            if axis not in self.grid:
                raise ValueError(f"continuation.axis: {axis!r} is not a grid path (grid: {list(self.grid)})")
            if any(axis == p or axis.startswith(p + ".") for p in NOT_CONTINUABLE):
                raise ValueError(f"continuation.axis: {axis!r} changes the packing, so a point cannot start from "
                                 "its neighbour's state; continue along the shear rate or a potential's field")
        return self

    def predecessors(self, points: list["Point"]) -> dict[str, str | None]:
        """Point key -> the key of the point it continues from (None: a fresh start)."""
        if self.continuation is None:
            return {p.key: None for p in points}
        dim = self.axis_name(self.continuation.axis)
        chains: dict[tuple, list[Point]] = {}
        for p in points:
            chains.setdefault(tuple((k, _hashable(v)) for k, v in p.coords.items() if k != dim), []).append(p)
        out = {}
        for chain in chains.values():
            chain.sort(key=lambda p: p.coords[dim], reverse=self.continuation.order == "descending")
            out.update({p.key: (chain[i - 1].key if i else None) for i, p in enumerate(chain)})
        return out

    def axis_name(self, path: str) -> str:
        return self.names.get(path, path.split(".")[-1])

    def axes(self) -> dict[str, list]:
        """Dimension name -> coordinate values, ``system`` first."""
        out = {"system": list(self.systems) or [_label_of(self.base)]}
        for path, values in self.grid.items():
            out[self.axis_name(path)] = values.values() if isinstance(values, Range) else list(values)
        return out

    def digest(self) -> str:
        """Hash of the sweep's content (which store it may resume)."""
        # order matters: axis order; no continuation leaves the digest of the sweeps made before it
        skip = {"retry_failed"} | ({"continuation"} if self.continuation is None else set())
        text = json.dumps(self.model_dump(mode="json", exclude=skip))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Point:
    """One point of the grid: its coordinates, indices, storage key and full scene dict."""

    coords: dict[str, Any]
    index: tuple[int, ...]
    scene: dict[str, Any]

    @property
    def key(self) -> str:
        parts = [f"{k}={_fmt(v)}" for k, v in self.coords.items()]
        return "__".join(parts).replace("/", "_").replace(" ", "_")


def _hashable(v):
    return json.dumps(v, sort_keys=True) if isinstance(v, dict | list) else v


def _fmt(v) -> str:
    if isinstance(v, float):
        return "inf" if math.isinf(v) else format(v, ".10g")
    return str(v)


def _label_of(scene: dict) -> str:
    """The system label (io.system_label) of a scene dict, from the families its components declare."""
    from rheosim.core.components import system_label
    from rheosim.core.registry import components

    def family(kind, of: str, default: str) -> str:  # unknown or garbage kinds: the default family
        return getattr(components(of).get(kind) if isinstance(kind, str) else None, "family", default)

    noise = scene.get("noise")
    noise_family = family(noise.get("kind") if isinstance(noise, dict) else None, "noise", "brownian") \
        if noise else None
    pots = scene.get("potentials")
    kinds = [p.get("kind") for p in pots if isinstance(p, dict)] if isinstance(pots, list) else []
    return system_label(noise_family, (family(k, "potential", "rigid") for k in kinds))


def _split(path: str) -> list[str | int]:
    return [int(p) if p.isdigit() else p for p in path.split(".")]


def set_path(scene: dict, path: str, value, where: str | None = None) -> None:
    """Set ``a.b.0.c`` in nested dicts/lists (creating tables as needed); ``where`` names the
    sweep field that asked, in the SpecError when the path does not fit the scene."""
    where = where or path
    keys = _split(path)
    node = scene
    for i, k in enumerate(keys):
        if isinstance(k, int):
            if not isinstance(node, list) or k >= len(node):
                raise SpecError(f"{where}: no list element {k} in {path_text(keys[:i]) or 'the scene'}",
                                [(tuple(keys[:i]), "")])
        elif not isinstance(node, dict):
            raise SpecError(f"{where}: {path_text(keys[:i]) or 'the scene'} is {show(node)}, not a table",
                            [(tuple(keys[:i]), "")])
        if i == len(keys) - 1:
            node[k] = value
            return
        if not isinstance(k, int) and node.get(k) is None:
            node[k] = [] if isinstance(keys[i + 1], int) else {}
        node = node[k]


def _remove(scene: dict, path: str) -> None:
    """Drop ``a.b.c`` from the scene (nothing there: nothing to drop)."""
    keys = _split(path)
    node = scene
    for k in keys[:-1]:
        if isinstance(node, dict) and k in node or isinstance(node, list) and isinstance(k, int) and k < len(node):
            node = node[k]
        else:
            return
    if isinstance(node, dict):
        node.pop(keys[-1], None)


def _merge(base: dict, changes: dict, where: str) -> None:
    for k, v in changes.items():
        if "." in k:
            set_path(base, k, copy.deepcopy(v), where=f"{where}[{k!r}]")
        elif isinstance(v, dict) and isinstance(base.get(k), dict):
            _merge(base[k], v, f"{where}.{k}")
        else:
            base[k] = copy.deepcopy(v)


_SCENE_PATH = re.compile(r"\b(system|potentials|noise|boundary|integrator|observers|run|stiffness|precision)"
                         r"(\.[A-Za-z_]\w*|\[\d+\])*")


def _parse_path(text: str) -> tuple:
    """``potentials[0].kn`` -> ('potentials', 0, 'kn')."""
    return tuple(int(p) if p.isdigit() else p for p in re.findall(r"[A-Za-z_]\w*|\d+", text))


def _prefix(a: tuple, b: tuple) -> bool:
    """``a`` is ``b`` or one of its parents."""
    return 0 < len(a) <= len(b) and b[:len(a)] == a


def _source(sweep: SweepSpec, label: str, path: tuple, grid: bool = True) -> str:
    """The sweep field that gave a point's scene the value at ``path``: a grid axis (unless not
    ``grid``), the variant's set or the base (empty for a check of the whole scene). A table the
    base does not have was made by the axis or set key that runs through it."""
    if not path:
        return ""
    var = sweep.systems.get(label)
    givers = [(tuple(_split(axis)), ("grid", axis)) for axis in (sweep.grid if grid else ())]
    for key in var.set if var is not None else ():
        keys = tuple(_split(key)) if "." in key else (key,)
        givers.append((keys, ("systems", label, "set", key)))
    for keys, where in givers:
        if _prefix(keys, path):
            return path_text(where + (tuple(path[len(keys):]) if where[0] == "systems" and len(keys) == 1 else ()))
    in_base = _has(sweep.base, path)
    for keys, where in givers:
        if not in_base and _prefix(path, keys):
            return path_text(where)
    return path_text(("base",) + tuple(path))


def _has(tree, path) -> bool:
    for p in path:
        if isinstance(tree, dict) and p in tree or isinstance(tree, list) and isinstance(p, int) and p < len(tree):
            tree = tree[p]
        else:
            return False
    return True


def expand(sweep: SweepSpec) -> list[Point]:
    """Every point of the sweep, each scene validated (SpecError names the point and field)."""
    axes = sweep.axes()
    paths = list(sweep.grid)
    variants = sweep.systems or {axes["system"][0]: Variant()}
    points = []
    for index in itertools.product(*(range(len(v)) for v in axes.values())):
        label = axes["system"][index[0]]
        scene = copy.deepcopy(sweep.base)
        var = variants[label]
        try:
            _merge(scene, var.set, f"systems.{label}.set")
        except SpecError as err:
            src = _source(sweep, "", err.fields[0][0]) if err.fields else ""
            raise SpecError(f"{err}" + (f"  [from {src}]" if src else "")) from None
        for path in var.remove:
            _remove(scene, path)
        coords = {"system": label}
        for dim_i, path in enumerate(paths, start=1):
            value = list(axes.values())[dim_i][index[dim_i]]
            coords[sweep.axis_name(path)] = value
            try:
                set_path(scene, path, value, where=f"grid[{path!r}]")
            except SpecError as err:  # the path runs into a value: say which field gave it
                src = _source(sweep, label, err.fields[0][0], grid=False) if err.fields else ""
                key = Point(coords=coords, index=tuple(index), scene=scene).key
                raise SpecError(f"sweep point {key}: {err}" + (f"  [from {src}]" if src else "")) from None
        point = Point(coords=coords, index=tuple(index), scene=scene)
        try:
            parse_scene(scene)
        except SpecError as err:
            if not err.fields:
                raise SpecError(f"sweep point {point.key}: {err}") from None
            lines = []
            for path, line in err.fields:
                # the fields the line names (system.Pe needs system.kT > 0), else its own path
                said = re.sub(r"'[^']*'", "", line)  # not the names a 'did you mean' offers
                named = ([path] if path else []) + [_parse_path(m.group(0)) for m in _SCENE_PATH.finditer(said)]
                srcs = list(dict.fromkeys(_source(sweep, label, p) for p in named))
                lines.append(f"  {line}" + (f"  [from {', '.join(srcs)}]" if any(srcs) else ""))
            raise SpecError(f"sweep point {point.key}: invalid scene spec:\n" + "\n".join(lines)) from None
        points.append(point)
    return points


def _non_finite(tree, prefix=()):
    """(path, value) of every NaN or infinite number in nested dicts and lists."""
    if isinstance(tree, float) and not math.isfinite(tree):
        yield prefix, tree
    elif isinstance(tree, dict):
        for k, v in tree.items():
            yield from _non_finite(v, prefix + (k,))
    elif isinstance(tree, list | tuple):
        for i, v in enumerate(tree):
            yield from _non_finite(v, prefix + (i,))


def parse_sweep(data: dict[str, Any] | SweepSpec) -> SweepSpec:
    """Validate a sweep dict (as read from TOML), or raise SpecError naming the fields."""
    if isinstance(data, SweepSpec):
        return data
    if not isinstance(data, dict):
        raise SpecError(f"invalid sweep spec: expected a table, got {show(data)}")
    bad = [f"  {path_text(p)}: must be a finite number, got {v}" for p, v in _non_finite(data)]
    if bad:  # base, set and grid hold scene values unchecked until a point is made of them
        raise SpecError("invalid sweep spec:\n" + "\n".join(bad))
    sweep = validate(SweepSpec, data, "invalid sweep spec")
    expand(sweep)  # every point must be a valid scene
    return sweep


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep TOML file."""
    return parse_sweep(read_toml(path))
