"""The static equilibrium of the end-effector on sagging cables (elastic catenaries).

The wrench the cables must supply is `c4drake.model.wrench.required_wrench` (paper eq. 3); here it
is met by catenary end forces instead of straight-cable tensions (J T = w with sag).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from c4drake.errors import InputError
from c4drake.model import catenary_kernels
from c4drake.model import sagging_kernels as kernels
from c4drake.model.catenary import CatenarySolution, family_derivatives
from c4drake.model.jit import ENABLED
from c4drake.model.rigid_body import cross_rows
from c4drake.model.tensions import TensionQP, check_bounds
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.validation import vector, vector3

@dataclasses.dataclass
class SaggingEquilibrium:
    """The static equilibrium of the end-effector on m elastic catenaries
    (`sagging_equilibrium`): per cable the unstretched length L0 (m) a winch pays out, the force
    on the end-effector (N, in {B}), the tensions at the pulley (what the winch and t_max see)
    and at the attachment (N), the sag (m); `residual` the 6 components of Σ [F_k ; r_k × F_k] − w
    (N, N·m); `status` "ok", "infeasible" (no pulley tensions in [t_min, t_max] balance w) or
    "not converged"; `catenary` the cables' `CatenarySolution` (derivatives)."""

    unstretched_lengths: np.ndarray
    forces: np.ndarray
    pulley_tensions: np.ndarray
    attachment_tensions: np.ndarray
    sag: np.ndarray
    residual: np.ndarray
    status: str
    iterations: int
    catenary: object = dataclasses.field(repr=False)
    #: H_k (N), the taut limits H_f,k (N, `taut_limit`) and each cable's lower tension bound
    #: max(t_min, T_f,k) (N); the active set (+1 at that bound, −1 at t_max) and the six
    #: multipliers of eq. 3 (what `warm_start` reuses).
    horizontal_tensions: np.ndarray = dataclasses.field(repr=False, default=None)
    taut_limits: np.ndarray = dataclasses.field(repr=False, default=None)
    slope_limits: np.ndarray = dataclasses.field(repr=False, default=None)
    least_tensions: np.ndarray = dataclasses.field(repr=False, default=None)
    active_set: np.ndarray = dataclasses.field(repr=False, default=None)
    multipliers: np.ndarray = dataclasses.field(repr=False, default=None)
    #: The pulley tensions T_f,k at the taut limits (N; what `limits_from` reuses).
    floor_tensions: np.ndarray = dataclasses.field(repr=False, default=None)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def limits(self):
        """(H_f, T_f, the slope limits) (m,) each: what `limits_from` reuses."""
        return self.taut_limits, self.floor_tensions, self.slope_limits


