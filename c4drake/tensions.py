"""Tension distribution: the paper's methods (section 2.2) and a bounded QP.

Every function takes the structure matrix J (6 × m, eq. 4) and the wrench w that the cables must
supply (J T = w, the right-hand side of eq. 3, see `c4drake.statics.required_wrench`).

The methods behind one interface (`TensionMethod`), registered by name (`register`, `METHODS`,
`get_method`): "qp" (`TensionQP`), "particular" (eq. 6–7), "homogeneous" (eq. 6), "nnls"
(section 2.2.2) and "specified_values" (eq. 8); the optimisation-based "min_max"
(`MinMaxTension`, the ∞-norm LP), "max_margin" (`MaxMargin`), "p_norm" (`PNorm`, p = 1, 2, 4)
and "analytic_centre" (`AnalyticCentre`); the closed-form family "closed_form" (`ClosedForm`),
"improved_closed_form" (`ImprovedClosedForm`), "dykstra" (`Dykstra`) and "puncture"
(`Puncture`). A new method is one
`TensionMethod` subclass decorated with `register`: the allocator system, the scenario schema
and the statics report take it from the registry.
"""

from __future__ import annotations

import dataclasses
import inspect
import itertools
import logging
import math

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import ClarabelSolver, ClpSolver, MathematicalProgram, OsqpSolver

from c4drake.errors import InputError
from c4drake.validation import one_of, positive_number, vector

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

#: Allowed `status` values, with the integer codes the Drake systems output.
STATUS_CODES = {"ok": 0, "negative": 1, "above_max": 2, "infeasible": 3}
#: The status names by code (the `allocation_status` output of the allocator system).
STATUS_NAMES = tuple(sorted(STATUS_CODES, key=STATUS_CODES.get))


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
    active_set: np.ndarray | None = None  # +1 at t_min, −1 at t_max, 0 free (`TensionQP`)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class NonSmoothAllocation(RuntimeError):
    """The QP's tensions are only piecewise smooth at this point (`ActiveSetStructure`), so a
    derivative on one active set is not the allocation's. `structure` says why."""

    def __init__(self, message, structure):
        super().__init__(message)
        self.structure = structure


@dataclasses.dataclass
class ActiveSetStructure:
    """The QP optimum's active set as sensitivity analysis sees it (`TensionQP.structure`).

    `side` (m): +1 at t_min, −1 at t_max, 0 strictly inside (to `rtol`); `rank`: the number of
    wrench directions the cables strictly inside span; `pieces`: the active sets (same coding)
    of the smooth pieces of the allocation that meet at this optimum — fixed-active-set maps
    (`kkt_tensions`) whose free cables span all six wrench directions and that pass through
    this optimum with bound multipliers ≥ 0. `smooth` when there is exactly one, the cables at
    their bounds being strongly active (multipliers > `rtol` × their scale) and those inside
    spanning the wrench space (LICQ and strict complementarity: then the allocation is
    differentiable and its derivative is that piece's).
    """

    side: np.ndarray
    rank: int
    pieces: list
    rtol: float

    @property
    def smooth(self) -> bool:
        return self.rank == 6 and len(self.pieces) == 1

    def describe(self, names=None) -> str:
        """Why the allocation is not smooth here, in one sentence ("" if it is)."""
        if self.smooth:
            return ""
        names = names or [str(k + 1) for k in range(len(self.side))]
        at_min, at_max = np.flatnonzero(self.side > 0), np.flatnonzero(self.side < 0)
        bounds = ", ".join(f"{len(ks)} at {label} ({' '.join(names[k] for k in ks)})"
                           for ks, label in ((at_min, "t_min"), (at_max, "t_max")) if len(ks))
        inside = int(np.count_nonzero(self.side == 0))
        if self.rank < 6:
            why = (f"the {inside} cables strictly inside their bounds span only {self.rank} of "
                   f"the 6 wrench directions ({bounds})")
        else:
            why = f"a bound's multiplier vanishes (to {self.rtol:g} of its scale; {bounds})"
        return (f"degenerate active set: {why}, so {len(self.pieces)} smooth pieces of the "
                "allocation meet here")


def _check(J, w):
    J = np.asarray(J, dtype=float)
    w = np.asarray(w, dtype=float).reshape(-1)
    if J.ndim != 2 or J.shape[0] != 6 or w.shape != (6,):
        raise InputError(f"J must be 6 × m and w 6-vector; got J {J.shape} and w {w.shape}")
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(w))):
        raise InputError("J and w must be finite (a NaN or inf reached the tension distribution)")
    return J, w


def _status(T, t_min=0.0, t_max=np.inf, tol=1e-9) -> str:
    """"negative" if some T_k < t_min − tol, else "above_max" if some T_k > t_max + tol, else
    "ok"."""
    return ("negative" if np.any(T < t_min - tol) else
            "above_max" if np.any(T > t_max + tol) else "ok")


def _result(J, w, T):
    return TensionResult(T, float(np.linalg.norm(J @ T - w)), _status(T))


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
    from c4drake.statics import PAPER_MASS, required_wrench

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


def specified_values_solution(J, w, lower_tensions, num_upper=8) -> TensionResult:
    """Lower tensions t_5 … t_8 given, upper ones T_14 = J_14⁺ (w − J_58 t_58) (eq. 8)."""
    J, w = _check(J, w)
    t58 = np.broadcast_to(np.asarray(lower_tensions, dtype=float), (J.shape[1] - num_upper,))
    J14, J58 = J[:, :num_upper], J[:, num_upper:]
    T14 = np.linalg.lstsq(J14, w - J58 @ t58, rcond=None)[0]
    return _result(J, w, np.concatenate([T14, t58]))


def check_bounds(t_min, t_max, num_cables):
    """(t_min, t_max) as (m,) arrays from 1 or m values each: t_min finite and ≥ 0 (cables
    cannot push), t_max > t_min (inf for no upper limit). The package's one rule for tension
    limits: every function that takes them checks them here."""
    # a message shows an array as the list it holds
    t_min, t_max = (v.tolist() if isinstance(v, np.ndarray) else v for v in (t_min, t_max))
    lower = vector(t_min, "t_min", num_cables, "N; cables cannot push", minimum=0.0)
    try:
        upper = np.broadcast_to(np.asarray(t_max, dtype=float), (num_cables,)).copy()
    except (TypeError, ValueError):
        upper = np.full(num_cables, np.nan)
    if not np.all(upper > lower):
        raise InputError(f"t_max = {t_max!r}: must be 1 or {num_cables} numbers greater than "
                         f"t_min = {t_min!r} (N; inf for no upper limit)")
    return lower, upper


def limit_text(values) -> str:
    """A tension limit for a message: "100" for one value (or all equal), "100…300" for
    per-cable values, their lowest and highest (N)."""
    values = np.atleast_1d(np.asarray(values, dtype=float))
    low, high = values.min(), values.max()
    return f"{low:g}" if low == high else f"{low:g}…{high:g}"


def limits_text(t_min, t_max) -> str:
    """"[t_min, t_max] N" for a message, per-cable limits as ranges ("… N per cable")."""
    per_cable = np.ptp(np.atleast_1d(t_min)) > 0 or np.ptp(np.atleast_1d(t_max)) > 0
    return (f"[{limit_text(t_min)}, {limit_text(t_max)}] N"
            + (" per cable" if per_cable else ""))


