"""rheosim: overdamped Langevin simulations of sheared dense suspensions.

Import this one name; the main objects are re-exported here.
"""
from rheosim import layout

layout.install()  # the old flat import paths (rheosim.simulation, ...) name the moved modules

from rheosim.results import accessor  # noqa: E402  # noqa: F401  (registers ds.rheo)
from rheosim.runtime.calibration import calibrated_simulation  # noqa: E402
from rheosim.results.io import open_results, results_dataset, write_dataset  # noqa: E402
from rheosim.core.registry import register  # noqa: E402
from rheosim.runtime.simulation import Simulation, SimulationError  # noqa: E402
from rheosim.scene.specs import SpecError, load_scene, parse_scene, scene_schema  # noqa: E402
from rheosim.core.state import State  # noqa: E402
from rheosim.core.version import __version__  # noqa: E402

__all__ = ["Simulation", "calibrated_simulation", "SimulationError", "State", "SpecError", "load_scene", "parse_scene",
           "scene_schema", "results_dataset", "write_dataset", "open_results", "register",
           "__version__"]
