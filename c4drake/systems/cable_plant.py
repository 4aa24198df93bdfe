"""The C4 end-effector as a free rigid body pulled by its cables (paper eq. 9 and 12).

The end-effector keeps all six degrees of freedom, so that translation-only motion is a result of
the simulation (of the parallelogram cables and the controller), not an assumption.

State x = [p, θ, v, ω] (12): p the end-effector centre P in {B}; θ = (roll, pitch, yaw) of the
end-effector frame {E} in {B} (R = R_z(yaw) R_y(pitch) R_x(roll)); v = ṗ; ω the angular velocity
of {E} in {B}, expressed in {B}.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RollPitchYaw_
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.geometry import (C4Geometry, CableRobotGeometry, c4_lower_anchor_points,
                              cable_wrench_at, cyclic_rows, structure_matrix, unit_vectors)
from c4drake.rigid_body import (ANGULAR_VELOCITY, ORIENTATION, POSITION, VELOCITY,
                                RigidBodyModel, inertia_matrix, rigid_body_acceleration,
                                rotation_rows, rpy_rates)
from c4drake.validation import positive_number, vector3

def external_wrench(port, context, zero):
    """W_R (eq. 3) on a plant's optional `external_wrench` port: `zero` when it is not
    connected; a float value must be finite."""
    if not port.HasValue(context):
        return zero
    wrench = port.Eval(context)
    if wrench.dtype != object and not np.all(np.isfinite(wrench)):
        raise InputError(f"external_wrench = {wrench.tolist()}: must be finite")
    return wrench



@TemplateSystem.define("C4CablePlant_", T_list=(float, AutoDiffXd))
def C4CablePlant_(T):

    class Impl(LeafSystem_[T]):
        """The end-effector pulled by m cables that cannot push (paper eq. 9 / eq. 12).

        @system
        name: C4CablePlant
        input_ports:
        - cable_tensions (or actuator_torques when actuation="torques": T = τ / r, eq. 12)
        - external_wrench (optional; [F_R ; M_R] about P in {B}, zero when unconnected)
        - lower_pulley_heights (only when pulley_heights_port=True)
        output_ports:
        - ee_state
        - cable_lengths
        - applied_tensions
        - slack
        @endsystem

        Cable k pulls with max(T_k, 0) along L̂_k at the current pose, rotation included; its
        wrench is J(p, R) max(T, 0) with the structure matrix of eq. 4. `cg_offset` is the CG
        relative to P in the end-effector frame (^P P_CG of eq. 2 at zero orientation),
        `inertia` is about the CG, in the end-effector frame. `ee_state` is the state itself, not
        direct-feedthrough. The roll-pitch-yaw rates are singular at pitch = ±π/2.
        """

        def _construct(self, geometry, mass, inertia, cg_offset=(0.0, 0.0, 0.0),
                       reel_radius=0.1, actuation="tensions", pulley_heights_port=False,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(geometry, CableRobotGeometry):
                raise InputError(f"geometry = {geometry!r}: must be a CableRobotGeometry "
                                 "(e.g. c4drake.geometry.C4Geometry)")
            if actuation not in ("tensions", "torques"):
                raise InputError(f"actuation = {actuation!r}: must be 'tensions' or 'torques'")
            if pulley_heights_port and not (isinstance(geometry, C4Geometry)
                                            and geometry.num_cables == 12):
                raise InputError("pulley_heights_port = True: needs a C4Geometry (its four lower "
                                 f"pulleys move), got {type(geometry).__name__}")
            self._geometry = copy.deepcopy(geometry)
            self._mass = positive_number(mass, "mass", "kg")
            self._inertia = inertia_matrix(inertia)
            self._inertia_inverse = np.linalg.inv(self._inertia)
            self._cg_offset = vector3(cg_offset, "cg_offset")
            self._reel_radius = positive_number(reel_radius, "reel_radius", "m")
            self._actuation = actuation
            self._pulley_heights_port = bool(pulley_heights_port)
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._body_points = np.array(geometry.body_points(), dtype=float)
            if pulley_heights_port:
                self._frame_side = float(geometry.frame_side)
            m = len(self._body_points)
            self._anchors5 = cyclic_rows(self._anchors)
            self._body_t = np.ascontiguousarray(self._body_points.T)
            self._model = RigidBodyModel(self._mass, self._inertia, self._cg_offset)
            self._zero_wrench = np.zeros(6)
            self._command_scale = 1.0 if actuation == "tensions" else 1.0 / self._reel_radius

            self._state_index = self.DeclareContinuousState(12)
            self._command_port = self.DeclareVectorInputPort(
                "cable_tensions" if actuation == "tensions" else "actuator_torques", m)
            self._wrench_port = self.DeclareVectorInputPort("external_wrench", 6)
            self._heights_port = (self.DeclareVectorInputPort("lower_pulley_heights", 4)
                                  if pulley_heights_port else None)

            self.DeclareStateOutputPort("ee_state", self._state_index)
            pose_tickets = {self.xc_ticket()}
            if pulley_heights_port:
                pose_tickets.add(self._heights_port.ticket())
            self.DeclareVectorOutputPort("cable_lengths", m, self._calc_cable_lengths,
                                         prerequisites_of_calc=pose_tickets)
            command_tickets = {self._command_port.ticket()}
            self.DeclareVectorOutputPort("applied_tensions", m, self._calc_applied_tensions,
                                         prerequisites_of_calc=command_tickets)
            self.DeclareVectorOutputPort("slack", m, self._calc_slack,
                                         prerequisites_of_calc=command_tickets)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._geometry, other._mass, other._inertia,
                            other._cg_offset, other._reel_radius, other._actuation,
                            other._pulley_heights_port, converter=converter)

        @property
        def geometry(self):
            return self._geometry

        @property
        def mass(self) -> float:
            return self._mass

        @property
        def inertia(self) -> np.ndarray:
            """3 × 3, about the CG, in the end-effector frame."""
            return self._inertia.copy()

        @property
        def cg_offset(self) -> np.ndarray:
            return self._cg_offset.copy()

        @property
        def reel_radius(self) -> float:
            return self._reel_radius

        def get_command_input_port(self):
            """`cable_tensions` or `actuator_torques`, whichever this plant was built with."""
            return self._command_port

        def SetPosition(self, context, p):
            """Set P (3) in this plant's context; orientation and velocities are unchanged."""
            state = context.get_mutable_continuous_state_vector()
            x = state.CopyToVector()
            x[POSITION] = vector3(p, "position") if T is float else np.asarray(p)
            state.SetFromVector(x)

        def SetState(self, context, p, rpy=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0),
                     omega=(0.0, 0.0, 0.0)):
            """Set the whole state [p, θ (roll-pitch-yaw), v, ω] in this plant's context."""
            x = np.concatenate([vector3(p, "position"), vector3(rpy, "rpy", "rad"),
                                vector3(v, "velocity", "m/s"),
                                vector3(omega, "angular_velocity", "rad/s")])
            context.get_mutable_continuous_state_vector().SetFromVector(x)

        def _anchor_points(self, context):
            if not self._pulley_heights_port:
                return self._anchors
            heights = self._heights_port.Eval(context)
            if T is float and not np.all(np.isfinite(heights)):
                raise InputError(f"lower_pulley_heights = {heights.tolist()}: must be finite")
            return np.vstack([self._anchors[:8],
                              c4_lower_anchor_points(self._frame_side, heights)])

        def _commanded_tensions(self, context):
            command = self._command_port.Eval(context)
            if T is float and not np.all(np.isfinite(command)):
                raise InputError(f"{self._command_port.get_name()} = {command.tolist()}: must "
                                 "be finite")
            return command * self._command_scale

        def _pose(self, x):
            rpy = RollPitchYaw_[T](x[ORIENTATION])
            return rpy, rpy.ToRotationMatrix().matrix()

        def DoCalcTimeDerivatives(self, context, derivatives):
            if T is float:
                self._float_derivatives(context, derivatives)
                return
            x = context.get_continuous_state_vector().CopyToVector()
            rpy, R = self._pose(x)
            moment_arms = self._body_points @ R.T
            unit, _ = unit_vectors(self._anchor_points(context),
                                   x[POSITION][None, :] + moment_arms)
            tensions = self._commanded_tensions(context)
            applied = np.maximum(tensions, 0.0)
            wrench = structure_matrix(unit, moment_arms) @ applied + external_wrench(
                self._wrench_port, context, self._zero_wrench)
            omega = x[ANGULAR_VELOCITY]
            a, alpha = rigid_body_acceleration(R, omega, wrench, self._mass, self._inertia,
                                               self._cg_offset,
                                               inertia_inverse=self._inertia_inverse)
            rpy_dot = rpy.CalcRpyDtFromAngularVelocityInParent(omega)
            derivatives.get_mutable_vector().SetFromVector(
                np.concatenate([x[VELOCITY], rpy_dot, a, alpha]))

        def _float_derivatives(self, context, derivatives):
            """The float fast path of DoCalcTimeDerivatives: the same equations (eq. 4, 9, 12)
            on Python floats and whole-row numpy calls (`cable_wrench_at`, `RigidBodyModel`),
            results equal to round-off."""
            x = context.get_continuous_state_vector().CopyToVector()
            px, py, pz, roll, pitch, yaw, vx, vy, vz, wx, wy, wz = x.tolist()
            R = rotation_rows(roll, pitch, yaw)
            anchors5 = (self._anchors5 if not self._pulley_heights_port
                        else cyclic_rows(self._anchor_points(context)))
            command = self._command_port.Eval(context)
            if not math.isfinite(command.sum()):
                raise InputError(f"{self._command_port.get_name()} = {command.tolist()}: must "
                                 "be finite")
            if self._command_scale != 1.0:
                command = command * self._command_scale
            f, moment = cable_wrench_at(anchors5, self._body_t, (px, py, pz), R,
                                        np.maximum(command, 0.0))
            if self._wrench_port.HasValue(context):
                f0, f1, f2, m0, m1, m2 = external_wrench(self._wrench_port, context,
                                                         self._zero_wrench).tolist()
                f = (f[0] + f0, f[1] + f1, f[2] + f2)
                moment = (moment[0] + m0, moment[1] + m1, moment[2] + m2)
            omega = (wx, wy, wz)
            a, alpha = self._model.acceleration(R, omega, f, moment)
            derivatives.SetFromVector(np.array(
                (vx, vy, vz) + rpy_rates((roll, pitch, yaw), omega) + a + alpha))

        def _calc_cable_lengths(self, context, output):
            x = context.get_continuous_state_vector().CopyToVector()
            _, R = self._pose(x)
            _, lengths = unit_vectors(self._anchor_points(context),
                                      x[POSITION][None, :] + self._body_points @ R.T)
            output.SetFromVector(lengths)

        def _calc_applied_tensions(self, context, output):
            tensions = self._commanded_tensions(context)
            output.SetFromVector(np.maximum(tensions, 0.0))

        def _calc_slack(self, context, output):
            output.SetFromVector((self._command_port.Eval(context) <= 0.0).astype(float))

    return Impl


C4CablePlant = C4CablePlant_[None]
