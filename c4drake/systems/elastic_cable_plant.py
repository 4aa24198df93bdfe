"""The C4 end-effector on elastic cables wound on winches (what paper eq. 9 and 12 leave out).

Each cable k is an axial spring-damper between its reel and the end-effector that cannot push,
and each reel a rotor driven by its motor torque τ_k (the paper's control variables, eq. 5):

    unstretched free length   ℓ_k = ℓ0_k − r θ_k            (θ_k > 0 winds cable in)
    stretch                   δ_k = L_k(p, R) − ℓ_k          (L_k: pulley-to-attachment distance)
    tension                   T_k = EA δ_k / ℓ_k + c_k (L̇_k + r θ̇_k)   if δ_k ≥ 0 and that is > 0,
                              T_k = 0 otherwise (slack: no push)
    reel                      J_r θ̈_k = τ_k − r T_k
    end-effector              Newton–Euler with the wrench J(p, R) T + W_R (eq. 9, exact form)

EA/ℓ_k is the rope's axial stiffness (Hooke's law on the unstretched length), c_k a viscous
dashpot in parallel (Kelvin–Voigt), L̇_k = −L̂_kᵀ (v + ω × r_k). The pulleys are fixed points and
the cable's own mass and sag are neglected (a taut 6 mm rope of 50 m weighs ≈ 7 kg against
≥ 100 N of tension). At exactly zero stretch a cable counts as taut, so a linearisation there
takes the stretching side.

State x = [p, θ_rpy, v, ω (the rigid plant's 12, `C4CablePlant`), θ (12 reel angles),
θ̇ (12 reel rates)], 36 in all.
"""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.math import RollPitchYaw_
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.geometry import CableRobotGeometry, structure_matrix, unit_vectors
from c4drake.rigid_body import (ANGULAR_VELOCITY, ORIENTATION, POSITION, VELOCITY, cross_rows,
                                inertia_matrix, rigid_body_acceleration)
from c4drake.systems.cable_plant import external_wrench
from c4drake.validation import positive_number, vector, vector3

#: Slices of the elastic plant's state beyond the rigid end-effector's 12.
EE_STATE, REEL_ANGLES, REEL_RATES = slice(0, 12), slice(12, 24), slice(24, 36)


def wire_rope_axial_stiffness(diameter, modulus, fill_factor) -> float:
    """EA of a wire rope: the effective (rope) modulus E on the metallic area
    A = f π d² / 4 (d the nominal diameter, f the fill factor), in N."""
    return float(modulus) * float(fill_factor) * np.pi * float(diameter) ** 2 / 4.0


def cable_damping(axial_stiffness, lengths, mass, damping_ratio) -> np.ndarray:
    """Dashpots c_k = 2 ζ_c √(k_k m), k_k = EA / ℓ_k: ζ_c is the damping ratio of the
    end-effector mass m hanging on cable k alone (a mass on one spring-damper), N·s/m."""
    k = float(axial_stiffness) / np.asarray(lengths, dtype=float)
    return 2.0 * float(damping_ratio) * np.sqrt(k * float(mass))


#: A cable carrying less than this (N) counts as slack, so that a cable allocated exactly 0 N is
#: slack whatever the round-off in its stretch.
SLACK_TENSION = 1e-6


def elastic_tensions(stretch, stretch_rate, unstretched, axial_stiffness, damping):
    """T_k = EA δ_k / ℓ_k + c_k δ̇_k where δ_k ≥ 0 and that exceeds `SLACK_TENSION`, else 0
    (unilateral: no push).

    Works for float and AutoDiffXd arrays: the taut/slack decision is taken on the values.
    """
    tension = axial_stiffness * stretch / unstretched + damping * stretch_rate
    if tension.dtype == object:
        taut = ((ExtractValue(stretch)[:, 0] >= 0.0)
                & (ExtractValue(tension)[:, 0] > SLACK_TENSION))
    else:
        taut = (stretch >= 0.0) & (tension > SLACK_TENSION)
    return np.where(taut, tension, 0.0 * tension)


