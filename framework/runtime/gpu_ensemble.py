"""Many systems of one scene on the GPU at once: the points of a sweep or replicas, one thread
block each, in one launch per chunk (:meth:`GpuLoop.call_many`)."""
from __future__ import annotations

import time

from rheosim.runtime.simulation import SimulationError


def _check(sims: list) -> None:
    loop = sims[0].gpu_loop
    if any(getattr(sim.gpu_loop, "large", False) for sim in sims):
        raise ValueError("a system on the CUDA backend's large path (rheosim.gpu.backend.LARGE_MIN_N disks or more) "
                         "fills the GPU alone: run it with Simulation.run, not in an ensemble")
    for sim in sims:
        if sim.gpu_loop is None or sim.gpu_loop.key != loop.key or sim.gpu_loop.n != loop.n:
            raise ValueError('an ensemble needs Simulations of one scene on run.backend = "cuda" '
                             "(the same components and number of disks)")


def run_ensemble(sims: list, steps, record: bool = True) -> list[SimulationError | None]:
    """Advance Simulations of one scene (``run.backend = "cuda"``; the same components and N,
    their own seeds, state, shear rate and parameters) together, as ``Simulation.run(steps=...)``
    would one by one: ``steps`` is one count for all or one per system.

    Each system's samples, step count and stops are booked as by its own ``run``; a system that
    stops (a blow-up) leaves the ensemble, which goes on. Returns, per system, None or the
    SimulationError that stopped it. ``wall_seconds`` of each system counts the ensemble's time."""
    if not sims:
        return []
    _check(sims)
    left = [int(steps)] * len(sims) if isinstance(steps, int) else [int(s) for s in steps]
    if len(left) != len(sims) or min(left) < 0:
        raise ValueError("steps: one count >= 0 for all systems or one per system")
    for sim in sims:
        sim.compile()
    errors: list[SimulationError | None] = [None] * len(sims)
    live = [q for q in range(len(sims)) if left[q] > 0]
    loop = sims[0].gpu_loop
    while live:
        size = {q: min(sims[q].spec.run.chunk, left[q]) for q in live}
        chunks = {q: sims[q].chunk_begin(size[q], record) for q in live}
        t0 = time.perf_counter()
        outs = loop.call_many([chunks[q]["values"] for q in live])
        elapsed = time.perf_counter() - t0
        still = []
        for q, out in zip(live, outs):
            sim = sims[q]
            sim.wall_seconds += elapsed
            if record:
                sim.production_seconds += elapsed
            try:
                done = sim.chunk_end(chunks[q], out)
                if done < size[q]:  # a list overflow: the list is larger now, the system goes on
                    done += sim.advance_chunk(size[q] - done, record) if out[0] == 1 else 0
                left[q] -= done
                if left[q] > 0:
                    still.append(q)
            except SimulationError as err:
                errors[q] = err
        live = still
    for sim in sims:
        sim.collect_samples()
    return errors


def run_scenes(sims: list) -> list[SimulationError | None]:
    """``Simulation.run_scene`` for an ensemble: every system's equilibration (discarded), then its
    production (recorded), each of its own length (strains become each system's step counts).
    A [precision] rule is not run in an ensemble (refused)."""
    if any(sim.spec.precision is not None for sim in sims):
        raise ValueError("a scene with a [precision] rule runs alone (Simulation.run_scene), not in an ensemble")
    errors: list[SimulationError | None] = [None] * len(sims)

    def phase(counts, record):
        live = [q for q in range(len(sims)) if errors[q] is None]
        for q, err in zip(live, run_ensemble([sims[q] for q in live], [counts[q] for q in live], record)):
            errors[q] = err

    runs = [sim.spec.run for sim in sims]
    phase([r.equilibration_steps for r in runs], False)
    phase([sim.steps_for_strain(r.equilibration_strain) if r.equilibration_strain else 0
           for sim, r in zip(sims, runs)], False)
    phase([r.steps if r.steps is not None else sim.steps_for_strain(r.strain) for sim, r in zip(sims, runs)], True)
    return errors
