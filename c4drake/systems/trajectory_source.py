"""A Drake source of the desired trajectory q_d(t) (paper eq. 14) and its first two derivatives.

Output ports `desired_position`, `desired_velocity`, `desired_acceleration` (3 each, base frame
{B}), as the computed-torque controller (eq. 24) reads them: a Diagram of one evaluation per
time, stacked, and Drake's `Demultiplexer` (`split_source`), so that reading the three costs one
Python call.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import DiagramBuilder, LeafSystem_, System
from pydrake.systems.primitives import Demultiplexer, TrajectorySource
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.model.trajectories import (CircleTrajectory, ContourWallTrajectory, OrientationProfile,
                                        WaypointTrajectory)
from c4drake.printing.time_scaling import PrintTrajectory

OUTPUT_PORTS = ("desired_position", "desired_velocity", "desired_acceleration")
#: The ports of an orientation profile's source (`make_orientation_source`).
ORIENTATION_PORTS = ("desired_orientation", "desired_angular_velocity",
                     "desired_angular_acceleration")


@TemplateSystem.define("AnalyticTrajectorySource_", T_list=(float, AutoDiffXd))
def AnalyticTrajectorySource_(T):

    class Impl(LeafSystem_[T]):
        """Outputs `config.evaluate(t)` stacked, [position; velocity; acceleration] (9), on its
        one port `stacked`: one evaluation per time (the port's value depends on time only),
        which `split_source` splits into three ports without Python. For T = AutoDiffXd the
        output is a constant (the trajectory does not depend on state or inputs), so the
        source does not stop a Diagram's scalar conversion.
        """

        def _construct(self, config, converter=None):
            LeafSystem_[T].__init__(self, converter)
            config.validate()
            self._config = copy.deepcopy(config)
            self._rows = hasattr(config, "evaluate_rows")
            self._into = hasattr(config, "evaluate_into")
            self._values = np.zeros((3, 3))
            self._stacked = self._values.reshape(9)
            self.DeclareVectorOutputPort("stacked", 9, self._calc_values, {self.time_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._config, converter)

        def config(self):
            """A copy of the trajectory config this source evaluates."""
            return copy.deepcopy(self._config)

        def _calc_values(self, context, output):
            t = context.get_time()
            t = t if T is float else t.value()
            out = self._values
            if self._into:
                self._config.evaluate_into(t, out)
            else:
                out[:] = (self._config.evaluate_rows(t) if self._rows
                          else self._config.evaluate(t))
            output.SetFromVector(self._stacked)

    return Impl


AnalyticTrajectorySource = AnalyticTrajectorySource_[None]


def split_source(source, port_names=OUTPUT_PORTS, name="trajectory_source",
                 source_name="evaluate") -> System:
    """A Diagram `name` of `source` (`source_name`; its output port 0 stacked [q; q̇; q̈], 9)
    split by a `Demultiplexer` into the three ports `port_names`."""
    builder = DiagramBuilder()
    source = builder.AddNamedSystem(source_name, source)
    split = builder.AddNamedSystem("split", Demultiplexer([3, 3, 3]))
    builder.Connect(source.get_output_port(0), split.get_input_port())
    for row, port in enumerate(port_names):
        builder.ExportOutput(split.get_output_port(row), port)
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def make_waypoint_source(config: WaypointTrajectory) -> System:
    """Drake's `TrajectorySource` (with two derivatives) split by a `Demultiplexer`.

    The derivatives are zero before the first and after the last waypoint time.
    """
    config.validate()
    return split_source(TrajectorySource(config.piecewise_polynomial(),
                                         output_derivative_order=2), source_name="waypoints")


def make_orientation_source(profile: OrientationProfile) -> System:
    """The System that outputs an orientation profile's θ_d, ω_d, α_d (`ORIENTATION_PORTS`)."""
    return split_source(AnalyticTrajectorySource(profile), ORIENTATION_PORTS,
                        "orientation_source")


def make_trajectory_source(config) -> System:
    """The System that outputs the desired trajectory described by `config`."""
    if isinstance(config, WaypointTrajectory):
        return make_waypoint_source(config)
    if isinstance(config, (CircleTrajectory, ContourWallTrajectory, PrintTrajectory)):
        return split_source(AnalyticTrajectorySource(config))
    raise InputError(f"trajectory = {config!r}: must be a CircleTrajectory, "
                     "ContourWallTrajectory, WaypointTrajectory or PrintTrajectory")
