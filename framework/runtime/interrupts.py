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


class StopFlag:
    """Where a signal is recorded (``signum``, 0 until one arrives); a Simulation given it as
    ``stop_flag`` stops at the end of its current chunk once it is set."""

    def __init__(self):
        self.signum = 0


@contextlib.contextmanager
def _handled(signums, on_signal):
    """While inside, each of ``signums`` records itself in the yielded StopFlag, then calls
    ``on_signal(signum)``; the previous handlers are restored on leaving."""
    flag = StopFlag()

    def handler(signum, frame):  # noqa: ARG001 - the handler's signature
        flag.signum = signum
        on_signal(signum)

    old = {s: signal.signal(s, handler) for s in signums}
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def stop_on_signals(signums=(signal.SIGINT, signal.SIGTERM)):
    """While inside, SIGINT and SIGTERM set the yielded StopFlag instead of ending the process (a
    signal before the Simulation exists is kept: it stops the run after its first chunk)."""
    return _handled(signums, lambda signum: None)


def _raise_interrupt(signum: int) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def interrupt_on_signals(signums=(signal.SIGINT, signal.SIGTERM)):
    """While inside, SIGINT and SIGTERM raise KeyboardInterrupt in the main thread (a sweep stops
    at once, its finished points committed); the yielded StopFlag says which signal it was."""
    return _handled(signums, _raise_interrupt)