def check_num_cables(num_cables) -> int:
    """`num_cables` as an int: at least six cables, one per wrench direction."""
    if isinstance(num_cables, bool) or not isinstance(num_cables, (int, np.integer)) or (
            num_cables < 6):
        raise InputError(f"num_cables = {num_cables!r}: must be an integer ≥ 6 (J is 6 × m)")
    return int(num_cables)


class TensionMethod:
    """The interface every tension-distribution method implements, for J T = w (eq. 3–4).

    - `name`: what `register` files it under, e.g. "qp";
    - the constructor `(t_min=0.0, t_max=10_000.0, num_cables=12, *, its options)`, every value
      checked (one `InputError` naming the field, the value and what is allowed);
    - `solve(J, w, warm_start=None) -> TensionResult`, its status judged against the method's
      bounds [t_min, t_max]; the third argument, the warm start (`TensionQP` calls it
      `active_set`), is the previous result's `active_set` (or `warm_start_from` the tensions
      held) and changes only the time taken;
    - `enforces_bounds`: True when `solve` keeps t_min ≤ T ≤ t_max and reports a wrench it
      cannot supply as "infeasible" (what `c4drake.allocation.Allocator`'s saturation is for);
    - `uses_bounds`: True when the tensions depend on [t_min, t_max] (the bounded methods, the
      closed form's midpoint);
    - for linearisation, `structure(J, tensions)` — None where the method is smooth wherever it
      is defined, else the optimum's `ActiveSetStructure` — and
      `differentiable_tensions(J, w, result)`: `result` re-evaluated for J and w of any scalar
      type (float or AutoDiffXd) on its active set.

    A new method is one subclass decorated with `register`.
    """

    name = ""
    enforces_bounds = False
    uses_bounds = False

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        self.num_cables = check_num_cables(num_cables)
        self.t_min, self.t_max = check_bounds(t_min, t_max, self.num_cables)
        self._status_tol = 1e-9 * self.t_max.max(where=np.isfinite(self.t_max), initial=1.0)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        raise NotImplementedError

    def differentiable_tensions(self, J, w, result):
        raise NotImplementedError(f"tension method {self.name!r} has no derivative")

    def structure(self, J, tensions) -> ActiveSetStructure | None:
        return None

    def warm_start_from(self, tensions):
        """The warm start for the next `solve` from the tensions of the last (a sampled
        allocator holds only those); None for a method that takes none."""
        return None

    def judged(self, result: TensionResult) -> TensionResult:
        """`result` with its status judged against [t_min, t_max], to 1e-9 × max(1, t_max)
        (the finite ones); "infeasible" kept."""
        if result.status != "infeasible":
            result.status = _status(result.tensions, self.t_min, self.t_max, self._status_tol)
        return result


_REGISTRY: dict[str, type[TensionMethod]] = {}
#: The registered method names, in the order of registration: "qp", then the paper's (a live
#: view: a method registered later appears in it).
METHODS = _REGISTRY.keys()
_COMMON_OPTIONS = ("t_min", "t_max", "num_cables")


def register(cls):
    """Class decorator: file a `TensionMethod` subclass under its `name` (`get_method`)."""
    if not (isinstance(cls, type) and issubclass(cls, TensionMethod)):
        raise TypeError(f"register: {cls!r} is not a TensionMethod subclass")
    if not cls.name or _REGISTRY.get(cls.name, cls) is not cls:
        raise ValueError(f"register: name {cls.name!r} of {cls.__name__} is empty or taken")
    _REGISTRY[cls.name] = cls
    return cls


def method_class(name) -> type[TensionMethod]:
    """The class registered as `name` (InputError naming the registered ones if none is)."""
    return _REGISTRY[one_of(name, "method", METHODS)]


def method_options(name) -> tuple[str, ...]:
    """The options of the method registered as `name`, besides t_min, t_max and num_cables:
    the keyword parameters of its constructor."""
    cls = method_class(name)
    return tuple(p.name for p in inspect.signature(cls.__init__).parameters.values()
                 if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
                 and p.name not in ("self",) + _COMMON_OPTIONS)


def get_method(name, **options) -> TensionMethod:
    """The method registered as `name`, configured with `options` (t_min, t_max, num_cables and
    its own, `method_options`), e.g. `get_method("qp", t_min=0.0, t_max=10_000.0)`."""
    allowed = _COMMON_OPTIONS + method_options(name)
    unknown = [key for key in options if key not in allowed]
    if unknown:
        given = ", ".join(f"{key} = {options[key]!r}" for key in unknown)
        raise InputError(f"{given}: not an option of method {name!r}; its options are "
                         f"{', '.join(allowed)}")
    return _REGISTRY[name](**options)


