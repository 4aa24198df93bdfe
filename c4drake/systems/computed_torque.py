"""Computed-torque control of the C4 end-effector (paper eq. 18–27).

The controller outputs the wrench w that the cables must supply, J T = w; a tension allocator
turns it into tensions (eq. 19's J⁺, or a QP) and the reels into torques τ = r T (eq. 5).
"""

from __future__ import annotations

import dataclasses
import math
from typing import List

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RollPitchYaw_
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.geometry import rotation_rows
from c4drake.statics import GRAVITY
from c4drake.systems.cable_plant import (ANGULAR_VELOCITY, ORIENTATION, POSITION, VELOCITY,
                                         RigidBodyModel, inertia_matrix, rigid_body_wrench)
from c4drake.validation import positive_number, vector, vector3


def _per_axis(value, field):
    """One number for all three axes or one per axis (x, y, z), each finite and ≥ 0."""
    return vector(value, field, 3, "x, y, z", minimum=0.0).tolist()


@dataclasses.dataclass
class ControllerGains:
    """Diagonal PD gains of eq. 18 / 24 per axis: translation (x, y, z), rotation (θ_x, θ_y, θ_z).

    `kp` in 1/s², `kv` in 1/s. The default is the paper's first design, ζ = 1, ω_n = 10 rad/s.
    """

    kp: List[float] = dataclasses.field(default_factory=lambda: [100.0] * 3)
    kv: List[float] = dataclasses.field(default_factory=lambda: [20.0] * 3)
    kp_rotation: List[float] = dataclasses.field(default_factory=lambda: [100.0] * 3)
    kv_rotation: List[float] = dataclasses.field(default_factory=lambda: [20.0] * 3)

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise InputError naming the first gain that is not one or three numbers ≥ 0."""
        for name in ("kp", "kv", "kp_rotation", "kv_rotation"):
            setattr(self, name, _per_axis(getattr(self, name), f"gains.{name}"))

    @classmethod
    def from_natural_frequency(cls, omega_n, zeta=1.0, omega_n_rotation=None,
                               zeta_rotation=None) -> "ControllerGains":
        """k_p = ω_n², k_v = 2 ζ ω_n (eq. 25–27); rotation uses the same ω_n, ζ unless given.

        `omega_n` and `zeta` may be scalars or one value per axis.
        """
        omega_n = np.asarray(_per_axis(omega_n, "omega_n"))
        zeta = np.asarray(_per_axis(zeta, "zeta"))
        if np.any(omega_n <= 0.0):
            raise InputError(f"omega_n = {omega_n.tolist()}: must be > 0 (rad/s)")
        omega_r = omega_n if omega_n_rotation is None else np.asarray(
            _per_axis(omega_n_rotation, "omega_n_rotation"))
        zeta_r = zeta if zeta_rotation is None else np.asarray(
            _per_axis(zeta_rotation, "zeta_rotation"))
        if np.any(omega_r <= 0.0):
            raise InputError(f"omega_n_rotation = {omega_r.tolist()}: must be > 0 (rad/s)")
        return cls(kp=list(omega_n**2), kv=list(2.0 * zeta * omega_n),
                   kp_rotation=list(omega_r**2), kv_rotation=list(2.0 * zeta_r * omega_r))

    def diagonals(self):
        """(k_p, k_v) as (6,) arrays, [translation ; rotation]."""
        return (np.concatenate([self.kp, self.kp_rotation]),
                np.concatenate([self.kv, self.kv_rotation]))


def commanded_acceleration(ee_state, desired_position, desired_velocity, desired_acceleration,
                           kp, kv):
    """The outer PD loop of eq. 18 / 24: Ẍ_cmd = Ẍ_d + k_v ė + k_p e, (6,).

    Translation: e = p_d − p, ė = v_d − v (eq. 16–17). Rotation is regulated to θ_d = 0, ω_d = 0
    (the paper's translation-only motion, section 3.1): α_cmd = −k_v ω − k_p θ with θ the
    roll-pitch-yaw angles (θ̇ = ω to first order about θ = 0).
    """
    x = ee_state
    a = (desired_acceleration + kv[:3] * (desired_velocity - x[VELOCITY])
         + kp[:3] * (desired_position - x[POSITION]))
    alpha = -kv[3:] * x[ANGULAR_VELOCITY] - kp[3:] * x[ORIENTATION]
    return np.concatenate([a, alpha])


def computed_torque(ee_state, desired_position, desired_velocity, desired_acceleration, kp, kv,
                    mass, inertia, cg_offset=(0.0, 0.0, 0.0), g=GRAVITY):
    """The wrench the cables must supply, w = J T, by computed torque (eq. 18–24).

    This is eq. 19 without its allocation (τ = r J⁺ w): w = M Ẍ_cmd + V − G with Ẍ_cmd from
    `commanded_acceleration`, M = [m 0; 0 I] and G = −[m g ; c × m g] (eq. 20, 22 without r J⁺).
    For a CG at P (c = 0) it is the paper's law with V = ω × I ω (the paper's V = 0; zero for
    ω = 0 or an isotropic inertia). For an offset c it is the exact rigid-body inverse dynamics
    (`rigid_body_wrench`): M gains the couplings m c × a and m α × c, V the centripetal
    m ω × (ω × c), so the plant is still linearised exactly. `inertia` (3 moments or 3 × 3,
    about the CG) and `cg_offset` are in the end-effector frame; `kp`, `kv` are the (6,)
    diagonals of eq. 24 (`ControllerGains.diagonals`).
    """
    scalar = AutoDiffXd if ee_state.dtype == object else float
    R = RollPitchYaw_[scalar](ee_state[ORIENTATION]).ToRotationMatrix().matrix()
    acceleration = commanded_acceleration(ee_state, desired_position, desired_velocity,
                                          desired_acceleration, kp, kv)
    inertia = np.diag(inertia) if np.ndim(inertia) == 1 else np.asarray(inertia)
    return rigid_body_wrench(R, ee_state[ANGULAR_VELOCITY], acceleration[:3], acceleration[3:],
                             mass, inertia, np.asarray(cg_offset, dtype=float), g)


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
        output_ports:
        - desired_wrench
        @endsystem

        `mass`, `inertia` (3 moments or 3 × 3, about the CG) and `cg_offset` are the controller's
        model, which may differ from the plant's. `desired_wrench` = [f ; M] about P in {B},
        J T = w; it is direct-feedthrough from every input.
        """

        def _construct(self, mass, inertia, cg_offset=(0.0, 0.0, 0.0), gains=None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            gains = ControllerGains() if gains is None else gains
            if not isinstance(gains, ControllerGains):
                raise InputError(f"gains = {gains!r}: must be a ControllerGains")
            gains.validate()
            self._gains = dataclasses.replace(gains)
            self._kp, self._kv = self._gains.diagonals()
            self._mass = positive_number(mass, "controller mass", "kg")
            self._inertia = inertia_matrix(inertia, "controller inertia")
            self._cg_offset = vector3(cg_offset, "controller cg_offset")
            self._model = RigidBodyModel(self._mass, self._inertia, self._cg_offset)
            self._kp_list, self._kv_list = self._kp.tolist(), self._kv.tolist()
            self._inputs = tuple(self.DeclareVectorInputPort(name, size) for name, size in (
                ("desired_position", 3), ("desired_velocity", 3), ("desired_acceleration", 3),
                ("ee_state", 12)))
            self.DeclareVectorOutputPort("desired_wrench", 6, self._calc_desired_wrench,
                                         prerequisites_of_calc={self.all_input_ports_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._mass, other._inertia, other._cg_offset, other._gains,
                            converter=converter)

        @property
        def gains(self) -> ControllerGains:
            return dataclasses.replace(self._gains)

        def _calc_desired_wrench(self, context, output):
            if T is float:
                self._float_desired_wrench(context, output)
                return
            values = [port.Eval(context) for port in self._inputs]
            desired, ee_state = values[:3], values[3]
            output.SetFromVector(computed_torque(ee_state, *desired, self._kp, self._kv, self._mass,
                                                 self._inertia, self._cg_offset))

        def _float_desired_wrench(self, context, output):
            """The float fast path: `computed_torque` (eq. 18–24) on Python floats
            (`RigidBodyModel.wrench`), equal to round-off. A non-finite input gives a
            non-finite wrench (NaN and ∞ propagate through every term), so only the wrench is
            checked, and the offending input is named then."""
            position, velocity, acceleration, ee_state = self._inputs
            pdx, pdy, pdz = position.Eval(context).tolist()
            vdx, vdy, vdz = velocity.Eval(context).tolist()
            adx, ady, adz = acceleration.Eval(context).tolist()
            px, py, pz, roll, pitch, yaw, vx, vy, vz, wx, wy, wz = (
                ee_state.Eval(context).tolist())
            kp0, kp1, kp2, kp3, kp4, kp5 = self._kp_list
            kv0, kv1, kv2, kv3, kv4, kv5 = self._kv_list
            a = (adx + kv0 * (vdx - vx) + kp0 * (pdx - px),
                 ady + kv1 * (vdy - vy) + kp1 * (pdy - py),
                 adz + kv2 * (vdz - vz) + kp2 * (pdz - pz))
            alpha = (-kv3 * wx - kp3 * roll, -kv4 * wy - kp4 * pitch, -kv5 * wz - kp5 * yaw)
            wrench = self._model.wrench(rotation_rows(roll, pitch, yaw), (wx, wy, wz), a, alpha)
            if not math.isfinite(math.fsum(wrench)):
                for port in self._inputs:
                    value = port.Eval(context)
                    if not np.all(np.isfinite(value)):
                        raise InputError(f"{port.get_name()} = {value.tolist()}: must be finite")
            output.SetFromVector(np.array(wrench))

    return Impl


ComputedTorqueController = ComputedTorqueController_[None]