class _BoxLeastSquares:
    """min Σ q_k (x_k − r_k)² s.t. A x = b, lo ≤ x ≤ hi (A 6 × m), with q, r, lo, hi new at each
    call: primal-dual active-set iterations from the previous call's active set (as
    `c4drake.model.tensions.TensionQP` does with fixed bounds), else a Drake MathematicalProgram solved
    by Clarabel and refined on its active set. Returns (x, side) or None if infeasible."""

    def __init__(self, m):
        from pydrake.solvers import ClarabelSolver, MathematicalProgram
        self._prog = MathematicalProgram()
        self._x = self._prog.NewContinuousVariables(m, "x")
        self._cost = self._prog.AddQuadraticCost(np.eye(m), np.zeros(m), 0.0, self._x,
                                                 is_convex=True)
        self._eq = self._prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), self._x)
        self._box = self._prog.AddBoundingBoxConstraint(np.zeros(m), np.zeros(m), self._x)
        self._solver = ClarabelSolver()
        self.side = np.zeros(m, dtype=np.int8)
        # where the linearised request has no answer within the bounds: the closest wrench
        self._closest = MathematicalProgram()
        self._xc = self._closest.NewContinuousVariables(m, "x")
        self._closest_cost = self._closest.AddQuadraticCost(np.eye(m), np.zeros(m), 0.0,
                                                            self._xc, is_convex=True)
        self._closest_box = self._closest.AddBoundingBoxConstraint(np.zeros(m), np.zeros(m),
                                                                   self._xc)

    def closest(self, A, b, q, r, lo, hi):
        """min ‖A x − b‖² + 1e-8 Σ q (x − r)² within lo ≤ x ≤ hi: the tensions whose linearised
        wrench comes closest to b, or None."""
        scale = max(1.0, float(np.abs(r).max()), float(np.abs(b).max()))
        Q = 2.0 * (A.T @ A + 1e-8 * np.diag(q)) * scale * scale
        c = -2.0 * (A.T @ b + 1e-8 * q * r) * scale
        self._closest_cost.evaluator().UpdateCoefficients(Q, c, 0.0, is_convex=True)
        self._closest_box.evaluator().set_bounds(lo / scale, np.minimum(hi, 1e12) / scale)
        result = self._solver.Solve(self._closest)
        return scale * result.GetSolution(self._xc) if result.is_success() else None

    def _pdas(self, A, b, q, r, lo, hi, side, max_iterations=12):
        Jq = A / q
        for _ in range(max_iterations):
            free = side == 0
            x0 = np.where(side > 0, lo, np.where(side < 0, hi, r))
            if np.count_nonzero(free) < 6 or not np.all(np.isfinite(x0)):
                return None
            try:
                nu = np.linalg.solve((Jq * free) @ A.T, b - A @ x0)
            except np.linalg.LinAlgError:
                return None
            u = Jq.T @ nu
            new = (r + u < lo).astype(np.int8) - (r + u > hi)
            if np.array_equal(new, side):
                x = np.where(free, r + u, x0)
                if np.linalg.norm(A @ x - b) <= 1e-9 * max(1.0, np.linalg.norm(b)):
                    return x, side
                return None
            side = new
        return None

    def solve(self, A, b, q, r, lo, hi):
        answer = self._pdas(A, b, q, r, lo, hi, self.side)
        if answer is None:
            scale = max(1.0, float(np.abs(r).max()))
            self._cost.evaluator().UpdateCoefficients(np.diag(2 * q * scale * scale),
                                                      -2 * q * r * scale, 0.0, is_convex=True)
            self._eq.evaluator().UpdateCoefficients(A * scale, b)
            self._box.evaluator().set_bounds(lo / scale, hi / scale)
            result = self._solver.Solve(self._prog)
            if not result.is_success():
                return None
            x = scale * result.GetSolution(self._x)
            tol = 1e-7 * np.maximum(np.abs(hi - lo), 1.0)
            side = (x <= lo + tol).astype(np.int8) - (x >= hi - tol)
            answer = self._pdas(A, b, q, r, lo, hi, side, 3) or (x, side)
        self.side = answer[1]
        return answer


#: A cable counts as taut while its pulley tension rises at least this fraction as fast with its
#: horizontal tension as a straight cable's does (dT/dH ≥ γ L / l); below that it hangs.
TAUT_FRACTION = 0.5


def taut_limit(rope, start, end, fraction=TAUT_FRACTION, guess=None, rtol=1e-9,
               iterations=30, floor=None, floor_guess=None):
    """Per cable, the horizontal tension H_f (m,) below which the cable between `start` and `end`
    hangs rather than pulls (dT/dH = `fraction` × chord / horizontal span), and its pulley tension
    T_f (m,). dT/dH rises with H; H_f is bracketed on a grid of H (one stacked solve) or started
    from `guess` (a previous one), then refined by secant iterations on log H to `rtol`. With a
    `floor` height (m), H_f is raised where needed so that no cable hangs below it (from
    `floor_guess`, a previous raised H_f, if given)."""
    H, T, _ = _taut_limits(rope, start, end, fraction, guess, rtol, iterations, floor,
                           floor_guess)
    return H, T