@register
class TensionQP(TensionMethod):
    """min Σ_k q_k (T_k − T_ref,k)²  s.t.  J T = w,  t_min ≤ T ≤ t_max — the modern answer.

    Registered as "qp". T_ref defaults to t_min and the weights q to 1: the smallest tensions
    that balance w.

    The Drake MathematicalProgram is built once; each `solve` updates J, w (`UpdateCoefficients`)
    and solves it with a solver instance kept on the object. With `shortcuts` (the default) a
    primal-dual active-set iteration runs first, from a guessed active set (e.g. the previous
    step's) or from none — where the equality-constrained closed form already satisfies the bounds
    it *is* the QP optimum —; where it does not converge, Goldfarb and Idnani's dual active-set
    method finds the active set. An answer is accepted only when it meets every KKT condition;
    otherwise the program decides. A program answer is refined on its own active set, so that
    J T = w holds to round-off. An infeasible request returns status "infeasible" and
    the tensions within the bounds whose wrench is closest to w in the least-squares sense.
    """

    name = "qp"
    enforces_bounds = True
    uses_bounds = True

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, t_ref=None, weights=None,
                 solver="clarabel", shortcuts=True):
        super().__init__(t_min, t_max, num_cables)
        m, t_min, t_max = self.num_cables, self.t_min, self.t_max
        t_ref = t_min.copy() if t_ref is None else vector(t_ref, "t_ref", m, "N")
        q = np.ones(m) if weights is None else vector(weights, "weights", m, "1")
        if np.any(q <= 0):
            raise InputError(f"weights = {weights!r}: must be 1 or {m} positive numbers")
        one_of(solver, "solver", ("clarabel", "osqp"))
        self.t_ref, self.weights = t_ref, q
        self._m = m
        self._qinv = 1.0 / q
        self._unit_weights = bool(np.all(q == 1.0))
        self._zero_ref = not np.any(t_ref)
        self._lower, self._upper = t_min - t_ref, t_max - t_ref  # bounds on T − T_ref
        self._finite_bounds = bool(np.all(np.isfinite(t_max)))
        self.shortcuts = bool(shortcuts)
        self._levels = np.stack([t_ref, t_min, t_max])  # indexed by side 0, +1, −1
        self._index = np.arange(m)
        self._all_free = np.zeros(m, dtype=np.int8)
        self._terms = {}  # active set bytes → `_side_terms`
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

    def _side_terms(self, side, key):
        """The terms of an active set's KKT point that depend only on `side`, cached by its bytes:
        T0 (T_ref on the free cables, the bound on the held ones), T0 − T_ref (None if zero), the
        free cables as 1.0 (None if all are free) and whether the 6 × 6 system can be regular
        (at least six free cables, no held bound infinite)."""
        T0 = self._levels[side, self._index]
        shift = T0 - self.t_ref
        free = side == 0
        num_free = np.count_nonzero(free)
        regular = num_free >= 6 and (self._finite_bounds or bool(np.all(np.isfinite(T0))))
        terms = (T0, shift if np.count_nonzero(shift) else None,
                 None if num_free == len(free) else free.astype(float), regular)
        if len(self._terms) >= 4096:
            self._terms.clear()
        self._terms[key] = terms
        return terms

    def tensions_on_active_set(self, J, w, active_set):
        """The QP's tensions with its active set held fixed (+1 at t_min, −1 at t_max, 0 free),
        for float or AutoDiffXd J and w (`kkt_tensions`): at an optimum with that active set
        this is the optimum, and for AutoDiffXd its derivative with respect to J and w."""
        side = np.asarray(active_set, dtype=np.int8)
        return kkt_tensions(J, w, side == 0, self._levels[side, self._index], self._qinv)

    def differentiable_tensions(self, J, w, result):
        """`tensions_on_active_set` on `result.active_set`; for AutoDiffXd its value is
        `result`'s tensions clipped to the bounds, so that a plant's max(T, 0) keeps the
        derivative of a cable at t_min = 0."""
        T = self.tensions_on_active_set(J, w, result.active_set)
        if T.dtype != object:
            return T
        value = np.clip(result.tensions, self.t_min, self.t_max)
        return T + (value - ExtractValue(T)[:, 0])

    def warm_start_from(self, tensions):
        """The active set of `tensions`: the cables within 1e-6 (t_max − t_min) of a bound."""
        tol = 1e-6 * (self.t_max - self.t_min)
        return (tensions <= self.t_min + tol).astype(np.int8) - (tensions >= self.t_max - tol)

    def structure(self, J, T, rtol=1e-6) -> ActiveSetStructure:
        """The optimum T's `ActiveSetStructure` for J (float): which bounds are strongly active
        and the smooth pieces of the allocation meeting there.

        Cables within `rtol` × max(1, max |T|) of a bound count as at it. With I the cables
        inside and B those at a bound, a piece holds S ⊆ B and frees F = I ∪ (B − S): it meets
        here when J_F spans the six wrench directions and some ν satisfies stationarity on F,
        J_Fᵀ ν = Q_F (T_F − T_ref,F) (the released bounds' multipliers vanish), with the held
        ones' multipliers μ_S = Q_S (T_S − T_ref,S) − J_Sᵀ ν on the right side of zero (to `rtol`
        of the scale of Q (T − T_ref)). Unless holding all of B is the strongly active, regular
        case (checked first), every subset of B is tried, fewest released first. A cable whose
        column of J is zero (a lost cable, `cable_available`) is held at its bound and never
        released: it carries nothing on either side, so it has no multiplier to vanish.
        """
        J = np.asarray(J, dtype=float)
        T = np.asarray(T, dtype=float)
        tol = rtol * max(1.0, np.abs(T).max())
        side = (T <= self.t_min + tol).astype(np.int8) - (T >= self.t_max - tol)
        g = self.weights * (T - self.t_ref)  # Q (T − T_ref) = Jᵀν + μ
        mu_tol = rtol * max(1.0, np.abs(g).max())
        scaled = J * np.sqrt(self._qinv)

        def rank(free):
            sv = np.linalg.svd(scaled[:, free], compute_uv=False) if free.any() else np.zeros(0)
            return int(np.count_nonzero(sv > 1e-9 * max(1.0, sv.max(initial=0.0))))

        def meets(free):
            if rank(free) < 6:
                return False
            nu = np.linalg.lstsq(J[:, free].T, g[free], rcond=None)[0]
            if np.abs(J[:, free].T @ nu - g[free]).max() > mu_tol:
                return False
            held = ~free
            return bool(np.all(side[held] * (g[held] - J[:, held].T @ nu) >= -mu_tol))

        inside = side == 0
        absent = ~J.any(axis=0)
        if np.count_nonzero(inside) >= 6:  # the common case first: regular, strongly active
            Si = scaled[:, inside]
            M = Si @ Si.T
            eig = np.linalg.eigvalsh(M)
            if eig[0] > 1e-18 * eig[-1]:  # singular values within 1e-9 of the largest
                nu = np.linalg.solve(J[:, inside] @ J[:, inside].T, J[:, inside] @ g[inside])
                mu = side * (g - J.T @ nu)  # on the cables inside: 0 (side 0)
                stationary = np.abs(g[inside] - J[:, inside].T @ nu).max() <= mu_tol
                if stationary and np.all(mu[~inside & ~absent] > mu_tol):
                    return ActiveSetStructure(side, 6, [side.copy()], rtol)
        r = rank(inside)
        bound = np.flatnonzero(~inside & ~absent)
        pieces = []
        for size in range(len(bound) + 1):
            for released in itertools.combinations(bound, size):
                free = inside.copy()
                free[list(released)] = True
                if meets(free):
                    pieces.append(np.where(free, 0, side).astype(np.int8))
        return ActiveSetStructure(side, r, pieces, rtol)

    # A singular system's NaN is expected and rejected; as a decorator errstate costs ~0.5 µs
    # per call, half of a `with` block.
    @np.errstate(invalid="ignore", over="ignore")
    def _active_set_solve(self, J, w, side, max_iterations=8):
        """Primal-dual active-set (PDAS) iterations from a guess `side` (+1 held at t_min, −1 at
        t_max, 0 free): the answer if they reach a point that meets every KKT condition, else
        None.

        On an active set the free cables are T = T_ref + Q⁻¹Jᵀν and the held ones sit at their
        bound T0, so J T = w gives ν from the 6 × 6 system (J Q⁻¹_f Jᵀ) ν = w − J T0, Q⁻¹_f = Q⁻¹
        on the free cables and 0 on the held ones (`kkt_tensions`). The next active set is where
        u = Q⁻¹Jᵀν lies outside [t_min − T_ref, t_max − T_ref]: on a free cable u is T − T_ref,
        on a held one u is beyond its bound exactly when the bound's multiplier
        q (T0 − T_ref − u) has the right sign. (This is Newton's method on the dual, whose
        gradient is w − J clip(T_ref + u, t_min, t_max).) When the active set repeats, every KKT
        condition but J T = w holds by construction, and that one is checked. None also when an
        iterate holds so many cables that its system is singular (where PDAS cycles;
        `_dual_active_set` does not) or after `max_iterations`.
        """
        Jq = J if self._unit_weights else J * self._qinv
        w_ref = w if self._zero_ref else w - J.dot(self.t_ref)  # w − J T_ref
        lower, upper, cache = self._lower, self._upper, self._terms
        Jt = J.T
        key = side.tobytes()
        for _ in range(max_iterations):
            T0, shift, free, regular = cache.get(key) or self._side_terms(side, key)
            if not regular:
                return None
            rhs = w_ref if shift is None else w_ref - J.dot(shift)
            M = Jq.dot(Jt) if free is None else (Jq * free).dot(Jt)
            u = _solve(M, rhs).dot(Jq)  # NaN if M is singular, rejected below
            side = (u < lower).view(np.int8) - (u > upper).view(np.int8)
            previous, key = key, side.tobytes()
            if key == previous:
                break
        else:
            return None
        T = T0 + (u if free is None else free * u)
        r = J.dot(T) - w
        residual2 = r.dot(r)
        if not residual2 <= 1e-12 * max(1.0, w.dot(w)):
            return None
        return TensionResult(T, math.sqrt(residual2), "ok", side)

    @np.errstate(invalid="ignore", over="ignore", divide="ignore")
    def _dual_active_set(self, J, w):
        """The optimum's active set by Goldfarb and Idnani's dual active-set method (Math.
        Programming 27, 1983; the algorithm inside quadprog) on the bounds, with J T = w held
        throughout; None if no tensions within the bounds balance w (or after 4 m steps).

        With bound multipliers μ (q (T − T_ref) = Jᵀν + μ), J T = w gives T = T_p + P μ with
        P = Q⁻¹ − Q⁻¹Jᵀ (J Q⁻¹ Jᵀ)⁻¹ J Q⁻¹ and T_p the equality-constrained minimum (μ = 0).
        From T_p with no cable held, each step takes the most violated bound k and moves μ_k
        (up at t_min, down at t_max) with the held cables A kept at their bounds: T moves along
        z = P e_k − P_{:A} r and μ_A along −r, r = P_AA⁻¹ P_Ak. The step ends where cable k
        reaches its bound (k joins A) or a held multiplier reaches zero (that cable leaves A and
        the step goes on). The dual objective rises with every step, so no active set repeats
        and the method ends. K = P_AA⁻¹ (zero outside A × A) is kept by rank-one updates: the
        bordered inverse when k joins (z_k = P_kk − P_kA r), the principal-submatrix inverse
        when j leaves.
        """
        m = self._m
        t_min, t_max = self.t_min, self.t_max
        Jq = J * self._qinv
        M = Jq.dot(J.T)
        T = self.t_ref + _solve(M, w - J.dot(self.t_ref)).dot(Jq)
        P = np.diag(self._qinv) - _solve(M, Jq.T).dot(Jq)  # rows of the solve: Jqᵀ M⁻¹
        if not (np.all(np.isfinite(P)) and np.all(np.isfinite(T))):  # NaN if M is singular
            return None
        tol = 1e-9 * max(1.0, np.abs(T).max())
        mu, K = np.zeros(m), np.zeros((m, m))
        side = np.zeros(m, dtype=np.int8)
        k = None  # the bound being added, s = +1 at t_min, −1 at t_max
        for _ in range(4 * m):
            if k is None:
                violation = np.maximum(t_min - T, T - t_max)
                k = int(violation.argmax())
                if not violation[k] > tol:
                    return side
                s, bound = (1, t_min[k]) if T[k] < t_min[k] else (-1, t_max[k])
            r = K.dot(P[:, k])
            z = P[:, k] - P.dot(r)
            full = s * (bound - T[k]) / z[k] if z[k] > 1e-12 * self._qinv[k] else np.inf
            falling = r * (s * side)  # rate at which side_j μ_j falls per unit step
            partial, j = np.inf, -1
            if np.count_nonzero(falling > 0):
                ratios = np.divide(side * mu, falling, out=np.full(m, np.inf), where=falling > 0)
                j = int(ratios.argmin())
                partial = ratios[j]
            step = s * min(full, partial)
            if not np.isfinite(step):
                return None
            T += step * z
            mu -= step * r
            mu[k] += step
            if full <= partial:
                v = r.copy()
                v[k] = -1.0
                K += v[:, None] * (v / z[k])
                side[k], T[k], k = s, bound, None
            else:
                K -= K[:, j, None] * (K[j] / K[j, j])
                K[j], K[:, j] = 0.0, 0.0
                side[j], mu[j] = 0, 0.0
        return None

    def solve(self, J, w, active_set=None) -> TensionResult:
        """Solve for J (6 × m) and w (6,); `active_set` is a guess to start from: the previous
        answer's `active_set` (+1 at t_min, −1 at t_max, 0 free).

        With `shortcuts`, PDAS (`_active_set_solve`) runs from the guess (or from no cable held:
        the minimum-norm solution, which is the optimum when it is within the bounds); if it
        does not converge, Goldfarb–Idnani (`_dual_active_set`) finds the active set and PDAS
        checks it. Only then does the MathematicalProgram decide.
        """
        J = np.asarray(J, dtype=float)
        w = np.asarray(w, dtype=float)
        if w.ndim != 1:
            w = w.reshape(-1)
        if self.shortcuts and J.shape == (6, self._m) and w.shape == (6,):
            side = self._all_free if active_set is None else np.asarray(active_set, dtype=np.int8)
            result = self._active_set_solve(J, w, side)
            if result is not None:
                return result
        J, w = _check(J, w)
        if self.shortcuts and J.shape[1] == self._m:
            side = self._dual_active_set(J, w)
            result = None if side is None else self._active_set_solve(J, w, side, 3)
            if result is not None:
                return result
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


