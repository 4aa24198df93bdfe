"""The end-effector as a rigid body: its state, rotations, cross products and Newton–Euler
dynamics (paper eq. 9 and 12 in exact form), as pure functions for every scalar type.

State x = [p, θ, v, ω] (12): p the end-effector centre P in {B}; θ = (roll, pitch, yaw) of the
end-effector frame {E} in {B} (R = R_z(yaw) R_y(pitch) R_x(roll), Drake's `RollPitchYaw`);
v = ṗ; ω the angular velocity of {E} in {B}, expressed in {B}.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.containers import namedview
from pydrake.math import RollPitchYaw_

from c4drake.errors import InputError
from c4drake.model.wrench import GRAVITY, gravity_vector

#: Slices of the end-effector state x = [p, θ (roll-pitch-yaw), v, ω].
POSITION, ORIENTATION, VELOCITY, ANGULAR_VELOCITY = (slice(0, 3), slice(3, 6), slice(6, 9),
                                                     slice(9, 12))
#: Named view of the end-effector state: `EndEffectorState(x).z`, `.yaw`, `.wx`, …
EndEffectorState = namedview("EndEffectorState", ["x", "y", "z", "roll", "pitch", "yaw",
                                                  "vx", "vy", "vz", "wx", "wy", "wz"])
NUM_EE_STATES = 12

_I = np.array([1, 2, 0])


_J = np.array([2, 0, 1])


def cross_rows(a, b):
    """Row-wise cross product a_k × b_k of two (..., 3) arrays, without a per-row loop."""
    return a[..., _I] * b[..., _J] - a[..., _J] * b[..., _I]


def cross(a, b):
    """a × b of two 3-sequences (floats or AutoDiffXd) as a 3-tuple: the one cross product of
    the package (`cross3` and `cross_rows` are its array forms)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def cross3(a, b):
    """a × b of two 3-vectors (float or AutoDiffXd) as an array, ~7× faster than `cross_rows`
    on one row."""
    return np.array(cross(a.tolist(), b.tolist()))


def rotation_rows(roll: float, pitch: float, yaw: float):
    """R = R_z(yaw) R_y(pitch) R_x(roll) as 9 floats, row-major, with the operations of Drake's
    `RotationMatrix(RollPitchYaw)` (float only; `math`, no numpy)."""
    c0, c1, c2 = math.cos(roll), math.cos(pitch), math.cos(yaw)
    s0, s1, s2 = math.sin(roll), math.sin(pitch), math.sin(yaw)
    c2_s1, s2_s1 = c2 * s1, s2 * s1
    return (c2 * c1, c2_s1 * s0 - s2 * c0, c2_s1 * c0 + s2 * s0,
            s2 * c1, s2_s1 * s0 + c2 * c0, s2_s1 * c0 - c2 * s0,
            -s1, c1 * s0, c1 * c0)


def rotation_matrix(rpy):
    """R = R_z(yaw) R_y(pitch) R_x(roll) (3 × 3) for θ = (roll, pitch, yaw), any scalar type."""
    scalar = float if np.asarray(rpy).dtype != object else type(np.asarray(rpy).flat[0])
    return RollPitchYaw_[scalar](np.asarray(rpy)).ToRotationMatrix().matrix()


def inertia_matrix(inertia, field: str = "inertia") -> np.ndarray:
    """The 3 × 3 rotational inertia about the CG from 3 principal moments or a 3 × 3 matrix.

    Raises InputError unless it is symmetric, positive definite and obeys the triangle
    inequality (I_a + I_b ≥ I_c) of a physical body.
    """
    try:
        value = np.asarray(inertia, dtype=float)
    except (TypeError, ValueError):
        value = None
    if value is not None and value.shape == (3,):
        value = np.diag(value)
    if value is None or value.shape != (3, 3) or not np.all(np.isfinite(value)):
        raise InputError(f"{field} = {inertia!r}: must be 3 principal moments or a 3 × 3 matrix "
                         "(kg·m², about the CG), all finite")
    if not np.allclose(value, value.T, rtol=0.0, atol=1e-12 * np.abs(value).max()):
        raise InputError(f"{field} = {inertia!r}: the 3 × 3 matrix must be symmetric")
    moments = np.linalg.eigvalsh(value)
    if moments[0] <= 0.0 or moments[0] + moments[1] < moments[2] * (1.0 - 1e-12):
        raise InputError(f"{field} = {inertia!r}: principal moments {moments.tolist()} must be "
                         "positive and satisfy the triangle inequality I_a + I_b ≥ I_c")
    return value


