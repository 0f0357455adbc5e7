"""rheosim: overdamped Langevin simulations of sheared dense suspensions.

Import this one name; the main objects are re-exported here.
"""
from . import accessor  # noqa: F401  (registers ds.rheo)
from .calibration import calibrated_simulation
from .io import open_results, results_dataset, write_dataset
from .registry import register
from .simulation import Simulation, SimulationError
from .specs import SpecError, load_scene, parse_scene, scene_schema
from .state import State
from .version import __version__

__all__ = ["Simulation", "calibrated_simulation", "SimulationError", "State", "SpecError", "load_scene", "parse_scene",
           "scene_schema", "results_dataset", "write_dataset", "open_results", "register",
           "__version__"]
