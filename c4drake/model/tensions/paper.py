"""The paper's tension methods (section 2.2): the particular solution (eq. 6–7), the homogeneous
solution (eq. 6) with the uniform null vector, non-negative least squares (section 2.2.2) and
specified values (eq. 8)."""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.errors import InputError
from c4drake.model.tensions.base import (TensionMethod, TensionResult, _check, _result,
                                         check_bounds, limits_text, register)
from c4drake.model.tensions.kernels import kkt_tensions, nnls_solution, solve_any
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.validation import vector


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
    `wrench` defaults to the paper's 1000 N end-effector (J T = w). `t_min`, `t_max`: one value
    each or one per cable (`check_bounds`); t_max None: no upper limit.
    """

    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    Js = geometry.jacobians(poses)
    m = Js.shape[2]
    lower, upper = check_bounds(t_min, np.inf if t_max is None else t_max, m)
    W = np.broadcast_to(w, (len(poses), 6))
    JJt = Js @ np.swapaxes(Js, 1, 2)
    Tp = np.einsum("nki,nk->ni", Js, np.linalg.solve(JJt, W[..., None])[..., 0])
    ones = np.ones(m)
    n = ones - np.einsum("nki,nk->ni", Js,
                         np.linalg.solve(JJt, (Js @ ones)[..., None])[..., 0])
    tiny = 1e-12
    lo, hi = -np.inf, np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        bounds = [(lower, 1.0)] + ([] if t_max is None else [(upper, -1.0)])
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
    reason = "" if exists else (f"no uniform null vector keeps every tension in "
                                f"{limits_text(lower, upper)}: it needs c ≥ {lo:.6g} N for the "
                                f"lower bound and c ≤ {hi:.6g} N for the others")
    return UniformNullVector(float(lo), float(hi), bool(exists), reason)


def specified_values_solution(J, w, lower_tensions, num_upper=8) -> TensionResult:
    """Lower tensions t_5 … t_8 given, upper ones T_14 = J_14⁺ (w − J_58 t_58) (eq. 8)."""
    J, w = _check(J, w)
    t58 = np.broadcast_to(np.asarray(lower_tensions, dtype=float), (J.shape[1] - num_upper,))
    J14, J58 = J[:, :num_upper], J[:, num_upper:]
    T14 = np.linalg.lstsq(J14, w - J58 @ t58, rcond=None)[0]
    return _result(J, w, np.concatenate([T14, t58]))


@register
class ParticularSolution(TensionMethod):
    """The minimum-norm tensions J⁺ w (eq. 6–7, `particular_solution`). Unbounded: the status
    says where they leave [t_min, t_max] (negative lower cables, the paper's figure 5)."""

    name = "particular"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        m = self.num_cables
        self._free, self._zeros, self._ones = np.ones(m, bool), np.zeros(m), np.ones(m)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        return self.judged(particular_solution(J, w))

    def differentiable_tensions(self, J, w, result):
        """J⁺ w in closed form (`kkt_tensions` with every cable free)."""
        return kkt_tensions(J, w, self._free, self._zeros, self._ones)


@register
class HomogeneousSolution(TensionMethod):
    """J⁺ w + (I − J⁺ J) h (eq. 6, `homogeneous_solution`), `null_vector` h the paper's {w}
    (1 value: h·1, or m values, N). Unbounded: the status says where T leaves [t_min, t_max]."""

    name = "homogeneous"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, null_vector=None):
        super().__init__(t_min, t_max, num_cables)
        m = self.num_cables
        if null_vector is None:
            raise InputError(f"null_vector = None: method 'homogeneous' needs the paper's {{w}} "
                             f"of eq. 6, 1 or {m} finite numbers (N)")
        vector(null_vector, "null_vector", m, "N, the paper's {w} of eq. 6")
        self.null_vector = np.broadcast_to(np.asarray(null_vector, dtype=float), (m,))
        self._free, self._ones = np.ones(m, bool), np.ones(m)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        return self.judged(homogeneous_solution(J, w, self.null_vector))

    def differentiable_tensions(self, J, w, result):
        """Eq. 6 in closed form (`kkt_tensions` from T0 = h, every cable free)."""
        return kkt_tensions(J, w, self._free, self.null_vector, self._ones)


@register
class NonNegativeLeastSquares(TensionMethod):
    """lsqnonneg (section 2.2.2, `nnls_solution`): T ≥ 0, "infeasible" where J T = w has no
    such solution; t_max not enforced (the status says where T exceeds it)."""

    name = "nnls"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        self._zeros, self._ones = np.zeros(self.num_cables), np.ones(self.num_cables)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        return self.judged(nnls_solution(J, w))

    def differentiable_tensions(self, J, w, result):
        """Least squares on the positive cables of `result` (minimum norm when more than six
        are positive, as Lawson–Hanson's answer is)."""
        positive = result.tensions > 0.0
        if positive.sum() > J.shape[0]:
            return kkt_tensions(J, w, positive, self._zeros, self._ones)
        Jp = J[:, positive]
        T = np.zeros(self.num_cables, dtype=object)
        T[:] = 0.0
        T[positive] = solve_any(Jp.T @ Jp, Jp.T @ w)
        return T


@register
class SpecifiedValues(TensionMethod):
    """Lower tensions given, upper ones T_14 = J_14⁺ (w − J_58 t_58) (eq. 8,
    `specified_values_solution`): `lower_tensions` t_5 … t_8 (1 or m − `num_upper` values, N),
    `num_upper` the upper cables, listed first (the C4's 8). Unbounded: the status says where
    the upper tensions leave [t_min, t_max]."""

    #: The C4's upper cables, listed first in its cable order: 4 pairs.
    NUM_UPPER = 8

    name = "specified_values"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, lower_tensions=None,
                 num_upper=NUM_UPPER):
        super().__init__(t_min, t_max, num_cables)
        m = self.num_cables
        if isinstance(num_upper, bool) or not isinstance(num_upper, (int, np.integer)) or not (
                6 <= num_upper < m):
            raise InputError(f"num_upper = {num_upper!r}: must be an integer from 6 to {m - 1} "
                             "(the upper cables span the wrench, at least one is lower)")
        self.num_upper = int(num_upper)
        if lower_tensions is None:
            raise InputError(f"lower_tensions = None: method 'specified_values' needs t_5 … t_8 "
                             f"of eq. 8, 1 or {m - num_upper} finite numbers (N)")
        vector(lower_tensions, "lower_tensions", m - self.num_upper, "N")
        self.lower_tensions = np.broadcast_to(np.asarray(lower_tensions, dtype=float),
                                              (m - self.num_upper,))
        self._upper = np.arange(m) < self.num_upper
        self._fixed = np.r_[np.zeros(self.num_upper), self.lower_tensions]
        self._ones = np.ones(m)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        return self.judged(specified_values_solution(J, w, self.lower_tensions, self.num_upper))

    def differentiable_tensions(self, J, w, result):
        """Eq. 8 in closed form (`kkt_tensions`, the lower cables held at t_5 … t_8)."""
        return kkt_tensions(J, w, self._upper, self._fixed, self._ones)
