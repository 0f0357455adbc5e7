"""Many systems of one scene on the GPU at once: the points of a sweep or replicas, one thread
block each, in one launch per chunk (:meth:`GpuLoop.call_many`)."""
from __future__ import annotations

import time

from ..simulation import SimulationError


def run_ensemble(sims: list, steps: int | None = None, strain: float | None = None,
                 record: bool = True) -> list[SimulationError | None]:
    """Advance Simulations of one scene (``run.backend = "cuda"``; the same components and N,
    their own seeds, state, shear rate and parameters) together by ``steps`` (or ``strain``, which
    must then mean the same number of steps for all), as ``Simulation.run`` would one by one.

    Each system's samples, step count and stops are booked as by its own ``run``; a system that
    stops (a blow-up) leaves the ensemble, which goes on. Returns, per system, None or the
    SimulationError that stopped it. ``wall_seconds`` of each system counts the ensemble's time."""
    if not sims:
        return []
    loop = sims[0]._gpu
    for sim in sims:
        if sim._gpu is None or sim._gpu.key != loop.key or sim._gpu.n != loop.n:
            raise ValueError('run_ensemble needs Simulations of one scene on run.backend = "cuda" '
                             "(the same components and number of disks)")
    if (steps is None) == (strain is None):
        raise ValueError("give exactly one of steps or strain")
    if strain is not None:
        counts = {sim.steps_for_strain(strain) for sim in sims}
        if len(counts) > 1:
            raise ValueError(f"strain {strain} is {sorted(counts)} steps for these systems: give steps")
        steps = counts.pop()
    for sim in sims:
        sim.compile()
    errors: list[SimulationError | None] = [None] * len(sims)
    live = list(range(len(sims)))
    remaining = int(steps)
    while remaining > 0 and live:
        n = min(sims[live[0]].spec.run.chunk, remaining)
        chunks = [sims[q]._chunk_begin(n, record) for q in live]
        t0 = time.perf_counter()
        outs = loop.call_many([c["values"] for c in chunks])
        elapsed = time.perf_counter() - t0
        still = []
        for q, chunk, out in zip(live, chunks, outs):
            sim = sims[q]
            sim.wall_seconds += elapsed
            if record:
                sim.production_seconds += elapsed
            try:
                done = sim._chunk_end(chunk, out)
                while done < n:  # a list overflow: this system catches up alone, then rejoins
                    done += sim._run_chunk(n - done, record)
                still.append(q)
            except SimulationError as err:
                errors[q] = err
        live = still
        remaining -= n
    for sim in sims:
        sim._collect()
    return errors