class _BoundedMethod(TensionMethod):
    """What the optimisation-based methods share: bounds enforced, an infeasible request answered
    with the tensions within the bounds whose wrench is closest to w (`TensionQP`'s phase 2)."""

    enforces_bounds = True
    uses_bounds = True

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        self._closest_qp = None
        self._rtol = 1e-7

    def _infeasible(self, J, w) -> TensionResult:
        if self._closest_qp is None:
            self._closest_qp = TensionQP(self.t_min, self.t_max, self.num_cables)
        J, w = _check(J, w)
        T = self._closest_qp._closest_within_bounds(J, w, self._closest_qp._scale_for(J, w))
        return TensionResult(T.tensions, T.residual, "infeasible", T.active_set)

    def _side(self, T):
        """+1 at t_min, −1 at t_max, 0 inside (to 1e-7 × max(1, max |T|))."""
        tol = self._rtol * max(1.0, np.abs(T).max())
        return (T <= self.t_min + tol).astype(np.int8) - (T >= self.t_max - tol)

    def _finish(self, J, w, T, side) -> TensionResult:
        T = np.clip(T, self.t_min, self.t_max)
        residual = float(np.linalg.norm(J @ T - w))
        ok = residual <= 1e-6 * max(1.0, np.linalg.norm(w))
        return TensionResult(T, residual, "ok" if ok else "infeasible", side)


