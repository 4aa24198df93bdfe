"""Compiled kernel of a cable plant's time derivatives (`c4drake.systems.cable_plant`): the
end-effector pulled by m cables (paper eq. 4, 9, 12) of one of the models of
`c4drake.model.cables` — ideal (`IdealCable`: T = max(s u, 0) along the chord for the command u,
s = 1 or 1 / r), elastic on winches (`ElasticWinchCable`: Hooke with a dashpot, unilateral) or
sagging on winches (`CatenaryWinchCable`: the elastic catenary, `catenary_kernels.warm_solve`,
with the dashpot lumped at its ends, `sagging_end_forces`) — in one call, with the operations of
the numpy reference where the order allows (results equal to round-off).

Arguments: the state x = [p, θ, v, ω, reel angles, reel rates], the command (m,), the external
wrench (6,), the anchors a_k and body points b_k (m, 3) each, `winches` (2, m): ℓ0_k and c_k
(any values for ideal cables), `parameters` (`plant_parameters`), for a sagging cable its
catenaries' memory (`warm_solve`), and `scratch` (`scratch_size` floats).
"""

from __future__ import annotations

import math

import numpy as np

from c4drake.model import catenary_kernels as catenary
from c4drake.model import rigid_body_kernels as body_kernels
from c4drake.model.cables import SLACK_TENSION
from c4drake.model.jit import njit
from c4drake.model.rigid_body import GIMBAL_LOCK_COS_PITCH

IDEAL, ELASTIC, CATENARY = 0, 1, 2
#: After the rigid body (`rigid_body_kernels.NUM_BODY` values): the cable kind, the command
#: scale (1 / r for torques on ideal cables), EA, r, J_r, w, 1 / EA.
KIND, SCALE, AXIAL_STIFFNESS, REEL_RADIUS, REEL_INERTIA, WEIGHT, COMPLIANCE = range(
    body_kernels.NUM_BODY, body_kernels.NUM_BODY + 7)
#: Status codes beyond `catenary_kernels`' (OK … NOT_CONVERGED): gimbal lock, a non-finite
#: command or wrench, a non-finite state.
GIMBAL_LOCK, BAD_COMMAND, BAD_STATE = 10, 11, 12
OK = catenary.OK


def plant_parameters(rigid_body, kind, scale=1.0, axial_stiffness=np.inf, reel_radius=1.0,
                     reel_inertia=1.0, weight_per_length=0.0) -> np.ndarray:
    """The kernel's parameter array: a `rigid_body_kernels.rigid_body_parameters` array and the
    cables' scalars."""
    return np.concatenate([rigid_body, [float(kind), float(scale), float(axial_stiffness),
                                        float(reel_radius), float(reel_inertia),
                                        float(weight_per_length), 1.0 / float(axial_stiffness)]])


def scratch_size(num_cables: int) -> int:
    """The floats of `plant_derivatives`' scratch for m cables."""
    return 11 * num_cables


