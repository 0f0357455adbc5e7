"""A sweep store carried to another machine in one small file: pack what a resume needs, unpack it.

A sweep that outlives a machine (a working period on a node that is wiped, a move from a cluster to
a laptop) needs, to go on where it stopped: each done point's summary and bookkeeping, its final
state (where a continued point starts) and the checkpoint of each point that was running
(``states/<key>.resume.npz``). The full store also holds the points' time series, which make it
large. :func:`pack` writes, into one zip file,

    carry.json                    format, the sweep spec and digest, the version, and per done or
                                  failed point its run Dataset (``Dataset.to_dict``) without the
                                  variables longer than ``max_values`` (named in the point's
                                  ``carry_dropped`` attr; scalars always stay)
    states/<key>.final_state.npz  each done point's final state
    states/<key>.resume.npz       each unfinished point's last checkpoint, byte for byte

and :func:`unpack` commits those points into a store of the same sweep (made if absent), through
the store's own atomic commit: a failed point stays failed (rerun only with retry_failed), a done
point's final state is the same arrays (rewritten with its spec). Points the target already has
(done or failed) are left as they are; nothing is written over, and a damaged carry file is
refused before anything is written. The sweep then resumes as if it had never moved: a continued point starts from the
carried final state, a checkpointed point from the carried checkpoint, and both end bit for bit as
in the store that never moved (tests/test_store_carry.py). Numbers are carried exactly (JSON
floats round-trip float64).
"""
from __future__ import annotations

import io
import json
import os
import time
import uuid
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
    failed: list[str] = field(default_factory=list)  # failed points: their message and small variables
    resume: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)  # unpack: points the target store already had


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _run_dict(ds: xr.Dataset, max_values: int) -> dict:
    """The run Dataset as a dict, without the variables longer than ``max_values`` (never a scalar)."""
    big = sorted(str(v) for v in ds.variables if ds[v].size > max(max_values, 1))
    out = ds.drop_vars(big).load().to_dict(data="list")
    out["attrs"]["carry_dropped"] = ", ".join(big)
    return out


def pack(store_path: str | Path, out: str | Path, *, max_values: int = MAX_VALUES,
         overwrite: bool = False) -> CarryReport:
    """Write the carry file ``out`` (a zip) of the sweep store ``store_path``; see the module docstring.
    Refuses to replace an existing ``out`` unless ``overwrite``, and a folder always."""
    if max_values < 1:
        raise ValueError(f"max_values = {max_values}: must be at least 1 (the summary scalars are always carried)")
    store = SweepStore.open(store_path)
    out = Path(out)
    if out.is_dir():
        raise StoreError(f"{out}: is a folder; name the carry file to write (a .zip)")
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out}: exists; pass overwrite=True (--overwrite) to replace it")
    if not out.parent.is_dir():
        raise StoreError(f"{out}: its folder {out.parent} does not exist; make it first")
    report = CarryReport()
    points: dict[str, dict] = {}
    states = store.path / "states"
    tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
            for point, status in zip(store.points, store.statuses()):
                key = point.key
                if status.state in ("done", "failed"):
                    points[key] = _run_dict(store.run_dataset(key), max_values)
                    (report.done if status.state == "done" else report.failed).append(key)
                final = states / f"{key}{FINAL_STATE}"
                if status.state == "done" and final.exists():
                    z.write(final, f"states/{final.name}")
                resume = states / f"{key}{RESUME}"
                if status.state != "done" and resume.exists():
                    z.write(resume, f"states/{resume.name}")
                    report.resume.append(key)
            attrs = store.attrs()
            meta = {"format": FORMAT, "sweep": attrs["sweep"], "sweep_digest": attrs.get("sweep_digest"),
                    "sweep_name": store.sweep.name, "packed_with": __version__,
                    "packed_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "source": str(store.path),
                    "points": points, "resume": report.resume, "failed": report.failed}
            z.writestr("carry.json", json.dumps(meta, default=_jsonable))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return report