def rigid_body_acceleration(R, omega, wrench, mass, inertia, cg_offset, g=GRAVITY,
                            inertia_inverse=None):
    """Newton–Euler forward dynamics of the end-effector about P (paper eq. 9, exact form).

    `wrench` = [f ; M] is the non-gravity wrench about P in {B} (cables J T plus W_R); gravity acts
    at the CG c = R ^E c_CG. With I_c = R I Rᵀ the inertia about the CG:
        f + m g = m (a_P + α × c + ω × (ω × c))          (Newton, at the CG)
        M − c × f = I_c α + ω × I_c ω                     (Euler, about the CG)
    For c = 0 this is eq. 9, [m 0; 0 I] Ẍ = J T + [F_R + m g ; M_R], plus the gyroscopic term
    ω × I ω that eq. 9 leaves out (zero for ω = 0 or a cube's isotropic inertia).
    `inertia_inverse` (I⁻¹, optional) saves the 3 × 3 inversion. Returns (a_P, α), both in {B}.
    """
    if inertia_inverse is None:
        inertia_inverse = np.linalg.inv(inertia)
    c = R @ cg_offset
    force, moment = wrench[:3], wrench[3:]
    gyroscopic = cross3(omega, R @ (inertia @ (R.T @ omega)))
    alpha = R @ (inertia_inverse @ (R.T @ (moment - cross3(c, force) - gyroscopic)))
    a = force / mass + gravity_vector(g) - cross3(alpha, c) - cross3(omega, cross3(omega, c))
    return a, alpha


def mat_vec(M, v):
    """M v for M a row-major 9-tuple and v a 3-sequence of floats (no numpy)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = M
    x, y, z = v
    return (m00 * x + m01 * y + m02 * z, m10 * x + m11 * y + m12 * z,
            m20 * x + m21 * y + m22 * z)


def mat_t_vec(M, v):
    """Mᵀ v for M a row-major 9-tuple and v a 3-sequence of floats (no numpy)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = M
    x, y, z = v
    return (m00 * x + m10 * y + m20 * z, m01 * x + m11 * y + m21 * z,
            m02 * x + m12 * y + m22 * z)


