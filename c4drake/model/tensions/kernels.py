"""Small linear-algebra kernels the tension methods share: solves for float or AutoDiffXd
arrays, the KKT tensions of an equality-constrained least-norm problem and a Newton step."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from c4drake.model.tensions.base import TensionResult, _check


try:
    # numpy's gufunc behind np.linalg.solve, without its ~3 µs of Python checks per call (the QP's
    # hot path; float64 arguments only); a singular matrix gives NaN instead of LinAlgError.
    # Private, hence the fallback.
    from numpy.linalg._umath_linalg import solve1 as _solve
except ImportError:  # pragma: no cover - depends on the numpy build
    def _solve(M, b):
        """M⁻¹ b for b a vector or a stack of vectors (rows), NaN if M is singular."""
        try:
            return np.linalg.solve(M, b[..., None])[..., 0]
        except np.linalg.LinAlgError:
            return np.full(np.shape(b), np.nan)


def solve_any(M, b):
    """M⁻¹ b for float arrays or AutoDiffXd object arrays (b a vector or a matrix).

    For AutoDiffXd the value comes from numpy's solve and the derivative from
    d(M⁻¹ b) = M⁻¹ (db − dM M⁻¹ b), so a small dense solve costs two numpy solves rather than
    an elimination on AutoDiffXd scalars.
    """
    if M.dtype != object and b.dtype != object:
        return np.linalg.solve(M, b)
    M = np.asarray(M, dtype=object)
    b = np.asarray(b, dtype=object)
    n = M.shape[0]
    column = b.ndim == 1
    B = b.reshape(n, -1)
    Mv = ExtractValue(M.reshape(-1)).reshape(n, n)
    X = np.linalg.solve(Mv, ExtractValue(B.reshape(-1)).reshape(B.shape))
    dM = ExtractGradient(M.reshape(-1))
    dB = ExtractGradient(B.reshape(-1))
    k = max(dM.shape[1], dB.shape[1])
    dM = (dM if dM.shape[1] == k else np.zeros((n * n, k))).reshape(n, n, k)
    dB = (dB if dB.shape[1] == k else np.zeros((B.size, k))).reshape(B.shape + (k,))
    dX = np.linalg.solve(Mv, (dB - np.einsum("ijk,jc->ick", dM, X)).reshape(n, -1))
    X_ad = InitializeAutoDiff(X.reshape(-1, 1),
                              dX.reshape(n, B.shape[1], k).reshape(-1, k)).reshape(X.shape)
    return X_ad[:, 0] if column else X_ad


def kkt_tensions(J, w, free, T0, qinv):
    """The stationary point of min Σ q_k (T_k − T0_k)² s.t. J T = w on a fixed active set.

    The cables where `free` is False stay at T0 (their bound); the free ones are
    T_free = T0_free + Q⁻¹ J_fᵀ ν with ν = (J_f Q⁻¹ J_fᵀ)⁻¹ (w − J T0): the closed form of the
    KKT system (`TensionQP._active_set_solve`) with the active set held fixed. J and w may be float or
    AutoDiffXd arrays; the answer is differentiable wherever the active set does not change.
    With all cables free, T0 = 0 and q = 1 it is the particular solution J⁺ w (eq. 6–7); with
    T0 = h, the homogeneous solution of eq. 6; with the lower cables fixed at t_5 … t_8 and
    q = 1, eq. 8.
    """
    free = np.asarray(free, dtype=bool)
    Jf = J[:, free]
    nu = solve_any((Jf * qinv[free]) @ Jf.T, w - J @ T0)
    T = np.array(T0, dtype=object if object in (J.dtype, np.asarray(w).dtype) else float)
    T[free] = T[free] + qinv[free] * (Jf.T @ nu)
    return T


def _newton_step(J, w, T, free, g, h):
    """T after one Newton step on min f(T) s.t. J T = w over the `free` cables (the others held),
    g and h the gradient and the diagonal Hessian of f on the free cables at T (float):
    T_F − h⁻¹ (g + J_Fᵀ ν) with ν = −(J_F h⁻¹ J_Fᵀ)⁻¹ (w − J T + J_F h⁻¹ g) (Boyd and
    Vandenberghe, Convex Optimization, §10.2, infeasible start). J, w float or AutoDiffXd: at a
    solution the step is zero and its derivative the implicit-function derivative of the
    optimality conditions (§10.1), returned with the step's ν."""
    Jf = J[:, free]
    Jh = Jf * (1.0 / h)
    nu = -solve_any(Jh @ Jf.T, w - J @ T + Jh @ g)
    T = np.array(T, dtype=object if object in (J.dtype, np.asarray(w).dtype) else float)
    T[free] = T[free] - (g + Jf.T @ nu) / h
    return T, nu


def _with_value(T, value):
    """AutoDiffXd tensions T with their value replaced by `value` (float), derivatives kept."""
    if T.dtype != object:
        return T
    return T + (value - ExtractValue(T)[:, 0])


def nnls_solution(J, w, max_iterations=None) -> TensionResult:
    """MATLAB's lsqnonneg: min ‖J T − w‖ subject to T ≥ 0 (section 2.2.2), Lawson–Hanson in numpy.

    Its answer is a vertex of the feasible set: few cables carry load, the rest are exactly slack,
    and the active set switches along a path, which makes the tensions non-smooth.

    The tolerance is lsqnonneg's, 10 ε ‖J‖₁ max(6, m), times ‖w‖: T and the gradient Jᵀ(w − J T)
    scale with w, and so does their rounding. (lsqnonneg's, for data of order 1, is below the
    rounding of a gradient at w of 1 kN: once J T = w to 1e-13 N it went on adding and dropping
    cables by that rounding until its iteration limit, on an answer that depended on the BLAS
    kernel.) Gradients within it of the largest are a tie, which goes to the first cable, as
    lsqnonneg's `max` does for equal ones: the C4's parallel cables of a pair (1a, 1b) tie
    exactly at every translation under a pure force, and the last bit of J must not choose
    between them. The answer is homogeneous: nnls_solution(J, c w) = c · nnls_solution(J, w).
    """
    J, w = _check(J, w)
    m = J.shape[1]
    tol = 10 * np.finfo(float).eps * np.linalg.norm(J, 1) * max(J.shape) * np.linalg.norm(w)
    T = np.zeros(m)
    passive = np.zeros(m, dtype=bool)
    grad = J.T @ (w - J @ T)
    for _ in range(max_iterations or 3 * m):
        if passive.all() or np.max(grad[~passive]) <= tol:
            break
        candidates = np.where(~passive, grad, -np.inf)
        passive[np.flatnonzero(candidates >= candidates.max() - tol)[0]] = True
        while True:
            s = np.zeros(m)
            s[passive] = np.linalg.lstsq(J[:, passive], w, rcond=None)[0]
            if np.all(s[passive] > tol):
                break
            shrink = passive & (s <= tol)
            alpha = np.min(T[shrink] / (T[shrink] - s[shrink]))
            T = T + alpha * (s - T)
            passive &= T > tol
            T[~passive] = 0.0
        T = s
        grad = J.T @ (w - J @ T)
    res = float(np.linalg.norm(J @ T - w))
    status = "ok" if res <= 1e-6 * max(1.0, np.linalg.norm(w)) else "infeasible"
    return TensionResult(T, res, status)
