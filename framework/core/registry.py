"""Component registry: built-in plugins plus third-party ones from the entry-point group.

A component is a frozen pydantic spec class with a ``kind`` literal and a ``component``
class variable naming what it is (``potential``, ``noise``, ``boundary``, ``integrator``,
``observer``). Third-party packages expose a module or a callable through the entry-point
group ``rheosim.plugins``; loading it registers its classes with :func:`register`.
"""
from __future__ import annotations

import functools
import importlib
import importlib.metadata

KINDS = ("potential", "noise", "boundary", "integrator", "observer")
# the scene's default observer, which also measures the pressure for [stiffness] and [precision]
STRESS_OBSERVER = "stress"
ENTRY_POINT_GROUP = "rheosim.plugins"

_BUILTIN_MODULES = (
    "rheosim.plugins.potentials.harmonic",
    "rheosim.plugins.potentials.entropic",
    "rheosim.plugins.potentials.hard_core",
    "rheosim.plugins.potentials.hookean_bond",
    "rheosim.plugins.noise.brownian",
    "rheosim.plugins.boundaries.lees_edwards",
    "rheosim.plugins.boundaries.walls",
    "rheosim.plugins.boundaries.pressure_walls",
    "rheosim.plugins.integrators.euler_maruyama",
    "rheosim.plugins.integrators.leimkuhler_matthews",
    "rheosim.plugins.integrators.heun",
    "rheosim.plugins.integrators.adaptive_heun",
    "rheosim.plugins.integrators.heyes_melrose",
    "rheosim.plugins.integrators.heyes_melrose_bridge",
    "rheosim.plugins.observers.stress",
    "rheosim.plugins.observers.velocity_profile",
    "rheosim.plugins.observers.contacts",
    "rheosim.plugins.observers.trajectory",
    "rheosim.plugins.observers.wall_gap",
    "rheosim.plugins.observers.stress_correlation",
)

_registry: dict[str, dict[str, type]] = {kind: {} for kind in KINDS}
_origin: dict[tuple[str, str], str] = {}
_listeners: list = []
_failed: dict[str, str] = {}  # entry point name -> "module: the error" of a plugin that failed to load


def on_register(callback) -> None:
    """Call ``callback()`` after each registration (the scene model rebuilds its unions)."""
    _listeners.append(callback)


def register(cls: type) -> type:
    """Register a component class (usable as a decorator). Returns the class unchanged."""
    component = getattr(cls, "component", None)
    if component not in KINDS:
        raise TypeError(f"{cls.__name__}.component must be one of {KINDS}, got {component!r}")
    kind = cls.model_fields["kind"].default
    if not isinstance(kind, str) or not kind:
        raise TypeError(f"{cls.__name__} needs a default string for its `kind` field")
    existing = _registry[component].get(kind)
    if existing is not None and existing is not cls and existing.__qualname__ != cls.__qualname__:
        raise ValueError(f"{component} kind {kind!r} is already registered by {existing.__module__}")
    _registry[component][kind] = cls
    _origin[(component, kind)] = cls.__module__
    for callback in _listeners:
        callback()
    return cls


@functools.lru_cache(maxsize=None)
def load_plugins() -> tuple[str, ...]:
    """Import the built-in components and every entry point of ``rheosim.plugins`` once.

    Returns the names of the entry points loaded.
    """
    for module in _BUILTIN_MODULES:
        importlib.import_module(module)
    loaded = []
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _failed:
            continue
        try:  # a plugin that fails fails alone: recorded, and named where a scene needs it
            obj = ep.load()
            if isinstance(obj, type):
                register(obj)
            elif callable(obj):
                obj()
        except Exception as err:  # noqa: BLE001 - any error of a third-party import
            _failed[ep.name] = f"{ep.value}: {type(err).__name__}: {err}"
            continue
        loaded.append(ep.name)
    return tuple(loaded)


def failed_plugins() -> dict[str, str]:
    """Entry points of ``rheosim.plugins`` that failed to load: name -> "module: the error"."""
    load_plugins()
    return dict(_failed)


def components(kind: str) -> dict[str, type]:
    """All registered classes of one component kind, by their ``kind`` name."""
    if kind not in KINDS:
        raise KeyError(f"unknown component kind {kind!r}; expected one of {KINDS}")
    load_plugins()
    return dict(_registry[kind])


def origin(kind: str, name: str) -> str:
    """The module that registered a component."""
    load_plugins()
    return _origin[(kind, name)]
