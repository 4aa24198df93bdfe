"""TensionAllocator: cable tensions and actuator torques for a desired wrench (paper eq. 3–8).

The controller asks for the wrench w that the cables must supply (J T = w, eq. 3); this system
distributes it over the twelve cables with one of the methods of `c4drake.tensions` and outputs
the tensions T, the actuator torques τ = r T (eq. 5) and an integer allocation status.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.common.value import AbstractValue
from pydrake.solvers import ClpSolver, MathematicalProgram
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.geometry import cyclic_rows, structure_matrix, structure_matrix_at, unit_vectors
from c4drake.rigid_body import cross3, rotation_matrix, rotation_rows
from c4drake.statics import gravity_vector
from c4drake.tensions import (STATUS_CODES, NonSmoothAllocation, TensionQP, TensionResult,
                              homogeneous_solution, kkt_tensions, nnls_solution,
                              particular_solution, solve_any, specified_values_solution)
from c4drake.validation import one_of, positive_number

#: The allocation methods: the bounded QP (default) and the paper's section 2.2 methods.
METHODS = ("qp", "particular", "homogeneous", "nnls", "specified_values")
#: What the QP does with a wrench no tensions within the bounds can supply.
SATURATIONS = ("scale", "closest")

#: `allocation_status` output codes ↔ `TensionResult.status` strings (`c4drake.tensions`).
STATUS_NAMES = tuple(sorted(STATUS_CODES, key=STATUS_CODES.get))
_INFEASIBLE = float(STATUS_CODES["infeasible"])


class WrenchScaling:
    """Direction-preserving saturation: the largest s ∈ [0, 1] for which w_0 + s (w − w_0) is
    feasible, J T = w_0 + s (w − w_0) with t_min ≤ T ≤ t_max (a linear program built once).

    w_0 is the static wrench that holds the end-effector still (the right-hand side of eq. 3
    with W_R = 0); scaling the controller's correction w − w_0 towards it keeps gravity
    compensated and the commanded force-to-moment ratio, where the least-squares closest wrench
    trades the moments (N·m) against the forces (N) and can tumble the end-effector.
    """

    def __init__(self, t_min, t_max, num_cables=12):
        m = num_cables
        self._prog = MathematicalProgram()
        self._x = self._prog.NewContinuousVariables(m + 1, "T_s")
        self._prog.AddLinearCost(np.r_[np.zeros(m), -1.0], 0.0, self._x)
        self._eq = self._prog.AddLinearEqualityConstraint(np.zeros((6, m + 1)), np.zeros(6),
                                                          self._x)
        self._prog.AddBoundingBoxConstraint(np.r_[np.full(m, t_min), 0.0],
                                            np.r_[np.full(m, t_max), 1.0], self._x)
        self._A = np.zeros((6, m + 1))
        self._solver = ClpSolver()

    def scale(self, J, w0, w):
        """s* (None when even w_0 is infeasible)."""
        d = w - w0
        self._A[:, :-1] = J
        self._A[:, -1] = -d
        self._eq.evaluator().UpdateCoefficients(self._A, w0)
        answer = self._solver.Solve(self._prog)
        return float(answer.GetSolution(self._x)[-1]) if answer.is_success() else None


class _Allocation:
    """One allocation: tensions, status code and the QP's active set (the next warm start)."""

    __slots__ = ("tensions", "status", "active_set", "inputs")

    def __init__(self, num_cables):
        self.tensions = np.zeros(num_cables)
        self.status = 0.0
        self.active_set = None
        self.inputs = None  # the bytes of the inputs this allocation was computed for


