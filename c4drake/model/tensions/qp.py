"""The bounded tension QP (`TensionQP`): min ‖T − t_ref‖² s.t. J T = w, t_min ≤ T ≤ t_max."""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np
from pydrake.autodiffutils import ExtractValue
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver

from c4drake.errors import InputError
from c4drake.model.tensions.base import (ActiveSetStructure, TensionMethod, TensionResult, _check,
                                         register)
from c4drake.model.tensions.kernels import _solve, kkt_tensions, nnls_solution
from c4drake.validation import one_of, vector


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
