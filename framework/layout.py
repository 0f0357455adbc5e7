"""The package's layers, bottom to top, and the import paths of modules that moved into them.

A module imports only from its own layer or from layers below it (tests/test_layers.py checks
every import, function-local ones included); the built-in plugins import only ``core`` and
``analysis``. The old flat paths (``rheosim.simulation``, ``rheosim.components``, ...) still import:
each names the same module object as its new path, so scripts, third-party plugins and pickled
checkpoints written against them keep working.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

# (folder, what it holds), bottom to top
LAYERS = (
    ("core", "what plugins import: component bases, registry, loop interface and pieces, RNG, state, statistics"),
    ("analysis", "estimators and fits on arrays and Datasets"),
    ("scene", "the validated specs: scene, sweep, precision and their rules and messages"),
    ("geometry", "neighbour lists, spatial sort, packings and start states"),
    ("compose", "the composer: the generated chunk loops of the CPU backends"),
    ("gpu", "the CUDA backend's generated kernels and device lists"),
    ("runtime", "the Simulation, its calibration, checkpoints, stops and progress"),
    ("results", "Datasets, stores, inputs and outputs, export"),
    ("sweeps", "sweep points, the sweep runner and the recipe runner"),
    ("validation", "the stability suite and the convergence study"),
    ("cli", "the typer command line"),
)
PLUGIN_LAYERS = ("core", "analysis")

# old dotted path -> new dotted path (the layout before the layers)
MOVED = {f"rheosim.{old}": f"rheosim.{new}" for old, new in {
    "registry": "core.registry", "components": "core.components", "capabilities": "core.capabilities",
    "loop_interface": "core.loop_interface", "loop_pieces": "core.loop_pieces", "rng": "core.rng",
    "state": "core.state", "dataset_parts": "core.dataset_parts", "version": "core.version",
    "analysis.errors": "core.statistics", "compose.text": "core.source_text",
    "specs": "scene.specs", "spec_errors": "scene.spec_errors", "precision": "scene.precision",
    "scene_rules": "scene.rules", "sweep": "scene.sweep",
    "neighbours": "geometry.neighbours", "neighbours_par": "geometry.neighbours_par",
    "pair_lists": "geometry.pair_lists", "reach_check": "geometry.reach_check",
    "spatial_sort": "geometry.spatial_sort", "strips": "geometry.strips", "packing": "geometry.packing",
    "fire": "geometry.fire", "start_state": "geometry.start_state",
    "collision_state": "compose.collision_state", "substep_state": "compose.substep_state",
    "simulation": "runtime.simulation", "calibration": "runtime.calibration",
    "checkpoint": "runtime.checkpoint", "interrupts": "runtime.interrupts", "progress": "runtime.progress",
    "stops": "runtime.stops", "parallel_mode": "runtime.parallel_mode", "gpu.ensemble": "runtime.gpu_ensemble",
    "io": "results.io", "outputs": "results.outputs", "inputs": "results.inputs", "accessor": "results.accessor",
    "export": "results.export", "store": "results.store", "store_template": "results.store_template",
    "sweep_point": "sweeps.point", "sweep_runner": "sweeps.runner", "recipe_runner": "sweeps.recipe_runner",
    "gpu.sweep_points": "sweeps.gpu_points",
    "cli_common": "cli.common", "cli_recipes": "cli.recipes",
}.items()}


class MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports an old path as the module at its new path (the same object, under both names)."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname in MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        module = importlib.import_module(MOVED[spec.name])
        spec.loader_state = module.__spec__  # the import machinery sets __spec__; exec_module restores it
        return module

    def exec_module(self, module):
        """Nothing to run (the module ran under its new name); its own spec is put back."""
        module.__spec__ = module.__spec__.loader_state


def install() -> None:
    """Put the finder on ``sys.meta_path`` once."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())
