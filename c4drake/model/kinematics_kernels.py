"""Compiled kernels of `c4drake.model.kinematics` (float only): the rigid forward kinematics'
Levenberg–Marquardt loop (`gauss_newton`) as one call, with the small dense helpers it needs.

The same equations and operation order as the numpy reference in `kinematics` (eq. 4's
structure matrix, Rodrigues' formula, Gaussian elimination with partial pivoting in place of
LAPACK's `gesv`); the tests compare both. Called only when `c4drake.model.jit.ENABLED`."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit


@njit
def solve_small(A, b):
    """x of A x = b for a small dense A (n × n), by Gaussian elimination with partial pivoting
    (the algorithm of LAPACK's unblocked `getf2`/`getrs`); A and b are not modified. A zero pivot
    gives non-finite entries (the callers treat them as a failed step)."""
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
