"""TensionAllocator: cable tensions and actuator torques for a desired wrench (paper eq. 3–8).

The controller asks for the wrench w that the cables must supply (J T = w, eq. 3); this system
distributes it over the cables with one `TensionMethod` of `c4drake.model.tensions`, saturated by
`c4drake.model.allocation.Allocator`, and outputs the tensions T, the actuator torques τ = r T (eq. 5)
and an integer allocation status.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError, SaturatedAllocation
from c4drake.model.allocation import DEFAULT_SATURATION, Allocator
from c4drake.model.geometry import cyclic_rows, structure_matrix, structure_matrix_at, unit_vectors
from c4drake.model.jit import ENABLED as JIT_ENABLED
from c4drake.model.rigid_body import ORIENTATION, POSITION, rotation_matrix, rotation_rows
from c4drake.model.tensions import (STATUS_CODES, NonSmoothAllocation, TensionMethod, TensionQP,
                                    get_method, method_options)
from c4drake.model.tensions.compiled import pack_parameters, qp_at_pose
from c4drake.validation import positive_number

_INFEASIBLE = float(STATUS_CODES["infeasible"])


class _Allocation:
    """One allocation: tensions, status code and the active set (the method's next warm
    start)."""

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
        tensions within the bounds: with `saturation` "scale" (default) those of the largest
        feasible step w_0 + s (w − w_0) from the static wrench w_0 (`WrenchScaling`; needs the
        end-effector `mass` and its `cg_offset` in its frame), with "closest" the least-squares
        closest wrench (`TensionQP`'s phase 2, also the fallback when w_0 itself is infeasible).

        `method`: a name registered in `c4drake.model.tensions.METHODS` — "qp" (`TensionQP`,
        min ‖T − T_ref‖² s.t. J T = w, t_min ≤ T ≤ t_max), "particular" (eq. 6 first term,
        eq. 7), "homogeneous" (eq. 6 with `null_vector`), "nnls" (section 2.2.2) or
        "specified_values" (eq. 8 with `lower_tensions`) —, configured with `t_min`, `t_max`,
        the geometry's cable count and those of `t_ref`, `weights`, `null_vector` and
        `lower_tensions` that it takes; or a `TensionMethod` instance, used as it is (its own
        bounds and options). The paper's methods do not enforce the bounds; their status reports
        tensions outside [t_min, t_max].

        `period` = 0: the allocation is a continuous function of the inputs, computed once per
        context into a cache entry; the QP's last active set stays in that cache entry (part of
        the context) as the next warm start. `period` > 0: sampled control, a zero-order hold
        — the inputs (and so the controller feeding `desired_wrench`) are sampled every
        `period` seconds by a periodic discrete update (and once at initialisation); the
        discrete state [T (12), status (1)] is the held output and its active bounds the warm
        start (T and τ = r T are also held in groups of their own, which the tension and torque
        ports output without a Python call). Either way the QP optimum is unique, so the warm
        start changes only the time taken, not the answer. The hold is this system's own
        discrete state rather than a `ZeroOrderHold` on the tensions: the allocation runs once
        per sample, not at every integrator stage; the controller, direct-feedthrough, is
        evaluated inside this update, at the sample's instant, on the state sampled then (no
        delay). Drake's `Linearize` refuses any diagram with both continuous and
        discrete state (a `SystemExit`, with or without `ZeroOrderHold`), so a sampled loop is
        linearised from the period = 0 subsystems: the plant's (A, B) discretised over the
        period, Φ = e^{A P}, Γ = ∫₀ᴾ e^{A s} ds B, closed with the allocator's feedthrough.

        AutoDiffXd (for `Linearize`): the allocation is solved in float at the inputs' values,
        then re-evaluated on AutoDiffXd with its active set held fixed (the method's
        `differentiable_tensions`): for the QP the closed form of its KKT system,
        T_free = T_ref + Q⁻¹ J_fᵀ ν, ν = (J_f Q⁻¹ J_fᵀ)⁻¹ (w − J T_fixed), whose derivative is
        that of the QP wherever the active set does not change; for the paper's methods their
        own closed forms. A saturated ("infeasible") allocation has no such derivative and
        raises. A method with a `structure` (the QP's: bounds whose multipliers vanish released)
        is differentiated on its strongly active set; where the optimum is degenerate — several
        smooth pieces of the allocation meet there, e.g. fewer than six free cables spanning the
        wrench space — the allocation has no derivative and `NonSmoothAllocation` is raised,
        unless the abstract parameter `derivative_active_set` (`set_derivative_active_set`)
        names the piece to differentiate (one of `structure.pieces`).
        """

        def _construct(self, geometry, method="qp", t_min=0.0, t_max=10_000.0, reel_radius=0.1,
                       period=0.0, t_ref=None, weights=None, null_vector=None,
                       lower_tensions=None, saturation=DEFAULT_SATURATION, mass=None,
                       cg_offset=(0.0, 0.0, 0.0), converter=None):
            LeafSystem_[T].__init__(self, converter)
            positive_number(reel_radius, "reel_radius", "m")
            if not (np.isfinite(period) and period >= 0):
                raise InputError(f"period = {period!r}: must be 0 (continuous) or a positive "
                                 "sampling period (s)")
            m = geometry.num_cables
            if isinstance(method, TensionMethod):
                if method.num_cables != m:
                    raise InputError(f"method = {method.name!r}: configured for "
                                     f"{method.num_cables} cables, the geometry has {m}")
                tension_method = method
            else:
                options = dict(t_ref=t_ref, weights=weights, null_vector=null_vector,
                               lower_tensions=lower_tensions)
                takes = method_options(method)
                tension_method = get_method(method, t_min=t_min, t_max=t_max, num_cables=m,
                                            **{k: v for k, v in options.items() if k in takes})
            self._args = dict(geometry=geometry, method=method, t_min=t_min, t_max=t_max,
                              reel_radius=reel_radius, period=period, t_ref=t_ref,
                              weights=weights, null_vector=null_vector,
                              lower_tensions=lower_tensions, saturation=saturation, mass=mass,
                              cg_offset=cg_offset)
            self._allocator = Allocator(tension_method, saturation, mass, cg_offset)
            self._method = tension_method
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._cable_names = list(geometry.cable_names)
            self._body = np.array(geometry.body_points(), dtype=float)
            self._anchors5 = cyclic_rows(self._anchors)
            self._body_t = np.ascontiguousarray(self._body.T)
            self._t_min = float(tension_method.t_min.min())
            self._t_max = float(tension_method.t_max.max())
            self._reel_radius = float(reel_radius)
            # The compiled sample (`_fast_sample`): the QP's active-set iteration at the pose.
            self._compiled = None
            if (T is float and JIT_ENABLED and period > 0 and type(tension_method) is TensionQP
                    and tension_method.shortcuts):
                self._compiled = pack_parameters(self._anchors5, self._body_t,
                                                 tension_method.t_min, tension_method.t_max,
                                                 tension_method.t_ref,
                                                 1.0 / tension_method.weights)
                # [T, status, τ = r T] of a sample, and its views that `_hold` writes.
                self._sampled = np.zeros(2 * m + 1)
                self._sampled_views = (self._sampled[:m + 1], self._sampled[:m],
                                       self._sampled[m + 1:])

            self._piece = self.DeclareAbstractParameter(AbstractValue.Make(np.zeros(0, np.int8)))
            self._desired_wrench = self.DeclareVectorInputPort("desired_wrench", 6)
            self._ee_state = self.DeclareVectorInputPort("ee_state", 12)
            self._available = self.DeclareVectorInputPort("cable_available", m)
            if period > 0:
                self._held = self.DeclareDiscreteState(m + 1)
                self._held_tensions = self.DeclareDiscreteState(m)
                self._held_torques = self.DeclareDiscreteState(m)
                self.DeclareInitializationDiscreteUpdateEvent(self._sample)
                self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._sample)
                self.DeclareStateOutputPort("cable_tensions", self._held_tensions)
                self.DeclareStateOutputPort("actuator_torques", self._held_torques)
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
                self.DeclareVectorOutputPort("actuator_torques", m, self._calc_torques,
                                             {source})
            self.DeclareVectorOutputPort("allocation_status", 1, self._calc_status, {source})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter, **other._args)

        @property
        def method(self) -> str:
            """The name of the tension method (`tension_method.name`)."""
            return self._method.name

        @property
        def tension_method(self) -> TensionMethod:
            return self._method

        @property
        def period(self) -> float:
            return self._args["period"]

        @property
        def tension_limits(self) -> tuple[float, float]:
            """(t_min, t_max), N (the lowest t_min and highest t_max of per-cable bounds)."""
            return self._t_min, self._t_max

        def structure(self, ee_state, w):
            """The method's `structure` at the allocation for float inputs: the QP optimum's
            `ActiveSetStructure`; None for the paper's methods, smooth wherever defined."""
            J = self.jacobian(ee_state)
            return self._method.structure(J, self.allocate(J, w).tensions)

        def jacobian(self, ee_state, R=None):
            """J at the pose in `ee_state` (eq. 4), 6 × m."""
            if np.asarray(ee_state).dtype != object and (R is None or R.dtype != object):
                x = np.asarray(ee_state, dtype=float).tolist()
                rows = (rotation_rows(*x[ORIENTATION]) if R is None
                        else tuple(np.asarray(R, dtype=float).reshape(9).tolist()))
                return structure_matrix_at(self._anchors5, self._body_t, x[POSITION], rows)
            R = rotation_matrix(ee_state[ORIENTATION]) if R is None else R
            r = self._body @ R.T
            unit, _ = unit_vectors(self._anchors, ee_state[POSITION] + r)
            return structure_matrix(unit, r)

        def wrench_shortfall(self, ee_state, tensions, desired_wrench) -> float:
            """‖J T − w‖ (N, N·m mixed) at the pose in `ee_state`: what `tensions` leave of w."""
            return float(np.linalg.norm(self.jacobian(ee_state) @ tensions - desired_wrench))

        def set_derivative_active_set(self, context, active_set=None) -> None:
            """The piece (+1 at t_min, −1 at t_max, 0 free) AutoDiffXd differentiates a method
            with a `structure` (the QP) on in `context` (this system's); None: the strongly
            active set, or `NonSmoothAllocation` where the optimum is degenerate."""
            value = (np.zeros(0, np.int8) if active_set is None
                     else np.asarray(active_set, dtype=np.int8).copy())
            context.get_mutable_abstract_parameter(self._piece).set_value(value)

        def _derivative_piece(self, context, J, result, pose):
            """The active set to differentiate `result` on: the one set in `context`, else the
            method's strongly active set (None for a method without a `structure`)."""
            piece = context.get_abstract_parameter(self._piece).get_value()
            if len(piece):
                return piece
            structure = self._method.structure(J, result.tensions)
            if structure is None:
                return result.active_set
            if not structure.smooth:
                raise NonSmoothAllocation(
                    f"TensionAllocator: the allocation has no derivative at ee_state "
                    f"{np.round(pose, 6).tolist()}: "
                    f"{structure.describe(self._cable_names)}", structure)
            return structure.pieces[0]

        def allocate(self, J, w, active_set=None, R=None, infeasible_before=False):
            """The `TensionResult` of the method for J T = w, status against its bounds,
            saturated (`c4drake.model.allocation.Allocator.allocate`)."""
            return self._allocator.allocate(J, w, active_set, R, infeasible_before)

        def differentiable_tensions(self, J, w, result):
            """`result` (the allocation for the values of J and w) re-evaluated for J and w of
            any scalar type on its active set (the method's `differentiable_tensions`)."""
            return self._method.differentiable_tensions(J, w, result)

        def _allocate_inputs(self, context, active_set, infeasible_before, x=None, w=None):
            x = self._ee_state.Eval(context) if x is None else x
            w = self._desired_wrench.Eval(context) if w is None else w
            xv, wv = (x, w) if T is float else (ExtractValue(x)[:, 0], ExtractValue(w)[:, 0])
            # A sum is finite only if every entry is (∞ − ∞ and NaN give NaN).
            if not (math.isfinite(xv.sum()) and math.isfinite(wv.sum())):
                raise RuntimeError(f"TensionAllocator at t = {context.get_time()} s: non-finite "
                                   f"input (ee_state {xv}, desired_wrench {wv})")
            pose = xv.tolist()
            rows = rotation_rows(*pose[ORIENTATION])
            R = np.array(rows).reshape(3, 3)
            J = structure_matrix_at(self._anchors5, self._body_t, pose[POSITION], rows)
            lost = self._lost_cables(context)
            if lost is not None:
                J[:, lost] = 0.0
            result = self.allocate(J, wv, active_set, R, infeasible_before)
            if lost is not None:
                result.tensions = np.where(lost, 0.0, result.tensions)
            if T is float:
                return result
            if result.status == "infeasible":
                raise SaturatedAllocation(
                    f"TensionAllocator at ee_state {np.round(xv[:6], 6).tolist()}: the "
                    f"allocation is saturated "
                    f"(no tensions within [{self._t_min}, {self._t_max}] N supply "
                    f"{wv.tolist()}), so it has no derivative")
            result.active_set = self._derivative_piece(context, J, result, xv[:6])
            result.tensions = self._method.differentiable_tensions(self.jacobian(x), w, result)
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
            if self._compiled is not None and self._fast_sample(context, discrete_state):
                return
            held = context.get_discrete_state(self._held).CopyToVector()
            if T is not float:
                held = ExtractValue(held)[:, 0]
            result = self._allocate_inputs(context, self._method.warm_start_from(held[:-1]),
                                           held[-1] == _INFEASIBLE)
            held = np.append(result.tensions, float(STATUS_CODES[result.status]))
            self._hold(discrete_state, held, held[:-1], self._reel_radius * held[:-1])

        def _hold(self, discrete_state, held, tensions, torques):
            """The sample `held` = [T, status] into the discrete state, with its tensions and
            torques τ = r T (eq. 5) in groups of their own: the state output ports, read
            without Python."""
            discrete_state.set_value(self._held, held)
            discrete_state.set_value(self._held_tensions, tensions)
            discrete_state.set_value(self._held_torques, torques)

        def _fast_sample(self, context, discrete_state) -> bool:
            """`_sample` for the QP in one compiled call (`qp_at_pose`): J at the pose and the
            active-set iteration warm-started from the held tensions, where no cable is lost and
            the held allocation was not saturated; False (nothing done) where the kernel does
            not answer, for the reference path to decide."""
            held = context.get_discrete_state(self._held).get_value()
            if held[-1] == _INFEASIBLE or self._available.HasValue(context):
                return False
            sample, tensions, torques = self._sampled_views
            if not qp_at_pose(self._compiled, self._ee_state.Eval(context),
                              self._desired_wrench.Eval(context), held, 8, sample):
                return False
            np.multiply(self._reel_radius, tensions, out=torques)
            self._hold(discrete_state, sample, tensions, torques)
            return True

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
