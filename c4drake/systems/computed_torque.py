"""The computed-torque controller as a Drake system (the law of eq. 18–27 is
`c4drake.control.control_law`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.control.computed_torque_compiled import computed_torque_kernel, pack_model
from c4drake.control.control_law import (ControllerGains, computed_torque, computed_torque_floats,
                                         computed_torque_tracking_orientation)
from c4drake.errors import InputError
from c4drake.model.jit import ENABLED as JIT_ENABLED
from c4drake.model.rigid_body import RigidBodyModel, inertia_matrix
from c4drake.systems.parameters import (declare_parameter_cache, parameter_value, rigid_body,
                                        rigid_body_vector)
from c4drake.validation import positive_number, vector3


@TemplateSystem.define("ComputedTorqueController_", T_list=(float, AutoDiffXd))
def ComputedTorqueController_(T):

    class Impl(LeafSystem_[T]):
        """Computed-torque control law (eq. 18–27) with its own model of the end-effector.

        @system
        name: ComputedTorqueController
        input_ports:
        - desired_position
        - desired_velocity
        - desired_acceleration
        - ee_state
        - desired_orientation (with track_orientation)
        - desired_angular_velocity (with track_orientation)
        - desired_angular_acceleration (with track_orientation)
        output_ports:
        - desired_wrench
        @endsystem

        `mass`, `inertia` (3 moments or 3 × 3, about the CG) and `cg_offset` are the controller's
        model, which may differ from the plant's. `desired_wrench` = [f ; M] about P in {B},
        J T = w; it is direct-feedthrough from every input. The gains and the model are numeric
        parameters of the Context (`SetGains`, `SetModel`; the constructor's values are the
        defaults), so that one diagram serves a sweep over them. With `track_orientation` the
        controller has three more inputs, `desired_orientation` (roll-pitch-yaw θ_d) and ω_d,
        α_d in the base frame, and, when they are connected, the orientation tracks θ_d(t)
        (`computed_torque_tracking_orientation`); otherwise it is held at zero (the paper's
        law).
        """

        def _construct(self, mass, inertia, cg_offset=(0.0, 0.0, 0.0), gains=None,
                       track_orientation=False, converter=None):
            LeafSystem_[T].__init__(self, converter)
            gains = ControllerGains() if gains is None else gains
            if not isinstance(gains, ControllerGains):
                raise InputError(f"gains = {gains!r}: must be a ControllerGains")
            gains.validate()
            self._gains = dataclasses.replace(gains)
            self._mass = positive_number(mass, "controller mass", "kg")
            self._inertia = inertia_matrix(inertia, "controller inertia")
            self._cg_offset = vector3(cg_offset, "controller cg_offset")
            self._gains_index = self.DeclareNumericParameter(
                BasicVector_[T](np.concatenate(self._gains.diagonals())))
            self._model_index = self.DeclareNumericParameter(BasicVector_[T](
                rigid_body_vector(self._mass, self._inertia, self._cg_offset)))
            if T is float:
                self._fast_model = declare_parameter_cache(self, "rigid_body_model",
                                                           self._fast_model_and_gains)
                self._wrench = np.zeros(6)
            self._inputs = tuple(self.DeclareVectorInputPort(name, size) for name, size in (
                ("desired_position", 3), ("desired_velocity", 3), ("desired_acceleration", 3),
                ("ee_state", 12)))
            self._track_orientation = bool(track_orientation)
            self._orientation_inputs = tuple(self.DeclareVectorInputPort(name, 3) for name in (
                "desired_orientation", "desired_angular_velocity",
                "desired_angular_acceleration") if self._track_orientation)
            self.DeclareVectorOutputPort("desired_wrench", 6, self._calc_desired_wrench,
                                         prerequisites_of_calc={self.all_input_ports_ticket(),
                                                                self.all_parameters_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._mass, other._inertia, other._cg_offset, other._gains,
                            other._track_orientation, converter=converter)

        @property
        def gains(self) -> ControllerGains:
            """The default gains (the Context's may differ: `GetGains`)."""
            return dataclasses.replace(self._gains)

        def SetGains(self, context, gains: ControllerGains) -> None:
            """Set the gains k_p, k_v (eq. 24–27) in this controller's context."""
            if not isinstance(gains, ControllerGains):
                raise InputError(f"gains = {gains!r}: must be a ControllerGains")
            gains.validate()
            context.get_mutable_numeric_parameter(self._gains_index).SetFromVector(
                np.concatenate(gains.diagonals()))

        def GetGains(self, context) -> ControllerGains:
            values = self._parameters(context, self._gains_index)
            kp, kv = np.split(values if T is float else ExtractValue(values)[:, 0], 2)
            return ControllerGains(kp=kp[:3], kv=kv[:3], kp_rotation=kp[3:], kv_rotation=kv[3:])

        def SetModel(self, context, mass, inertia, cg_offset=(0.0, 0.0, 0.0)) -> None:
            """Set the controller's model of the end-effector in this controller's context."""
            context.get_mutable_numeric_parameter(self._model_index).SetFromVector(
                rigid_body_vector(mass, inertia, cg_offset, "controller "))

        def _parameters(self, context, index):
            return parameter_value(context, index, T)

        def _model(self, context):
            """(mass, inertia 3 × 3, cg_offset) from the context."""
            return rigid_body(self._parameters(context, self._model_index))

        def _fast_model_and_gains(self, context):
            kp, kv = np.split(self._parameters(context, self._gains_index), 2)
            model, kp, kv = RigidBodyModel(*self._model(context)), kp.tolist(), kv.tolist()
            return model, kp, kv, pack_model(model, kp, kv)

        def _calc_desired_wrench(self, context, output):
            if self._orientation_inputs and self._orientation_inputs[0].HasValue(context):
                self._orientation_desired_wrench(context, output)
                return
            if T is float:
                self._float_desired_wrench(context, output)
                return
            values = [port.Eval(context) for port in self._inputs]
            desired, ee_state = values[:3], values[3]
            kp, kv = np.split(self._parameters(context, self._gains_index), 2)
            output.SetFromVector(computed_torque(ee_state, *desired, kp, kv,
                                                 *self._model(context)))

        def _orientation_desired_wrench(self, context, output):
            """Computed torque along an orientation profile (all three orientation inputs)."""
            desired = [port.Eval(context) for port in self._inputs[:3]]
            ee_state = self._inputs[3].Eval(context)
            orientation = [port.Eval(context) for port in self._orientation_inputs]
            kp, kv = np.split(self._parameters(context, self._gains_index), 2)
            wrench = computed_torque_tracking_orientation(ee_state, *desired, *orientation, kp,
                                                          kv, *self._model(context))
            if T is float and not np.all(np.isfinite(wrench)):
                for port in self._inputs + self._orientation_inputs:
                    value = port.Eval(context)
                    if not np.all(np.isfinite(value)):
                        raise InputError(f"{port.get_name()} = {value.tolist()}: must be finite")
            output.SetFromVector(wrench)

        def _float_desired_wrench(self, context, output):
            """The float fast path: `computed_torque` (eq. 18–24) on Python floats
            (`RigidBodyModel.wrench`), equal to round-off. A non-finite input gives a
            non-finite wrench (NaN and ∞ propagate through every term), so only the wrench is
            checked, and the offending input is named then. With the compiled kernels
            (`c4drake.model.jit`) the same operations run as one numba call
            (`computed_torque_kernel`)."""
            model, kp, kv, packed = self._fast_model.Eval(context)
            position, velocity, acceleration, ee_state = self._inputs
            if JIT_ENABLED:
                wrench = self._wrench
                finite = computed_torque_kernel(
                    packed, position.Eval(context), velocity.Eval(context),
                    acceleration.Eval(context), ee_state.Eval(context), wrench)
            else:
                wrench = computed_torque_floats(
                    model, kp, kv, position.Eval(context).tolist(),
                    velocity.Eval(context).tolist(), acceleration.Eval(context).tolist(),
                    ee_state.Eval(context).tolist())
                finite = math.isfinite(math.fsum(wrench))
                wrench = np.asarray(wrench)
            if not finite:
                for port in self._inputs:
                    value = port.Eval(context)
                    if not np.all(np.isfinite(value)):
                        raise InputError(f"{port.get_name()} = {value.tolist()}: must be finite")
            output.SetFromVector(wrench)

    return Impl


ComputedTorqueController = ComputedTorqueController_[None]