def _taut_limits(rope, start, end, fraction=TAUT_FRACTION, guess=None, rtol=1e-9,
                 iterations=30, floor=None, floor_guess=None):
    """`taut_limit`'s (H_f, T_f) and the slope limit before any floor raised it."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    m = start.shape[0]
    d = end - start
    chord = np.linalg.norm(d, axis=1)
    target = fraction * chord / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9 * chord)

    def excess(x, guess=None):
        """dT/dH − target and T at H = exp(x), x (k, m): one solve for the k × m catenaries
        (from `guess`, their (V, L0), if given); the catenaries' (V, L0) (2, k, m); the
        solution."""
        k = x.shape[0]
        s = rope.solve_for_horizontal_tension(np.tile(start, (k, 1)), np.tile(end, (k, 1)),
                                              np.exp(x).reshape(-1), guess)
        slope = family_derivatives(s)[1].reshape(k, m)
        return slope - target, s.tension_at_end.reshape(k, m), np.stack(
            [s.vertical_force, s.unstretched_length]).reshape(2, k, m), s

    cols = np.arange(m)
    if guess is None:
        grid = np.log(rope.weight_per_length * chord) + np.linspace(np.log(0.02), np.log(20.0),
                                                                    12)[:, None]
        f, T, family, s = excess(grid)
        above = f >= 0.0
        j = np.clip(np.argmax(above, axis=0), 1, grid.shape[0] - 1)
        j = np.where(above.any(axis=0), j, grid.shape[0] - 1)
        x0, x1, f0, f1 = grid[j - 1, cols], grid[j, cols], f[j - 1, cols], f[j, cols]
        T1, last = T[j, cols], family[:, j, cols]
    else:
        x1 = np.log(np.asarray(guess, dtype=float))
        x0 = x1 + 0.02
        f, T, family, s = excess(np.stack([x1, x0]))
        f1, f0, T1, last = f[0], f[1], T[0], family[:, 0]
        j = 0
    for _ in range(iterations):  # each catenary from the last iterate's
        if np.all(np.abs(f1) <= rtol * target):
            break
        step = f1 * (x1 - x0) / np.where(f1 != f0, f1 - f0, 1.0)
        x0, f0 = x1, f1
        x1 = x1 - np.clip(step, -1.0, 1.0)
        f, T, family, s = excess(x1[None, :], last)
        f1, T1, last, j = f[0], T[0], family[:, 0], 0
    slope_limit = np.exp(x1)
    if floor is None:
        return slope_limit, T1, slope_limit
    # the catenaries at exp(x1) are the last solve's (row j of its k × m)
    heights = s.lowest_height.reshape(-1, m)[j, cols]
    H, T = _above_floor(rope, start, end, x1, T1, heights, floor, floor_guess)
    return H, T, slope_limit


def _above_floor(rope, start, end, x, T, heights, floor, guess=None, tol=1e-9, iterations=40):
    """Raise each H = exp(x) until its cable's lowest point (at exp(x): `heights`, m) is at
    least at `floor` (m): secant iterations on log H for the cables that hang below it (the
    lowest point rises with H), from `guess` (a previous raised H) where it is above exp(x)."""
    # A cable whose end is at (or below) the floor reaches it there: it may not dip more than
    # 1e-3 of its chord below that end (a floor of its own, so that the limit stays unique).
    chord = np.linalg.norm(end - start, axis=1)
    floor = np.minimum(floor, np.minimum(start[:, 2], end[:, 2]) - 1e-3 * chord)
    gap = heights - floor
    low = gap < 0.0
    if not low.any():
        return np.exp(x), T
    T = T.copy()
    a, b = start[low], end[low]
    x0 = x[low]
    if guess is not None:
        x0 = np.maximum(x0, np.log(np.asarray(guess, dtype=float)[low]))
    x1 = x0 + 0.02
    k = x0.size
    both = rope.solve_for_horizontal_tension(np.vstack([a, a]), np.vstack([b, b]),
                                             np.exp(np.concatenate([x0, x1])))
    floor = floor[low]
    g = both.lowest_height - np.concatenate([floor, floor])
    g0, g1 = g[:k], g[k:]
    last = np.stack([both.vertical_force[k:], both.unstretched_length[k:]])
    sol = None
    for _ in range(iterations):  # each catenary from the last iterate's
        if sol is not None and np.all(np.abs(g1) <= tol):
            break
        step = g1 * (x1 - x0) / np.where(g1 != g0, g1 - g0, 1.0)
        x0, g0 = x1, g1
        x1 = x1 - np.clip(step, -1.0, 1.0)
        sol = rope.solve_for_horizontal_tension(a, b, np.exp(x1), last)
        g1 = sol.lowest_height - floor
        last = np.stack([sol.vertical_force, sol.unstretched_length])
    x = x.copy()
    x[low] = x1
    T[low] = sol.tension_at_end
    return np.exp(x), T


def tension_imbalance(geometry, position, rope, tensions, wrench=None, rotation=None):
    """Σ [F_k ; r_k × F_k] − w (6,) when the cables are catenaries of `rope` carrying `tensions`
    (N, e.g. a massless method's) at their pulleys, on the taut branch; a cable cannot pull less
    than at its taut limit (`taut_limit`, floor at z = 0), where a lower tension is held."""

    p = vector3(position, "position")
    R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    start, end = geometry.attachment_points(p, R), geometry.anchor_points()
    _, least = taut_limit(rope, start, end, floor=0.0)
    held = np.maximum(np.asarray(tensions, dtype=float), least)
    forces = rope.solve(start, end, rope.unstretched_length(start, end, held)).force_on_start
    return np.concatenate([forces.sum(axis=0), cross_rows(start - p, forces).sum(axis=0)]) - w


_PROGRAMS: dict = {}
_BOUNDS: dict = {}


def _bounds(t_min, t_max, m):
    """`check_bounds`, kept for bounds given as one number each (the arrays are only read)."""
    if not (type(t_min) in (float, int) and type(t_max) in (float, int)):
        return check_bounds(t_min, t_max, m)
    key = (t_min, t_max, m)
    if key not in _BOUNDS:
        if len(_BOUNDS) >= 16:
            _BOUNDS.clear()
        _BOUNDS[key] = check_bounds(t_min, t_max, m)
    return _BOUNDS[key]


def _programs(m, t_min, t_max):
    """The massless QP and the Newton step's QP for m cables and these bounds, built once."""

    key = (m, t_min.tobytes(), t_max.tobytes())
    if key not in _PROGRAMS:
        if len(_PROGRAMS) >= 16:
            _PROGRAMS.clear()
        _PROGRAMS[key] = (TensionQP(t_min, t_max, num_cables=m), _BoxLeastSquares(m))
    return _PROGRAMS[key]


def sagging_equilibrium(geometry, position, rope, wrench=None, t_min=0.0, t_max=10_000.0,
                        rotation=None, warm_start=None, floor=0.0, tolerance=1e-10,
                        max_iterations=50, t_ref=None, limits_from=None):
    """Eq. 3 with cables that sag: the unstretched lengths for which m elastic catenaries
    (`rope`, a `c4drake.model.catenary.ElasticCatenary`) hold the end-effector at `position` (and
    `rotation`, default identity) against `wrench` w (default: the paper's 1000 N weight,
    `required_wrench(PAPER_MASS)`), Σ_k [F_k ; r_k × F_k] = w about P, with every pulley tension
    T_k in [t_min, t_max].

    Objective: as the QP for straight cables (`c4drake.model.tensions.TensionQP`), the least
    Σ_k (T_k − T_ref,k)² of the pulley tensions (`t_ref`, N, 1 or m values; default t_min),
    over taut cables: a cable may not hang so slack that
    its pulley tension rises with its pull less than half as fast as a straight cable's
    (`taut_limit`, `TAUT_FRACTION`), nor hang below `floor` (m, the frame's floor; None: no
    floor); that limit acts as a per-cable t_min. (Below it a cable's
    force swings with tiny tension changes: the massless optimum's 0 N cables sit there.)

    Method: each cable is parameterised by its horizontal tension H_k, one catenary per H_k
    (`ElasticCatenary.solve_for_horizontal_tension`); Newton–SQP steps in the pulley tensions:
    the wrench linearised in T_k, the QP with the Lagrangian's Hessian (the curvature of each
    cable's force along its family, by a forward difference in H) and the bounds, solved by active-set
    iterations; steps kept within H_k / 2 … 2 H_k. It starts from the massless QP's tensions,
    or from `warm_start` (a previous `SaggingEquilibrium`, e.g. the last point of a path).
    `limits_from`: a `SaggingEquilibrium` at this same position and rotation with this rope and
    floor (e.g. an earlier pass over the same path), or its `limits`, whose taut limits are
    taken instead of recomputed."""
    position = vector3(position, "position")
    R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    w = required_wrench(PAPER_MASS) if wrench is None else vector(
        wrench, "wrench", 6, "N and N·m", broadcast=False)
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) \
            or max_iterations < 1:
        raise InputError(f"max_iterations = {max_iterations!r}: must be a whole number ≥ 1")
    m = geometry.num_cables
    t_min, t_max = _bounds(t_min, t_max, m)
    reference = t_min if t_ref is None else vector(t_ref, "t_ref", m, "N")
    straight_qp, subproblem = _programs(m, t_min, t_max)
    attach = geometry.attachment_points(position, R)
    arms = attach - position
    pulleys = geometry.anchor_points()
    warm = warm_start if isinstance(warm_start, SaggingEquilibrium) and \
        warm_start.horizontal_tensions.shape == (m,) else None
    same = limits_from.limits if isinstance(limits_from, SaggingEquilibrium) else limits_from
    if same is not None:
        try:
            same = tuple(np.asarray(v, dtype=float) for v in same)
        except (TypeError, ValueError):
            same = ()
        if len(same) != 3 or any(v.shape != (m,) for v in same):
            raise InputError(f"limits_from = {limits_from!r}: must be a SaggingEquilibrium at "
                             f"this position, or its `limits` (three arrays of {m} values, N)")
    if ENABLED and (floor is None or np.ndim(floor) == 0):
        found = _compiled_equilibrium(geometry, position, R, rope, w, t_min, t_max, reference,
                                      straight_qp, subproblem, attach, arms, pulleys, warm,
                                      same, floor, tolerance, max_iterations)
        if found is not None:
            return found
    if same is not None:
        H_floor, T_floor, H_slope = same
    else:
        H_floor, T_floor, H_slope = _taut_limits(
            rope, attach, pulleys, floor=floor,
            guess=None if warm is None else warm.slope_limits,
            floor_guess=None if warm is None else warm.taut_limits)
    lower = np.maximum(t_min, T_floor)
    if warm is None:
        H = np.maximum(_massless_horizontal(geometry, position, R, w, straight_qp, attach,
                                            pulleys), H_floor)
        subproblem.side = np.zeros(m, dtype=np.int8)
        guess, nu = None, np.zeros(6)
    else:
        H, nu = np.maximum(warm.horizontal_tensions, H_floor), warm.multipliers
        guess = np.stack([warm.catenary.vertical_force, warm.catenary.unstretched_length])
        subproblem.side = warm.active_set.copy()
    scale = max(1.0, float(np.linalg.norm(w)))
    side, relaxed = subproblem.side, []
    both_attach, both_pulleys = np.vstack([attach, attach]), np.vstack([pulleys, pulleys])
    tangent = np.zeros((2, m))
    for iteration in range(1, max_iterations + 1):
        # the catenaries at H and at H + h (for the curvature), in one solve
        h = 1e-5 * H
        pair = None if guess is None else np.hstack([guess, guess + tangent * h])
        both = rope.solve_for_horizontal_tension(both_attach, both_pulleys,
                                                 np.concatenate([H, H + h]), pair)
        dF2, g2, dL2 = family_derivatives(both)
        F, T = both.force_on_start[:m], both.tension_at_end[:m]
        dF, g, dL = dF2[:m], g2[:m], dL2[:m]
        guess = np.stack([both.vertical_force[:m], both.unstretched_length[:m]])
        tangent = np.stack([dF[:, 2], dL])
        W = np.concatenate([F.sum(axis=0), cross_rows(arms, F).sum(axis=0)])
        A = np.vstack([dF.T, cross_rows(arms, dF).T]) / g
        d2F = (dF2[m:] - dF) / h[:, None]
        d2T = (g2[m:] - g) / h
        second = (d2F * g[:, None] - dF * d2T[:, None]) / (g ** 3)[:, None]
        curvature = np.vstack([second.T, cross_rows(arms, second).T])
        q = np.maximum(1.0 - curvature.T @ nu, 0.1)
        target = T - (T - reference) / q
        b = w - W + A @ T
        status, u, side, nu = _qp_step(subproblem, A, b, q, target, lower, t_max, T, W, w,
                                       side, nu, relaxed, tolerance, scale)
        if status is not None:
            break
        H, guess = _next_horizontal(H, u - T, g, H_floor, guess, tangent)
    else:
        status = "not converged"
    s = rope.solve_for_horizontal_tension(attach, pulleys, H, guess)
    if status == "ok" and (np.any(T < t_min - 1e-9 * scale) or np.any(T > t_max + 1e-9 * scale)):
        status = "infeasible"
    return SaggingEquilibrium(
        unstretched_lengths=s.unstretched_length, forces=F, pulley_tensions=T,
        attachment_tensions=s.tension_at_start, sag=s.sag, residual=W - w, status=status,
        iterations=iteration, catenary=s, horizontal_tensions=H, taut_limits=H_floor,
        slope_limits=H_slope,
        least_tensions=lower, active_set=side, multipliers=nu, floor_tensions=T_floor)


