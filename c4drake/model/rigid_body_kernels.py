"""Compiled kernels of the end-effector's rigid-body maths (`c4drake.model.rigid_body`): the
rotation of roll-pitch-yaw angles, the angle rates and the Newton–Euler forward dynamics (paper
eq. 9 in exact form), with the operations of the float fast paths `rotation_rows`, `rpy_rates`
and `RigidBodyModel.acceleration`, as njit functions for other kernels.

A rigid body is one float array `body` (`rigid_body_parameters`): mass, the inertia I about the
CG (9, row-major, body frame), its inverse (9), the CG offset ^E c (3) and g. A rotation is a
row-major 9-tuple."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit
from c4drake.model.wrench import GRAVITY

#: Indices into a rigid-body parameter array.
MASS, INERTIA, INVERSE, CG_OFFSET, G = 0, 1, 10, 19, 22
NUM_BODY = 23


def rigid_body_parameters(mass, inertia, cg_offset, g=GRAVITY) -> np.ndarray:
    """The kernels' rigid body: [m, I (9), I⁻¹ (9), ^E c (3), g] (float)."""
    inertia = np.asarray(inertia, dtype=float).reshape(3, 3)
    return np.concatenate([[float(mass)], inertia.reshape(9), np.linalg.inv(inertia).reshape(9),
                           np.asarray(cg_offset, dtype=float).reshape(3), [float(g)]])


@njit
def rotation(roll, pitch, yaw):
    """R = R_z(yaw) R_y(pitch) R_x(roll), row-major 9-tuple (`rotation_rows`)."""
    c0, c1, c2 = math.cos(roll), math.cos(pitch), math.cos(yaw)
    s0, s1, s2 = math.sin(roll), math.sin(pitch), math.sin(yaw)
    c2_s1, s2_s1 = c2 * s1, s2 * s1
    return (c2 * c1, c2_s1 * s0 - s2 * c0, c2_s1 * c0 + s2 * s0,
            s2 * c1, s2_s1 * s0 + c2 * c0, s2_s1 * c0 - c2 * s0,
            -s1, c1 * s0, c1 * c0)


@njit
def _mat_vec(M, offset, x, y, z):
    """M v for M the 9 entries of `M` from `offset` (row-major)."""
    return (M[offset] * x + M[offset + 1] * y + M[offset + 2] * z,
            M[offset + 3] * x + M[offset + 4] * y + M[offset + 5] * z,
            M[offset + 6] * x + M[offset + 7] * y + M[offset + 8] * z)


@njit
def _rot(R, x, y, z):
    return (R[0] * x + R[1] * y + R[2] * z, R[3] * x + R[4] * y + R[5] * z,
            R[6] * x + R[7] * y + R[8] * z)


@njit
def _rot_t(R, x, y, z):
    return (R[0] * x + R[3] * y + R[6] * z, R[1] * x + R[4] * y + R[7] * z,
            R[2] * x + R[5] * y + R[8] * z)


@njit
def _cross(a0, a1, a2, b0, b1, b2):
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


@njit
def rpy_rates(pitch, yaw, wx, wy, wz):
    """θ̇ from ω (in {B}) (`rigid_body.rpy_rates`); the caller checks gimbal lock."""
    cp = math.cos(pitch)
    one_over_cp = 1.0 / cp
    sy, cy = math.sin(yaw), math.cos(yaw)
    cy_over_cp, sy_over_cp = cy * one_over_cp, sy * one_over_cp
    sp = math.sin(pitch)
    return (cy_over_cp * wx + sy_over_cp * wy, -sy * wx + cy * wy,
            cy_over_cp * sp * wx + sy_over_cp * sp * wy + wz)


@njit
def acceleration(body, R, wx, wy, wz, f0, f1, f2, m0, m1, m2):
    """(a_P, α) of the end-effector under the non-gravity wrench [f ; M] about P
    (`RigidBodyModel.acceleration`, eq. 9 exact form): two 3-tuples."""
    t = _rot_t(R, wx, wy, wz)
    t = _mat_vec(body, INERTIA, t[0], t[1], t[2])
    t = _rot(R, t[0], t[1], t[2])
    g0, g1, g2 = _cross(wx, wy, wz, t[0], t[1], t[2])
    mass, g = body[MASS], body[G]
    c = _rot(R, body[CG_OFFSET], body[CG_OFFSET + 1], body[CG_OFFSET + 2])
    if body[CG_OFFSET] == 0.0 and body[CG_OFFSET + 1] == 0.0 and body[CG_OFFSET + 2] == 0.0:
        t = _rot_t(R, m0 - g0, m1 - g1, m2 - g2)
        t = _mat_vec(body, INVERSE, t[0], t[1], t[2])
        return (f0 / mass + 0.0, f1 / mass + 0.0, f2 / mass - g), _rot(R, t[0], t[1], t[2])
    cf0, cf1, cf2 = _cross(c[0], c[1], c[2], f0, f1, f2)
    t = _rot_t(R, m0 - cf0 - g0, m1 - cf1 - g1, m2 - cf2 - g2)
    t = _mat_vec(body, INVERSE, t[0], t[1], t[2])
    alpha = _rot(R, t[0], t[1], t[2])
    ac0, ac1, ac2 = _cross(alpha[0], alpha[1], alpha[2], c[0], c[1], c[2])
    w = _cross(wx, wy, wz, c[0], c[1], c[2])
    wc0, wc1, wc2 = _cross(wx, wy, wz, w[0], w[1], w[2])
    return ((f0 / mass + 0.0 - ac0 - wc0, f1 / mass + 0.0 - ac1 - wc1,
             f2 / mass - g - ac2 - wc2), alpha)
