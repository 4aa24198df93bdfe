"""Compiled kernel of the state estimator's observer (float only): ẋ̂ of `StateEstimator`
(`c4drake.systems.state_estimator`) from its state, the forward kinematics' pose and the
desired wrench, in one call per derivative.

The observer of `c4drake.model.sensing` on the rigid body of `c4drake.model.rigid_body`: the
model's accelerations (eq. 9, exact form: `RigidBodyModel.acceleration`), the roll-pitch-yaw
rates (`rpy_rates`) and the correction l₁ e, l₂ e on the innovation e = y − (q̂ − τ q̂_v). The
same equations and operation order as those float paths (`rotation_rows`, `mat_vec`,
`mat_t_vec`, `cross`); the tests compare both. Called only when `c4drake.model.jit.ENABLED`.

`model` = [m, g, l₁, l₂, I (9, row-major, about the CG), I⁻¹ (9), ^E c (3), whether c ≠ 0]
(`model_array`); `measurement` = [fits, P (3), θ (3), …] of the forward kinematics."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit
from c4drake.model.rigid_body import GIMBAL_LOCK_COS_PITCH


def model_array(model, l1, l2) -> np.ndarray:
    """The kernel's `model` array of a `RigidBodyModel` and the observer's gains (l₁, l₂)."""
    return np.array([model.mass, model.g, l1, l2, *model.inertia, *model.inverse,
                     *model.cg_offset, float(model.has_offset)])


@njit
def _mat_vec(M, v):
    """M v for M a row-major 9-tuple (`rigid_body.mat_vec`)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = M
    x, y, z = v
    return (m00 * x + m01 * y + m02 * z, m10 * x + m11 * y + m12 * z,
            m20 * x + m21 * y + m22 * z)


@njit
def _mat_t_vec(M, v):
    """Mᵀ v (`rigid_body.mat_t_vec`)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = M
    x, y, z = v
    return (m00 * x + m10 * y + m20 * z, m01 * x + m11 * y + m21 * z,
            m02 * x + m12 * y + m22 * z)


@njit
def _cross(a, b):
    """a × b of two 3-tuples (`rigid_body.cross`)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


@njit
def _nine(values, o):
    """The 9-tuple of `values[o:o + 9]`."""
    return (values[o], values[o + 1], values[o + 2], values[o + 3], values[o + 4],
            values[o + 5], values[o + 6], values[o + 7], values[o + 8])


@njit
def observer_derivatives(x, measurement, wrench, tau, model, out):
    """ẋ̂ (12) of `StateEstimator._float_derivatives` into `out`; False (nothing written) at
    gimbal lock (|cos pitch| < `GIMBAL_LOCK_COS_PITCH`), where the caller raises Drake's error."""
    roll, pitch, yaw = x[3], x[4], x[5]
    c1 = math.cos(pitch)
    if abs(c1) < GIMBAL_LOCK_COS_PITCH:
        return False
    if measurement[0] != 0.0:
        e = (measurement[1] - (x[0] - tau * x[6]), measurement[2] - (x[1] - tau * x[7]),
             measurement[3] - (x[2] - tau * x[8]), measurement[4] - (x[3] - tau * x[9]),
             measurement[5] - (x[4] - tau * x[10]), measurement[6] - (x[5] - tau * x[11]))
    else:
        e = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # rotation_rows(roll, pitch, yaw)
    c0, c2 = math.cos(roll), math.cos(yaw)
    s0, s1, s2 = math.sin(roll), math.sin(pitch), math.sin(yaw)
    c2_s1, s2_s1 = c2 * s1, s2 * s1
    R = (c2 * c1, c2_s1 * s0 - s2 * c0, c2_s1 * c0 + s2 * s0,
         s2 * c1, s2_s1 * s0 + c2 * c0, s2_s1 * c0 - c2 * s0,
         -s1, c1 * s0, c1 * c0)
    # RigidBodyModel.acceleration
    mass, g, l1, l2 = model[0], model[1], model[2], model[3]
    inertia, inverse = _nine(model, 4), _nine(model, 13)
    omega = (x[9], x[10], x[11])
    g0, g1, g2 = _cross(omega, _mat_vec(R, _mat_vec(inertia, _mat_t_vec(R, omega))))
    f0, f1, f2 = wrench[0], wrench[1], wrench[2]
    m0, m1, m2 = wrench[3], wrench[4], wrench[5]
    if model[25] == 0.0:
        alpha = _mat_vec(R, _mat_vec(inverse, _mat_t_vec(R, (m0 - g0, m1 - g1, m2 - g2))))
        a = (f0 / mass + 0.0, f1 / mass + 0.0, f2 / mass - g)
    else:
        c = _mat_vec(R, (model[22], model[23], model[24]))
        cf0, cf1, cf2 = _cross(c, (f0, f1, f2))
        alpha = _mat_vec(R, _mat_vec(inverse, _mat_t_vec(
            R, (m0 - cf0 - g0, m1 - cf1 - g1, m2 - cf2 - g2))))
        ac0, ac1, ac2 = _cross(alpha, c)
        wc0, wc1, wc2 = _cross(omega, _cross(omega, c))
        a = (f0 / mass + 0.0 - ac0 - wc0, f1 / mass + 0.0 - ac1 - wc1,
             f2 / mass - g - ac2 - wc2)
    # rpy_rates(θ, ω)
    one_over_cp = 1.0 / c1
    cy_over_cp, sy_over_cp = c2 * one_over_cp, s2 * one_over_cp
    wx, wy, wz = omega
    rates = (cy_over_cp * wx + sy_over_cp * wy, -s2 * wx + c2 * wy,
             cy_over_cp * s1 * wx + sy_over_cp * s1 * wy + wz)
    for i in range(3):
        out[i] = x[6 + i] + l1 * e[i]
        out[3 + i] = rates[i] + l1 * e[3 + i]
        out[6 + i] = a[i] + l2 * e[i]
        out[9 + i] = alpha[i] + l2 * e[3 + i]
    return True