def _qp_step(subproblem, A, b, q, target, lower, t_max, T, W, w, side, nu, relaxed, tolerance,
             scale):
    """One Newton–SQP step's QP (`_BoxLeastSquares`) from its linearisation: (status, u, side,
    ν), status "ok" (converged), "infeasible" (no step left) or None (step to u); `relaxed`
    the wrench shortfalls of the steps so far taken towards the closest tensions."""
    answer = subproblem.solve(A, b, q, target, lower, t_max)
    if answer is None:
        # no tensions within the bounds meet the linearised request: step towards the
        # closest; infeasible once those steps stall short of w
        u = subproblem.closest(A, b, q, target, lower, t_max)
        shortfall = float(np.linalg.norm(W - w))
        relaxed.append(shortfall)
        stalled = len(relaxed) > 5 and shortfall > 0.99 * min(relaxed[:-5])
        if u is None or stalled or np.all(np.abs(u - T) <= 1e-6 * np.maximum(T, 1.0)):
            return "infeasible", u, side, nu
        return None, u, side, np.zeros(6)
    u, side = answer
    free = side == 0
    nu = np.linalg.lstsq(A[:, free].T, q[free] * (u[free] - target[free]), rcond=None)[0]
    if np.linalg.norm(W - w) <= tolerance * scale and np.all(
            np.abs(u - T) <= tolerance * np.maximum(T, 1.0)):
        return "ok", u, side, nu
    return None, u, side, nu


