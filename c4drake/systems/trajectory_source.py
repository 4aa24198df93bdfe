"""A Drake source of the desired trajectory q_d(t) (paper eq. 14) and its first two derivatives.

Output ports `desired_position`, `desired_velocity`, `desired_acceleration` (3 each, base frame
{B}), as the computed-torque controller (eq. 24) reads them.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder, LeafSystem_, System, ValueProducer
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
        """Outputs `config.evaluate(t)`: position, velocity and acceleration (3 each), on the
        ports `port_names` (default `OUTPUT_PORTS`; an orientation profile's `ORIENTATION_PORTS`).

        The three come from one evaluation per time, kept in a cache entry that depends on time
        only. For T = AutoDiffXd the outputs are constants (the trajectory does not depend on
        state or inputs), so the source does not stop a Diagram's scalar conversion.
        """

        def _construct(self, config, port_names=OUTPUT_PORTS, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._port_names = tuple(port_names)
            config.validate()
            self._config = copy.deepcopy(config)
            self._rows = hasattr(config, "evaluate_rows")
            self._into = hasattr(config, "evaluate_into")
            self._values = self.DeclareCacheEntry(
                "desired position, velocity and acceleration",
                ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros((3, 3))),
                              calc=self._calc_values),
                {self.time_ticket()})
            for row, name in enumerate(self._port_names):
                self.DeclareVectorOutputPort(
                    name, 3,
                    lambda context, output, row=row: output.SetFromVector(
                        self._values.Eval(context)[row]),
                    {self._values.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._config, other._port_names, converter)

        def config(self):
            """A copy of the trajectory config this source evaluates."""
            return copy.deepcopy(self._config)

        def _calc_values(self, context, value):
            t = context.get_time()
            out = value.get_mutable_value()
            t = t if T is float else t.value()
            if self._into:
                self._config.evaluate_into(t, out)
            else:
                out[:] = (self._config.evaluate_rows(t) if self._rows
                          else self._config.evaluate(t))

    return Impl


AnalyticTrajectorySource = AnalyticTrajectorySource_[None]


def make_waypoint_source(config: WaypointTrajectory) -> System:
    """Drake's `TrajectorySource` (with two derivatives) split by a `Demultiplexer`.

    The derivatives are zero before the first and after the last waypoint time.
    """
    config.validate()
    builder = DiagramBuilder()
    source = builder.AddNamedSystem(
        "waypoints", TrajectorySource(config.piecewise_polynomial(), output_derivative_order=2))
    demux = builder.AddNamedSystem("split", Demultiplexer([3, 3, 3]))
    builder.Connect(source.get_output_port(), demux.get_input_port())
    for row, name in enumerate(OUTPUT_PORTS):
        builder.ExportOutput(demux.get_output_port(row), name)
    diagram = builder.Build()
    diagram.set_name("trajectory_source")
    return diagram


def make_orientation_source(profile: OrientationProfile) -> System:
    """The System that outputs an orientation profile's θ_d, ω_d, α_d (`ORIENTATION_PORTS`)."""
    source = AnalyticTrajectorySource(profile, ORIENTATION_PORTS)
    source.set_name("orientation_source")
    return source


def make_trajectory_source(config) -> System:
    """The System that outputs the desired trajectory described by `config`."""
    if isinstance(config, WaypointTrajectory):
        return make_waypoint_source(config)
    if isinstance(config, (CircleTrajectory, ContourWallTrajectory, PrintTrajectory)):
        source = AnalyticTrajectorySource(config)
        source.set_name("trajectory_source")
        return source
    raise InputError(f"trajectory = {config!r}: must be a CircleTrajectory, "
                     "ContourWallTrajectory, WaypointTrajectory or PrintTrajectory")