class _VertexMethod(_BoundedMethod):
    """An LP over (T, z), z one scalar besides the tensions (or none), solved by Clp (simplex, a
    vertex to round-off). Its tensions are piecewise linear in w (piecewise smooth in J) where
    the optimal vertex is unique and changes only where the active set does:
    `differentiable_tensions` re-solves the vertex's square system (`_vertex_system`)."""

    def _links(self, T):
        """(a, b, z_at_cap): per cable T_k = a_k + b_k z on the vertex, b_k = 0 for a cable at a
        bound (a_k the bound) or NaN for a free one; z_at_cap the value z is held at, if any."""
        raise NotImplementedError

    def _vertex_system(self, J, w, T):
        """The vertex through T re-solved for J, w of any scalar type: the free cables and z
        from J T = w; `NonSmoothAllocation` unless exactly six unknowns remain with a regular
        6 × 6 system."""
        a, b = self._links(T)
        free = np.isnan(b)
        linked = ~free & (b != 0)
        held = ~free & ~linked
        side = self._side(T)
        cols = [J[:, free]] + ([J[:, linked] @ b[linked]] if linked.any() else [])
        num = int(np.count_nonzero(free)) + bool(linked.any())
        Ev = np.column_stack([np.asarray(ExtractValue(c) if c.dtype == object else c,
                                         dtype=float).reshape(6, -1) for c in cols])
        sv = np.linalg.svd(Ev, compute_uv=False) if num else np.zeros(0)
        if num != 6 or sv.min(initial=np.inf) <= 1e-9 * sv.max(initial=1.0):
            rank = int(np.count_nonzero(sv > 1e-9 * sv.max(initial=1.0)))
            raise NonSmoothAllocation(
                f"{self.name}: the LP vertex is not unique or not regular here ({num} unknowns "
                f"of rank {rank} for the 6 equations J T = w; {int(held.sum())} cables at a "
                f"bound, {int(linked.sum())} tied to the LP's extra variable), so the "
                "allocation has no derivative", ActiveSetStructure(side, rank, [], self._rtol))
        E = np.column_stack(cols) if J.dtype == object else Ev
        rhs = w - J[:, ~free] @ a[~free]
        x = solve_any(E, rhs)
        out = np.array(a, dtype=object if object in (J.dtype, np.asarray(w).dtype) else float)
        out[free] = x[:int(np.count_nonzero(free))]
        if linked.any():
            out[linked] = out[linked] + b[linked] * x[-1]
        return out

    def differentiable_tensions(self, J, w, result):
        """The vertex's tensions for J, w of any scalar type (piecewise linear in w, constant
        active set); `NonSmoothAllocation` where the vertex is not a regular 6 × 6 system."""
        return _with_value(self._vertex_system(J, w, result.tensions), result.tensions)

    def _polished(self, J, w, T):
        """The vertex through T re-solved in float (J T = w to round-off), T if irregular."""
        try:
            return self._vertex_system(J, w, T)
        except NonSmoothAllocation:
            return T


@register
class MinMaxTension(_VertexMethod):
    """The minimum peak tension: min u s.t. J T = w, t_min ≤ T ≤ t_max, T_k ≤ u — the ∞-norm of
    the tensions as a linear program (the min-max LP of Borgstrom et al., "NIMS-PL: a
    cable-driven robot with self-calibration capabilities", IEEE T-RO 25(5), 2009; CASPR's
    "min ∞-norm" method). Built once, J and w updated per solve,
    Clp. The optimum's peak u* is unique; the tensions below it need not be (then the vertex
    Clp returns is one of many, and `differentiable_tensions` raises `NonSmoothAllocation`).
    """

    name = "min_max"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        m = self.num_cables
        prog = self._prog = MathematicalProgram()
        self._T = prog.NewContinuousVariables(m, "T")
        self._u = prog.NewContinuousVariables(1, "u")
        self._eq = prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), self._T)
        prog.AddBoundingBoxConstraint(self.t_min, self.t_max, self._T)
        prog.AddLinearConstraint(np.hstack([np.eye(m), -np.ones((m, 1))]), np.full(m, -np.inf),
                                 np.zeros(m), np.concatenate([self._T, self._u]))
        prog.AddLinearCost([1.0], 0.0, self._u)
        self._solver = ClpSolver()

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        self._eq.evaluator().UpdateCoefficients(J, w)
        answer = self._solver.Solve(self._prog)
        if not answer.is_success():
            return self._infeasible(J, w)
        T = self._polished(J, w, answer.GetSolution(self._T))
        return self._finish(J, w, T, self._side(T))

    def _links(self, T):
        side = self._side(T)
        tol = self._rtol * max(1.0, np.abs(T).max())
        a = np.where(side > 0, self.t_min, np.where(side < 0, self.t_max, 0.0))
        b = np.where(side != 0, 0.0, np.where(T >= T.max() - tol, 1.0, np.nan))
        return a, b


@register
class MaxMargin(_VertexMethod):
    """The "optimally safe" distribution: the tensions farthest from their bounds, max s s.t.
    J T = w, t_min + s ≤ T ≤ t_max − s, s ≤ `margin_cap` — the workspace LP's margin s*
    (`c4drake.feasibility.FeasibilityLP`; the tension-margin distribution of Lim et al., CASPR's
    "optimally safe" method). s* < 0: "infeasible" (closest tensions within
    the bounds). Built once, Clp. Beside the cables at t_min + s* or t_max − s* the tensions are
    not unique in general (then `differentiable_tensions` raises `NonSmoothAllocation`).
    """

    name = "max_margin"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, margin_cap=10_000.0):
        super().__init__(t_min, t_max, num_cables)
        self.margin_cap = positive_number(margin_cap, "margin_cap", "N")
        m = self.num_cables
        prog = self._prog = MathematicalProgram()
        self._T = prog.NewContinuousVariables(m, "T")
        self._s = prog.NewContinuousVariables(1, "s")
        self._eq = prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), self._T)
        eye, ones, inf = np.eye(m), np.ones((m, 1)), np.full(m, np.inf)
        prog.AddLinearConstraint(np.block([[eye, -ones], [eye, ones]]),
                                 np.concatenate([self.t_min, -inf]),
                                 np.concatenate([inf, self.t_max]),
                                 np.concatenate([self._T, self._s]))
        prog.AddBoundingBoxConstraint(-np.inf, self.margin_cap, self._s)
        prog.AddLinearCost([-1.0], 0.0, self._s)
        self._solver = ClpSolver()
        self.margin = np.nan  # s* of the last solve

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        self._eq.evaluator().UpdateCoefficients(J, w)
        answer = self._solver.Solve(self._prog)
        self.margin = float(answer.GetSolution(self._s)[0]) if answer.is_success() else -np.inf
        if self.margin < 0.0:
            return self._infeasible(J, w)
        T = self._polished(J, w, answer.GetSolution(self._T))
        return self._finish(J, w, T, self._side(T))

    def _links(self, T):
        lower, upper = T - self.t_min, self.t_max - T
        s = min(lower.min(), upper.min())
        tol = self._rtol * max(1.0, np.abs(T).max())
        b = np.where(lower <= s + tol, 1.0, np.where(upper <= s + tol, -1.0, np.nan))
        a = np.where(b > 0, self.t_min, np.where(b < 0, self.t_max, 0.0))
        if s >= self.margin_cap - tol:  # s held at its cap: those cables are fixed
            a, b = np.where(np.isnan(b), a, a + b * self.margin_cap), np.where(np.isnan(b), b, 0.0)
        return a, b


