"""Stopping a run on SIGINT or SIGTERM at the end of its current chunk, its results kept.

The compiled chunk cannot be interrupted; a signal sets ``Simulation.stop_request`` and the run
raises :class:`Interrupted` when the chunk returns, with every sample of the finished chunks
collected. ``rheosim run`` then writes the partial Dataset (attrs ``partial = 1``, the strain and
steps reached) and the state (a checkpoint .npz), and exits 128 + the signal number.
"""
from __future__ import annotations

import contextlib
import signal


class Interrupted(RuntimeError):
    """A run stopped by a signal at the end of a chunk (``signum``; ``step``: the state's step)."""

    def __init__(self, signum: int, step: int):
        super().__init__(f"stopped by {signal.Signals(signum).name} at step {step} (the end of a chunk)")
        self.signum = signum
        self.step = step


@contextlib.contextmanager
def stop_on_signals(sim, signums=(signal.SIGINT, signal.SIGTERM)):
    """While inside, SIGINT and SIGTERM ask ``sim`` to stop at the end of its current chunk."""
    def ask(signum, frame):  # noqa: ARG001 - the handler's signature
        sim.stop_request = signum

    old = {s: signal.signal(s, ask) for s in signums}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
