"""Compiled kernels of `c4drake.model.kinematics` (float only): the rigid forward kinematics'
Levenberg–Marquardt loop (`gauss_newton`) as one call, with the small dense helpers it needs.

The same equations and operation order as the numpy reference in `kinematics` (eq. 4's
structure matrix, Rodrigues' formula, Gaussian elimination with partial pivoting in place of
LAPACK's `gesv`); the tests compare both. Called only when `c4drake.model.jit.ENABLED`."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model import catenary_kernels as cat
from c4drake.model.jit import njit


@njit
def solve_small(A, b):
    """x of A x = b for a small dense A (n × n), by Gaussian elimination with partial pivoting
    (the algorithm of LAPACK's unblocked `getf2`/`getrs`); A and b are not modified. A zero pivot
    gives NaN entries (the callers treat them as a failed step; numba would raise on the
    division)."""
    n = b.shape[0]
    M = A.copy()
    x = b.copy()
    for j in range(n):
        k = j
        big = abs(M[j, j])
        for i in range(j + 1, n):
            if abs(M[i, j]) > big:
                big, k = abs(M[i, j]), i
        if k != j:
            for c in range(n):
                M[j, c], M[k, c] = M[k, c], M[j, c]
            x[j], x[k] = x[k], x[j]
        pivot = M[j, j]
        if pivot == 0.0:
            x[:] = np.nan
            return x
        for i in range(j + 1, n):
            f = M[i, j] / pivot
            for c in range(j + 1, n):
                M[i, c] -= f * M[j, c]
            x[i] -= f * x[j]
    for j in range(n - 1, -1, -1):
        s = x[j]
        for c in range(j + 1, n):
            s -= M[j, c] * x[c]
        x[j] = s / M[j, j]
    return x


@njit
def rotate(phi, R):
    """exp([φ]×) R (Rodrigues' formula), as `kinematics.rotate`."""
    x, y, z = phi[0], phi[1], phi[2]
    a2 = x * x + y * y + z * z
    if a2 < 1e-16:
        s, c = 1.0, 0.5
    else:
        a = math.sqrt(a2)
        s, c = math.sin(a) / a, (1.0 - math.cos(a)) / a2
    E = np.empty((3, 3))
    E[0, 0], E[0, 1], E[0, 2] = 1.0 - c * (y * y + z * z), c * x * y - s * z, c * x * z + s * y
    E[1, 0], E[1, 1], E[1, 2] = c * x * y + s * z, 1.0 - c * (x * x + z * z), c * y * z - s * x
    E[2, 0], E[2, 1], E[2, 2] = c * x * z - s * y, c * y * z + s * x, 1.0 - c * (x * x + y * y)
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = E[i, 0] * R[0, j] + E[i, 1] * R[1, j] + E[i, 2] * R[2, j]
    return out


@njit
def arms_at(body, R):
    """r_k = R b_k (m × 3) for the body points b_k (m × 3)."""
    m = body.shape[0]
    arms = np.empty((m, 3))
    for k in range(m):
        for i in range(3):
            arms[k, i] = R[i, 0] * body[k, 0] + R[i, 1] * body[k, 1] + R[i, 2] * body[k, 2]
    return arms


@njit
def lengths_and_jacobian(anchors, body, p, R, J):
    """L_k = ‖a_k − p − R b_k‖ (m,), and J (6 × m, eq. 4: [L̂_k ; r_k × L̂_k]) written into `J`
    unless it has no columns; anchors and body points (m × 3)."""
    m = anchors.shape[0]
    arms = arms_at(body, R)
    L = np.empty(m)
    for k in range(m):
        v0 = anchors[k, 0] - arms[k, 0] - p[0]
        v1 = anchors[k, 1] - arms[k, 1] - p[1]
        v2 = anchors[k, 2] - arms[k, 2] - p[2]
        length = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        L[k] = length
        if J.shape[1] == m:
            u0, u1, u2 = v0 / length, v1 / length, v2 / length
            J[0, k], J[1, k], J[2, k] = u0, u1, u2
            J[3, k] = arms[k, 1] * u2 - arms[k, 2] * u1
            J[4, k] = arms[k, 2] * u0 - arms[k, 0] * u2
            J[5, k] = arms[k, 0] * u1 - arms[k, 1] * u0
    return L


@njit
def dot(a, b):
    """Σ a_k b_k of two vectors, summed in order (numba's `@` needs SciPy's BLAS)."""
    s = 0.0
    for k in range(a.shape[0]):
        s += a[k] * b[k]
    return s


@njit
def _normal_equations(J, r, lam):
    n, m = J.shape
    JJ = np.empty((n, n))
    rhs = np.empty(n)
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += J[i, k] * r[k]
        rhs[i] = s
        for j in range(i, n):
            s = 0.0
            for k in range(m):
                s += J[i, k] * J[j, k]
            JJ[i, j] = s
            JJ[j, i] = s
    if lam > 0.0:
        for i in range(n):
            JJ[i, i] *= 1.0 + lam
    return JJ, rhs


@njit
def gauss_newton(anchors, body, lengths, p, R, max_iterations, step_tolerance, trusted_step):
    """`kinematics.gauss_newton` as one kernel: Levenberg–Marquardt on min ‖L(p, R) − ℓ‖²;
    (p, R, residual, J, iterations, converged)."""
    m = anchors.shape[0]
    none = np.empty((6, 0))
    lam = 0.0
    J = np.empty((6, m))
    r = lengths_and_jacobian(anchors, body, p, R, J) - lengths
    cost = -1.0
    for k in range(1, max_iterations + 1):
        JJ, rhs = _normal_equations(J, r, lam)
        step = solve_small(JJ, rhs)
        size = (step[0] * step[0] + step[1] * step[1] + step[2] * step[2] + step[3] ** 2
                + step[4] ** 2 + step[5] ** 2)
        p_new = p + step[:3]
        R_new = rotate(step[3:], R)
        if size < step_tolerance * step_tolerance:
            r_new = lengths_and_jacobian(anchors, body, p_new, R_new, none) - lengths
            return p_new, R_new, r_new, J, k, True
        J_new = np.empty((6, m))
        r_new = lengths_and_jacobian(anchors, body, p_new, R_new, J_new) - lengths
        if size < trusted_step * trusted_step and lam == 0.0:
            p, R, r, J, cost = p_new, R_new, r_new, J_new, -1.0
            continue
        if cost < 0.0:
            cost = dot(r, r)
        cost_new = dot(r_new, r_new)
        if cost_new <= cost:
            p, R, r, J, cost = p_new, R_new, r_new, J_new, cost_new
            lam = 0.0 if lam < 1e-6 else lam / 10.0
        else:
            lam = 1e-3 if lam == 0.0 else 10.0 * lam
            if lam > 1e12:
                return p, R, r, J, k, False
    return p, R, r, J, max_iterations, False


@njit
def solve_pose(anchors, body, lengths, p, R, max_iterations, step_tolerance, trusted_step):
    """`gauss_newton` after checking the lengths (all finite and positive), with the largest
    |residual|: (p, R, residual, J, iterations, 1 converged / 0 not / −1 bad lengths,
    max |residual|)."""
    for k in range(lengths.shape[0]):
        if not (lengths[k] > 0.0 and lengths[k] < np.inf):
            return p, R, lengths, np.empty((6, 0)), 0, -1, 0.0
    p, R, r, J, iterations, converged = gauss_newton(anchors, body, lengths, p, R,
                                                     max_iterations, step_tolerance,
                                                     trusted_step)
    largest = 0.0
    for k in range(r.shape[0]):
        largest = max(largest, abs(r[k]))
    return p, R, r, J, iterations, 1 if converged else 0, largest


@njit
def _cholesky_positive(S):
    """True when the symmetric S is positive definite (every Cholesky pivot > 0)."""
    n = S.shape[0]
    Lc = np.zeros((n, n))
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= Lc[j, k] * Lc[j, k]
        if not d > 0.0:
            return False
        Lc[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            s = S[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = s / Lc[j, j]
    return True


@njit
def catenary_wrench(anchors, body, L0, w, c, p, R, guess, rows, vec, start, wrench, J, dT):
    """`kinematics.catenary_wrench` on floats: the elastic catenaries (`catenary_kernels.
    solve_into`, from `guess`: (2, m) (H, V) or none) from the attachments P + R b_k to the
    pulleys; their wrench about P (6) into `wrench`, its derivative by (P, φ) (6 × 6) into `J`
    and the pulley tensions' (m × 6) into `dT` (the tensions are `rows[ROW_TB]`). With
    K_k = −∂f_k/∂a_k: df_k = −K_k (dP − [r_k]× δφ), d(r_k × f_k) = [f_k]× [r_k]× δφ +
    [r_k]× df_k. Returns the catenary's status code."""
    m = L0.shape[0]
    arms = arms_at(body, R)
    for k in range(m):
        for i in range(3):
            start[k, i] = p[i] + arms[k, i]
    status = cat.solve_into(start, anchors, L0, w, c, guess, rows, vec)
    if status != cat.OK:
        return status
    for i in range(6):
        wrench[i] = 0.0
        for j in range(6):
            J[i, j] = 0.0
    K = np.empty((3, 3))
    df = np.empty((3, 6))
    for k in range(m):
        l_H, l_V, l_L = rows[cat.ROW_JAC, k], rows[cat.ROW_JAC + 1, k], rows[cat.ROW_JAC + 2, k]
        h_H, h_V = rows[cat.ROW_JAC + 3, k], rows[cat.ROW_JAC + 4, k]
        H, VB, TB = rows[cat.ROW_H, k], rows[cat.ROW_VB, k], rows[cat.ROW_TB, k]
        ex, ey, l = rows[cat.ROW_EX, k], rows[cat.ROW_EY, k], rows[cat.ROW_L, k]
        det = l_H * h_V - l_V * h_H
        # ∂(H, V)/∂d (d = end − start) by the implicit-function theorem on Irvine's equations
        dH0, dH1, dH2 = h_V / det * ex, h_V / det * ey, -l_V / det
        dV0, dV1, dV2 = -h_H / det * ex, -h_H / det * ey, l_H / det
        g = H / l
        # K = ∂f/∂d = e_h ∂H/∂d + e_z ∂V/∂d + (H / l) (I − e_h e_hᵀ) on x, y
        K[0, 0], K[0, 1], K[0, 2] = ex * dH0 + g * (1.0 - ex * ex), ex * dH1 - g * ex * ey, \
            ex * dH2
        K[1, 0], K[1, 1], K[1, 2] = ey * dH0 - g * ey * ex, ey * dH1 + g * (1.0 - ey * ey), \
            ey * dH2
        K[2, 0], K[2, 1], K[2, 2] = dV0, dV1, dV2
        r0, r1, r2 = arms[k, 0], arms[k, 1], arms[k, 2]
        f0, f1, f2 = vec[1, k, 0], vec[1, k, 1], vec[1, k, 2]
        for i in range(3):
            # df = −K [I, −[r]×]: −K on dP, K [r]× on δφ
            df[i, 0], df[i, 1], df[i, 2] = -K[i, 0], -K[i, 1], -K[i, 2]
            df[i, 3] = K[i, 1] * r2 - K[i, 2] * r1
            df[i, 4] = K[i, 2] * r0 - K[i, 0] * r2
            df[i, 5] = K[i, 0] * r1 - K[i, 1] * r0
        for j in range(6):
            J[0, j] += df[0, j]
            J[1, j] += df[1, j]
            J[2, j] += df[2, j]
            J[3, j] += r1 * df[2, j] - r2 * df[1, j]
            J[4, j] += r2 * df[0, j] - r0 * df[2, j]
            J[5, j] += r0 * df[1, j] - r1 * df[0, j]
        # [f]× [r]× = r fᵀ − (f · r) I
        fr = f0 * r0 + f1 * r1 + f2 * r2
        J[3, 3] += r0 * f0 - fr
        J[3, 4] += r0 * f1
        J[3, 5] += r0 * f2
        J[4, 3] += r1 * f0
        J[4, 4] += r1 * f1 - fr
        J[4, 5] += r1 * f2
        J[5, 3] += r2 * f0
        J[5, 4] += r2 * f1
        J[5, 5] += r2 * f2 - fr
        wrench[0] += f0
        wrench[1] += f1
        wrench[2] += f2
        wrench[3] += r1 * f2 - r2 * f1
        wrench[4] += r2 * f0 - r0 * f2
        wrench[5] += r0 * f1 - r1 * f0
        # ∂T_B/∂start = −(H ∂H/∂d + V_B ∂V/∂d) / T_B, and its moment r × that for δφ
        g0 = -(H * dH0 + VB * dV0) / TB
        g1 = -(H * dH1 + VB * dV1) / TB
        g2 = -(H * dH2 + VB * dV2) / TB
        dT[k, 0], dT[k, 1], dT[k, 2] = g0, g1, g2
        dT[k, 3], dT[k, 4], dT[k, 5] = r1 * g2 - r2 * g1, r2 * g0 - r0 * g2, r0 * g1 - r1 * g0
    return status


@njit
def _fit(anchors, body, L0, w, c, p, R, guess, target, measured, scale, tension_tolerance,
         rows, vec, start, wrench, J, dT, r, A, residual):
    """The residuals of `sagging_forward_kinematics`' fit at (p, R): the balance (wrench − w) /
    scale, then (T − T̃) / tension_tolerance, into `r` and their derivative into `A`, the
    unscaled ones into `residual`; the catenary's status."""
    status = catenary_wrench(anchors, body, L0, w, c, p, R, guess, rows, vec, start, wrench,
                             J, dT)
    if status != cat.OK:
        return status
    for i in range(6):
        residual[i] = wrench[i] - target[i]
        r[i] = residual[i] / scale
        for j in range(6):
            A[i, j] = J[i, j] / scale
    for k in range(measured.shape[0]):
        residual[6 + k] = rows[cat.ROW_TB, k] - measured[k]
        r[6 + k] = residual[6 + k] / tension_tolerance
        for j in range(6):
            A[6 + k, j] = dT[k, j] / tension_tolerance
    return status


#: `sagging_pose`'s status codes (a catenary's failure is `CATENARY_FAILED`).
POSE_OK, POSE_INCONSISTENT, POSE_NOT_CONVERGED, POSE_UNSTABLE, CATENARY_FAILED = 0, 1, 2, 3, 4


@njit
def sagging_pose(anchors, body, L0, w, c, target, p, R, measured, tension_tolerance, scale,
                 max_iterations, step_tolerance, guess):
    """`kinematics.sagging_forward_kinematics` after its input checks, on floats: Newton on the
    force balance over P (`_balance_forces`), then Levenberg–Marquardt on the wrench balance
    (and the measured tensions, `measured` (m,) or none) over (P, φ). Each catenary starts from
    the last one (`catenary_kernels.solve_into`'s first-order prediction), the first from
    `guess` (a solution's rows, (H, V) (2 × m) or none). Returns (p, R, residual, status code,
    iterations, the last accepted catenary's rows)."""
    m = L0.shape[0]
    n = 6 + measured.shape[0]
    buffers = np.empty((2, cat.NUM_ROWS, m))
    vec = np.empty((3, m, 3))
    start = np.empty((m, 3))
    wrench, J, dT = np.empty(6), np.empty((6, 6)), np.empty((m, 6))
    previous = guess
    J3 = np.empty((3, 3))
    error = np.empty(3)
    out = 0
    for _ in range(max_iterations):
        status = catenary_wrench(anchors, body, L0, w, c, p, R, previous, buffers[out], vec,
                                 start, wrench, J, dT)
        if status != cat.OK:
            return p, R, np.zeros(n), CATENARY_FAILED, 0, buffers[out]
        previous, out = buffers[out], 1 - out
        for i in range(3):
            error[i] = wrench[i] - target[i]
            for j in range(3):
                J3[i, j] = J[i, j]
        step = -solve_small(J3, error)
        length = math.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
        if length > 0.5:
            step *= 0.5 / length
        p = p + step
        if length < 1e-6:
            break
    r, A, residual = np.empty(n), np.empty((n, 6)), np.empty(n)
    r_t, A_t, residual_t = np.empty(n), np.empty((n, 6)), np.empty(n)
    status = _fit(anchors, body, L0, w, c, p, R, previous, target, measured, scale,
                  tension_tolerance, buffers[out], vec, start, wrench, J, dT, r, A, residual)
    if status != cat.OK:
        return p, R, residual, CATENARY_FAILED, 0, buffers[out]
    previous, out = buffers[out], 1 - out
    cost = dot(r, r)
    lam, converged, iterations = 0.0, False, 0
    AA, rhs = np.empty((6, 6)), np.empty(6)
    for iterations in range(1, max_iterations + 1):
        for i in range(6):
            s = 0.0
            for k in range(n):
                s += A[k, i] * r[k]
            rhs[i] = s
            for j in range(6):
                s = 0.0
                for k in range(n):
                    s += A[k, i] * A[k, j]
                AA[i, j] = s
        if lam > 0.0:
            for i in range(6):
                AA[i, i] *= 1.0 + lam
        step = -solve_small(AA, rhs)
        p_new, R_new = p + step[:3], rotate(step[3:], R)
        status = _fit(anchors, body, L0, w, c, p_new, R_new, previous, target, measured, scale,
                      tension_tolerance, buffers[out], vec, start, wrench, J, dT, r_t, A_t,
                      residual_t)
        if status != cat.OK:
            return p, R, residual, CATENARY_FAILED, iterations, previous
        size = dot(step, step)
        if dot(r_t, r_t) <= cost or size < 1e-24:
            p, R = p_new, R_new
            r, r_t = r_t, r
            A, A_t = A_t, A
            residual, residual_t = residual_t, residual
            previous, out = buffers[out], 1 - out
            cost = dot(r, r)
            if size < (1e-3 * step_tolerance) ** 2:
                converged = True
                break
            lam = 0.0 if lam < 1e-6 else lam / 10.0
        else:
            lam = 1e-3 if lam == 0.0 else 10.0 * lam
            if lam > 1e12:
                break
    if not converged:
        return p, R, residual, POSE_NOT_CONVERGED, iterations, previous
    fits = True
    for i in range(6):
        if abs(residual[i]) > 1e3 * scale:
            fits = False
    for k in range(6, n):
        if abs(residual[k]) > tension_tolerance:
            fits = False
    if not fits:
        return p, R, residual, POSE_INCONSISTENT, iterations, previous
    S = np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            S[i, j] = -(A[i, j] + A[j, i]) / 2.0
    if not _cholesky_positive(S):
        return p, R, residual, POSE_UNSTABLE, iterations, previous
    return p, R, residual, POSE_OK, iterations, previous