@njit
def plant_derivatives(x, command, wrench, anchors, body_points, winches, parameters, work, vec,
                      cache, scratch, out):
    """ẋ of the plant into `out`; returns `catenary_kernels.OK` or a status code (then `out`
    is not set): `BAD_COMMAND` for a non-finite command or wrench, `BAD_STATE` for a
    non-finite state, `GIMBAL_LOCK`, or the catenaries' failure. `work`, `vec`, `cache`: the
    catenaries' memory (`warm_solve`; any arrays for ideal and elastic cables)."""
    m = anchors.shape[0]
    total = 0.0
    for k in range(m):
        total += command[k]
    for i in range(6):
        total += wrench[i]
    if not math.isfinite(total):
        return BAD_COMMAND
    total = 0.0
    for i in range(x.size):
        total += x[i]
    if not math.isfinite(total):
        return BAD_STATE
    pitch = x[4]
    if abs(math.cos(pitch)) < GIMBAL_LOCK_COS_PITCH:
        return GIMBAL_LOCK
    kind = int(parameters[KIND])
    R = body_kernels.rotation(x[3], pitch, x[5])
    wx, wy, wz = x[9], x[10], x[11]
    r = parameters[REEL_RADIUS]
    vectors = scratch[:9 * m].reshape((3, m, 3))
    arms, forces, attachments = vectors[0], vectors[1], vectors[2]
    free, winch = scratch[9 * m:10 * m], scratch[10 * m:11 * m]
    for k in range(m):
        b0, b1, b2 = body_points[k, 0], body_points[k, 1], body_points[k, 2]
        arms[k, 0] = R[0] * b0 + R[1] * b1 + R[2] * b2
        arms[k, 1] = R[3] * b0 + R[4] * b1 + R[5] * b2
        arms[k, 2] = R[6] * b0 + R[7] * b1 + R[8] * b2
    if kind == CATENARY:
        for k in range(m):
            for i in range(3):
                attachments[k, i] = x[i] + arms[k, i]
            free[k] = winches[0, k] - r * x[12 + k]
        status = catenary.warm_solve(attachments, anchors, free, parameters[WEIGHT],
                                     parameters[COMPLIANCE], work, vec, cache)
        if status != catenary.OK:
            return status
    for k in range(m):
        v0 = anchors[k, 0] - (x[0] + arms[k, 0])
        v1 = anchors[k, 1] - (x[1] + arms[k, 1])
        v2 = anchors[k, 2] - (x[2] + arms[k, 2])
        length = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        u0, u1, u2 = v0 / length, v1 / length, v2 / length
        if kind == IDEAL:
            T = max(command[k] * parameters[SCALE], 0.0)
            forces[k, 0], forces[k, 1], forces[k, 2] = T * u0, T * u1, T * u2
            continue
        c0, c1, c2 = body_kernels._cross(wx, wy, wz, arms[k, 0], arms[k, 1], arms[k, 2])
        rate = -(u0 * (x[6] + c0) + u1 * (x[7] + c1) + u2 * (x[8] + c2))
        stretch_rate = rate + r * x[12 + m + k]
        if kind == ELASTIC:
            free_k = winches[0, k] - r * x[12 + k]
            stretch = length - free_k
            T = parameters[AXIAL_STIFFNESS] * stretch / free_k + winches[1, k] * stretch_rate
            if not (stretch >= 0.0 and T > SLACK_TENSION):
                T = 0.0
            forces[k, 0], forces[k, 1], forces[k, 2] = T * u0, T * u1, T * u2
            winch[k] = T
        else:
            dashpot = winches[1, k] * stretch_rate
            TA = work[catenary.ROW_TA, k]
            start = TA + dashpot
            if not start > SLACK_TENSION:
                start = 0.0
            scale = start / TA if TA > 0.0 else 0.0
            for i in range(3):
                forces[k, i] = vec[1, k, i] * scale
            end = work[catenary.ROW_TB, k] + dashpot
            winch[k] = end if end > SLACK_TENSION else 0.0
    f0, f1, f2 = 0.0, 0.0, 0.0
    m0, m1, m2 = 0.0, 0.0, 0.0
    for k in range(m):
        F0, F1, F2 = forces[k, 0], forces[k, 1], forces[k, 2]
        f0, f1, f2 = f0 + F0, f1 + F1, f2 + F2
        t0, t1, t2 = body_kernels._cross(arms[k, 0], arms[k, 1], arms[k, 2], F0, F1, F2)
        m0, m1, m2 = m0 + t0, m1 + t1, m2 + t2
    a, alpha = body_kernels.acceleration(parameters, R, wx, wy, wz, f0 + wrench[0],
                                         f1 + wrench[1], f2 + wrench[2], m0 + wrench[3],
                                         m1 + wrench[4], m2 + wrench[5])
    rates = body_kernels.rpy_rates(pitch, x[5], wx, wy, wz)
    for i in range(3):
        out[i] = x[6 + i]
        out[3 + i] = rates[i]
        out[6 + i] = a[i]
        out[9 + i] = alpha[i]
    if kind != IDEAL:
        J = parameters[REEL_INERTIA]
        for k in range(m):
            out[12 + k] = x[12 + m + k]
            out[12 + m + k] = (command[k] - r * winch[k]) / J
    return catenary.OK