def read_meta(carry: str | Path) -> dict:
    """The ``carry.json`` of a carry file (the sweep, its digest and the carried points)."""
    try:
        with zipfile.ZipFile(carry) as z:
            meta = json.loads(z.read("carry.json"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError) as err:
        raise StoreError(f"{carry}: not a carry file (rheosim carry pack makes them): {err}") from None
    if meta.get("format") != FORMAT:
        raise StoreError(f"{carry}: carry format {meta.get('format')!r}, this rheosim reads {FORMAT}")
    return meta


def unpack(carry: str | Path, store_path: str | Path) -> CarryReport:
    """Commit the points of the carry file ``carry`` into the store ``store_path`` (made for the
    carried sweep if absent; refused if it holds another sweep). Points the store already has (done
    or failed), and checkpoints of points it has or has already checkpointed, are kept as they are.
    The whole file is checked before anything is written."""
    from rheosim.core.state import State
    from rheosim.scene.sweep import expand

    meta = read_meta(carry)
    sweep = parse_sweep(json.loads(meta["sweep"]))
    if meta.get("sweep_digest") not in (None, sweep.digest()):
        raise StoreError(f"{carry}: its sweep's digest {meta['sweep_digest']} is not that of the sweep it holds "
                         f"({sweep.digest()}): the file was made by another rheosim, or edited")
    store_path = Path(store_path)
    if store_path.exists():
        try:
            theirs = json.loads((store_path / "zarr.json").read_text()).get("attributes", {})
        except (OSError, json.JSONDecodeError):
            raise StoreError(f"{store_path}: exists and is not a sweep store; unpack into a new path") from None
        if theirs.get("sweep_digest") != sweep.digest():
            raise StoreError(f"{store_path}: holds {'sweep ' + repr(theirs['sweep_name']) if 'sweep_name' in theirs else 'no sweep'}"
                             f" (digest {theirs.get('sweep_digest')}), not the carried {sweep.name!r} "
                             f"(digest {sweep.digest()}); unpack into a new path")
    keys = {p.key for p in expand(sweep)}
    with zipfile.ZipFile(carry) as z:
        names = set(z.namelist())
        unknown = sorted(set(meta["points"]) - keys) + sorted(set(meta.get("resume", [])) - keys)
        missing = [k for k in meta.get("resume", []) if f"states/{k}{RESUME}" not in names]
        if unknown or missing:
            raise StoreError(f"{carry}: damaged: points not of sweep {sweep.name!r}: {unknown}; "
                             f"checkpoints listed but absent: {missing}")
        store = SweepStore.create_or_open(store_path, sweep)
        report = CarryReport()
        for key, d in meta["points"].items():
            if store.point_status(key).state in ("done", "failed"):
                report.kept.append(key)
                continue
            ds = xr.Dataset.from_dict(d)
            ds.attrs["carried_from"] = f"{Path(carry).name} (packed {meta.get('packed_at', '?')} from {meta.get('source', '?')})"
            if ds.attrs.get("status") == "failed":
                store.commit(store.by_key[key], None, dict(ds.attrs), extra=ds)
                report.failed.append(key)
                continue
            member = f"states/{key}{FINAL_STATE}"
            final = State.load(io.BytesIO(z.read(member))) if member in names else None
            store.commit(store.by_key[key], ds, dict(ds.attrs), final_state=final)
            report.done.append(key)
        for key in meta.get("resume", []):
            target = store.resume_path(key)
            if store.point_status(key).state in ("done", "failed") or target.exists():
                report.kept.append(key)
                continue
            tmp = target.with_name(f".{target.name}.{uuid.uuid4().hex[:8]}.tmp")  # whole, then renamed
            tmp.write_bytes(z.read(f"states/{key}{RESUME}"))
            tmp.replace(target)
            report.resume.append(key)
    return report
