"""Compiled fast path of the bounded tension QP at a pose (`c4drake.model.jit`): the structure
matrix J (eq. 4) and `TensionQP`'s primal-dual active-set iteration from a warm start, in one
numba call per sample.

The numpy code stays the definition and the reference: `geometry.structure_matrix_at` for J
and `TensionQP._active_set_solve` for the iteration (the same steps; the 6 × 6 system is
solved by Gaussian elimination with partial pivoting, so tensions agree with numpy's LAPACK
solve to round-off). The kernel answers only where the iteration converges to a point that
meets every KKT condition — then it is the QP's unique optimum —; otherwise (a singular or
irregular iterate, no convergence, non-finite input) it reports failure and the caller takes
the reference path. `TensionQP.at_pose` packs the parameters once.
"""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit

#: Rows of the packed parameters (`pack_parameters`), each of length m.
_ANCHORS, _BODY, _T_MIN, _T_MAX, _T_REF, _QINV, _LOWER, _UPPER, _TOL = 0, 5, 8, 9, 10, 11, 12, \
    13, 14
_ROWS = 15


def pack_parameters(anchors5, body_t, t_min, t_max, t_ref, qinv) -> np.ndarray:
    """The kernel's constant parameters as one contiguous (15, m) array: the anchors as
    `cyclic_rows` (5), the body points transposed (3), t_min, t_max, T_ref, 1/q, the bounds on
    T − T_ref and the warm start's tolerance 1e-6 (t_max − t_min) (`warm_start_from`)."""
    m = np.shape(body_t)[1]
    out = np.empty((_ROWS, m))
    out[_ANCHORS:_BODY] = anchors5
    out[_BODY:_T_MIN] = body_t
    out[_T_MIN], out[_T_MAX], out[_T_REF], out[_QINV] = t_min, t_max, t_ref, qinv
    out[_LOWER], out[_UPPER] = t_min - t_ref, t_max - t_ref
    out[_TOL] = 1e-6 * (t_max - t_min)
    return out


@njit
def _solve6(M, b, x):
    """x = M⁻¹ b for a 6 × 6 M by Gaussian elimination with partial pivoting (M and b are
    overwritten); False if a pivot is zero or not finite."""
    n = 6
    for k in range(n):
        p, big = k, abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                p, big = i, abs(M[i, k])
        if not (big > 0.0 and big < math.inf):
            return False
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            b[k], b[p] = b[p], b[k]
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            for j in range(k + 1, n):
                M[i, j] -= f * M[k, j]
            b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= M[i, j] * x[j]
        x[i] = s / M[i, i]
    return True


@njit
def qp_at_pose(params, pose, w, guess, max_iterations, out):
    """J at `pose` (p, roll-pitch-yaw: `rotation_rows` and `structure_matrix_at`) and the QP's
    active-set iteration (`TensionQP._active_set_solve`) from the active set of the tensions
    `guess` (its first m entries, `warm_start_from`; none held where `guess` is empty). Every
    entry of `pose` (the whole ee_state may be passed) and `w` must be finite. On success `out` (m + 1)
    holds the tensions and 0 (status "ok") and True is returned; False sends the caller to the
    reference path."""
    m = params.shape[1]
    for k in range(pose.shape[0]):
        if not math.isfinite(pose[k]):
            return False
    for k in range(6):
        if not math.isfinite(w[k]):
            return False
    px, py, pz = pose[0], pose[1], pose[2]
    c0, c1, c2 = math.cos(pose[3]), math.cos(pose[4]), math.cos(pose[5])
    s0, s1, s2 = math.sin(pose[3]), math.sin(pose[4]), math.sin(pose[5])
    c2_s1, s2_s1 = c2 * s1, s2 * s1
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = c2 * c1, c2_s1 * s0 - s2 * c0, c2_s1 * c0 + s2 * s0
    R[1, 0], R[1, 1], R[1, 2] = s2 * c1, s2_s1 * s0 + c2 * c0, s2_s1 * c0 - c2 * s0
    R[2, 0], R[2, 1], R[2, 2] = -s1, c1 * s0, c1 * c0
    J = np.empty((6, m))
    for k in range(m):
        b0, b1, b2 = params[5, k], params[6, k], params[7, k]
        r0 = R[0, 0] * b0 + R[0, 1] * b1 + R[0, 2] * b2
        r1 = R[1, 0] * b0 + R[1, 1] * b1 + R[1, 2] * b2
        r2 = R[2, 0] * b0 + R[2, 1] * b1 + R[2, 2] * b2
        v0 = params[0, k] - px - r0
        v1 = params[1, k] - py - r1
        v2 = params[2, k] - pz - r2
        n = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        u0, u1, u2 = v0 / n, v1 / n, v2 / n
        J[0, k], J[1, k], J[2, k] = u0, u1, u2
        J[3, k] = r1 * u2 - r2 * u1
        J[4, k] = r2 * u0 - r0 * u2
        J[5, k] = r0 * u1 - r1 * u0
    t_min, t_max, t_ref, qinv = params[8], params[9], params[10], params[11]
    lower, upper, tol = params[12], params[13], params[14]
    side = np.zeros(m, np.int8)
    if guess.shape[0] >= m:
        for k in range(m):
            side[k] = (1 if guess[k] <= t_min[k] + tol[k] else 0) - (
                1 if guess[k] >= t_max[k] - tol[k] else 0)
    Jq = np.empty((6, m))
    w_ref = np.empty(6)
    for i in range(6):
        s = w[i]
        for k in range(m):
            Jq[i, k] = J[i, k] * qinv[k]
            s -= J[i, k] * t_ref[k]
        w_ref[i] = s
    T0 = np.empty(m)
    u = np.empty(m)
    M = np.empty((6, 6))
    rhs = np.empty(6)
    nu = np.empty(6)
    converged = False
    for _ in range(max_iterations):
        free = 0
        for k in range(m):
            T0[k] = t_ref[k] if side[k] == 0 else (t_min[k] if side[k] > 0 else t_max[k])
            if side[k] == 0:
                free += 1
            elif not math.isfinite(T0[k]):
                return False
        if free < 6:
            return False
        for i in range(6):
            s = w_ref[i]
            for k in range(m):
                if side[k] != 0:
                    s -= J[i, k] * (T0[k] - t_ref[k])
            rhs[i] = s
            for j in range(6):
                s = 0.0
                for k in range(m):
                    if side[k] == 0:
                        s += Jq[i, k] * J[j, k]
                M[i, j] = s
        if not _solve6(M, rhs, nu):
            return False
        same = True
        for k in range(m):
            s = 0.0
            for i in range(6):
                s += nu[i] * Jq[i, k]
            u[k] = s
            new = (1 if s < lower[k] else 0) - (1 if s > upper[k] else 0)
            if new != side[k]:
                same = False
            side[k] = new
        if same:
            converged = True
            break
    if not converged:
        return False
    for k in range(m):
        out[k] = T0[k] + u[k] if side[k] == 0 else T0[k]
    residual2, scale = 0.0, 0.0
    for i in range(6):
        r = -w[i]
        for k in range(m):
            r += J[i, k] * out[k]
        residual2 += r * r
        scale += w[i] * w[i]
    if not residual2 <= 1e-12 * max(1.0, scale):
        return False
    out[m] = 0.0
    return True
