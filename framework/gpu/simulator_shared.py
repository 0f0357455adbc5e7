"""Shared arrays that every thread of a block sees, in the CUDA simulator.

The simulator (``NUMBA_ENABLE_CUDASIM=1``) runs each thread of a block as a Python thread. Its
``cuda.shared.array`` finds the block's array by the calling line and makes it on first use, with
a look-up and a store that are not one step: two threads that both reach the line before either
has stored the array get two different arrays. A reduction over the block (thread 0 reading what
the others wrote, as ``step_kernel`` of :mod:`.large_source` does) then reads uninitialised memory.
Measured with a 16-thread block summing ones at ``sys.setswitchinterval(1e-6)``: 1 block in 1200
was wrong; in CI it showed as a spurious overlap stop of a large-path run under load.

:func:`thread_safe_shared_arrays` replaces that method with one that looks up and stores under a
lock, keyed as the simulator keys it (the caller's file and line). Real GPUs are not affected.
"""
from __future__ import annotations

import sys
import threading

_LOCK = threading.Lock()


def thread_safe_shared_arrays() -> bool:
    """Make the simulator's ``cuda.shared.array`` thread safe (once per process). Returns True if
    the simulator's method is now the locked one, False if this Numba's simulator is not the kind
    this fixes (no ``_allocations`` table): then nothing is changed."""
    import numpy as np
    from numba.core import types
    from numba.cuda.simulator import kernelapi
    from numba.np import numpy_support

    cls = kernelapi.FakeCUDAShared
    if getattr(cls.array, "rheosim_locked", False):  # done before
        return True
    if "_allocations" not in getattr(cls.__init__, "__code__", object()).co_names:
        return False
    unlocked = cls.array

    def array(self, shape, dtype):
        if shape == 0:  # dynamic shared memory: one buffer, no look-up
            return unlocked(self, shape, dtype)
        if isinstance(dtype, types.Type):
            dtype = numpy_support.as_dtype(dtype)
        frame = sys._getframe(1)
        caller = (frame.f_code.co_filename, frame.f_lineno)
        with _LOCK:
            res = self._allocations.get(caller)
            if res is None:
                res = np.empty(shape, dtype)
                self._allocations[caller] = res
        return res

    array.rheosim_locked = True
    array.unlocked = unlocked  # the simulator's own (for the test that shows the race)
    array.__doc__ = unlocked.__doc__
    cls.array = array
    return True
