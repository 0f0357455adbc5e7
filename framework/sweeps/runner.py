"""Run a sweep's points: in this process, in a local process pool, or on a dask cluster.

Each point is run by :func:`run_point` on a worker, which claims it, runs the scene and writes
its own region and run group into the store: results never travel back through the pool or
the scheduler, only a few words of status. A point that fails (a blow-up, a bad parameter) is
recorded as failed with its message (and, for a blow-up, the last good state) and the others
go on.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

from rheosim.scene.specs import parse_scene
from rheosim.results.store import StoreError, SweepStore
from rheosim.scene.sweep import Point, SweepSpec
from rheosim.sweeps.point import run_point


@dataclass
class SweepReport:
    """What a call to :func:`run_sweep` did."""

    total: int
    done_before: int
    ran: int = 0
    failed: list[tuple[str, str]] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # held by another live process
    wall_time_s: float = 0.0
    failed_before: list[tuple[str, str]] = field(default_factory=list)  # failed earlier, not retried now
    in_flight: list[str] = field(default_factory=list)  # running when the sweep was interrupted
    done_at_stop: int = 0  # points done in the store when the sweep was interrupted


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by an interrupt (Ctrl-C; SIGTERM through the command line): ``report``
    says what finished and which points were in flight (their workers were stopped; the same
    command reruns them, from their checkpoint where run.checkpoint_every is set)."""

    def __init__(self, report: SweepReport):
        super().__init__(f"sweep interrupted with {len(report.in_flight)} points in flight")
        self.report = report


def _worker_init(parent: int, threads: int) -> None:  # pragma: no cover - runs in pool workers
    """A pool worker: its share of the cores for run.loop = 'auto', and its end with the sweep's.
    It ignores SIGINT (a Ctrl-C reaches the whole process group): the sweep decides, names the
    points its workers hold and stops them."""
    import signal

    from rheosim.runtime.parallel_mode import WORKER_THREADS_ENV

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ[WORKER_THREADS_ENV] = str(threads)
    _die_with_parent(parent)