@register
class PNorm(_BoundedMethod):
    """min ‖T‖_p s.t. J T = w, t_min ≤ T ≤ t_max, for `p` 1, 2 or 4 (Gosselin and Grenier, "On
    the determination of the force distribution in overconstrained cable-driven parallel
    mechanisms", Meccanica 46, 2011: the 2-norm a QP, larger p spreading the load towards the
    peak-minimising ∞-norm, `MinMaxTension`). The norm of T itself, as in that paper (T ≥ t_min
    ≥ 0, so ‖T‖_1 = Σ T_k).

    p = 1: a linear program (Clp, built once); a vertex, piecewise linear in w, derivative as
    `MinMaxTension`'s. p = 2: `TensionQP` with T_ref = 0. p = 4: min Σ T_k⁴ by a primal-dual
    active-set iteration from the 2-norm answer's active set, each active set solved by Newton's
    method with equality constraints (`_newton_step`) to a Newton decrement below 1e-24 × Σ T⁴
    (at most 50 steps); an answer is returned when every KKT condition holds (bounds to 1e-7 ×
    max T, the held cables' multipliers of the right sign). If the iteration does not settle
    (not seen on the tests' poses) a warning is logged and the last iterate is returned, its
    status judged against the bounds. Smooth on each active set: `differentiable_tensions` is
    the implicit-function derivative on the free cables.
    """

    name = "p_norm"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, p=2):
        super().__init__(t_min, t_max, num_cables)
        if isinstance(p, bool) or p not in (1, 2, 4):
            raise InputError(f"p = {p!r}: must be 1, 2 or 4 (the norm ‖T‖_p minimised)")
        self.p = int(p)
        m = self.num_cables
        self._qp = TensionQP(self.t_min, self.t_max, m, t_ref=0.0) if p != 1 else None
        if p == 1:
            prog = self._prog = MathematicalProgram()
            self._T = prog.NewContinuousVariables(m, "T")
            self._eq = prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), self._T)
            prog.AddBoundingBoxConstraint(self.t_min, self.t_max, self._T)
            prog.AddLinearCost(np.ones(m), 0.0, self._T)
            self._solver = ClpSolver()
            self._vertex = _L1Vertex(self)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        if self.p == 2:
            return self._qp.solve(J, w, warm_start)
        J, w = _check(J, w)
        if self.p == 1:
            self._eq.evaluator().UpdateCoefficients(J, w)
            answer = self._solver.Solve(self._prog)
            if not answer.is_success():
                return self._infeasible(J, w)
            T = self._vertex._polished(J, w, answer.GetSolution(self._T))
            return self._finish(J, w, T, self._side(T))
        start = self._qp.solve(J, w, warm_start)
        if start.status == "infeasible":
            return start
        return self._quartic(J, w, start.tensions, start.active_set)

    def _quartic(self, J, w, T, side):
        """Σ T⁴ on active sets: Newton on the free cables, then bounds added or released."""
        m = self.num_cables
        side = np.asarray(side, dtype=np.int8).copy()
        for _ in range(4 * m):
            free = side == 0
            if np.count_nonzero(free) < 6:
                break
            T = np.where(side > 0, self.t_min, np.where(side < 0, self.t_max, T))
            for _ in range(50):
                Tf = T[free]
                scale = max(1.0, np.abs(Tf).max())
                h = np.maximum(12.0 * Tf ** 2, 1e-12 * scale ** 2)
                T_new, nu = _newton_step(J, w, T, free, 4.0 * Tf ** 3, h)
                step = T_new - T
                T = T_new
                if np.dot(step[free] ** 2, h) <= 1e-24 * np.sum(T ** 4):
                    break
            tol = self._rtol * max(1.0, np.abs(T).max())
            mu = 4.0 * T ** 3 + J.T @ nu  # bound multipliers on the held cables
            low, high = free & (T < self.t_min - tol), free & (T > self.t_max + tol)
            wrong = ~free & (side * mu < -self._rtol * np.abs(4.0 * T ** 3).max())
            if not (low.any() or high.any() or wrong.any()):
                return self.judged(self._finish(J, w, T, side))
            side[low], side[high] = 1, -1
            if not (low.any() or high.any()):
                side[np.flatnonzero(wrong)[np.argmin((side * mu)[wrong])]] = 0
        logging.getLogger(__name__).warning("p_norm p = 4: the active-set iteration did not "
                                            "converge; the last iterate is reported")
        return self.judged(TensionResult(T, float(np.linalg.norm(J @ T - w)), "ok", side))

    def warm_start_from(self, tensions):
        return self._qp.warm_start_from(tensions) if self._qp is not None else None

    def structure(self, J, tensions):
        return self._qp.structure(J, tensions) if self.p == 2 else None

    def differentiable_tensions(self, J, w, result):
        """p = 2: `TensionQP`'s; p = 1: the LP vertex's (`_VertexMethod`); p = 4: one Newton
        step on the free cables of `result` at its tensions, whose derivative is the
        implicit-function derivative of the optimality conditions there."""
        if self.p == 2:
            return self._qp.differentiable_tensions(J, w, result)
        if self.p == 1:
            return self._vertex.differentiable_tensions(J, w, result)
        T = result.tensions
        free = np.asarray(result.active_set) == 0
        Tf = T[free]
        T_ad, _ = _newton_step(J, w, T, free, 4.0 * Tf ** 3,
                               np.maximum(12.0 * Tf ** 2, 1e-12 * max(1.0, Tf.max()) ** 2))
        return _with_value(T_ad, T)


class _L1Vertex(_VertexMethod):
    """The 1-norm LP's vertex (no variable besides T): cables at bounds fixed, the rest free."""

    name = "p_norm"

    def __init__(self, owner):
        self.t_min, self.t_max, self.num_cables = owner.t_min, owner.t_max, owner.num_cables
        self._rtol = owner._rtol

    def _links(self, T):
        side = self._side(T)
        a = np.where(side > 0, self.t_min, np.where(side < 0, self.t_max, 0.0))
        return a, np.where(side != 0, 0.0, np.nan)


@register
class AnalyticCentre(_BoundedMethod):
    """The analytic centre of the feasible tensions: max Σ_k log(T_k − t_min) + log(t_max − T_k)
    s.t. J T = w (Boyd and Vandenberghe, Convex Optimization, 2004, §8.5.3), by Newton's method
    with equality constraints (§10.2, `_newton_step`) from the maximum-margin tensions
    (`MaxMargin`, strictly inside when s* > 0), backtracking to stay inside, until the Newton
    decrement λ² < 1e-20 (at most 100 steps). Needs a finite t_max. s* < 0: "infeasible";
    s* ≤ 1e-9 × (t_max − t_min) (no interior): the maximum-margin tensions. Smooth everywhere
    inside: `differentiable_tensions` is the implicit-function derivative of its optimality
    conditions.
    """

    name = "analytic_centre"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        if not np.all(np.isfinite(self.t_max)):
            raise InputError(f"t_max = {t_max!r}: method 'analytic_centre' needs finite upper "
                             "limits (the centre of an unbounded set does not exist)")
        self._start = MaxMargin(self.t_min, self.t_max, self.num_cables)
        self._all = np.ones(self.num_cables, dtype=bool)

    def _derivatives(self, T):
        lo, hi = T - self.t_min, self.t_max - T
        return 1.0 / hi - 1.0 / lo, 1.0 / lo ** 2 + 1.0 / hi ** 2

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        start = self._start.solve(J, w)
        if start.status == "infeasible":
            return start
        T = start.tensions
        if self._start.margin <= 1e-9 * (self.t_max - self.t_min).min():
            return start

        def barrier(T):
            return -np.sum(np.log(T - self.t_min) + np.log(self.t_max - T))

        f = barrier(T)
        for _ in range(100):
            g, h = self._derivatives(T)
            T_new, _ = _newton_step(J, w, T, self._all, g, h)
            step = T_new - T
            decrement = np.dot(step ** 2, h)
            if decrement < 1e-20:
                T = T_new
                break
            alpha = 1.0
            while True:
                trial = T + alpha * step
                inside = np.all(trial > self.t_min) and np.all(trial < self.t_max)
                if inside and barrier(trial) <= f - 0.25 * alpha * decrement:
                    break
                alpha *= 0.5
                if alpha < 1e-12:
                    break
            T = trial if inside else T
            f = barrier(T)
        return self._finish(J, w, T, np.zeros(self.num_cables, dtype=np.int8))

    def differentiable_tensions(self, J, w, result):
        """One Newton step at `result`'s tensions for J, w of any scalar type: zero in value,
        its derivative that of the centre (implicit function theorem on the optimality
        conditions g(T) + Jᵀν = 0, J T = w)."""
        g, h = self._derivatives(result.tensions)
        T, _ = _newton_step(J, w, result.tensions, self._all, g, h)
        return _with_value(T, result.tensions)


