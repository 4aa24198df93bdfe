"""Compiled computed torque (eq. 18–24) for the controller's float path (`c4drake.model.jit`):
`computed_torque_floats` with `RigidBodyModel.wrench`, the same operations in the same order,
in one numba call. The numpy and float code in `c4drake.control.control_law` and
`c4drake.model.rigid_body` stays the definition and the reference."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit

#: Length of the packed model and gains (`pack_model`).
PACKED = 27


def pack_model(model, kp, kv) -> np.ndarray:
    """[m, g, has_offset, I (9, row-major), c (3), k_p (6), k_v (6)] of a `RigidBodyModel` and
    the gains' diagonals, as one float array."""
    return np.array([model.mass, model.g, float(model.has_offset), *model.inertia,
                     *model.cg_offset, *kp, *kv], dtype=float)


@njit
def _mat_vec(M, o, x, y, z):
    """M v for the row-major 3 × 3 at M[o:o + 9] (`mat_vec`)."""
    return (M[o] * x + M[o + 1] * y + M[o + 2] * z, M[o + 3] * x + M[o + 4] * y + M[o + 5] * z,
            M[o + 6] * x + M[o + 7] * y + M[o + 8] * z)


@njit
def _mat_t_vec(M, o, x, y, z):
    """Mᵀ v for the row-major 3 × 3 at M[o:o + 9] (`mat_t_vec`)."""
    return (M[o] * x + M[o + 3] * y + M[o + 6] * z, M[o + 1] * x + M[o + 4] * y + M[o + 7] * z,
            M[o + 2] * x + M[o + 5] * y + M[o + 8] * z)


@njit
def _cross(a0, a1, a2, b0, b1, b2):
    return (a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


@njit
def computed_torque_kernel(params, pd, vd, ad, x, out):
    """`out` (6) = `computed_torque_floats(model, kp, kv, pd, vd, ad, x)` for the packed
    `params` (`pack_model`); returns whether every entry of `out` is finite (their sum is)."""
    mass, g, has_offset = params[0], params[1], params[2] != 0.0
    kp, kv = params[15:21], params[21:27]
    px, py, pz, roll, pitch, yaw = x[0], x[1], x[2], x[3], x[4], x[5]
    vx, vy, vz, wx, wy, wz = x[6], x[7], x[8], x[9], x[10], x[11]
    a0 = ad[0] + kv[0] * (vd[0] - vx) + kp[0] * (pd[0] - px)
    a1 = ad[1] + kv[1] * (vd[1] - vy) + kp[1] * (pd[1] - py)
    a2 = ad[2] + kv[2] * (vd[2] - vz) + kp[2] * (pd[2] - pz)
    al0 = -kv[3] * wx - kp[3] * roll
    al1 = -kv[4] * wy - kp[4] * pitch
    al2 = -kv[5] * wz - kp[5] * yaw
    c0, c1, c2 = math.cos(roll), math.cos(pitch), math.cos(yaw)
    s0, s1, s2 = math.sin(roll), math.sin(pitch), math.sin(yaw)
    c2_s1, s2_s1 = c2 * s1, s2 * s1
    R = np.empty(9)
    R[0], R[1], R[2] = c2 * c1, c2_s1 * s0 - s2 * c0, c2_s1 * c0 + s2 * s0
    R[3], R[4], R[5] = s2 * c1, s2_s1 * s0 + c2 * c0, s2_s1 * c0 - c2 * s0
    R[6], R[7], R[8] = -s1, c1 * s0, c1 * c0
    t0, t1, t2 = _mat_t_vec(R, 0, al0, al1, al2)
    t0, t1, t2 = _mat_vec(params, 3, t0, t1, t2)
    ia0, ia1, ia2 = _mat_vec(R, 0, t0, t1, t2)
    t0, t1, t2 = _mat_t_vec(R, 0, wx, wy, wz)
    t0, t1, t2 = _mat_vec(params, 3, t0, t1, t2)
    t0, t1, t2 = _mat_vec(R, 0, t0, t1, t2)
    gy0, gy1, gy2 = _cross(wx, wy, wz, t0, t1, t2)
    if not has_offset:
        out[0], out[1], out[2] = mass * (a0 - 0.0), mass * (a1 - 0.0), mass * (a2 + g)
        out[3], out[4], out[5] = ia0 + gy0, ia1 + gy1, ia2 + gy2
        return math.isfinite(out[0] + out[1] + out[2] + out[3] + out[4] + out[5])
    cx, cy, cz = _mat_vec(R, 0, params[12], params[13], params[14])
    ac0, ac1, ac2 = _cross(al0, al1, al2, cx, cy, cz)
    t0, t1, t2 = _cross(wx, wy, wz, cx, cy, cz)
    wc0, wc1, wc2 = _cross(wx, wy, wz, t0, t1, t2)
    f0 = mass * (a0 + ac0 + wc0 - 0.0)
    f1 = mass * (a1 + ac1 + wc1 - 0.0)
    f2 = mass * (a2 + ac2 + wc2 + g)
    cf0, cf1, cf2 = _cross(cx, cy, cz, f0, f1, f2)
    out[0], out[1], out[2] = f0, f1, f2
    out[3], out[4], out[5] = ia0 + gy0 + cf0, ia1 + gy1 + cf1, ia2 + gy2 + cf2
    return math.isfinite(out[0] + out[1] + out[2] + out[3] + out[4] + out[5])
