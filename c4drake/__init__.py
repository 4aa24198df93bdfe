"""c4drake: the C4 cable-suspended construction robot on Drake."""

from c4drake.geometry import C4_CABLE_NAMES, C4Geometry, CableRobotGeometry
from c4drake.statics import gravity_wrench, required_wrench

__all__ = ["C4_CABLE_NAMES", "C4Geometry", "CableRobotGeometry", "gravity_wrench",
           "required_wrench"]
