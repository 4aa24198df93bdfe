"""Computed-torque control of the C4 end-effector (paper eq. 18–27), as pure functions.

The law outputs the wrench w that the cables must supply, J T = w; a tension-distribution method
turns it into tensions (eq. 19's J⁺, or a QP) and the reels into torques τ = r T (eq. 5).
"""

from __future__ import annotations

import dataclasses
from typing import List

import numpy as np

from c4drake.errors import InputError
from c4drake.model.rigid_body import (ANGULAR_VELOCITY, ORIENTATION, POSITION, VELOCITY,
                                      rigid_body_wrench, rotation_matrix, rotation_rows)
from c4drake.model.wrench import GRAVITY
from c4drake.validation import vector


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
    R = rotation_matrix(ee_state[ORIENTATION])
    acceleration = commanded_acceleration(ee_state, desired_position, desired_velocity,
                                          desired_acceleration, kp, kv)
    inertia = np.diag(inertia) if np.ndim(inertia) == 1 else np.asarray(inertia)
    return rigid_body_wrench(R, ee_state[ANGULAR_VELOCITY], acceleration[:3], acceleration[3:],
                             mass, inertia, np.asarray(cg_offset), g)


def computed_torque_floats(model, kp, kv, desired_position, desired_velocity,
                           desired_acceleration, ee_state):
    """`computed_torque` (eq. 18–24) on Python floats: `model` a `RigidBodyModel`, `kp`, `kv`
    the (6,) diagonals and every other argument a sequence of floats; returns the wrench as a
    6-tuple, equal to `computed_torque` to round-off (the float fast path of the controller)."""
    pdx, pdy, pdz = desired_position
    vdx, vdy, vdz = desired_velocity
    adx, ady, adz = desired_acceleration
    px, py, pz, roll, pitch, yaw, vx, vy, vz, wx, wy, wz = ee_state
    kp0, kp1, kp2, kp3, kp4, kp5 = kp
    kv0, kv1, kv2, kv3, kv4, kv5 = kv
    a = (adx + kv0 * (vdx - vx) + kp0 * (pdx - px),
         ady + kv1 * (vdy - vy) + kp1 * (pdy - py),
         adz + kv2 * (vdz - vz) + kp2 * (pdz - pz))
    alpha = (-kv3 * wx - kp3 * roll, -kv4 * wy - kp4 * pitch, -kv5 * wz - kp5 * yaw)
    return model.wrench(rotation_rows(roll, pitch, yaw), (wx, wy, wz), a, alpha)


def rotation_error(R_desired, R):
    """e_R = ½ vee(Q − Qᵀ) for Q = R_d Rᵀ: sin φ times the axis (base frame) of the rotation φ
    that takes R to R_d — the rotation vector to first order, smooth for every φ < π/2 and
    made of products only (any scalar type)."""
    Q = R_desired @ R.T
    return 0.5 * np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])


def computed_torque_tracking_orientation(ee_state, desired_position, desired_velocity,
                                         desired_acceleration, desired_orientation,
                                         desired_angular_velocity,
                                         desired_angular_acceleration, kp, kv, mass, inertia,
                                         cg_offset=(0.0, 0.0, 0.0), g=GRAVITY):
    """`computed_torque` (eq. 18–24) with an orientation profile θ_d(t) instead of θ_d = 0:
    α_cmd = α_d + k_v (ω_d − ω) + k_p e_R (`rotation_error` of R(θ_d) and R(θ)), ω_d and α_d
    in the base frame. On the profile (e_R = 0, ω = ω_d) the exact model gives α = α_d, so the
    platform stays on it; off it the rotational error obeys eq. 25 to first order."""
    x = ee_state
    R = rotation_matrix(x[ORIENTATION])
    a = (desired_acceleration + kv[:3] * (desired_velocity - x[VELOCITY])
         + kp[:3] * (desired_position - x[POSITION]))
    alpha = (desired_angular_acceleration + kv[3:] * (desired_angular_velocity
                                                      - x[ANGULAR_VELOCITY])
             + kp[3:] * rotation_error(rotation_matrix(desired_orientation), R))
    inertia = np.diag(inertia) if np.ndim(inertia) == 1 else np.asarray(inertia)
    return rigid_body_wrench(R, x[ANGULAR_VELOCITY], a, alpha, mass, inertia,
                             np.asarray(cg_offset), g)
