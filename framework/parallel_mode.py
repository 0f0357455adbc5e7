"""run.loop and run.threads resolved for a scene: the serial or the multithreaded CPU loop."""
from __future__ import annotations

import numba

from .compose.parallel import PARALLEL_AUTO_MIN_N, PARALLEL_AUTO_MIN_THREADS, parallel_unsupported
from .specs import SpecError


def parallel_mode(spec, n: int, gap_check: bool) -> tuple[bool, int]:
    """(parallel, threads): whether the loop is the parallel one, and its thread count. 'auto' is
    parallel from PARALLEL_AUTO_MIN_N disks and PARALLEL_AUTO_MIN_THREADS threads on, when the
    scene allows it; an explicit 'parallel' the scene does not allow is refused, naming the component."""
    run = spec.run
    available = numba.config.NUMBA_NUM_THREADS
    threads = run.threads or available
    if threads > available:
        raise SpecError(f"run.threads = {threads}: Numba has {available} threads here (NUMBA_NUM_THREADS); "
                        f"give at most {available}, or set NUMBA_NUM_THREADS before starting")
    if run.loop == "serial" or run.backend != "cpu":
        return False, threads
    why = parallel_unsupported(spec.integrator, spec.boundary, spec.observers, gap_check)
    if run.loop == "auto":
        return (why is None and n >= PARALLEL_AUTO_MIN_N and threads >= PARALLEL_AUTO_MIN_THREADS), threads
    if why:
        raise SpecError(f'run.loop = "parallel": {why}')
    return True, threads
