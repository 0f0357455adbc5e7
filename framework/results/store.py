"""A sweep's zarr store: one labelled grid, one region per point, written atomically.

Layout of ``store.zarr``::

    (root)        summary variables (tau, P, mu, J, eta, ... with _err) and per-point
                  bookkeeping (status, wall_time_s, steps_per_second, ...) on the dimensions
                  (system, <grid axes>), one chunk per point; attrs: the sweep spec (JSON),
                  its digest, the package version
    runs/<key>    the point's full Dataset (time series, u_x(y), attrs: spec, seed, version,
                  wall time, status, message); a failed point holds only attrs
    claims/<key>.json   a point being run: host, pid, start time; its mtime is a heartbeat
    claims/<key>.progress.json  how far it has got (strain, steps, wall time; rheosim status)
    claims/events.jsonl one line per commit (who, when, the token its run group carries)
    states/<key>.final_state.npz  a done point's final State (where a continued point starts)
    states/<key>.resume.npz       the last checkpoint of a point still running (run.checkpoint_every):
                  a sweep killed while it ran resumes the point from there, bit for bit

The template (metadata, coordinates, NaN-filled variables) is written once, by renaming a
finished temporary store into place, and never rewritten. A point commits by renaming its
finished ``runs/<key>`` group into place after its summary region is written; so at every
moment the store opens cleanly, and a point is either done (its run group exists) or not.
Chunk files are written by zarr through a temporary file and a rename, so a killed write
leaves the old chunk. A killed sweep restarted with the same command runs only what has no
run group.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
import zarr

from rheosim.results.point_progress import PROGRESS, progress_text, read_progress
from rheosim.scene.specs import SpecError
from rheosim.results.store_template import summary_variables, template  # noqa: F401 (re-exported)
from rheosim.scene.sweep import BOOKKEEPING, STATUS_CODES  # noqa: F401 (re-exported)
from rheosim.scene.sweep import Point, SweepSpec, expand, parse_sweep

STALE_AFTER_S = 600.0  # a claim whose heartbeat is older than this is abandoned
HEARTBEAT_S = 30.0


FINAL_STATE = ".final_state.npz"  # states/<key> + this: a done point's final state (where a continued one starts)
RESUME = ".resume.npz"  # states/<key> + this: the checkpoint of a point still running (run.checkpoint_every)


class StoreError(RuntimeError):
    """The store cannot be used for this sweep (another sweep's store, or damaged)."""


@dataclass
class PointStatus:
    """Where one point stands: 'done', 'failed', 'running' or 'pending', with details."""

    key: str
    state: str
    message: str = ""
    host: str = ""
    pid: int = 0
    wall_time_s: float = math.nan


class SweepStore:
    """A sweep's store on disk (see the module docstring)."""

    def __init__(self, path: str | Path, sweep: SweepSpec, points: list[Point]):
        self.path = Path(path)
        self.sweep = sweep
        self.points = points
        self.by_key = {p.key: p for p in points}

    # ------------------------------------------------------------------ create / open
    @classmethod
    def create_or_open(cls, path: str | Path, sweep: SweepSpec) -> "SweepStore":
        """Write the template if the store is new; else check it holds this sweep."""
        path = Path(path)
        points = expand(sweep)
        if not path.exists():
            tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
            template(sweep, points).to_zarr(tmp, mode="w", consolidated=False)
            root = zarr.open_group(tmp, mode="a")
            root.create_group("runs")
            root.create_group("claims")
            root.create_group("states")
            try:
                os.rename(tmp, path)
            except OSError:  # another process made it first
                shutil.rmtree(tmp, ignore_errors=True)
        problem = store_mismatch(path, sweep)
        if problem:
            raise StoreError(problem)
        return cls(path, sweep, points)

    @classmethod
    def open(cls, path: str | Path) -> "SweepStore":
        """Open an existing store with the sweep it was made for."""
        path = Path(path)
        if not (path / "zarr.json").exists():
            raise StoreError(f"{path}: not a rheosim sweep store (no zarr.json)")
        attrs = json.loads((path / "zarr.json").read_text()).get("attributes", {})
        if "sweep" not in attrs:
            raise StoreError(f"{path}: not a sweep store (no 'sweep' attribute)")
        sweep = parse_sweep(json.loads(attrs["sweep"]))
        return cls(path, sweep, expand(sweep))

    @classmethod
    def open_light(cls, path: str | Path) -> "SweepStore":
        """Open for writing points only (no expansion of the grid): what a worker needs."""
        path = Path(path)
        attrs = json.loads((path / "zarr.json").read_text()).get("attributes", {})
        return cls(path, SweepSpec.model_validate(json.loads(attrs["sweep"])), [])

    def attrs(self) -> dict:
        return json.loads((self.path / "zarr.json").read_text()).get("attributes", {})

    def dataset(self) -> xr.Dataset:
        """The summary grid as a Dataset (lazy)."""
        return xr.open_zarr(self.path, consolidated=False, chunks=None)

    def final_state(self, key: str):
        """The State a done point ended in (None if it is not done or stored none)."""
        from rheosim.core.state import State

        attrs = self._run_attrs(key)
        path = self.path / "states" / f"{key}{FINAL_STATE}"
        if attrs is None or attrs.get("status") != "done" or not path.exists():
            return None
        return State.load(path)

    def resume_path(self, key: str, create: bool = True) -> Path:
        """``states/<key>.resume.npz``: the checkpoint of a point being run with run.checkpoint_every
        (removed when the point commits); ``create``: make the states group first if the store has none."""
        if create and not (self.path / "states" / "zarr.json").exists():
            zarr.open_group(self.path, mode="a").require_group("states")
        return self.path / "states" / f"{key}{RESUME}"

    def run_dataset(self, key: str) -> xr.Dataset:
        """The full Dataset of one done point."""
        return xr.open_zarr(self.path / "runs" / key, consolidated=False, chunks=None)

    # ------------------------------------------------------------------ status
    def _run_attrs(self, key: str) -> dict | None:
        meta = self.path / "runs" / key / "zarr.json"
        if not meta.exists():
            return None
        return json.loads(meta.read_text()).get("attributes", {})

    def point_status(self, key: str) -> PointStatus:
        attrs = self._run_attrs(key)
        if attrs is not None:
            return PointStatus(key, attrs.get("status", "done"), attrs.get("message", ""),
                               attrs.get("host", ""), int(attrs.get("pid", 0)),
                               float(attrs.get("wall_time_s", math.nan)))
        claim = self._read_claim(key)
        if claim is not None:
            if _claim_alive(claim, self._claim_path(key)):
                progress = read_progress(self.progress_path(key))
                how = f"; {progress_text(progress)}" if progress else ""
                return PointStatus(key, "running", f"since {time.ctime(claim['started'])}{how}", claim["host"],
                                   claim["pid"])
            return PointStatus(key, "pending", f"abandoned by {claim['host']}:{claim['pid']}")
        return PointStatus(key, "pending")

    def statuses(self) -> list[PointStatus]:
        return [self.point_status(p.key) for p in self.points]

    def todo(self, retry_failed: bool | None = None) -> list[Point]:
        """Points not done (and not failed, unless retrying), in grid order."""
        retry = self.sweep.retry_failed if retry_failed is None else retry_failed
        out = []
        for p in self.points:
            st = self.point_status(p.key)
            if st.state == "pending" or (retry and st.state == "failed"):
                out.append(p)
        return out

    def repair_status(self) -> int:
        """Make the root ``status`` variable agree with the run groups; returns points fixed."""
        ds = self.dataset()
        codes = ds["status"].values
        fixed = 0
        for p in self.points:
            st = self.point_status(p.key).state
            want = STATUS_CODES.get(st, 0)
            if codes[p.index] != want:
                self._write_region(p, {"status": want}, only=("status",))
                fixed += 1
        return fixed

    # ------------------------------------------------------------------ claims
    def _claim_path(self, key: str) -> Path:
        return self.path / "claims" / f"{key}.json"

    def _read_claim(self, key: str) -> dict | None:
        try:
            return json.loads(self._claim_path(key).read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def claim(self, key: str) -> bool:
        """Take the point for this process (atomic create); False if someone live holds it or it is done."""
        if self._run_attrs(key) is not None and self._run_attrs(key).get("status") == "done":
            return False
        path = self._claim_path(key)
        mine = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.time(), "token": uuid.uuid4().hex}
        text = json.dumps(mine)
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            old = self._read_claim(key)
            if old is not None and _claim_alive(old, path):
                return False
            tmp = path.with_name(f".{path.name}.{mine['token']}")
            tmp.write_text(text)
            os.replace(tmp, path)  # take over an abandoned claim
            time.sleep(0.05)
            now = self._read_claim(key)
            if now is None or now.get("token") != mine["token"]:
                return False
        else:
            with os.fdopen(fd, "w") as f:
                f.write(text)
        self.progress_path(key).unlink(missing_ok=True)  # a dead run's news is not this run's
        return True

    def release(self, key: str) -> None:
        self.progress_path(key).unlink(missing_ok=True)
        self._claim_path(key).unlink(missing_ok=True)

    def progress_path(self, key: str) -> Path:
        """``claims/<key>.progress.json``: how far a running point has got (rheosim.results.point_progress)."""
        return self.path / "claims" / f"{key}{PROGRESS}"

    def heartbeat(self, key: str) -> "Heartbeat":
        return Heartbeat(self._claim_path(key))

    # ------------------------------------------------------------------ writing a point
    def _write_region(self, point: Point, values: dict[str, float], only=None) -> None:
        dims = list(self.sweep.axes())
        names = only or list(values)
        data = {name: (dims, np.full((1,) * len(dims), values[name])) for name in names}
        region = {d: slice(i, i + 1) for d, i in zip(dims, point.index)}
        xr.Dataset(data).to_zarr(self.path, region=region, mode="r+", consolidated=False)

    def commit(self, point: Point, run: xr.Dataset | None, attrs: dict, extra: xr.Dataset | None = None,
               final_state=None) -> bool:
        """Write a finished (``run`` given) or failed (``run`` None) point; False if it was already done.

        ``extra``: variables kept with a failed point (its last good state). ``final_state``: the
        State a done point ended in (``states/<key>.final_state.npz``, written atomically before the
        run group's atomic rename, and read only once the group says done: a continued point
        starts from it, :meth:`final_state`).
        """
        key = point.key
        runs = self.path / "runs"
        if self._run_attrs(key) is not None and self._run_attrs(key).get("status") == "done":
            return False
        template = self.dataset()
        if run is not None:
            values = {}
            for name in template.data_vars:
                if name == "status":
                    continue
                if name in run and run[name].size == 1:
                    values[name] = float(np.asarray(run[name].values).ravel()[0])
                elif name in attrs:
                    values[name] = float(attrs[name])
                else:
                    values[name] = math.nan
            self._write_region(point, values)
            ds = run.copy()
            ds.attrs.update({k: v for k, v in attrs.items() if v is not None})
            ds.attrs["status"] = "done"
        else:
            ds = (extra.copy() if extra is not None else xr.Dataset())
            ds.attrs.update({**attrs, "status": "failed"})
        token = uuid.uuid4().hex
        tmp = runs / f".{key}.{token[:8]}.tmp"
        ds.attrs["point"] = json.dumps(point.coords)
        ds.attrs["commit_token"] = token
        ds.to_zarr(tmp, mode="w", consolidated=False)
        if final_state is not None and run is not None:
            if not (self.path / "states" / "zarr.json").exists():  # a store made before continuation
                zarr.open_group(self.path, mode="a").require_group("states")
            final_state.save(self.path / "states" / f"{key}{FINAL_STATE}", attrs.get("spec", ""))
        # logged before the rename: a kill in between leaves a line whose token no run group has
        self.log("commit", key, status=ds.attrs["status"], token=token)
        old = runs / key
        if old.exists():  # a failed point being retried
            trash = runs / f".{key}.{uuid.uuid4().hex[:8]}.old"
            os.replace(old, trash)
            shutil.rmtree(trash, ignore_errors=True)
        try:
            os.rename(tmp, old)
        except OSError:  # another process committed it between our check and now
            shutil.rmtree(tmp, ignore_errors=True)
            return False
        self._write_region(point, {"status": STATUS_CODES[ds.attrs["status"]]}, only=("status",))
        return True

    def log(self, event: str, key: str, **info) -> None:
        """Append one line to claims/events.jsonl (one write with O_APPEND: lines never interleave)."""
        line = json.dumps({"event": event, "key": key, "host": socket.gethostname(), "pid": os.getpid(),
                           "time": time.time(), **info}) + "\n"
        fd = os.open(self.path / "claims" / "events.jsonl", os.O_CREAT | os.O_APPEND | os.O_WRONLY, 0o644)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)

    def events(self) -> list[dict]:
        """Every logged event (commits), oldest first."""
        path = self.path / "claims" / "events.jsonl"
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


