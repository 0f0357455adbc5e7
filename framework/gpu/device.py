"""Plugin kernels compiled for the GPU: a Numba ``@njit`` function becomes a CUDA device function,
and so does every ``@njit`` function it calls, so that a plugin author writes one kernel for both."""
from __future__ import annotations

import types

_DEVICE: dict[int, object] = {}


def _is_dispatcher(obj) -> bool:
    return hasattr(obj, "py_func") and hasattr(obj, "targetoptions")


def _called_names(code) -> set[str]:
    """Global names a code object (and the code objects nested in it) reads."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _called_names(const)
    return names


def device_function(func):
    """The CUDA device version of ``func`` (a Numba dispatcher or a plain function), cached.

    The function's code is rebound to a copy of its globals in which each ``@njit`` function it
    reads is replaced by that function's device version (recursively), then compiled with
    ``cuda.jit(device=True)``. Raises TypeError for a global that cannot run on the device (a
    Python object other than numbers, numpy arrays and modules is left for Numba to refuse)."""
    from numba import cuda

    py = getattr(func, "py_func", func)
    key = id(py)
    if key in _DEVICE:
        return _DEVICE[key]
    glob = dict(py.__globals__)
    for name in _called_names(py.__code__):
        value = glob.get(name)
        if value is not None and _is_dispatcher(value) and value is not func:
            glob[name] = device_function(value)
    clone = types.FunctionType(py.__code__, glob, py.__name__, py.__defaults__, py.__closure__)
    clone.__qualname__ = py.__qualname__
    clone.__doc__ = py.__doc__
    dev = cuda.jit(device=True)(clone)
    _DEVICE[key] = dev
    return dev
