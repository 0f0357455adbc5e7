"""run.loop and run.threads resolved for a scene: the serial or the multithreaded CPU loop."""
from __future__ import annotations

import os

import numba

from rheosim.compose.parallel import PARALLEL_AUTO_MIN_N, PARALLEL_AUTO_MIN_THREADS, parallel_unsupported
from rheosim.scene.specs import SpecError


# set by a sweep in its local worker processes: the threads each may use (the cores over the workers)
WORKER_THREADS_ENV = "RHEOSIM_WORKER_THREADS"


def parallel_mode(spec, n: int, gap_check: bool) -> tuple[bool, int]:
    """(parallel, threads): whether the loop is the parallel one, and its thread count. 'auto' is
    parallel from PARALLEL_AUTO_MIN_N disks and PARALLEL_AUTO_MIN_THREADS threads on, when the
    scene allows it and run.near_list is not 'on', with at most the worker's share of the cores in a
    sweep's pool; an explicit 'parallel' the scene does not allow is refused, naming the component."""
    run = spec.run
    available = numba.config.NUMBA_NUM_THREADS
    threads = run.threads or available
    share = os.environ.get(WORKER_THREADS_ENV, "")  # a sweep's pool worker: its share of the cores
    auto_threads = min(threads, max(1, int(share))) if share.strip().isdigit() else threads
    if threads > available:
        raise SpecError(f"run.threads = {threads}: Numba has {available} threads here (NUMBA_NUM_THREADS); "
                        f"give at most {available}, or set NUMBA_NUM_THREADS before starting")
    if run.loop == "serial" or run.backend != "cpu":
        return False, threads
    why = parallel_unsupported(spec.integrator, spec.boundary, spec.observers, gap_check, spec.potentials)
    if run.loop == "auto":
        # an explicit run.near_list = "on" asks for the serial loop's near list: auto keeps it
        on = (why is None and n >= PARALLEL_AUTO_MIN_N and auto_threads >= PARALLEL_AUTO_MIN_THREADS
              and getattr(run, "near_list", "auto") != "on")
        return on, auto_threads
    if why:
        raise SpecError(f'run.loop = "parallel": {why}')
    return True, threads
