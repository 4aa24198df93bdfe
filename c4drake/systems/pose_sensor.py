"""PoseSensor: an external measurement of the end-effector's pose (a laser tracker, say)."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.rigid_body import NUM_EE_STATES
from c4drake.model.sensing import sample_noise
from c4drake.validation import finite_number


@TemplateSystem.define("PoseSensor_", T_list=(float, AutoDiffXd))
def PoseSensor_(T):

    class Impl(LeafSystem_[T]):
        """The pose [P (m) ; θ roll-pitch-yaw (rad)] measured every `period` s and held, with
        Gaussian noise of standard deviations `position_noise` (m) and `orientation_noise` (rad)
        drawn per measurement (`sample_noise`, seeded `seed`).

        @system
        name: PoseSensor
        input_ports:
        - ee_state
        output_ports:
        - measured_pose
        @endsystem
        """

        def _construct(self, period, position_noise=0.0, orientation_noise=0.0, seed=0,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._period = finite_number(period, "sensors.pose_sensor.period", "s", 0.0,
                                         strict=True)
            self._position_noise = finite_number(position_noise,
                                                 "sensors.pose_sensor.position_noise", "m", 0.0)
            self._orientation_noise = finite_number(
                orientation_noise, "sensors.pose_sensor.orientation_noise", "rad", 0.0)
            self._seed = int(seed)
            self._std = np.r_[np.full(3, self._position_noise),
                              np.full(3, self._orientation_noise)]
            self._input = self.DeclareVectorInputPort("ee_state", NUM_EE_STATES)
            self._state = self.DeclareDiscreteState(np.zeros(6))
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._update)
            self.DeclareStateOutputPort("measured_pose", self._state)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._period, other._position_noise,
                            other._orientation_noise, other._seed, converter=converter)

        def _update(self, context, discrete_state):
            k = round(context.get_time() / self._period)
            pose = self._input.Eval(context)[:6] + sample_noise(self._seed, k, self._std, 6)
            discrete_state.set_value(self._state, pose)

    return Impl


PoseSensor = PoseSensor_[None]
