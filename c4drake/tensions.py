"""Tension distribution: the paper's methods (section 2.2) and a bounded QP.

Every function takes the structure matrix J (6 × m, eq. 4) and the wrench w that the cables must
supply (J T = w, the right-hand side of eq. 3, see `c4drake.statics.required_wrench`).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver

from c4drake.errors import InputError

try:
    # numpy's gufunc behind np.linalg.solve, without its ~3 µs of Python checks per call (the QP's
    # hot path); a singular matrix gives NaN instead of LinAlgError. Private, hence the fallback.
    from numpy.linalg._umath_linalg import solve1 as _gufunc_solve

    def _solve(M, b):
        return _gufunc_solve(M, b, signature="dd->d")
except ImportError:  # pragma: no cover - depends on the numpy build
    def _solve(M, b):
        try:
            return np.linalg.solve(M, b)
        except np.linalg.LinAlgError:
            return np.full(len(b), np.nan)

#: Allowed `status` values, with the integer codes the Drake systems output.
STATUS_CODES = {"ok": 0, "negative": 1, "above_max": 2, "infeasible": 3}


@dataclasses.dataclass
class TensionResult:
    """A tension vector with its wrench residual ‖J T − w‖ and a status.

    status: "ok" (all tensions within the method's bounds and J T = w), "negative" (some tension
    below t_min or below zero), "above_max" (some tension above t_max) or "infeasible" (no tensions
    within the bounds balance w: `tensions` then give the closest wrench within the bounds).
    """

    tensions: np.ndarray
    residual: float
    status: str
    active_set: np.ndarray | None = None  # +1 at t_min, −1 at t_max, 0 free (TensionQP only)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _check(J, w):
    J = np.asarray(J, dtype=float)
    w = np.asarray(w, dtype=float).reshape(-1)
    if J.ndim != 2 or J.shape[0] != 6 or w.shape != (6,):
        raise InputError(f"J must be 6 × m and w 6-vector; got J {J.shape} and w {w.shape}")
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(w))):
        raise InputError("J and w must be finite (a NaN or inf reached the tension distribution)")
    return J, w


def _result(J, w, T, t_min=0.0, t_max=np.inf, tol=1e-9):
    if np.any(T < t_min - tol):
        status = "negative"
    elif np.any(T > t_max + tol):
        status = "above_max"
    else:
        status = "ok"
    return TensionResult(T, float(np.linalg.norm(J @ T - w)), status)


def pseudoinverse(J) -> np.ndarray:
    """J⁺ = Jᵀ (J Jᵀ)⁻¹ (eq. 7), for J of full row rank."""
    J = np.asarray(J, dtype=float)
    return np.linalg.solve(J @ J.T, J).T


def particular_solution(J, w) -> TensionResult:
    """The minimum-norm tensions T = J⁺ w (first term of eq. 6, with eq. 7)."""
    J, w = _check(J, w)
    return _result(J, w, J.T @ np.linalg.solve(J @ J.T, w))


def null_space_projector(J) -> np.ndarray:
    """I − J⁺ J, the projector onto the null space of J (second term of eq. 6)."""
    J = np.asarray(J, dtype=float)
    return np.eye(J.shape[1]) - pseudoinverse(J) @ J


def homogeneous_solution(J, w, null_vector) -> TensionResult:
    """T = J⁺ w + (I − J⁺ J) h (eq. 6); `null_vector` is the paper's arbitrary vector {w}, here h.

    A scalar h means the uniform vector h·1.
    """
    J, w = _check(J, w)
    h = np.broadcast_to(np.asarray(null_vector, dtype=float), (J.shape[1],))
    T = J.T @ np.linalg.solve(J @ J.T, w - J @ h) + h
    return _result(J, w, T)


@dataclasses.dataclass
class UniformNullVector:
    """The interval of c for which h = c·1 in eq. 6 keeps t_min ≤ T ≤ t_max at every given pose.

    `c_min` is the smallest and `c_max` the largest c with every tension in [t_min, t_max]: the
    null-space direction n = (I − J⁺J) 1 has negative entries too, so c is bounded above even
    without t_max. `exists` is False when c_min > c_max or some tension cannot be moved by c at
    all (then `reason` says why).
    """

    c_min: float
    c_max: float
    exists: bool
    reason: str = ""


def min_uniform_null_vector(geometry, poses, wrench=None, t_min=0.0, t_max=None):
    """Smallest (and largest) uniform null-space vector h = c·1 of eq. 6 over a set of poses.

    T(c) = J⁺ w + c n with n = (I − J⁺J) 1, so each cable at each pose bounds c from one side:
    t_min ≤ T_k(c) ≤ t_max gives c ≥ (t_min − T_pk)/n_k for n_k > 0, c ≤ … for n_k < 0.
    `wrench` defaults to the paper's 1000 N end-effector (J T = w).
    """
    from c4drake.statics import PAPER_MASS, required_wrench

    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    Js = geometry.jacobians(poses)
    m = Js.shape[2]
    W = np.broadcast_to(w, (len(poses), 6))
    JJt = Js @ np.swapaxes(Js, 1, 2)
    Tp = np.einsum("nki,nk->ni", Js, np.linalg.solve(JJt, W[..., None])[..., 0])
    ones = np.ones(m)
    n = ones - np.einsum("nki,nk->ni", Js,
                         np.linalg.solve(JJt, (Js @ ones)[..., None])[..., 0])
    tiny = 1e-12
    lo, hi = -np.inf, np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        bounds = [(t_min, 1.0)] + ([] if t_max is None else [(t_max, -1.0)])
        for limit, side in bounds:
            # side * (Tp + c n - limit) >= 0
            a, b = side * n, side * (Tp - limit)
            fixed = np.abs(a) <= tiny
            if np.any(fixed & (b < 0)):
                k = np.argwhere(fixed & (b < 0))[0]
                return UniformNullVector(np.nan, np.nan, False,
                                         f"cable {geometry.cable_names[k[1]]} at pose {poses[k[0]]} "
                                         "is not changed by a uniform null vector")
            c = -b / a
            lo = max(lo, np.max(c[a > tiny], initial=-np.inf))
            hi = min(hi, np.min(c[a < -tiny], initial=np.inf))
    exists = lo <= hi
    reason = "" if exists else (f"no uniform null vector keeps every tension in [{t_min}, "
                                f"{t_max}] N: it needs c ≥ {lo:.6g} N for the lower bound and "
                                f"c ≤ {hi:.6g} N for the others")
    return UniformNullVector(float(lo), float(hi), bool(exists), reason)


def nnls_solution(J, w, max_iterations=None) -> TensionResult:
    """MATLAB's lsqnonneg: min ‖J T − w‖ subject to T ≥ 0 (section 2.2.2), Lawson–Hanson in numpy.

    Its answer is a vertex of the feasible set: few cables carry load, the rest are exactly slack,
    and the active set switches along a path, which makes the tensions non-smooth.
    """
    J, w = _check(J, w)
    m = J.shape[1]
    tol = 10 * np.finfo(float).eps * np.linalg.norm(J, 1) * max(J.shape)
    T = np.zeros(m)
    passive = np.zeros(m, dtype=bool)
    grad = J.T @ (w - J @ T)
    for _ in range(max_iterations or 3 * m):
        if passive.all() or np.max(grad[~passive]) <= tol:
            break
        candidates = np.where(~passive, grad, -np.inf)
        passive[np.argmax(candidates)] = True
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


def specified_values_solution(J, w, lower_tensions, num_upper=8) -> TensionResult:
    """Lower tensions t_5 … t_8 given, upper ones T_14 = J_14⁺ (w − J_58 t_58) (eq. 8)."""
    J, w = _check(J, w)
    t58 = np.broadcast_to(np.asarray(lower_tensions, dtype=float), (J.shape[1] - num_upper,))
    J14, J58 = J[:, :num_upper], J[:, num_upper:]
    T14 = np.linalg.lstsq(J14, w - J58 @ t58, rcond=None)[0]
    return _result(J, w, np.concatenate([T14, t58]))


class TensionQP:
    """min Σ_k q_k (T_k − T_ref,k)²  s.t.  J T = w,  t_min ≤ T ≤ t_max — the modern answer.

    T_ref defaults to t_min and the weights q to 1: the smallest tensions that balance w.

    The Drake MathematicalProgram is built once; each `solve` updates J, w (`UpdateCoefficients`)
    and solves it with a solver instance kept on the object. With `shortcuts` (the default) a
    primal-dual active-set iteration runs first, from a guessed active set (e.g. the previous
    step's) or from none — where the equality-constrained closed form already satisfies the bounds
    it *is* the QP optimum —, and its answer is accepted only when it meets every KKT condition;
    otherwise the program decides. A program answer is refined on its own active set, so that
    J T = w holds to round-off. An infeasible request returns status "infeasible" and
    the tensions within the bounds whose wrench is closest to w in the least-squares sense.
    """

    def __init__(self, t_min=0.0, t_max=10_000.0, t_ref=None, weights=None, num_cables=12,
                 solver="clarabel", shortcuts=True):
        m = int(num_cables)
        t_min = np.broadcast_to(np.asarray(t_min, dtype=float), (m,)).copy()
        t_max = np.broadcast_to(np.asarray(t_max, dtype=float), (m,)).copy()
        if np.any(t_min < 0) or not np.all(np.isfinite(t_min)):
            raise InputError(f"t_min = {t_min.tolist()}: must be finite and ≥ 0 N (cables cannot push)")
        if np.any(t_max <= t_min) or np.any(np.isnan(t_max)):
            raise InputError(f"t_max = {t_max.tolist()}: must be greater than t_min = "
                             f"{t_min.tolist()} N")
        t_ref = t_min.copy() if t_ref is None else np.broadcast_to(
            np.asarray(t_ref, dtype=float), (m,)).copy()
        q = np.ones(m) if weights is None else np.broadcast_to(
            np.asarray(weights, dtype=float), (m,)).copy()
        if not np.all(np.isfinite(t_ref)):
            raise InputError(f"t_ref = {t_ref.tolist()}: must be finite")
        if np.any(q <= 0) or not np.all(np.isfinite(q)):
            raise InputError(f"weights = {q.tolist()}: must be positive and finite")
        if solver not in ("clarabel", "osqp"):
            raise InputError(f"solver = {solver!r}: must be 'clarabel' or 'osqp'")
        self.t_min, self.t_max, self.t_ref, self.weights = t_min, t_max, t_ref, q
        self._qinv = 1.0 / q
        self.shortcuts = bool(shortcuts)
        self._levels = np.stack([t_ref, t_min, t_max])  # indexed by side 0, +1, −1
        self._index = np.arange(m)
        self._no_bounds = np.zeros(m, dtype=np.int8)
        self._side_terms = {}  # active set bytes → terms of its KKT point (`_kkt_point`)
        self._solver = ClarabelSolver() if solver == "clarabel" else OsqpSolver()

        # Both programs are in scaled tensions τ = T / s, s chosen per solve from the size of the
        # answer, so that they stay well conditioned whatever t_max and w are.
        self._prog = MathematicalProgram()
        tau = self._T = self._prog.NewContinuousVariables(m, "tau")
        self._cost = self._prog.AddQuadraticCost(np.diag(2 * q), np.zeros(m), 0.0, tau,
                                                 is_convex=True)
        self._eq = self._prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), tau)
        self._box = self._prog.AddBoundingBoxConstraint(t_min, t_max, tau)

        # Phase 2 for infeasible requests: min ‖e‖² + ε Σ q (τ − T_ref / s)² subject to
        # J τ − e = w / s and the bounds; e is the wrench shortfall.
        self._closest = MathematicalProgram()
        tau_c = self._Tc = self._closest.NewContinuousVariables(m, "tau")
        e = self._closest.NewContinuousVariables(6, "e")
        self._eps = 1e-8
        self._closest_cost = self._closest.AddQuadraticCost(
            np.diag(np.concatenate([2 * self._eps * q, np.full(6, 2.0)])), np.zeros(m + 6), 0.0,
            np.concatenate([tau_c, e]), is_convex=True)
        self._closest_eq = self._closest.AddLinearEqualityConstraint(
            np.zeros((6, m + 6)), np.zeros(6), np.concatenate([tau_c, e]))
        self._closest_box = self._closest.AddBoundingBoxConstraint(t_min, t_max, tau_c)
        self._fallback_solver = OsqpSolver() if solver == "clarabel" else ClarabelSolver()
        logging.getLogger("drake").setLevel(logging.WARNING)

    @property
    def num_cables(self) -> int:
        return len(self.t_min)

    def _kkt_point(self, J, w, side):
        """Stationary point with the cables where `side` = +1 / −1 held at t_min / t_max.

        Free cables: T = T_ref + q⁻¹ Jᵀν, with ν from J T = w (a 6 × 6 solve); held cables sit
        at their bound. g = q (T − T_ref) − Jᵀν is zero on the free cables and the bound
        multiplier on the held ones (side·g ≥ 0 at the optimum). Returns T and u = T − g, so
        that the next active set is u < t_min (lower) and u > t_max (upper); on the free cables
        u is T bit for bit. The terms that depend only on `side` are cached by its bytes.
        """
        key = side.tobytes()
        terms = self._side_terms.get(key)
        if terms is None:
            free = side == 0
            held = ~free
            T0 = self._levels[side, self._index]
            d = free * self._qinv
            terms = (T0, d, T0 - held * self.weights * (T0 - self.t_ref), d + held)
            if len(self._side_terms) >= 4096:
                self._side_terms.clear()
            self._side_terms[key] = terms
        T0, d, a, b = terms
        nu = _solve((J * d) @ J.T, w - J @ T0)  # NaN when singular: the caller rejects it
        Jt_nu = nu @ J
        return T0 + d * Jt_nu, a + b * Jt_nu

    def tensions_on_active_set(self, J, w, active_set):
        """The QP's tensions with its active set held fixed (+1 at t_min, −1 at t_max, 0 free),
        for float or AutoDiffXd J and w (`kkt_tensions`): at an optimum with that active set
        this is the optimum, and for AutoDiffXd its derivative with respect to J and w."""
        side = np.asarray(active_set, dtype=np.int8)
        return kkt_tensions(J, w, side == 0, self._levels[side, self._index], self._qinv)

    def _active_set_solve(self, J, w, side, max_iterations=10):
        """Primal-dual active-set iterations from a guess `side` (+1 lower, −1 upper, 0 free);
        the answer only if it meets every KKT condition.

        The iteration stops when the active set repeats; then every free cable is within
        [t_min, t_max] and every held one has a multiplier of the right sign (exactly, by the
        construction of u in `_kkt_point`), so J T = w is the condition left to check.
        """
        t_min, t_max = self.t_min, self.t_max
        with np.errstate(invalid="ignore", over="ignore"):
            for _ in range(max_iterations):
                T, u = self._kkt_point(J, w, side)
                new_side = (u < t_min).view(np.int8) - (u > t_max).view(np.int8)
                if new_side.tobytes() == side.tobytes():
                    break
                side = new_side
            else:
                return None
            r = J @ T - w
            residual = math.sqrt(r @ r)
        if not residual <= 1e-6 * max(1.0, abs(w).max()):
            return None
        return TensionResult(T, residual, "ok", side)

    def solve(self, J, w, active_set=None) -> TensionResult:
        """Solve for J (6 × m) and w (6,); `active_set` is a guess to start from: the previous
        answer's `active_set` (+1 at t_min, −1 at t_max, 0 free)."""
        J = np.asarray(J, dtype=float)
        w = np.asarray(w, dtype=float).reshape(-1)
        if self.shortcuts and J.shape == (6, self.num_cables) and w.shape == (6,):
            side = self._no_bounds if active_set is None else np.asarray(active_set, dtype=np.int8)
            result = self._active_set_solve(J, w, side)
            if result is not None:
                return result
        J, w = _check(J, w)
        scale = self._scale_for(J, w)
        self._eq.evaluator().UpdateCoefficients(J, w / scale)
        self._cost.evaluator().UpdateCoefficients(np.diag(2 * self.weights),
                                                  -2 * self.weights * self.t_ref / scale, 0.0,
                                                  is_convex=True)
        self._box.evaluator().set_bounds(self.t_min / scale, self.t_max / scale)
        answer = self._solver.Solve(self._prog)
        if not answer.is_success():
            return self._closest_within_bounds(J, w, scale)
        T = scale * answer.GetSolution(self._T)
        tol = 1e-6 * (self.t_max - self.t_min).clip(max=1e6)
        side = (T <= self.t_min + tol).astype(np.int8) - (T >= self.t_max - tol)
        refined = self._active_set_solve(J, w, side, max_iterations=1)
        if refined is not None:
            return refined
        T = np.clip(T, self.t_min, self.t_max)
        return TensionResult(T, float(np.linalg.norm(J @ T - w)), "ok", side)

    def _scale_for(self, J, w) -> float:
        """s for the scaled programs: the size of the minimum-norm answer or of the bounds used."""
        try:
            particular = np.abs(J.T @ np.linalg.solve(J @ J.T, w)).max()
        except np.linalg.LinAlgError:
            particular = 0.0
        return float(max(1.0, particular, self.t_min.max(), np.abs(self.t_ref).max()))

    def _closest_within_bounds(self, J, w, scale) -> TensionResult:
        """Phase 2: the least-squares-closest wrench achievable within the bounds.

        If neither solver answers, NNLS's least-squares tensions clipped to t_max stand in (finite
        and within the bounds, never NaN).
        """
        m = self.num_cables
        self._closest_cost.evaluator().UpdateCoefficients(
            np.diag(np.concatenate([2 * self._eps * self.weights, np.full(6, 2.0)])),
            np.concatenate([-2 * self._eps * self.weights * self.t_ref / scale, np.zeros(6)]),
            0.0, is_convex=True)
        self._closest_eq.evaluator().UpdateCoefficients(np.hstack([J, -np.eye(6)]), w / scale)
        self._closest_box.evaluator().set_bounds(self.t_min / scale, self.t_max / scale)
        for solver in (self._solver, self._fallback_solver):
            answer = solver.Solve(self._closest)
            if answer.is_success():
                T = scale * answer.GetSolution(self._Tc)
                break
        else:
            logging.getLogger(__name__).warning("closest-wrench QP failed; using NNLS, clipped")
            T = nnls_solution(J, w).tensions
        T = np.clip(np.nan_to_num(T[:m], nan=0.0), self.t_min, self.t_max)
        residual = float(np.linalg.norm(J @ T - w))
        feasible = residual <= 1e-6 * max(1.0, np.linalg.norm(w))
        side = (T <= self.t_min).astype(np.int8) - (T >= self.t_max)
        return TensionResult(T, residual, "ok" if feasible else "infeasible", side)


def solve_any(M, b):
    """M⁻¹ b for float arrays or AutoDiffXd object arrays (b a vector or a matrix).

    For AutoDiffXd the value comes from numpy's solve and the derivative from
    d(M⁻¹ b) = M⁻¹ (db − dM M⁻¹ b), so a small dense solve costs two numpy solves rather than
    an elimination on AutoDiffXd scalars.
    """
    if M.dtype != object and b.dtype != object:
        return np.linalg.solve(M, b)
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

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
    KKT system (`TensionQP._kkt_point`) with the active set held fixed. J and w may be float or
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
