"""The end-effector as a free rigid body pulled by m cables of one cable model (paper eq. 9, 12).

The end-effector keeps all six degrees of freedom, so that translation-only motion is a result of
the simulation (of the parallelogram cables and the controller), not an assumption. The state is
the end-effector's x = [p, θ, v, ω] (`c4drake.model.rigid_body`) followed by the cable model's state
(`c4drake.model.cables`: none for ideal cables, reel angles and rates for cables on winches).
"""

from __future__ import annotations

import copy
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RollPitchYaw_, inv
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.model import cable_kernels
from c4drake.model.cables import (DEFAULT_ACTUATION, CableModel, CatenaryWinchCable,
                                  ElasticWinchCable, IdealCable)
from c4drake.model.geometry import (C4Geometry, CableRobotGeometry, c4_lower_anchor_points,
                                    cable_wrench_at, cyclic_rows, structure_matrix, unit_vectors)
from c4drake.model.jit import ENABLED as JIT
from c4drake.model.rigid_body import (ANGULAR_VELOCITY, NUM_EE_STATES, ORIENTATION, POSITION,
                                      VELOCITY, RigidBodyModel, cross_rows, inertia_matrix,
                                      rigid_body_acceleration, rotation_rows, rpy_rates)
from c4drake.model.rigid_body_kernels import rigid_body_parameters
from c4drake.systems.parameters import (PlantProperties, declare_parameter_cache, parameter_value,
                                        rigid_body, rigid_body_vector)
from c4drake.validation import positive_number, vector3


def external_wrench(port, context, zero):
    """W_R (eq. 3) on a plant's optional `external_wrench` port: `zero` when it is not
    connected; a float value must be finite."""
    if not port.HasValue(context):
        return zero
    wrench = port.Eval(context)
    if wrench.dtype != object and not math.isfinite(wrench.sum()):
        raise InputError(f"external_wrench = {wrench.tolist()}: must be finite")
    return wrench