class RigidBodyModel:
    """Mass, inertia I (about the CG, body frame), its inverse and the CG offset ^E c as floats,
    for the float fast paths of `rigid_body_acceleration` and `rigid_body_wrench` (`R` a
    row-major 9-tuple, vectors 3-tuples; `math`-only arithmetic, no numpy call)."""

    def __init__(self, mass, inertia, cg_offset, g=GRAVITY):
        self.mass = float(mass)
        self.inertia = tuple(np.asarray(inertia, dtype=float).reshape(9).tolist())
        self.inverse = tuple(np.linalg.inv(np.asarray(inertia, float)).reshape(9).tolist())
        self.cg_offset = tuple(np.asarray(cg_offset, dtype=float).reshape(3).tolist())
        self.has_offset = any(self.cg_offset)
        self.g = float(g)

    def acceleration(self, R, omega, force, moment):
        """(a_P, α) of `rigid_body_acceleration` (eq. 9, exact form), float only."""
        gyroscopic = cross(omega, mat_vec(R, mat_vec(self.inertia, mat_t_vec(R, omega))))
        m0, m1, m2 = moment
        g0, g1, g2 = gyroscopic
        f0, f1, f2 = force
        mass = self.mass
        if not self.has_offset:
            alpha = mat_vec(R, mat_vec(self.inverse, mat_t_vec(R, (m0 - g0, m1 - g1, m2 - g2))))
            return (f0 / mass + 0.0, f1 / mass + 0.0, f2 / mass - self.g), alpha
        c = mat_vec(R, self.cg_offset)
        cf0, cf1, cf2 = cross(c, force)
        alpha = mat_vec(R, mat_vec(self.inverse, mat_t_vec(
            R, (m0 - cf0 - g0, m1 - cf1 - g1, m2 - cf2 - g2))))
        ac0, ac1, ac2 = cross(alpha, c)
        wc0, wc1, wc2 = cross(omega, cross(omega, c))
        return ((f0 / mass + 0.0 - ac0 - wc0, f1 / mass + 0.0 - ac1 - wc1,
                 f2 / mass - self.g - ac2 - wc2), alpha)

    def wrench(self, R, omega, a, alpha):
        """[f ; M] of `rigid_body_wrench` (eq. 9 solved for J T), float only, as a 6-tuple."""
        a0, a1, a2 = a
        mass, g = self.mass, self.g
        inertia_alpha = mat_vec(R, mat_vec(self.inertia, mat_t_vec(R, alpha)))
        gyroscopic = cross(omega, mat_vec(R, mat_vec(self.inertia, mat_t_vec(R, omega))))
        if not self.has_offset:
            return (mass * (a0 - 0.0), mass * (a1 - 0.0), mass * (a2 + g),
                    inertia_alpha[0] + gyroscopic[0], inertia_alpha[1] + gyroscopic[1],
                    inertia_alpha[2] + gyroscopic[2])
        c = mat_vec(R, self.cg_offset)
        ac0, ac1, ac2 = cross(alpha, c)
        wc0, wc1, wc2 = cross(omega, cross(omega, c))
        force = (mass * (a0 + ac0 + wc0 - 0.0), mass * (a1 + ac1 + wc1 - 0.0),
                 mass * (a2 + ac2 + wc2 + g))
        cf0, cf1, cf2 = cross(c, force)
        return force + (inertia_alpha[0] + gyroscopic[0] + cf0,
                        inertia_alpha[1] + gyroscopic[1] + cf1,
                        inertia_alpha[2] + gyroscopic[2] + cf2)


#: |cos(pitch)| below which the roll-pitch-yaw rates are singular (Drake's gimbal-lock limit).
GIMBAL_LOCK_COS_PITCH = 0.008


def rpy_rates(rpy, omega):
    """θ̇ from ω (in {B}) for θ = (roll, pitch, yaw), float only: Drake's
    `RollPitchYaw.CalcRpyDtFromAngularVelocityInParent` with its operations; at gimbal lock
    (|cos pitch| < 0.008) Drake's own call raises its error."""
    pitch, yaw = rpy[1], rpy[2]
    cp = math.cos(pitch)
    if abs(cp) < GIMBAL_LOCK_COS_PITCH:
        RollPitchYaw_[float](np.asarray(rpy, float)).CalcRpyDtFromAngularVelocityInParent(
            np.asarray(omega, float))
    one_over_cp = 1.0 / cp
    sy, cy = math.sin(yaw), math.cos(yaw)
    cy_over_cp, sy_over_cp = cy * one_over_cp, sy * one_over_cp
    wx, wy, wz = omega
    sp = math.sin(pitch)
    return (cy_over_cp * wx + sy_over_cp * wy, -sy * wx + cy * wy,
            cy_over_cp * sp * wx + sy_over_cp * sp * wy + wz)


def rigid_body_wrench(R, omega, a, alpha, mass, inertia, cg_offset, g=GRAVITY):
    """Inverse of `rigid_body_acceleration`: the non-gravity wrench [f ; M] about P that gives
    the accelerations (a_P, α) (paper eq. 9 solved for J T with W_R = 0, exact form)."""
    c = R @ cg_offset
    force = mass * (a + cross3(alpha, c) + cross3(omega, cross3(omega, c)) - gravity_vector(g))
    moment = (R @ (inertia @ (R.T @ alpha)) + cross3(omega, R @ (inertia @ (R.T @ omega)))
              + cross3(c, force))
    return np.concatenate([force, moment])