@TemplateSystem.define("TensionAllocator_", T_list=(float, AutoDiffXd))
def TensionAllocator_(T):

    class Impl(LeafSystem_[T]):
        """Distributes a desired wrench over the cables (eq. 3, 6–8 or a bounded QP).

        Inputs: `desired_wrench` (6) — w, the wrench [F; M] about P the cables must supply —,
        `ee_state` (12) — [p, roll-pitch-yaw, v, ω] of the end-effector (only the pose is
        used, to build J, eq. 4) — and, optional, `cable_available` (m): 0 for a cable known to
        be lost (`CableFaults`), whose column of J is removed (set to zero) and whose tension is
        0, so that the remaining cables supply w on their own (infeasible where they cannot).
        Outputs: `cable_tensions` (12), `actuator_torques` (12, τ = r T, eq. 5) and
        `allocation_status` (1): the integer code of the allocation's status, 0 "ok",
        1 "negative", 2 "above_max", 3 "infeasible" (`STATUS_NAMES[code]`).
        A request no tensions within [t_min, t_max] can supply gets status "infeasible" and
        tensions within the bounds: with `saturation` "closest" (default) the least-squares closest
        wrench (`TensionQP`'s phase 2, also the fallback when w_0 itself is infeasible), with
        "scale" those of the largest feasible step w_0 + s (w − w_0) from the static wrench w_0
        (`WrenchScaling`; needs the end-effector `mass` and its `cg_offset` in its frame).

        `method`: "qp" (`TensionQP`, min ‖T − T_ref‖² s.t. J T = w, t_min ≤ T ≤ t_max),
        "particular" (eq. 6 first term, eq. 7), "homogeneous" (eq. 6 with `null_vector`),
        "nnls" (section 2.2.2) or "specified_values" (eq. 8 with `lower_tensions`). The paper's
        methods do not enforce the bounds; their status reports tensions outside
        [t_min, t_max].

        `period` = 0: the allocation is a continuous function of the inputs, computed once per
        context into a cache entry; the QP's last active set stays in that cache entry (part of
        the context) as the next warm start. `period` > 0: sampled control, a zero-order hold
        — the inputs (and so the controller feeding `desired_wrench`) are sampled every
        `period` seconds by a periodic discrete update (and once at initialisation); the
        discrete state [T (12), status (1)] is the held output and its active bounds the warm
        start. Either way the QP optimum is unique, so the warm start changes only the time
        taken, not the answer. The hold is this system's own discrete state rather than a
        `ZeroOrderHold` on the tensions: the allocation runs once per sample, not at every
        integrator stage. Drake's `Linearize` refuses any diagram with both continuous and
        discrete state (a `SystemExit`, with or without `ZeroOrderHold`), so a sampled loop is
        linearised from the period = 0 subsystems: the plant's (A, B) discretised over the
        period, Φ = e^{A P}, Γ = ∫₀ᴾ e^{A s} ds B, closed with the allocator's feedthrough.

        AutoDiffXd (for `Linearize`): the allocation is solved in float at the inputs' values,
        then re-evaluated on AutoDiffXd with its active set held fixed (`differentiable_tensions`):
        for the QP the closed form of its KKT system, T_free = T_ref + Q⁻¹ J_fᵀ ν,
        ν = (J_f Q⁻¹ J_fᵀ)⁻¹ (w − J T_fixed), whose derivative is that of the QP wherever the
        active set does not change; for the paper's methods their own closed forms. A saturated
        ("infeasible") allocation has no such derivative and raises. The QP is differentiated on
        its strongly active set (`TensionQP.structure`: bounds whose multipliers vanish released);
        where the optimum is degenerate — several smooth pieces of the allocation meet there, e.g.
        fewer than six free cables spanning the wrench space — the allocation has no derivative
        and `NonSmoothAllocation` is raised, unless the abstract parameter
        `derivative_active_set` (`set_derivative_active_set`) names the piece to differentiate
        (one of `structure.pieces`). The derivative's value is the optimum's tensions clipped to
        the bounds, so that a plant's max(T, 0) keeps the derivative of a cable at t_min = 0.
        """

        def _construct(self, geometry, method="qp", t_min=0.0, t_max=10_000.0, reel_radius=0.1,
                       period=0.0, t_ref=None, weights=None, null_vector=None,
                       lower_tensions=None, saturation="closest", mass=None,
                       cg_offset=(0.0, 0.0, 0.0), converter=None):
            LeafSystem_[T].__init__(self, converter)
            one_of(method, "method", METHODS)
            one_of(saturation, "saturation", SATURATIONS)
            if saturation == "scale" and method == "qp" and not (
                    mass is not None and np.isfinite(mass) and mass > 0):
                raise InputError(f"mass = {mass!r}: saturation 'scale' needs the end-effector "
                                 "mass (kg) for the static wrench it scales towards")
            positive_number(reel_radius, "reel_radius", "m")
            if not (np.isfinite(period) and period >= 0):
                raise InputError(f"period = {period!r}: must be 0 (continuous) or a positive "
                                 "sampling period (s)")
            if not (np.isfinite(t_min) and 0.0 <= t_min < t_max):
                raise InputError(f"t_min = {t_min!r}, t_max = {t_max!r}: need "
                                 "0 ≤ t_min < t_max (N)")
            if method == "homogeneous" and null_vector is None:
                raise InputError("method 'homogeneous' needs null_vector (the paper's {w}, eq. 6)")
            if method == "specified_values" and lower_tensions is None:
                raise InputError("method 'specified_values' needs lower_tensions (t_5 … t_8, "
                                 "eq. 8)")
            self._args = dict(geometry=geometry, method=method, t_min=t_min, t_max=t_max,
                              reel_radius=reel_radius, period=period, t_ref=t_ref,
                              weights=weights, null_vector=null_vector,
                              lower_tensions=lower_tensions, saturation=saturation, mass=mass,
                              cg_offset=cg_offset)
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._cable_names = list(geometry.cable_names)
            self._body = np.array(geometry.body_points(), dtype=float)
            self._anchors5 = cyclic_rows(self._anchors)
            self._body_t = np.ascontiguousarray(self._body.T)
            m = self._num_cables = len(self._body)
            self._method = method
            self._t_min, self._t_max = float(t_min), float(t_max)
            self._reel_radius = float(reel_radius)
            self._null_vector = None if null_vector is None else np.asarray(null_vector, float)
            self._lower_tensions = (None if lower_tensions is None
                                    else np.asarray(lower_tensions, float))
            self._qp = (TensionQP(t_min, t_max, t_ref, weights, num_cables=m)
                        if method == "qp" else None)
            self._scaling = (WrenchScaling(t_min, t_max, m)
                             if method == "qp" and saturation == "scale" else None)
            if self._scaling is not None:
                self._weight = float(mass) * gravity_vector()
                self._cg_offset = np.asarray(cg_offset, dtype=float).reshape(3)

            self._piece = self.DeclareAbstractParameter(AbstractValue.Make(np.zeros(0, np.int8)))
            self._desired_wrench = self.DeclareVectorInputPort("desired_wrench", 6)
            self._ee_state = self.DeclareVectorInputPort("ee_state", 12)
            self._available = self.DeclareVectorInputPort("cable_available", m)
            if period > 0:
                self._held = self.DeclareDiscreteState(m + 1)
                self.DeclareInitializationDiscreteUpdateEvent(self._sample)
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
                source = self.xd_ticket()
                self._read = self._read_held
            else:
                self._cache = self.DeclareCacheEntry(
                    "allocation", ValueProducer(allocate=lambda: AbstractValue.Make(
                        _Allocation(m)), calc=self._calc_allocation),
                    {self.all_input_ports_ticket()})
                source = self._cache.ticket()
                self._read = self._read_cache
            self.DeclareVectorOutputPort("cable_tensions", m, self._calc_tensions, {source})
            self.DeclareVectorOutputPort("actuator_torques", m, self._calc_torques, {source})
            self.DeclareVectorOutputPort("allocation_status", 1, self._calc_status, {source})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter, **other._args)

        @property
        def method(self) -> str:
            return self._method

        @property
        def period(self) -> float:
            return self._args["period"]

        @property
        def tension_limits(self) -> tuple[float, float]:
            """(t_min, t_max), N."""
            return self._t_min, self._t_max

        def structure(self, ee_state, w):
            """The QP optimum's `ActiveSetStructure` (`TensionQP.structure`) for float inputs;
            None for the paper's methods, smooth wherever they are defined."""
            if self._qp is None:
                return None
            J = self.jacobian(ee_state)
            return self._qp.structure(J, self.allocate(J, w).tensions)

        def jacobian(self, ee_state, R=None):
            """J at the pose in `ee_state` (eq. 4), 6 × m."""
            if np.asarray(ee_state).dtype != object and (R is None or R.dtype != object):
                x = np.asarray(ee_state, dtype=float).tolist()
                rows = (rotation_rows(*x[3:6]) if R is None
                        else tuple(np.asarray(R, dtype=float).reshape(9).tolist()))
                return structure_matrix_at(self._anchors5, self._body_t, x[:3], rows)
            R = rotation_matrix(ee_state[3:6]) if R is None else R
            r = self._body @ R.T
            unit, _ = unit_vectors(self._anchors, ee_state[:3] + r)
            return structure_matrix(unit, r)

        def set_derivative_active_set(self, context, active_set=None) -> None:
            """The QP piece (+1 at t_min, −1 at t_max, 0 free) AutoDiffXd differentiates in
            `context` (this system's); None: the strongly active set, or `NonSmoothAllocation`
            where the optimum is degenerate."""
            value = (np.zeros(0, np.int8) if active_set is None
                     else np.asarray(active_set, dtype=np.int8).copy())
            context.get_mutable_abstract_parameter(self._piece).set_value(value)

        def _derivative_piece(self, context, J, result, pose):
            """The active set to differentiate the QP's `result` on (see the class docstring)."""
            piece = context.get_abstract_parameter(self._piece).get_value()
            if len(piece):
                return piece
            structure = self._qp.structure(J, result.tensions)
            if not structure.smooth:
                raise NonSmoothAllocation(
                    f"TensionAllocator: the allocation has no derivative at ee_state "
                    f"{np.round(pose, 6).tolist()}: "
                    f"{structure.describe(self._cable_names)}", structure)
            return structure.pieces[0]

        def static_wrench(self, R):
            """w_0 = −[m g ; (R c) × m g], the wrench that holds the end-effector still (eq. 3)."""
            c = R @ self._cg_offset
            return -np.concatenate([self._weight, cross3(c, self._weight)])

        def allocate(self, J, w, active_set=None, R=None, infeasible_before=False):
            """The `TensionResult` of the chosen method for J T = w, status against the bounds.

            An infeasible w under saturation "scale" gets the tensions for the feasible
            w_0 + s* (w − w_0) (`WrenchScaling`, R the orientation for w_0), status "infeasible".
            `active_set` and `infeasible_before` are the warm start: the previous allocation's
            active set and whether it was infeasible (then the scaling is tried first).
            """
            if self._method == "qp":
                if self._scaling is None or not infeasible_before:
                    result = self._qp.solve(J, w, active_set)
                    if result.status != "infeasible" or self._scaling is None:
                        return result
                w0 = self.static_wrench(np.eye(3) if R is None else R)
                s = self._scaling.scale(J, w0, w)
                if s is None or s >= 1.0 - 1e-6:  # w_0 infeasible, or w (nearly) feasible
                    return self._qp.solve(J, w, active_set)
                scaled = self._qp.solve(J, w0 + (1.0 - 1e-9) * s * (w - w0), active_set)
                if scaled.status == "infeasible":
                    return self._qp.solve(J, w, active_set)
                T_ = scaled.tensions
                return TensionResult(T_, float(np.linalg.norm(J @ T_ - w)), "infeasible",
                                     scaled.active_set)
            if self._method == "particular":
                result = particular_solution(J, w)
            elif self._method == "homogeneous":
                result = homogeneous_solution(J, w, self._null_vector)
            elif self._method == "nnls":
                result = nnls_solution(J, w)
            else:
                result = specified_values_solution(J, w, self._lower_tensions)
            if result.status != "infeasible":
                tol = 1e-9 * max(1.0, self._t_max)
                T_ = result.tensions
                result.status = ("negative" if np.any(T_ < self._t_min - tol) else
                                 "above_max" if np.any(T_ > self._t_max + tol) else "ok")
            return result

        def differentiable_tensions(self, J, w, result):
            """`result` (the allocation for the values of J and w) re-evaluated for J and w of
            any scalar type on its active set: the QP's `tensions_on_active_set`, eq. 6–8 in
            closed form (`kkt_tensions`), NNLS as least squares on its positive cables (minimum
            norm when more than six are positive)."""
            m = self._num_cables
            ones = np.ones(m)
            if self._method == "qp":
                return self._qp.tensions_on_active_set(J, w, result.active_set)
            if self._method == "particular":
                return kkt_tensions(J, w, np.ones(m, bool), np.zeros(m), ones)
            if self._method == "homogeneous":
                return kkt_tensions(J, w, np.ones(m, bool),
                                    np.broadcast_to(self._null_vector, (m,)), ones)
            if self._method == "specified_values":
                lower = np.broadcast_to(self._lower_tensions, (m - 8,))
                return kkt_tensions(J, w, np.arange(m) < 8, np.r_[np.zeros(8), lower], ones)
            positive = result.tensions > 0.0
            if positive.sum() > J.shape[0]:  # Lawson–Hanson's minimum-norm least squares
                return kkt_tensions(J, w, positive, np.zeros(m), ones)
            Jp = J[:, positive]
            T_ = np.zeros(m, dtype=object)
            T_[:] = 0.0
            T_[positive] = solve_any(Jp.T @ Jp, Jp.T @ w)
            return T_

        def _allocate_inputs(self, context, active_set, infeasible_before, x=None, w=None):
            x = self._ee_state.Eval(context) if x is None else x
            w = self._desired_wrench.Eval(context) if w is None else w
            xv, wv = (x, w) if T is float else (ExtractValue(x)[:, 0], ExtractValue(w)[:, 0])
            # A sum is finite only if every entry is (∞ − ∞ and NaN give NaN).
            if not (math.isfinite(xv.sum()) and math.isfinite(wv.sum())):
                raise RuntimeError(f"TensionAllocator at t = {context.get_time()} s: non-finite "
                                   f"input (ee_state {xv}, desired_wrench {wv})")
            pose = xv.tolist()
            rows = rotation_rows(*pose[3:6])
            R = np.array(rows).reshape(3, 3)
            J = structure_matrix_at(self._anchors5, self._body_t, pose[:3], rows)
            lost = self._lost_cables(context)
            if lost is not None:
                J[:, lost] = 0.0
            result = self.allocate(J, wv, active_set, R, infeasible_before)
            if lost is not None:
                result.tensions = np.where(lost, 0.0, result.tensions)
            if T is float:
                return result
            if result.status == "infeasible":
                raise RuntimeError(
                    f"TensionAllocator at ee_state {np.round(xv[:6], 6).tolist()}: the "
                    f"allocation is saturated "
                    f"(no tensions within [{self._t_min}, {self._t_max}] N supply "
                    f"{wv.tolist()}), so it has no derivative")
            if self._method != "qp":
                result.tensions = self.differentiable_tensions(self.jacobian(x), w, result)
                return result
            result.active_set = self._derivative_piece(context, J, result, xv[:6])
            tensions = self.differentiable_tensions(self.jacobian(x), w, result)
            value = np.clip(result.tensions, self._t_min, self._t_max)
            result.tensions = tensions + (value - ExtractValue(tensions)[:, 0])
            return result

        def _lost_cables(self, context):
            """Mask of the cables `cable_available` reports lost (0), or None for none."""
            if not self._available.HasValue(context):
                return None
            available = self._available.Eval(context)
            if T is not float:
                available = ExtractValue(available)[:, 0]
            lost = available < 0.5
            return lost if lost.any() else None

        def _calc_allocation(self, context, value):
            """The allocation for the current inputs. Drake recomputes this cache entry
            whenever the state changes, also when the values stay the same (the integrator's
            first stage at the state just published): the allocation is a function of the
            inputs alone, so for bit-identical inputs the one held is kept."""
            allocation = value.get_mutable_value()
            x, w = self._ee_state.Eval(context), self._desired_wrench.Eval(context)
            inputs = None
            if T is float:
                inputs = x.tobytes() + w.tobytes() + (
                    self._available.Eval(context).tobytes()
                    if self._available.HasValue(context) else b"")
                if inputs == allocation.inputs:
                    return
            result = self._allocate_inputs(context, allocation.active_set,
                                           allocation.status == _INFEASIBLE, x, w)
            allocation.inputs = inputs
            allocation.tensions = result.tensions
            allocation.status = float(STATUS_CODES[result.status])
            allocation.active_set = result.active_set

        def _sample(self, context, discrete_state):
            held = context.get_discrete_state(self._held).CopyToVector()
            if T is not float:
                held = ExtractValue(held)[:, 0]
            if self._method == "qp":
                tol = 1e-6 * (self._t_max - self._t_min)
                T_ = held[:-1]
                active_set = ((T_ <= self._t_min + tol).astype(np.int8)
                              - (T_ >= self._t_max - tol))
            else:
                active_set = None
            result = self._allocate_inputs(context, active_set, held[-1] == _INFEASIBLE)
            discrete_state.set_value(
                self._held, np.append(result.tensions, float(STATUS_CODES[result.status])))

        def _read_cache(self, context):
            allocation = self._cache.Eval(context)
            return allocation.tensions, allocation.status

        def _read_held(self, context):
            held = context.get_discrete_state(self._held).CopyToVector()
            return held[:-1], held[-1]

        def _calc_tensions(self, context, output):
            output.SetFromVector(self._read(context)[0])

        def _calc_torques(self, context, output):
            output.SetFromVector(self._reel_radius * self._read(context)[0])

        def _calc_status(self, context, output):
            output.SetAtIndex(0, self._read(context)[1])

    return Impl


TensionAllocator = TensionAllocator_[None]