@TemplateSystem.define("CablePlant_", T_list=(float, AutoDiffXd))
def CablePlant_(T):

    class Impl(LeafSystem_[T], PlantProperties):
        """The end-effector pulled by m cables that cannot push (paper eq. 9 / eq. 12).

        @system
        name: CablePlant
        input_ports:
        - cable_tensions or actuator_torques (the cable model's `command_port`)
        - external_wrench (optional; [F_R ; M_R] about P in {B}, zero when unconnected)
        - lower_pulley_heights (only when pulley_heights_port=True)
        output_ports:
        - ee_state
        - reel_state (the cable model's `state_port`, when it has state)
        - free_lengths (cables on reels: the unstretched free lengths ℓ0 − r θ, what the
          winch encoders count)
        - cable_lengths
        - applied_tensions
        - slack
        @endsystem

        Cable k pulls with the cable model's tension T_k ≥ 0 along L̂_k at the current pose,
        rotation included; its wrench is J(p, R) T with the structure matrix of eq. 4.
        `cg_offset` is the CG relative to P in the end-effector frame (^P P_CG of eq. 2 at zero
        orientation), `inertia` (3 moments or 3 × 3) is about the CG, in the end-effector frame;
        the three are a numeric parameter of the Context (`SetRigidBody`; the constructor's values
        are the defaults), so that one diagram serves a sweep over them. `ee_state` is a function
        of the state only. The roll-pitch-yaw rates are singular at
        pitch = ±π/2.
        """

        def _construct(self, geometry, mass, inertia, cable=None, cg_offset=(0.0, 0.0, 0.0),
                       pulley_heights_port=False, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(geometry, CableRobotGeometry):
                raise InputError(f"geometry = {geometry!r}: must be a CableRobotGeometry "
                                 "(e.g. c4drake.model.geometry.C4Geometry)")
            cable = IdealCable() if cable is None else cable
            if not isinstance(cable, CableModel):
                raise InputError(f"cable = {cable!r}: must be a c4drake.model.cables.CableModel")
            m = geometry.num_cables
            cable.check(m)
            if pulley_heights_port and not (isinstance(geometry, C4Geometry) and m == 12):
                raise InputError("pulley_heights_port = True: needs a C4Geometry (its four lower "
                                 f"pulleys move), got {type(geometry).__name__}")
            if pulley_heights_port and cable.state_names:
                raise InputError("pulley_heights_port = True: only with ideal cables (a moving "
                                 "pulley would stretch a cable on a winch)")
            self._geometry = copy.deepcopy(geometry)
            self._cable = copy.deepcopy(cable)
            self._mass = positive_number(mass, "mass", "kg")
            self._inertia = inertia_matrix(inertia)
            self._cg_offset = vector3(cg_offset, "cg_offset")
            self._pulley_heights_port = bool(pulley_heights_port)
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._body_points = np.array(geometry.body_points(), dtype=float)
            if pulley_heights_port:
                self._frame_side = float(geometry.frame_side)
            self._num_cables = m
            self._fast = type(self._cable) is IdealCable
            self._anchors5 = cyclic_rows(self._anchors)
            self._body_t = np.ascontiguousarray(self._body_points.T)
            self._zero_wrench = np.zeros(6)
            self._body_index = self.DeclareNumericParameter(BasicVector_[T](
                rigid_body_vector(self._mass, self._inertia, self._cg_offset)))
            if T is float:
                self._fast_model = declare_parameter_cache(
                    self, "rigid_body_model",
                    lambda context: RigidBodyModel(*self.GetRigidBody(context)))
            self._inertia_inverse = declare_parameter_cache(
                self, "inertia_inverse", lambda context: (
                    np.linalg.inv if T is float else inv)(self.GetRigidBody(context)[1]))
            self._kernel = (_KERNEL_KINDS.get(type(self._cable)) if JIT and T is float
                            else None)
            if self._kernel is not None:
                self._declare_kernel()

            num_cable_states = self._cable.num_states(m)
            self._state_index = self.DeclareContinuousState(NUM_EE_STATES + num_cable_states)
            self._command_port = self.DeclareVectorInputPort(self._cable.command_port, m)
            self._wrench_port = self.DeclareVectorInputPort("external_wrench", 6)
            self._heights_port = (self.DeclareVectorInputPort("lower_pulley_heights", 4)
                                  if pulley_heights_port else None)

            state = {self.xc_ticket()}
            if num_cable_states == 0:
                self.DeclareStateOutputPort("ee_state", self._state_index)
            else:
                self.DeclareVectorOutputPort("ee_state", NUM_EE_STATES, self._calc_ee_state,
                                             prerequisites_of_calc=state)
                self.DeclareVectorOutputPort(self._cable.state_port, num_cable_states,
                                             self._calc_cable_state,
                                             prerequisites_of_calc=state)
            if isinstance(self._cable, ElasticWinchCable):
                self.DeclareVectorOutputPort("free_lengths", m, self._calc_free_lengths,
                                             prerequisites_of_calc=state)
            pose_tickets = set(state)
            if pulley_heights_port:
                pose_tickets.add(self._heights_port.ticket())
            self.DeclareVectorOutputPort("cable_lengths", m, self._calc_cable_lengths,
                                         prerequisites_of_calc=pose_tickets)
            tension_tickets = (state if self._cable.tensions_from_state
                               else {self._command_port.ticket()})
            self.DeclareVectorOutputPort("applied_tensions", m, self._calc_applied_tensions,
                                         prerequisites_of_calc=tension_tickets)
            self.DeclareVectorOutputPort("slack", m, self._calc_slack,
                                         prerequisites_of_calc=tension_tickets)

        def _declare_kernel(self):
            """The compiled derivative's constant inputs and buffers
            (`cable_kernels.plant_derivatives`)."""
            cable, m, kind = self._cable, self._num_cables, self._kernel
            winch = kind != cable_kernels.IDEAL
            self._kernel_anchors = self._anchors.copy()
            self._kernel_winches = (np.stack([cable.unstretched_lengths, cable.damping]) if winch
                                    else np.zeros((2, m)))
            scalars = ((1.0, cable.axial_stiffness, cable.reel_radius, cable.reel_inertia,
                        cable.weight_per_length if kind == cable_kernels.CATENARY else 0.0)
                       if winch else (cable.command_scale, np.inf, 1.0, 1.0, 0.0))
            self._kernel_parameters = declare_parameter_cache(
                self, "kernel_parameters", lambda context: cable_kernels.plant_parameters(
                    rigid_body_parameters(*self.GetRigidBody(context)), kind, *scalars))
            self._kernel_memory = (cable.kernel_memory if kind == cable_kernels.CATENARY else
                                   (np.zeros((1, m)), np.zeros((1, m, 3)), np.zeros(1)))
            self._kernel_scratch = np.empty(cable_kernels.scratch_size(m))
            self._kernel_out = np.empty(NUM_EE_STATES + cable.num_states(m))

        def _kernel_derivatives(self, context, derivatives) -> bool:
            """DoCalcTimeDerivatives by the compiled kernel; False when it declines (a
            non-finite command, wrench or state, gimbal lock, a failed catenary: the reference
            path then raises its error or gives its answer)."""
            x = context.get_continuous_state().CopyToVector()
            command = self._command_port.Eval(context)
            wrench = (self._wrench_port.Eval(context) if self._wrench_port.HasValue(context)
                      else self._zero_wrench)
            anchors = self._kernel_anchors
            if self._pulley_heights_port:
                anchors[:] = self._anchor_points(context)
            work, vectors, cache = self._kernel_memory
            status = cable_kernels.plant_derivatives(
                x, command, wrench, anchors, self._body_points, self._kernel_winches,
                self._kernel_parameters.Eval(context), work, vectors, cache,
                self._kernel_scratch, self._kernel_out)
            if status != cable_kernels.OK:
                return False
            derivatives.SetFromVector(self._kernel_out)
            return True

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._geometry, other._mass, other._inertia, other._cable,
                            other._cg_offset, other._pulley_heights_port, converter=converter)

        def SetRigidBody(self, context, mass, inertia, cg_offset=(0.0, 0.0, 0.0)) -> None:
            """Set the end-effector's mass, inertia (about the CG) and CG offset in `context`."""
            context.get_mutable_numeric_parameter(self._body_index).SetFromVector(
                rigid_body_vector(mass, inertia, cg_offset))

        def GetRigidBody(self, context):
            """(mass, inertia 3 × 3, cg_offset) in `context`."""
            return rigid_body(parameter_value(context, self._body_index, T))

        def get_command_input_port(self):
            """`cable_tensions` or `actuator_torques`, whichever the cable model takes."""
            return self._command_port

        def SetPosition(self, context, p):
            """Set P (3) in this plant's context; everything else is unchanged."""
            state = context.get_mutable_continuous_state_vector()
            x = state.CopyToVector()
            x[POSITION] = vector3(p, "position") if T is float else np.asarray(p)
            state.SetFromVector(x)

        def SetState(self, context, p, rpy=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0),
                     omega=(0.0, 0.0, 0.0), cable_state=None):
            """Set [p, θ (roll-pitch-yaw), v, ω, cable state (default zero)]."""
            n = self._cable.num_states(self._num_cables)
            x = np.concatenate([vector3(p, "position"), vector3(rpy, "rpy", "rad"),
                                vector3(v, "velocity", "m/s"),
                                vector3(omega, "angular_velocity", "rad/s"),
                                np.zeros(n) if cable_state is None
                                else np.asarray(cable_state, dtype=float).reshape(n)])
            context.get_mutable_continuous_state_vector().SetFromVector(x)

        def SetStaticEquilibrium(self, context, p, tensions=None):
            """At rest at P = p, orientation zero, the cables' state set to carry `tensions`
            (`CableModel.rest_state`; for a model with `force_vectors`, `rest_state_between`
            and the tensions at the winches; none needed for ideal cables, whose tension is the
            command)."""
            p = vector3(p, "position")
            if self._cable.force_vectors:
                state = self._cable.rest_state_between(self._geometry.attachment_points(p),
                                                       self._anchors, tensions)
            else:
                state = self._cable.rest_state(self._geometry.cable_lengths(p), tensions)
            self.SetState(context, p, cable_state=state)

        def _anchor_points(self, context):
            if not self._pulley_heights_port:
                return self._anchors
            heights = self._heights_port.Eval(context)
            if T is float and not np.all(np.isfinite(heights)):
                raise InputError(f"lower_pulley_heights = {heights.tolist()}: must be finite")
            return np.vstack([self._anchors[:8],
                              c4_lower_anchor_points(self._frame_side, heights)])

        def _command(self, context):
            command = self._command_port.Eval(context)
            if T is float and not np.all(np.isfinite(command)):
                raise InputError(f"{self._command_port.get_name()} = {command.tolist()}: must "
                                 "be finite")
            return command

        def _state(self, context):
            return context.get_continuous_state_vector().CopyToVector()

        def _cables(self, context, x, command):
            """(rpy, R, unit vectors, moment arms, tensions) of the cables at the state x; for a
            model with `force_vectors`, the forces on the attachment points (m, 3) in place of
            the unit vectors, and the tensions at the winches."""
            rpy = RollPitchYaw_[T](x[ORIENTATION])
            R = rpy.ToRotationMatrix().matrix()
            arms = self._body_points @ R.T
            unit, lengths = unit_vectors(self._anchor_points(context),
                                         x[POSITION][None, :] + arms)
            rates = None
            if self._cable.needs_length_rates:
                velocity = x[VELOCITY][None, :] + cross_rows(x[ANGULAR_VELOCITY][None, :], arms)
                rates = -(unit * velocity).sum(axis=1)
            if self._cable.force_vectors:
                forces, tensions = self._cable.forces(
                    x[POSITION][None, :] + arms, self._anchor_points(context), unit, lengths,
                    rates, x[NUM_EE_STATES:], command)
                return rpy, R, forces, arms, tensions
            tensions = self._cable.tensions(lengths, rates, x[NUM_EE_STATES:], command)
            return rpy, R, unit, arms, tensions

        def DoCalcTimeDerivatives(self, context, derivatives):
            if T is float and self._kernel is not None and self._kernel_derivatives(
                    context, derivatives):
                return
            if T is float and self._fast:
                self._float_derivatives(context, derivatives)
                return
            x = self._state(context)
            command = self._command(context)
            rpy, R, unit, arms, tensions = self._cables(context, x, command)
            wrench = (structure_matrix(unit, arms) @ tensions if not self._cable.force_vectors
                      else np.concatenate([unit.sum(axis=0), cross_rows(arms, unit).sum(axis=0)]))
            wrench = wrench + external_wrench(self._wrench_port, context, self._zero_wrench)
            omega = x[ANGULAR_VELOCITY]
            mass, inertia, cg_offset = self.GetRigidBody(context)
            a, alpha = rigid_body_acceleration(R, omega, wrench, mass, inertia, cg_offset,
                                               inertia_inverse=self._inertia_inverse.Eval(context))
            rpy_dot = rpy.CalcRpyDtFromAngularVelocityInParent(omega)
            derivatives.get_mutable_vector().SetFromVector(np.concatenate([
                x[VELOCITY], rpy_dot, a, alpha,
                self._cable.state_derivatives(x[NUM_EE_STATES:], tensions, command)]))

        def _float_derivatives(self, context, derivatives):
            """The float fast path of DoCalcTimeDerivatives for ideal cables: the same
            equations (eq. 4, 9, 12) on Python floats and whole-row numpy calls
            (`cable_wrench_at`, `RigidBodyModel`), results equal to round-off."""
            x = context.get_continuous_state().CopyToVector()
            px, py, pz, roll, pitch, yaw, vx, vy, vz, wx, wy, wz = x.tolist()
            R = rotation_rows(roll, pitch, yaw)
            anchors5 = (self._anchors5 if not self._pulley_heights_port
                        else cyclic_rows(self._anchor_points(context)))
            command = self._command_port.Eval(context)
            if not math.isfinite(command.sum()):
                raise InputError(f"{self._command_port.get_name()} = {command.tolist()}: must "
                                 "be finite")
            scale = self._cable.command_scale
            if scale != 1.0:
                command = command * scale
            f, moment = cable_wrench_at(anchors5, self._body_t, (px, py, pz), R,
                                        np.maximum(command, 0.0))
            wrench = external_wrench(self._wrench_port, context, None)
            if wrench is not None:
                f0, f1, f2, m0, m1, m2 = wrench.tolist()
                f = (f[0] + f0, f[1] + f1, f[2] + f2)
                moment = (moment[0] + m0, moment[1] + m1, moment[2] + m2)
            omega = (wx, wy, wz)
            a, alpha = self._fast_model.Eval(context).acceleration(R, omega, f, moment)
            derivatives.SetFromVector(np.array(
                (vx, vy, vz) + rpy_rates((roll, pitch, yaw), omega) + a + alpha))

        def _calc_ee_state(self, context, output):
            output.SetFromVector(self._state(context)[:NUM_EE_STATES])

        def _calc_cable_state(self, context, output):
            output.SetFromVector(self._state(context)[NUM_EE_STATES:])

        def _calc_free_lengths(self, context, output):
            angles = self._state(context)[NUM_EE_STATES:NUM_EE_STATES + self._num_cables]
            output.SetFromVector(self._cable.unstretched_lengths
                                 - self._cable.reel_radius * angles)

        def _calc_cable_lengths(self, context, output):
            x = self._state(context)
            R = RollPitchYaw_[T](x[ORIENTATION]).ToRotationMatrix().matrix()
            _, lengths = unit_vectors(self._anchor_points(context),
                                      x[POSITION][None, :] + self._body_points @ R.T)
            output.SetFromVector(lengths)

        def _tensions(self, context):
            if not self._cable.tensions_from_state:
                command = self._command(context)
                return self._cable.tensions(None, None, None, command), command
            return self._cables(context, self._state(context), None)[4], None

        def _calc_applied_tensions(self, context, output):
            output.SetFromVector(self._tensions(context)[0])

        def _calc_slack(self, context, output):
            output.SetFromVector(self._cable.slack(*self._tensions(context)))

    return Impl


