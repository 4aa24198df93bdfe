"""Tension methods from the literature: the optimisation-based min-max, max-margin, p-norms and
analytic centre, and the closed-form family (closed form, improved closed form, Dykstra,
puncture)."""

from __future__ import annotations

import logging

import numpy as np
from pydrake.autodiffutils import ExtractValue
from pydrake.solvers import ClpSolver, MathematicalProgram

from c4drake.errors import InputError
from c4drake.model.tensions.base import (ActiveSetStructure, NonSmoothAllocation, TensionMethod,
                                         TensionResult, _check, register)
from c4drake.model.tensions.kernels import _newton_step, _with_value, kkt_tensions, solve_any
from c4drake.model.tensions.qp import TensionQP
from c4drake.validation import positive_number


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
    (`c4drake.model.feasibility.FeasibilityLP`; the tension-margin distribution of Lim et al., CASPR's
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