def _next_horizontal(H, step, g, H_floor, guess, tangent):
    """The Newton step in H for the step in T (dT/dH = g), within H / 2 … 2 H and above
    0.9 H_f, and the catenaries' (V, L0) predicted there along their family."""
    H_next = np.clip(H + step / g, np.maximum(0.5 * H, 0.9 * H_floor), 2.0 * H)
    return H_next, guess + tangent * (H_next - H)


def _massless_horizontal(geometry, position, R, w, straight_qp, attach, pulleys):
    """The massless QP's tensions' horizontal components (N): the cold start's H."""
    d = pulleys - attach
    horizontal = np.maximum(np.hypot(d[:, 0], d[:, 1]) / np.linalg.norm(d, axis=1), 1e-6)
    return straight_qp.solve(geometry.jacobian(position, R), w).tensions * horizontal


_NONE = np.empty(0)
_NO_GUESS = np.empty((0, 0))
_STATUS = {kernels.OK: "ok", kernels.INFEASIBLE: "infeasible",
           kernels.NOT_CONVERGED: "not converged"}


def _compiled_equilibrium(geometry, position, R, rope, w, t_min, t_max, reference, straight_qp,
                          subproblem, attach, arms, pulleys, warm, same, floor, tolerance,
                          max_iterations):
    """`sagging_equilibrium` by `sagging_kernels` (the taut limits, then the Newton–SQP
    iterations), the steps whose QP needs more than the active-set iterations taken here as
    the reference takes them (`_qp_step`); None where a catenary fails (the reference runs)."""
    rw, rc = rope.weight_per_length, rope.compliance
    # writable copies: the kernels are compiled for writable arrays (a read-only one, as the
    # geometry's anchor points are, would compile them all again)
    attach, pulleys = np.array(attach, dtype=float), np.array(pulleys, dtype=float)
    m = len(attach)
    if same is not None:
        H_floor, T_floor, H_slope = same
    else:
        code, H_floor, T_floor, H_slope = kernels.taut_limits(
            attach, pulleys, rw, rc, TAUT_FRACTION,
            _NONE if warm is None else warm.slope_limits, 1e-9, 30,
            math.nan if floor is None else float(floor),
            _NONE if warm is None else warm.taut_limits)
        if code != catenary_kernels.OK:
            return None
    lower = np.maximum(t_min, T_floor)
    if warm is None:
        H = np.maximum(_massless_horizontal(geometry, position, R, w, straight_qp, attach,
                                            pulleys), H_floor)
        nu, side, guess = np.zeros(6), np.zeros(m), _NO_GUESS
    else:
        H, nu = np.maximum(warm.horizontal_tensions, H_floor), warm.multipliers
        side = warm.active_set.astype(float)
        guess = warm.catenary.rows[catenary_kernels.ROW_V:catenary_kernels.ROW_L0 + 1]
    arms = np.ascontiguousarray(arms)
    tangent, first, relaxed, status = np.zeros((2, m)), 1, [], None
    scale = max(1.0, float(np.linalg.norm(w)))
    while True:
        (code, iteration, H, guess, tangent, side, nu, F, T, W, g, A, b, q, target, rows,
         vectors, sag) = kernels.equilibrium(
            attach, pulleys, arms, w, t_min, t_max, reference, rw, rc, H, nu, guess, tangent,
            side, H_floor, lower, float(tolerance), first, int(max_iterations))
        if code != kernels.QP:
            break
        subproblem.side = side.astype(np.int8)
        status, u, side, nu = _qp_step(subproblem, A, b, q, target, lower, t_max, T, W, w,
                                       subproblem.side, nu, relaxed, tolerance, scale)
        if status is not None:
            break
        H, guess = _next_horizontal(H, u - T, g, H_floor, guess, tangent)
        if iteration == max_iterations:
            status = "not converged"
            break
        first, side = iteration + 1, side.astype(float)
    if code == kernels.FALLBACK:
        return None
    if code == kernels.QP:  # the reference's step ended it
        s = rope.solve_for_horizontal_tension(attach, pulleys, H, guess)
        sag = s.sag
        if status == "ok" and (np.any(T < t_min - 1e-9 * scale) or
                               np.any(T > t_max + 1e-9 * scale)):
            status = "infeasible"
    else:
        s = CatenarySolution._from_kernel(attach, pulleys, rows[catenary_kernels.ROW_L0], rw,
                                          rc, rows, vectors)
        status = _STATUS[code]
    return SaggingEquilibrium(
        unstretched_lengths=s.unstretched_length, forces=F, pulley_tensions=T,
        attachment_tensions=s.tension_at_start, sag=sag, residual=W - w, status=status,
        iterations=iteration, catenary=s, horizontal_tensions=H, taut_limits=H_floor,
        slope_limits=H_slope, least_tensions=lower, active_set=side.astype(np.int8),
        multipliers=nu, floor_tensions=T_floor)
