"""c4drake: the C4 cable-suspended construction robot on Drake."""

import importlib
import importlib.abc
import importlib.util
import sys
import types

#: Module paths before the layers became folders (issue 27) -> where the module is now. An old
#: path keeps working for one release: `import c4drake.cables` returns `c4drake.model.cables`
#: itself; "statics" (split in two) is one module with the names of both halves.
_MOVED = {
    **{name: f"c4drake.model.{name}" for name in (
        "allocation", "cables", "catenary", "feasibility", "geometry", "kinematics",
        "lumped_mass", "rigid_body", "robots", "ropes", "sensing", "trajectories")},
    "statics": ("c4drake.model.wrench", "c4drake.model.sagging"),
    "tensions": "c4drake.model.tensions",
    **{name: f"c4drake.control.{name}" for name in ("cascade", "composite", "control_law", "lqr")},
    "gcode": "c4drake.printing.gcode",
    "time_scaling": "c4drake.printing.time_scaling",
    "print_simulation": "c4drake.run.print_simulation",
    "results": "c4drake.run.results",
    "simulation": "c4drake.run.simulation",
    "builders": "c4drake.build",
    "studies.lqr_schedule": "c4drake.design.lqr_schedule",
}


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds `c4drake.<old name>` of `_MOVED` and returns the module at its new path."""

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.partition(".")
        if package == __name__ and name in _MOVED:
            return importlib.util.spec_from_loader(fullname, self)
        return None

    def create_module(self, spec):
        target = _MOVED[spec.name.partition(".")[2]]
        if isinstance(target, str):
            return importlib.import_module(target)
        merged = types.ModuleType(spec.name, "Old path of " + ", ".join(target) + ".")
        for part in target:
            merged.__dict__.update({k: v for k, v in vars(importlib.import_module(part)).items()
                                    if not k.startswith("__")})
        return merged

    def exec_module(self, module):
        pass


if not any(isinstance(finder, _MovedModules) for finder in sys.meta_path):
    sys.meta_path.insert(0, _MovedModules())

from c4drake.errors import InputError
from c4drake.model.geometry import C4_CABLE_NAMES, C4Geometry, CableRobotGeometry
from c4drake.scenario import FaultConfig, Scenario, TensionLimitWarning, load_scenario
from c4drake.build import build_closed_loop
from c4drake.run.results import Event, SimulationResult
from c4drake.run.simulation import simulate
from c4drake.statics import gravity_wrench, required_wrench
from c4drake.model.tensions import TensionQP
from c4drake.model.trajectories import CircleTrajectory, ContourWallTrajectory, WaypointTrajectory

__all__ = ["C4_CABLE_NAMES", "C4Geometry", "CableRobotGeometry", "CircleTrajectory",
           "ContourWallTrajectory", "Event", "FaultConfig", "InputError", "Scenario",
           "SimulationResult", "TensionLimitWarning", "TensionQP", "WaypointTrajectory",
           "build_closed_loop", "gravity_wrench", "load_scenario", "required_wrench", "simulate"]