class Heartbeat:
    """Touch a claim file every HEARTBEAT_S seconds while a point runs (context manager)."""

    def __init__(self, path: Path):
        self.path = path
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def _beat(self):
        while not self._stop.wait(HEARTBEAT_S):
            try:
                os.utime(self.path)
            except FileNotFoundError:
                return

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()


def _pid_alive(pid: int) -> bool:
    """True if the process runs (a zombie, killed but not yet reaped, counts as dead)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc: trust kill(0)
    return stat.rsplit(")", 1)[-1].split()[0] not in ("Z", "X")


def _claim_alive(claim: dict, path: Path) -> bool:
    """A claim is live if its process runs (same host) or its heartbeat is recent (other hosts)."""
    if claim.get("host") == socket.gethostname():
        return _pid_alive(int(claim["pid"]))
    try:
        return time.time() - path.stat().st_mtime < STALE_AFTER_S
    except FileNotFoundError:
        return False


def store_mismatch(path: str | Path, sweep: SweepSpec) -> str:
    """Why the existing ``path`` cannot take ``sweep`` (which store, whose sweep, what to do), or ''."""
    path = Path(path)
    try:
        attrs = json.loads((path / "zarr.json").read_text()).get("attributes", {})
    except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
        return (f"--out {path}: exists and is not a zarr store; write the sweep {sweep.name!r} to another --out")
    theirs = attrs.get("sweep_digest")
    if theirs == sweep.digest():
        return ""
    if theirs is None:
        return (f"--out {path}: is a zarr store but holds no sweep (a single run's output?); "
                f"write the sweep {sweep.name!r} to another --out")
    return (f"--out {path}: holds another sweep, {attrs.get('sweep_name')!r} (digest {theirs}), not this one "
            f"({sweep.name!r}, digest {sweep.digest()}): write to another --out, or, to resume "
            f"{attrs.get('sweep_name')!r}, rerun the same sweep file that made it (the digest covers its name, "
            "base, systems, grid and names)")


def check_store_sweep(path: str | Path, sweep: SweepSpec) -> None:
    """Raise SpecError if ``path`` exists and cannot take ``sweep`` (checked before anything runs)."""
    if Path(path).exists():
        problem = store_mismatch(path, sweep)
        if problem:
            raise SpecError(problem)