def _die_with_parent(parent: int | None = None) -> None:  # pragma: no cover - runs in pool workers
    """Pool workers end when the sweep process is killed (Linux), so no orphan writes later."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:
            pass
    if parent is not None and os.getppid() != parent:  # the sweep died before the signal was armed
        os._exit(1)


class _Display:
    """done/total, running, failed and time left, on a rich progress bar (or nothing)."""

    def __init__(self, total: int, done_before: int, enabled: bool):
        self.enabled = enabled and total > 0
        self.done = self.failed = 0
        self.total = total
        if self.enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[info]}"), TimeRemainingColumn())
            self.bar.start()
            self.task = self.bar.add_task("sweep", total=total, info=f"({done_before} done before)")

    def update(self, result: dict, running: int) -> None:
        if result["state"] == "failed":
            self.failed += 1
        self.done += 1
        if self.enabled:
            self.bar.update(self.task, advance=1, info=f"running {running}, failed {self.failed}")

    def close(self):
        if self.enabled:
            self.bar.stop()


def run_sweep(sweep: SweepSpec, out: str | Path, *, workers: int | None = None, scheduler=None,
              retry_failed: bool | None = None, progress: bool = False) -> SweepReport:
    """Run every point of ``sweep`` not yet in the store ``out``.

    workers: local processes (default: all cores; 1 runs in this process). scheduler: a dask
    ``distributed`` scheduler address (``tcp://host:8786``), a ``Client`` or a cluster object;
    then the points run on its workers, which must see ``out`` on a shared file system.
    """
    t0 = time.perf_counter()
    store = SweepStore.create_or_open(out, sweep)
    store.repair_status()
    todo = store.todo(retry_failed)
    total = len(store.points)
    todo_keys = {p.key for p in todo}
    statuses = store.statuses()
    earlier = [st for st in statuses if st.key not in todo_keys]
    report = SweepReport(total=total, done_before=sum(st.state == "done" for st in earlier),
                         failed_before=[(st.key, st.message) for st in earlier if st.state == "failed"])
    path = str(Path(out).resolve())
    preds = sweep.predecessors(store.points)
    after = {p.key: preds.get(p.key) for p in todo}
    held = {st.key for st in statuses if st.state == "running"}
    if sweep.continuation is not None and todo and parse_scene(todo[0].scene).run.backend == "cuda":
        raise StoreError("continuation runs points one after another along its axis; the cuda backend's batched "
                         "sweep does not: drop [continuation] or run on the cpu backend")
    display = _Display(len(todo), report.done_before, progress)

    started: set[str] = set()  # submitted and not yet recorded

    def start(key: str) -> str:
        started.add(key)
        return key

    def record(res: dict, running: int) -> None:
        started.discard(res["key"])
        if res["state"] == "done":
            report.ran += 1
        elif res["state"] == "failed":
            report.ran += 1
            report.failed.append((res["key"], res["message"]))
        else:
            report.skipped.append(res["key"])
        display.update(res, running)

    # a continued point waits for its predecessor (one of todo) to be committed; one whose
    # predecessor another process holds is left for that process's sweep, and so is the rest of
    # its chain (started here, it would begin afresh: its result would depend on the scheduling)
    blocked = {p.key: after[p.key] for p in todo if after[p.key] in held}
    grew = True
    while grew:
        grew = False
        for p in todo:
            if p.key not in blocked and after[p.key] in blocked:
                blocked[p.key] = blocked[after[p.key]]
                grew = True
    for p in todo:
        if p.key in blocked:
            why = (f"waits for {after[p.key]}, held by another process" if after[p.key] in held else
                   f"waits for {after[p.key]}, whose chain waits for {blocked[p.key]}, held by another process")
            record({"key": p.key, "state": "skipped", "wall_time_s": 0.0, "message": why}, 0)
    todo = [p for p in todo if p.key not in blocked]
    keys = {p.key for p in todo}

    def waves(points):
        """The points in rounds whose predecessors are all in earlier rounds (or not to run)."""
        left, done_keys, out = list(points), set(), []
        while left:
            wave = [p for p in left if after[p.key] not in keys or after[p.key] in done_keys]
            out.append(wave)
            done_keys |= {p.key for p in wave}
            left = [p for p in left if p.key not in done_keys]
        return out

    try:
        if scheduler is not None:
            for wave in waves(todo):
                _run_dask(scheduler, path, wave, record, after, start)
        elif todo and parse_scene(todo[0].scene).run.backend == "cuda":
            from rheosim.sweeps.gpu_points import run_points_on_gpu

            for p in todo:
                start(p.key)
            run_points_on_gpu(path, todo, record)
        elif (workers or os.cpu_count() or 1) == 1 or len(todo) <= 1:
            for wave in waves(todo):
                for p in wave:
                    start(p.key)
                    record(run_point(path, p, after[p.key]), 0)
        elif sweep.continuation is not None:
            _run_chains(path, todo, after, keys, workers, record, start, lambda: claimed(store, started))
        else:
            n = min(workers or os.cpu_count() or 1, len(todo))
            with _local_pool(n, lambda: claimed(store, started)) as pool:
                futures = {pool.submit(run_point, path, p) for p in todo if start(p.key)}
                while futures:
                    finished, futures = wait(futures, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        record(fut.result(), min(len(futures), n))
    except KeyboardInterrupt as stop:
        # a local pool names the points its live workers held (queued ones never started)
        report.in_flight = sorted(getattr(stop, "claimed", started))
        report.done_at_stop = sum(st.state == "done" for st in store.statuses())
        report.wall_time_s = time.perf_counter() - t0
        raise SweepInterrupted(report) from None
    finally:
        display.close()
    report.wall_time_s = time.perf_counter() - t0
    return report


def _pool(n: int) -> ProcessPoolExecutor:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    share = max(1, cores // n)  # threads per worker for run.loop = 'auto'
    return ProcessPoolExecutor(max_workers=n, mp_context=get_context("spawn"), initializer=_worker_init,
                               initargs=(os.getpid(), share))


def claimed(store: SweepStore, keys: set[str]) -> set[str]:
    """The points of ``keys`` whose claim a live process holds now."""
    return {st.key for st in store.statuses() if st.state == "running" and st.key in keys}


@contextlib.contextmanager
def _local_pool(n: int, holding=None):
    """A local process pool; on an interrupt (or any error) its workers are stopped at once rather
    than waited for (a stopped point's claim is abandoned, and the same command reruns it).
    ``holding()``: the points the workers hold, read before they are stopped and attached to a
    KeyboardInterrupt as ``claimed``."""
    pool = _pool(n)
    try:
        yield pool
    except BaseException as err:
        if isinstance(err, KeyboardInterrupt) and holding is not None:
            try:
                err.claimed = holding()
            except Exception:  # noqa: BLE001 - the store unreadable: name every submitted point
                pass
        for child in multiprocessing.active_children():
            child.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_chains(path: str, todo: list[Point], after: dict, keys: set, workers: int | None, record,
                start=lambda key: key, holding=None) -> None:
    """Continued points in a local pool: each is submitted once its predecessor has been committed."""
    n = min(workers or os.cpu_count() or 1, len(todo))
    successors: dict[str, list[Point]] = {}
    for p in todo:
        successors.setdefault(after[p.key], []).append(p)
    with _local_pool(n, holding) as pool:
        futures = {pool.submit(run_point, path, p, after[p.key]): start(p.key) for p in todo if after[p.key] not in keys}
        while futures:
            finished, _ = wait(set(futures), return_when=FIRST_COMPLETED)
            for fut in finished:
                key = futures.pop(fut)
                record(fut.result(), min(len(futures), n))
                for q in successors.get(key, []):
                    futures[pool.submit(run_point, path, q, key)] = start(q.key)


def _run_dask(scheduler, path: str, todo: list[Point], record, after: dict | None = None,
              start=lambda key: key) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover
        raise RuntimeError("--scheduler needs dask.distributed: pip install 'rheosim[dask]'") from None
    own = isinstance(scheduler, str)
    client = Client(scheduler) if own else (scheduler if isinstance(scheduler, Client) else Client(scheduler))
    try:
        futures = [client.submit(run_point, path, p, (after or {}).get(p.key), pure=False,
                                 key=f"rheosim-point-{p.key}-{time.time_ns()}") for p in todo if start(p.key)]
        remaining = len(futures)
        for fut in as_completed(futures):
            remaining -= 1
            record(fut.result(), remaining)
    finally:
        if own or not isinstance(scheduler, Client):
            client.close()
