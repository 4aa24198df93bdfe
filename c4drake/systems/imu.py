"""Imu: an inertial measurement unit on the platform."""

from __future__ import annotations

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.external_sensing import ImuSensor
from c4drake.model.rigid_body import NUM_EE_STATES
from c4drake.systems._sampled import DelayLine


@TemplateSystem.define("Imu_", T_list=(float, AutoDiffXd))
def Imu_(T):

    class Impl(LeafSystem_[T]):
        """The specific force and angular rate [f, ω] (m/s², rad/s; the end-effector's axes) of
        the `ImuSensor` `sensor` at P, read every `sensor.period` s and delivered `latency` s
        later (`DelayLine`; the last velocity and the Gauss–Markov biases in its memory):
        `valid` is 0 for a dropped reading, `time_stamp` the instant it was taken.

        @system
        name: Imu
        input_ports:
        - ee_state
        output_ports:
        - measurement
        - valid
        - time_stamp
        @endsystem
        """

        def _construct(self, sensor: ImuSensor, latency=0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._sensor, self._latency = sensor, latency
            self._input = self.DeclareVectorInputPort("ee_state", NUM_EE_STATES)
            self._line = DelayLine(self, T, 6, sensor.period, latency, self._measure,
                                   memory=[0.0] * ImuSensor.MEMORY)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._sensor, other._latency, converter=converter)

        @property
        def sensor(self) -> ImuSensor:
            return self._sensor

        def _measure(self, context, index, memory):
            return self._sensor.reading(self._input.Eval(context), index, memory)

    return Impl


Imu = Imu_[None]
