"""The Drake systems of the closed loop, one per module."""

from c4drake.systems import _templates  # noqa: F401 (first: pydrake's template scope, fast)
from c4drake.systems.cable_plant import C4CablePlant, CablePlant, ElasticCablePlant
from c4drake.systems.computed_torque import ComputedTorqueController
from c4drake.systems.tension_allocator import TensionAllocator
from c4drake.systems.trajectory_source import make_trajectory_source

__all__ = ["C4CablePlant", "CablePlant", "ComputedTorqueController", "ElasticCablePlant",
           "TensionAllocator", "make_trajectory_source"]
