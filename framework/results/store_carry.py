"""A sweep store carried to another machine in one small file: pack what a resume needs, unpack it.

A sweep that outlives a machine (a working period on a node that is wiped, a move from a cluster to
a laptop) needs, to go on where it stopped: each done point's summary and bookkeeping, its final
state (where a continued point starts) and the checkpoint of each point that was running
(``states/<key>.resume.npz``). The full store also holds the points' time series, which make it
large. :func:`pack` writes, into one zip file,

    carry.json                    format, the sweep spec and digest, the version, and per done point
                                  its run Dataset (``Dataset.to_dict``) without the variables longer
                                  than ``max_values`` (named in the point's ``carry_dropped`` attr)
    states/<key>.final_state.npz  each done point's final state, byte for byte
    states/<key>.resume.npz       each unfinished point's last checkpoint, byte for byte

and :func:`unpack` commits those points into a store of the same sweep (made if absent), through
the store's own atomic commit. Points the target already has are left as they are; nothing is
written over. The sweep then resumes as if it had never moved: a continued point starts from the
carried final state, a checkpointed point from the carried checkpoint, and both end bit for bit as
in the store that never moved (tests/test_store_carry.py). Numbers are carried exactly (JSON
floats round-trip float64).
"""
from __future__ import annotations

import io
import json
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from rheosim.core.version import __version__
from rheosim.results.store import FINAL_STATE, RESUME, SweepStore, StoreError
from rheosim.scene.sweep import parse_sweep

FORMAT = 1
MAX_VALUES = 512  # a run variable with more values than this (a time series) is not carried


@dataclass
class CarryReport:
    """What :func:`pack` or :func:`unpack` moved (point keys)."""

    done: list[str] = field(default_factory=list)
    resume: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)  # unpack: points the target store already had
    failed: list[str] = field(default_factory=list)  # pack: failed points, not carried (they rerun)


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _run_dict(ds: xr.Dataset, max_values: int) -> dict:
    big = sorted(str(v) for v in ds.variables if ds[v].size > max_values)
    small = ds.drop_vars(big).load()
    out = small.to_dict(data="list")
    out["attrs"]["carry_dropped"] = ", ".join(big)
    return out


def pack(store_path: str | Path, out: str | Path, *, max_values: int = MAX_VALUES,
         overwrite: bool = False) -> CarryReport:
    """Write the carry file ``out`` (a zip) of the sweep store ``store_path``; see the module docstring.
    Refuses to replace an existing ``out`` unless ``overwrite``."""
    store = SweepStore.open(store_path)
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out}: exists; pass overwrite=True (--overwrite) to replace it")
    report = CarryReport()
    points: dict[str, dict] = {}
    states = store.path / "states"
    tmp = out.with_name(f".{out.name}.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for point, status in zip(store.points, store.statuses()):
            key = point.key
            if status.state == "done":
                points[key] = _run_dict(store.run_dataset(key), max_values)
                final = states / f"{key}{FINAL_STATE}"
                if final.exists():
                    z.write(final, f"states/{final.name}")
                report.done.append(key)
            else:
                if status.state == "failed":
                    report.failed.append(key)
                resume = states / f"{key}{RESUME}"
                if resume.exists():
                    z.write(resume, f"states/{resume.name}")
                    report.resume.append(key)
        attrs = store.attrs()
        meta = {"format": FORMAT, "sweep": attrs["sweep"], "sweep_digest": attrs.get("sweep_digest"),
                "sweep_name": store.sweep.name, "packed_with": __version__,
                "packed_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "source": str(store.path),
                "points": points, "resume": report.resume, "failed": report.failed}
        z.writestr("carry.json", json.dumps(meta, default=_jsonable))
    tmp.replace(out)
    return report


def read_meta(carry: str | Path) -> dict:
    """The ``carry.json`` of a carry file (the sweep, its digest and the carried points)."""
    with zipfile.ZipFile(carry) as z:
        meta = json.loads(z.read("carry.json"))
    if meta.get("format") != FORMAT:
        raise StoreError(f"{carry}: carry format {meta.get('format')!r}, this rheosim reads {FORMAT}")
    return meta


def unpack(carry: str | Path, store_path: str | Path) -> CarryReport:
    """Commit the points of the carry file ``carry`` into the store ``store_path`` (made for the
    carried sweep if absent; refused if it holds another sweep). Done points the store already has,
    and checkpoints of points it has done or already checkpointed, are kept as they are."""
    from rheosim.core.state import State

    meta = read_meta(carry)
    sweep = parse_sweep(json.loads(meta["sweep"]))
    if meta.get("sweep_digest") not in (None, sweep.digest()):
        raise StoreError(f"{carry}: its sweep's digest {meta['sweep_digest']} is not that of the sweep it holds "
                         f"({sweep.digest()}): the file was made by another rheosim, or edited")
    store = SweepStore.create_or_open(store_path, sweep)
    report = CarryReport()
    with zipfile.ZipFile(carry) as z:
        names = set(z.namelist())
        for key, d in meta["points"].items():
            if key not in store.by_key:
                raise StoreError(f"{carry}: point {key} is not a point of sweep {sweep.name!r}")
            if store.point_status(key).state == "done":
                report.kept.append(key)
                continue
            ds = xr.Dataset.from_dict(d)
            ds.attrs["carried_from"] = f"{Path(carry).name} (packed {meta.get('packed_at', '?')} from {meta.get('source', '?')})"
            final = None
            member = f"states/{key}{FINAL_STATE}"
            if member in names:
                final = State.load(io.BytesIO(z.read(member)))
            store.commit(store.by_key[key], ds, dict(ds.attrs), final_state=final)
            report.done.append(key)
        for key in meta.get("resume", []):
            target = store.resume_path(key)
            if store.point_status(key).state == "done" or target.exists():
                report.kept.append(key)
                continue
            tmp = target.with_name(f".{target.name}.tmp")  # written whole, then renamed into place
            tmp.write_bytes(z.read(f"states/{key}{RESUME}"))
            tmp.replace(target)
            report.resume.append(key)
    return report