class _MidpointMethod(TensionMethod):
    """What the closed-form family shares: finite bounds and their midpoint T_m = (t_min +
    t_max) / 2, the tensions each pulls towards."""

    uses_bounds = True

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        if not np.all(np.isfinite(self.t_max)):
            raise InputError(f"t_max = {t_max!r}: method {self.name!r} needs finite upper "
                             "limits (T_m = (t_min + t_max) / 2)")
        self.t_mid = 0.5 * (self.t_min + self.t_max)
        self._ones = np.ones(self.num_cables)
        self._all = np.ones(self.num_cables, dtype=bool)


@register
class ClosedForm(_MidpointMethod):
    """T = T_m + J⁺ (w − J T_m), T_m = (t_min + t_max) / 2 (Pott, Bruckmann and Mikelsons,
    "Closed-form force distribution for parallel wire robots", Computational Kinematics, 2009):
    the tensions closest to T_m that balance w, bounds ignored. Where a tension leaves
    [t_min, t_max] the status says so ("negative" or "above_max"); the tensions are returned
    unclipped. An affine map in w, smooth in J (`kkt_tensions` with every cable free)."""

    name = "closed_form"

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        T = kkt_tensions(J, w, self._all, self.t_mid, self._ones)
        return self.judged(TensionResult(T, float(np.linalg.norm(J @ T - w)), "ok"))

    def differentiable_tensions(self, J, w, result):
        return kkt_tensions(J, w, self._all, self.t_mid, self._ones)


@register
class ImprovedClosedForm(_MidpointMethod, _BoundedMethod):
    """The improved closed form (Pott, "An improved force distribution algorithm for
    over-constrained cable-driven parallel robots", Computational Kinematics, 2014): the closed
    form (`ClosedForm`); while a tension leaves [t_min, t_max], the cable violating its bound
    most is fixed at that bound and the closed form redistributes w − J_fixed T_fixed over the
    remaining cables about their T_m. It ends with all tensions inside ("ok") or when the
    remaining cables no longer span the six wrench directions (fewer than six, or J_free of
    rank < 6): then status "infeasible" and the tensions within the bounds whose wrench is
    closest to w (`TensionQP`'s phase 2). "infeasible" here means the method found no
    distribution: with six degrees of redundancy it fails on some poses where tensions within
    the bounds exist (tests/test_tension_methods_closed_form.py measures how often). Piecewise
    smooth: `differentiable_tensions` is the closed form on the final set of fixed cables."""

    name = "improved_closed_form"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        self._index = np.arange(self.num_cables)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        side = np.zeros(self.num_cables, dtype=np.int8)
        T0 = self.t_mid.copy()
        tol = self._status_tol
        while True:
            free = side == 0
            Jf = J[:, free]
            sv = np.linalg.svd(Jf, compute_uv=False) if Jf.shape[1] >= 6 else np.zeros(1)
            if len(sv) < 6 or sv[-1] <= 1e-9 * sv[0]:
                return self._infeasible(J, w)
            T = kkt_tensions(J, w, free, T0, self._ones)
            below, above = self.t_min - T, T - self.t_max
            violation = np.where(free, np.maximum(below, above), 0.0)
            k = int(np.argmax(violation))
            if violation[k] <= tol:
                return self.judged(TensionResult(T, float(np.linalg.norm(J @ T - w)), "ok",
                                                 side))
            side[k] = 1 if below[k] > above[k] else -1
            T0[k] = self.t_min[k] if side[k] > 0 else self.t_max[k]

    def differentiable_tensions(self, J, w, result):
        side = np.asarray(result.active_set, dtype=np.int8)
        T0 = np.where(side > 0, self.t_min, np.where(side < 0, self.t_max, self.t_mid))
        return kkt_tensions(J, w, side == 0, T0, self._ones)


@register
class Dykstra(_MidpointMethod, _BoundedMethod):
    """Dykstra's alternating projections between the affine set {T : J T = w} and the box
    [t_min, t_max], started at T_m = (t_min + t_max) / 2 (Hassan and Khajepour, "Analysis of
    bounded cable tensions in cable-actuated parallel manipulators", IEEE T-RO 27(5), 2011).
    It converges to the projection of T_m onto the feasible tensions, min ‖T − T_m‖² s.t.
    J T = w, t_min ≤ T ≤ t_max (the box's correction term is kept; the affine set needs none).
    Stops when the two projections agree to `tol` × max(1, max t_max) (default 1e-9, checked
    every 10 iterations); the answer is then polished on the active set read off it (the cables
    within 1e-7 × max(1, max T) of a bound held, the others by the KKT closed form,
    `TensionQP.tensions_on_active_set`), kept if within the bounds. After `max_iterations`
    (default 20 000) without agreement — the set empty, or convergence too slow — status
    "infeasible" and the tensions within the bounds whose wrench is closest to w (`TensionQP`'s
    phase 2); an empty set thus costs the whole cap (about 90 ms at the default, against
    hundreds of microseconds to converge). Its limit is that QP's optimum (T_ref = T_m), so `structure` and
    `differentiable_tensions` are that QP's."""

    name = "dykstra"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, tol=1e-9,
                 max_iterations=20_000):
        super().__init__(t_min, t_max, num_cables)
        self.tol = positive_number(tol, "tol", "relative agreement of the two projections")
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) \
                or max_iterations < 10:
            raise InputError(f"max_iterations = {max_iterations!r}: must be an integer ≥ 10")
        self.max_iterations = int(max_iterations)
        self._qp = TensionQP(self.t_min, self.t_max, self.num_cables, t_ref=self.t_mid)
        self._scale = max(1.0, float(self.t_max.max()))

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        try:
            Jp = np.linalg.solve(J @ J.T, J).T  # J⁺ = Jᵀ (J Jᵀ)⁻¹
        except np.linalg.LinAlgError:
            return self._infeasible(J, w)
        N = np.eye(self.num_cables) - Jp @ J  # T ↦ N T + J⁺ w: the projection onto J T = w
        c = Jp @ w
        lo, hi = self.t_min, self.t_max
        x, q = self.t_mid.copy(), np.zeros(self.num_cables)
        tol = self.tol * self._scale
        for i in range(self.max_iterations):
            y = N @ x + c
            z = y + q
            x = np.clip(z, lo, hi)
            q = z - x
            if i % 10 == 9 and np.abs(x - y).max() <= tol:
                break
        else:
            return self._infeasible(J, w)
        side = self._side(x)
        T = self._qp.tensions_on_active_set(J, w, side)
        if not (np.all(T >= lo - tol) and np.all(T <= hi + tol)):
            T = x
        return self.judged(self._finish(J, w, T, side))

    def structure(self, J, tensions):
        return self._qp.structure(J, tensions)

    def differentiable_tensions(self, J, w, result):
        return self._qp.differentiable_tensions(J, w, result)