#: The cable models whose float derivatives the compiled kernel computes.
_KERNEL_KINDS = {IdealCable: cable_kernels.IDEAL, ElasticWinchCable: cable_kernels.ELASTIC,
                 CatenaryWinchCable: cable_kernels.CATENARY}

CablePlant = CablePlant_[None]


def C4CablePlant(geometry, mass, inertia, cg_offset=(0.0, 0.0, 0.0), reel_radius=0.1,
                 actuation=DEFAULT_ACTUATION, pulley_heights_port=False):
    """The paper's plant: `CablePlant` on ideal (rigid, massless) cables, driven by tensions or
    by reel torques T = τ / r (eq. 12)."""
    return CablePlant(geometry, mass, inertia, IdealCable(reel_radius, actuation), cg_offset,
                      pulley_heights_port)


def ElasticCablePlant(geometry, mass, inertia, unstretched_lengths, cg_offset=(0.0, 0.0, 0.0),
                      reel_radius=0.1, axial_stiffness=1.45e6, damping=0.0, reel_inertia=0.2):
    """`CablePlant` on elastic cables wound on reels driven by motor torques
    (`c4drake.model.cables.ElasticWinchCable`); state [p, θ, v, ω, reel angles, reel rates]."""
    return CablePlant(geometry, mass, inertia,
                      ElasticWinchCable(unstretched_lengths, axial_stiffness, damping,
                                        reel_radius, reel_inertia), cg_offset)