@TemplateSystem.define("ElasticCablePlant_", T_list=(float, AutoDiffXd))
def ElasticCablePlant_(T):

    class Impl(LeafSystem_[T]):
        """The end-effector on elastic, unilateral cables driven by reels (module docstring).

        @system
        name: ElasticCablePlant
        input_ports:
        - actuator_torques
        - external_wrench (optional; [F_R ; M_R] about P in {B}, zero when unconnected)
        output_ports:
        - ee_state
        - reel_state
        - applied_tensions
        - cable_lengths
        - slack
        @endsystem

        `axial_stiffness` EA (N) and `damping` c_k (N·s/m; 1 or m values) per cable,
        `reel_inertia` J_r (kg·m², reel plus motor as seen at the reel), `reel_radius` r (m),
        `unstretched_lengths` ℓ0_k (m): the free lengths at θ = 0. The end-effector's `mass`,
        `inertia` (about the CG) and `cg_offset` are as for `C4CablePlant`. Every output is a
        function of the state only (no direct feedthrough); `ee_state` has the rigid plant's
        layout, so the same controller and allocator close the loop.
        """

        def _construct(self, geometry, mass, inertia, unstretched_lengths,
                       cg_offset=(0.0, 0.0, 0.0), reel_radius=0.1, axial_stiffness=1.45e6,
                       damping=0.0, reel_inertia=0.2, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(geometry, CableRobotGeometry):
                raise InputError(f"geometry = {geometry!r}: must be a CableRobotGeometry "
                                 "(e.g. c4drake.geometry.C4Geometry)")
            self._geometry = copy.deepcopy(geometry)
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._body_points = np.array(geometry.body_points(), dtype=float)
            m = self._num_cables = len(self._body_points)
            self._mass = positive_number(mass, "mass", "kg")
            self._inertia = inertia_matrix(inertia)
            self._inertia_inverse = np.linalg.inv(self._inertia)
            self._cg_offset = vector3(cg_offset, "cg_offset")
            self._reel_radius = positive_number(reel_radius, "reel_radius", "m")
            self._EA = positive_number(axial_stiffness, "axial_stiffness", "N")
            self._reel_inertia = positive_number(reel_inertia, "reel_inertia", "kg·m²")
            self._damping = vector(damping, "damping", m, "N·s/m", minimum=0.0)
            lengths = np.asarray(unstretched_lengths, dtype=float).reshape(-1)
            if lengths.shape != (m,) or not (np.all(np.isfinite(lengths)) and np.all(lengths > 0)):
                raise InputError(f"unstretched_lengths = {unstretched_lengths!r}: must be {m} "
                                 "positive numbers (m)")
            self._unstretched = lengths
            self._zero_wrench = np.zeros(6)

            self.DeclareContinuousState(12 + 2 * m)
            self._torque_port = self.DeclareVectorInputPort("actuator_torques", m)
            self._wrench_port = self.DeclareVectorInputPort("external_wrench", 6)
            state = {self.xc_ticket()}
            self.DeclareVectorOutputPort("ee_state", 12, self._calc_ee_state,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("reel_state", 2 * m, self._calc_reel_state,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("applied_tensions", m, self._calc_tensions,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("cable_lengths", m, self._calc_lengths,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("slack", m, self._calc_slack,
                                         prerequisites_of_calc=state)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._geometry, other._mass, other._inertia,
                            other._unstretched, other._cg_offset, other._reel_radius, other._EA,
                            other._damping, other._reel_inertia, converter=converter)

        @property
        def geometry(self):
            return self._geometry

        @property
        def mass(self) -> float:
            return self._mass

        @property
        def inertia(self) -> np.ndarray:
            return self._inertia.copy()

        @property
        def reel_radius(self) -> float:
            return self._reel_radius

        @property
        def reel_inertia(self) -> float:
            return self._reel_inertia

        @property
        def axial_stiffness(self) -> float:
            return self._EA

        @property
        def damping(self) -> np.ndarray:
            return self._damping.copy()

        @property
        def unstretched_lengths(self) -> np.ndarray:
            """ℓ0_k, the free lengths at reel angle θ = 0."""
            return self._unstretched.copy()

        def get_command_input_port(self):
            return self._torque_port

        def static_reel_angles(self, p, tensions) -> np.ndarray:
            """θ that gives `tensions` (all ≥ 0) with the end-effector at rest at P = p,
            orientation zero: ℓ_k = L_k EA / (EA + T_k), θ_k = (ℓ0_k − ℓ_k) / r."""
            tensions = np.asarray(tensions, dtype=float)
            if tensions.shape != (self._num_cables,) or np.any(tensions < 0.0):
                raise InputError(f"tensions = {tensions.tolist()}: must be {self._num_cables} "
                                 "numbers ≥ 0 (N)")
            lengths = self._geometry.cable_lengths(vector3(p, "position"))
            free = lengths * self._EA / (self._EA + tensions)
            return (self._unstretched - free) / self._reel_radius

        def SetState(self, context, p, rpy=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0),
                     omega=(0.0, 0.0, 0.0), reel_angles=None, reel_rates=None):
            """Set [p, θ_rpy, v, ω, θ, θ̇]; reel angles and rates default to zero."""
            m = self._num_cables
            x = np.concatenate([vector3(p, "position"), vector3(rpy, "rpy", "rad"),
                                vector3(v, "velocity", "m/s"),
                                vector3(omega, "angular_velocity", "rad/s"),
                                np.zeros(m) if reel_angles is None else reel_angles,
                                np.zeros(m) if reel_rates is None else reel_rates])
            context.get_mutable_continuous_state_vector().SetFromVector(x)

        def SetStaticEquilibrium(self, context, p, tensions):
            """At rest at P = p, orientation zero, the reels wound to carry `tensions`."""
            self.SetState(context, p, reel_angles=self.static_reel_angles(p, tensions))

        def _kinematics(self, x):
            rpy = RollPitchYaw_[T](x[ORIENTATION])
            R = rpy.ToRotationMatrix().matrix()
            arms = self._body_points @ R.T
            unit, lengths = unit_vectors(self._anchors, x[POSITION][None, :] + arms)
            return rpy, arms, unit, lengths

        def _cable_tensions(self, x, arms, unit, lengths):
            r = self._reel_radius
            free = self._unstretched - r * x[REEL_ANGLES]
            velocity = x[VELOCITY][None, :] + cross_rows(x[ANGULAR_VELOCITY][None, :], arms)
            length_rate = -(unit * velocity).sum(axis=1)
            return elastic_tensions(lengths - free, length_rate + r * x[REEL_RATES], free,
                                    self._EA, self._damping)

        def _state(self, context):
            return context.get_continuous_state_vector().CopyToVector()

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = self._state(context)
            rpy, arms, unit, lengths = self._kinematics(x)
            tensions = self._cable_tensions(x, arms, unit, lengths)
            torques = self._torque_port.Eval(context)
            if T is float and not np.all(np.isfinite(torques)):
                raise InputError(f"actuator_torques = {torques.tolist()}: must be finite")
            R = rpy.ToRotationMatrix().matrix()
            wrench = structure_matrix(unit, arms) @ tensions + external_wrench(
                self._wrench_port, context, self._zero_wrench)
            omega = x[ANGULAR_VELOCITY]
            a, alpha = rigid_body_acceleration(R, omega, wrench, self._mass, self._inertia,
                                               self._cg_offset,
                                               inertia_inverse=self._inertia_inverse)
            reel_acceleration = (torques - self._reel_radius * tensions) / self._reel_inertia
            derivatives.get_mutable_vector().SetFromVector(np.concatenate([
                x[VELOCITY], rpy.CalcRpyDtFromAngularVelocityInParent(omega), a, alpha,
                x[REEL_RATES], reel_acceleration]))

        def _calc_ee_state(self, context, output):
            output.SetFromVector(self._state(context)[EE_STATE])

        def _calc_reel_state(self, context, output):
            output.SetFromVector(self._state(context)[12:])

        def _calc_tensions(self, context, output):
            x = self._state(context)
            output.SetFromVector(self._cable_tensions(x, *self._kinematics(x)[1:]))

        def _calc_lengths(self, context, output):
            output.SetFromVector(self._kinematics(self._state(context))[3])

        def _calc_slack(self, context, output):
            x = self._state(context)
            tensions = self._cable_tensions(x, *self._kinematics(x)[1:])
            values = tensions if T is float else ExtractValue(tensions)[:, 0]
            output.SetFromVector((values <= 0.0).astype(float))

    return Impl


ElasticCablePlant = ElasticCablePlant_[None]