class _PunctureStructure(ActiveSetStructure):
    """`Puncture.structure`: the pieces are the cables whose bound the line from J⁺w towards
    the closed form crosses last (+1 at t_min, −1 at t_max), all zero for J⁺w itself."""

    def describe(self, names=None) -> str:
        if self.smooth:
            return ""
        names = names or [str(k + 1) for k in range(len(self.side))]
        cables = [" ".join(f"t{names[k]} at {'t_min' if piece[k] > 0 else 't_max'}"
                           for k in np.flatnonzero(piece)) or "J⁺w itself"
                  for piece in self.pieces]
        return ("the line from J⁺w towards the closed form enters the bounds where "
                f"{len(self.pieces)} pieces meet ({'; '.join(cables)}), so the puncture "
                "point has no derivative here")


@register
class Puncture(_MidpointMethod):
    """The puncture method (Müller, Reichert and Bruckmann, "Analysis of a real-time capable
    cable force computation method", Cable-Driven Parallel Robots, Springer MMS 32, 2015,
    pp. 227–238), as CASPR implements it (darwinlau/CASPR,
    src/Analysis/InverseDynamics/Solvers/ClosedForm/id_cf_pm.m, the solver type
    PUNCTURE_METHOD of IDSolverClosedForm): T_p = J⁺ w when it is within [t_min, t_max];
    otherwise, if the closed form T_cf = T_p + (I − J⁺J) T_m (`ClosedForm`) is within them,
    the point where the segment from T_p to T_cf enters the box, T = T_p + s* (T_cf − T_p),
    s* = max over the cables outside of the s at which they reach their bound — the balanced
    tensions within the bounds nearest to J⁺w on that line. Where T_cf leaves the bounds the
    method finds nothing: T_cf is returned unclipped and the status says which bound
    ("negative" or "above_max"). CASPR tests only t_min on the segment; here a cable of T_p
    above t_max bounds s* too, so an "ok" answer is always within both bounds.

    Continuous wherever T_cf stays inside (s* is a maximum of continuous ratios); it jumps
    where T_cf leaves the bounds. Piecewise smooth: on one piece the cable crossing last is
    fixed, and `differentiable_tensions` is T_p + s (T_cf − T_p) with s from that cable (or
    T_p, or T_cf where the method failed); where two cables cross last together, or T_p
    touches a bound, `structure` lists the pieces that meet (`NonSmoothAllocation` in the
    allocator system unless one is chosen). A cable whose column of J is zero (a lost cable,
    `cable_available`) carries nothing: it bounds neither the segment nor the verdict and is
    reported at t_min, as the QP holds it."""

    name = "puncture"

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        super().__init__(t_min, t_max, num_cables)
        self._zeros = np.zeros(self.num_cables)
        self._s_tol = 1e-7  # crossings of s within this of the last one meet there

    def _line(self, J, w):
        """(T_p, T_cf) = (J⁺w, T_p + (I − J⁺J) T_m) for J, w of any scalar type."""
        return (kkt_tensions(J, w, self._all, self._zeros, self._ones),
                kkt_tensions(J, w, self._all, self.t_mid, self._ones))

    def _inside(self, T, present):
        """Every cable of `present` within the bounds (to the status tolerance)."""
        tol = self._status_tol
        return bool(np.all((T >= self.t_min - tol) & (T <= self.t_max + tol) | ~present))

    def _crossings(self, T_p, T_cf, present, touch=0.0):
        """(s, side) per cable of `present`: the s at which T_p + s (T_cf − T_p) reaches the
        bound T_p is beyond (or within `touch` of: s = 0), and that bound's side (+1 t_min,
        −1 t_max, 0 for a cable inside or absent)."""
        below = present & (T_p < self.t_min + touch)
        above = present & ~below & (T_p > self.t_max - touch)
        d = T_cf - T_p
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(below, (self.t_min - T_p) / d, np.where(above, (self.t_max - T_p) / d,
                                                                 0.0))
        return np.maximum(np.nan_to_num(s), 0.0), below.astype(np.int8) - above

    def solve(self, J, w, warm_start=None) -> TensionResult:
        J, w = _check(J, w)
        T_p, T_cf = self._line(J, w)
        present = J.any(axis=0)
        side = np.zeros(self.num_cables, dtype=np.int8)
        if self._inside(T_p, present):
            T = T_p
        elif not self._inside(T_cf, present):
            T = T_cf
        else:
            s, sides = self._crossings(T_p, T_cf, present)
            k = int(np.argmax(s))
            T = T_p + s[k] * (T_cf - T_p)
            side[k] = sides[k]
        T = np.where(present, T, self.t_min)
        return self.judged(TensionResult(T, float(np.linalg.norm(J @ T - w)), "ok", side))

    def structure(self, J, tensions) -> _PunctureStructure:
        """The pieces meeting at the answer for J and w = J `tensions`: the cables whose
        crossing s is within 1e-7 of the last one's, and J⁺w itself when s* ≤ 1e-7 (a cable of
        J⁺w within 1e-7 × max(1, max |T|) of its bound counts as crossing at s = 0)."""
        J = np.asarray(J, dtype=float)
        T_p, T_cf = self._line(J, J @ np.asarray(tensions, dtype=float))
        present = J.any(axis=0)
        sv = np.linalg.svd(J, compute_uv=False)
        rank = int(np.count_nonzero(sv > 1e-9 * sv.max(initial=1.0)))
        zeros = np.zeros(self.num_cables, dtype=np.int8)
        if not self._inside(T_cf, present) and not self._inside(T_p, present):
            return _PunctureStructure(zeros, rank, [zeros], self._s_tol)
        s, sides = self._crossings(T_p, T_cf, present, 1e-7 * max(1.0, np.abs(T_p).max()))
        last = s.max(initial=0.0)
        pieces = [np.where(np.arange(self.num_cables) == k, sides, 0).astype(np.int8)
                  for k in np.flatnonzero((sides != 0) & (s >= last - self._s_tol))]
        if last <= self._s_tol:
            pieces.append(zeros)
        side = np.sum(pieces, axis=0).astype(np.int8)
        return _PunctureStructure(side, rank, pieces, self._s_tol)

    def differentiable_tensions(self, J, w, result):
        """On `result`'s piece, for J and w of any scalar type: T_cf where the method failed
        (status not "ok"), T_p where no cable crossed (`active_set` all zero), else
        T_p + s (T_cf − T_p) with s = (b_k − T_p,k) / (T_cf,k − T_p,k) for the cable k that
        crossed last at its bound b_k."""
        T_p, T_cf = self._line(J, w)
        side = (np.zeros(self.num_cables, dtype=np.int8) if result.active_set is None
                else np.asarray(result.active_set, dtype=np.int8))
        if result.status != "ok":
            return _with_value(T_cf, result.tensions)
        if not side.any():
            return _with_value(T_p, result.tensions)
        k = int(np.flatnonzero(side)[0])
        bound = self.t_min[k] if side[k] > 0 else self.t_max[k]
        s = (bound - T_p[k]) / (T_cf[k] - T_p[k])
        return _with_value(T_p + s * (T_cf - T_p), result.tensions)
