"""SaggingAllocator: the closed loop's tension allocation with cables that sag (issue 15, item
4): the pulley tensions for which m elastic catenaries supply the desired wrench
(`c4drake.model.sagging.sagging_equilibrium`), and the torques τ = r T that hold them."""

from __future__ import annotations

import copy
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from c4drake.errors import InputError
from c4drake.model.geometry import CableRobotGeometry
from c4drake.model.rigid_body import ORIENTATION, POSITION, rotation_rows
from c4drake.model.sagging import sagging_equilibrium, tension_imbalance
from c4drake.model.tensions import STATUS_CODES, check_bounds
from c4drake.validation import positive_number


class _Held:
    """The last equilibrium (the next warm start) and the inputs it was computed for."""

    __slots__ = ("equilibrium", "inputs", "tensions", "status")

    def __init__(self, m):
        self.equilibrium, self.inputs = None, None
        self.tensions, self.status = np.zeros(m), 0.0


class SaggingAllocator(LeafSystem):
    """The tensions at the pulleys for which the cables, elastic catenaries of `rope`, supply
    the desired wrench w about P at the end-effector's pose, Σ_k [F_k ; r_k × F_k] = w, each in
    [t_min, t_max] (one value each or one per cable; `sagging_equilibrium`, its objective:
    least Σ (T_k − t_min)² over taut cables), and the torques τ = r T (eq. 5) a winch needs to hold them at rest.

    @system
    name: SaggingAllocator
    input_ports:
    - desired_wrench
    - ee_state
    output_ports:
    - cable_tensions
    - actuator_torques
    - allocation_status
    @endsystem

    The same ports as `TensionAllocator` (`cable_tensions` are the pulley tensions), so
    `c4drake.build` wires either. `period` = 0: continuous, the allocation a cache entry
    of the context; `period` > 0: sampled every period (and at initialisation) and held, in an
    abstract state. The last equilibrium, kept there, warm-starts the next (it changes the
    iterations, not the answer, to sagging_equilibrium's tolerance). Where no tensions in the
    bounds supply w (status "infeasible") the output is the last iterate's tensions clipped to
    the bounds. Float only: a diagram with it is not `Linearize`d (the massless
    `TensionAllocator` is).
    """

    def __init__(self, geometry, rope, t_min=0.0, t_max=10_000.0, reel_radius=0.1, period=0.0):
        LeafSystem.__init__(self)
        if not isinstance(geometry, CableRobotGeometry):
            raise InputError(f"geometry = {geometry!r}: must be a CableRobotGeometry")
        if not (np.isfinite(period) and period >= 0):
            raise InputError(f"period = {period!r}: must be 0 (continuous) or a positive "
                             "sampling period (s)")
        self._geometry, self._rope = geometry, rope
        self._t_min, self._t_max = check_bounds(t_min, t_max, geometry.num_cables)
        self._reel_radius = positive_number(reel_radius, "reel_radius", "m")
        self._period = float(period)
        m = geometry.num_cables
        self._desired_wrench = self.DeclareVectorInputPort("desired_wrench", 6)
        self._ee_state = self.DeclareVectorInputPort("ee_state", 12)
        if period > 0:
            self._held = self.DeclareAbstractState(AbstractValue.Make(_Held(m)))
            self.DeclareInitializationUnrestrictedUpdateEvent(self._sample)
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._sample)
            source = {self.abstract_state_ticket(self._held)}
            self._read = lambda context: context.get_abstract_state(self._held).get_value()
        else:
            self._cache = self.DeclareCacheEntry(
                "sagging_allocation", ValueProducer(
                    allocate=lambda: AbstractValue.Make(_Held(m)),
                    calc=lambda context, value: self._allocate(context,
                                                               value.get_mutable_value())),
                {self.all_input_ports_ticket()})
            source = {self._cache.ticket()}
            self._read = self._cache.Eval
        self.DeclareVectorOutputPort("cable_tensions", m, self._calc_tensions, source)
        self.DeclareVectorOutputPort("actuator_torques", m, self._calc_torques, source)
        self.DeclareVectorOutputPort("allocation_status", 1, self._calc_status, source)

    @property
    def rope(self):
        return self._rope

    @property
    def period(self) -> float:
        return self._period

    @property
    def tension_limits(self) -> tuple[float, float]:
        """(t_min, t_max), N (the lowest t_min and highest t_max of per-cable bounds)."""
        return float(self._t_min.min()), float(self._t_max.max())

    def equilibrium(self, ee_state, w, warm_start=None):
        """`sagging_equilibrium` at the pose in `ee_state` for the wrench w."""
        x = np.asarray(ee_state, dtype=float).tolist()
        R = np.array(rotation_rows(*x[ORIENTATION])).reshape(3, 3)
        return sagging_equilibrium(self._geometry, x[POSITION], self._rope, w, self._t_min,
                                   self._t_max, rotation=R, warm_start=warm_start)

    def wrench_shortfall(self, ee_state, tensions, desired_wrench) -> float:
        """What `tensions` at the pulleys leave of w on the sagging cables (N, N·m mixed) at the
        pose in `ee_state` (`c4drake.model.sagging.tension_imbalance`)."""
        x = np.asarray(ee_state, dtype=float)
        R = np.array(rotation_rows(*x[ORIENTATION].tolist())).reshape(3, 3)
        return float(np.linalg.norm(tension_imbalance(
            self._geometry, x[POSITION], self._rope, tensions, desired_wrench, R)))

    def _sample(self, context, state):
        held = copy.copy(context.get_abstract_state(self._held).get_value())
        self._allocate(context, held)
        state.get_mutable_abstract_state(self._held).set_value(held)

    def _allocate(self, context, held):
        x, w = self._ee_state.Eval(context), self._desired_wrench.Eval(context)
        if not (math.isfinite(x.sum()) and math.isfinite(w.sum())):
            raise RuntimeError(f"SaggingAllocator at t = {context.get_time()} s: non-finite "
                               f"input (ee_state {x}, desired_wrench {w})")
        inputs = x.tobytes() + w.tobytes()
        if inputs == held.inputs:
            return
        result = self.equilibrium(x, w, held.equilibrium)
        held.inputs = inputs
        if result.status == "ok":
            held.equilibrium = result
            held.tensions, held.status = result.pulley_tensions, 0.0
        else:
            held.tensions = np.clip(result.pulley_tensions, self._t_min, self._t_max)
            held.status = float(STATUS_CODES["infeasible"])

    def _calc_tensions(self, context, output):
        output.SetFromVector(self._read(context).tensions)

    def _calc_torques(self, context, output):
        output.SetFromVector(self._reel_radius * self._read(context).tensions)

    def _calc_status(self, context, output):
        output.SetAtIndex(0, self._read(context).status)
