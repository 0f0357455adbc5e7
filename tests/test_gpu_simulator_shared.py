"""The CUDA simulator's shared arrays under threads (rheosim.gpu.simulator_shared): two threads of
one block that reach ``cuda.shared.array`` together get one array. The race is made certain, not
left to the scheduler: the allocation table's look-up answers the first thread only after the
second has been through. The simulator's own method gives the two threads two arrays (the bug
that stopped a large-path CI run with a spurious overlap); the locked one gives them the same."""
from __future__ import annotations

import threading
import time

import numpy as np
from numba import float64
import pytest

kernelapi = pytest.importorskip("numba.cuda.simulator.kernelapi")

from rheosim.gpu.simulator_shared import thread_safe_shared_arrays


class SlowTable(dict):
    """The block's allocation table, whose first look-up reads, then waits 0.3 s before answering."""

    def __init__(self):
        super().__init__()
        self.calls = 0

    def get(self, key, default=None):
        value = super().get(key, default)
        self.calls += 1
        if self.calls == 1:
            time.sleep(0.3)
        return value


def arrays_of_two_threads(method) -> list:
    shared = kernelapi.FakeCUDAShared(0)
    shared._allocations = SlowTable()
    got = [None, None]

    def take(slot):
        got[slot] = method(shared, 8, float64)  # one line: the simulator's key for the array

    threads = [threading.Thread(target=take, args=(k,)) for k in (0, 1)]
    threads[0].start()
    time.sleep(0.05)  # the first thread is in its look-up
    threads[1].start()
    for t in threads:
        t.join()
    return got


def test_two_threads_of_a_block_get_one_shared_array():
    assert thread_safe_shared_arrays()
    locked = kernelapi.FakeCUDAShared.array
    assert locked.rheosim_locked and thread_safe_shared_arrays()  # a second call changes nothing
    assert kernelapi.FakeCUDAShared.array is locked
    a, b = arrays_of_two_threads(locked)
    assert a is b and a.shape == (8,) and a.dtype == np.float64
    a, b = arrays_of_two_threads(locked.unlocked)  # the simulator's own: the race this fixes
    assert a is not b


def test_the_locked_method_keys_arrays_by_line_as_the_simulator_does():
    thread_safe_shared_arrays()
    shared = kernelapi.FakeCUDAShared(16)
    first = shared.array(4, float64)
    second = shared.array(4, float64)
    again = [shared.array(4, float64) for _ in range(2)]
    assert first is not second  # two lines, two arrays
    assert again[0] is again[1]  # one line, one array
    dynamic = shared.array(0, float64)
    assert dynamic.shape == (2,)  # the dynamic buffer (16 bytes) as before
