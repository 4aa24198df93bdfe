"""c4drake: the C4 cable-suspended construction robot on Drake."""

from c4drake.errors import InputError
from c4drake.geometry import C4_CABLE_NAMES, C4Geometry, CableRobotGeometry
from c4drake.scenario import FaultConfig, Scenario, TensionLimitWarning, load_scenario
from c4drake.build import build_closed_loop
from c4drake.results import Event, SimulationResult
from c4drake.run.simulation import simulate
from c4drake.statics import gravity_wrench, required_wrench
from c4drake.tensions import TensionQP
from c4drake.trajectories import CircleTrajectory, ContourWallTrajectory, WaypointTrajectory

__all__ = ["C4_CABLE_NAMES", "C4Geometry", "CableRobotGeometry", "CircleTrajectory",
           "ContourWallTrajectory", "Event", "FaultConfig", "InputError", "Scenario",
           "SimulationResult", "TensionLimitWarning", "TensionQP", "WaypointTrajectory",
           "build_closed_loop", "gravity_wrench", "load_scenario", "required_wrench", "simulate"]
