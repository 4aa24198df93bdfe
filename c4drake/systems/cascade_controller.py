"""CascadeController: per-winch inner loops on the joint-space set-points under an outer
task-space loop, sampled (the law is `c4drake.control.cascade`)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from c4drake.control.cascade import (INFEASIBLE, OK, CascadeGains, JointReference,
                                     feedforward_wrench, length_jacobian, observer_gains,
                                     observer_step, outer_correction, winch_torques)
from c4drake.control.cascade_kernels import CONSTANTS, cascade_step
from c4drake.errors import InputError
from c4drake.model.jit import ENABLED
from c4drake.model.rigid_body import POSITION, VELOCITY
from c4drake.model.sagging import tension_imbalance
from c4drake.model.wrench import GRAVITY
from c4drake.validation import positive_number


class CascadeController(LeafSystem):
    """The winches' torques from their set-points (`JointReference`), the inner loops closed on
    the free lengths, the set-points moved by the outer loop on the end-effector's state.

    @system
    name: CascadeController
    input_ports:
    - desired_position
    - desired_velocity
    - desired_acceleration
    - ee_state
    - reel_state (true-state feedback) or measured_lengths (the encoders' free lengths)
    output_ports:
    - actuator_torques
    - cable_tensions
    - desired_wrench
    - static_wrench
    - allocation_status
    @endsystem

    Every `period` s (and at initialisation) it reads its inputs and holds its outputs (a
    zero-order hold; the readings of a sampled encoder are then one period old; at
    initialisation the reel observer starts at the first set-point: the robot homed there). `unstretched`:
    the reels' free lengths at θ = 0 (ℓ = ℓ0 − r θ); `reel_radius` r, `reel_inertia` J_r (the
    controller's model); `tension_limits` and `tension_reference` those of the set-points, for
    the plant's start (`c4drake.build.set_rest_state`); `rope` the controller's catenary
    (None: straight cables); `mass`, `cg_offset` the controller's end-effector. `measured`: the inner loops read the encoders' free lengths and
    estimate their rates by the α–β observer of `gains`, else the plant's `reel_state` (θ, θ̇).
    `desired_wrench` is eq. 24's feed-forward (no PD term) at q̈_d, `static_wrench` the part of it
    the set-points' static cable forces supply (less the dashpots: what the estimator's forward
    kinematics balances).
    `cable_tensions` are the set-points' pulley tensions T_d (the torques also hold the
    dashpots); `allocation_status` 2 where the set-points had no
    sagging equilibrium. Float only (the set-points are numbers: `c4drake.studies.certify`
    differentiates the law itself). With `c4drake.model.jit.ENABLED` each period's update is
    one compiled call (`c4drake.control.cascade_kernels.cascade_step`, the same law).
    """

    def __init__(self, geometry, reference: JointReference, gains: CascadeGains, unstretched,
                 reel_radius, reel_inertia, period, mass, cg_offset=(0.0, 0.0, 0.0),
                 measured=False, tension_limits=(0.0, 10_000.0), rope=None,
                 tension_reference=None):
        LeafSystem.__init__(self)
        m = geometry.num_cables
        if reference.num_cables != m:
            raise InputError(f"reference: set-points for {reference.num_cables} cables, the "
                             f"robot has {m}")
        self._geometry, self._reference, self._gains = geometry, reference, gains
        self._unstretched = np.asarray(unstretched, dtype=float).reshape(m)
        self._r = positive_number(reel_radius, "plant.reel_radius", "m")
        self._J = positive_number(reel_inertia, "reel_inertia", "kg·m²")
        self._period = positive_number(period, "controller.period", "s (the cascade is "
                                       "sampled)")
        self._mass, self._cg_offset = float(mass), np.asarray(cg_offset, dtype=float)
        self._measured = bool(measured)
        self._limits = tuple(float(t) for t in tension_limits)
        self._rope = rope
        self._tension_reference = tension_reference
        if measured:
            self._l1, self._l2 = observer_gains(gains, period)
        self._m = m
        # Held: τ (m), T_d (m), w_d (6), static w (6), status (1), ∫e (3), ℓ̂ (m), ℓ̂̇ (m).
        self._slices = {}
        start = 0
        for name, size in (("torques", m), ("tensions", m), ("wrench", 6), ("static", 6),
                           ("status", 1),
                           ("integral", 3), ("lengths", m), ("rates", m)):
            self._slices[name] = slice(start, start + size)
            start += size
        self._held = self.DeclareDiscreteState(start)
        values = dict(reel_radius=self._r, reel_inertia=self._J, kp=gains.kp, kd=gains.kd,
                      outer_kp=gains.outer_kp, outer_kv=gains.outer_kv,
                      outer_ki=gains.outer_ki, period=self._period,
                      l1=self._l1 if measured else 0.0, l2=self._l2 if measured else 0.0,
                      mass=self._mass, g=GRAVITY, measured=float(self._measured),
                      outer=float(bool(gains.outer_kp or gains.outer_kv or gains.outer_ki)),
                      ok=OK, infeasible=INFEASIBLE, square=2.0, cube=3.0,
                      **dict(zip(("cg_x", "cg_y", "cg_z"), self._cg_offset.tolist())))
        self._constants = np.array([float(values[name]) for name in CONSTANTS])
        self._cables = np.ascontiguousarray(np.column_stack(
            [geometry.anchor_points(), geometry.body_points(), self._unstretched]), dtype=float)
        self._scratch = np.zeros(5 * m + 6)
        self._inputs = {name: self.DeclareVectorInputPort(name, size) for name, size in (
            ("desired_position", 3), ("desired_velocity", 3), ("desired_acceleration", 3),
            ("ee_state", 12))}
        feedback = ("measured_lengths", m) if measured else ("reel_state", 2 * m)
        self._feedback = self.DeclareVectorInputPort(*feedback)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        for name, size in (("actuator_torques", m), ("cable_tensions", m), ("desired_wrench", 6),
                           ("static_wrench", 6), ("allocation_status", 1)):
            key = {"actuator_torques": "torques", "cable_tensions": "tensions",
                   "desired_wrench": "wrench", "static_wrench": "static",
                   "allocation_status": "status"}[name]
            self.DeclareVectorOutputPort(
                name, BasicVector(size),
                lambda context, output, key=key: output.SetFromVector(
                    context.get_discrete_state(self._held).value()[self._slices[key]]),
                prerequisites_of_calc={self.xd_ticket()})

    @property
    def reference(self) -> JointReference:
        return self._reference

    @property
    def gains(self) -> CascadeGains:
        return self._gains

    @property
    def period(self) -> float:
        return self._period

    @property
    def reel_radius(self) -> float:
        return self._r

    @property
    def reel_inertia(self) -> float:
        """J_r of the controller's model."""
        return self._J

    @property
    def measured(self) -> bool:
        """Whether the inner loops read the encoders (else the plant's reel state)."""
        return self._measured

    @property
    def tension_limits(self) -> tuple[float, float]:
        return self._limits

    @property
    def tension_reference(self):
        """T_ref of the set-points' tension distribution (None: t_min)."""
        return self._tension_reference

    def wrench_shortfall(self, ee_state, tensions, desired_wrench) -> float:
        """What the set-point tensions leave of w (N, N·m mixed) on the cables at the pose."""
        if self._rope is None:
            J = self._geometry.jacobian(np.asarray(ee_state, dtype=float)[POSITION])
            return float(np.linalg.norm(J @ tensions - desired_wrench))
        return float(np.linalg.norm(tension_imbalance(
            self._geometry, np.asarray(ee_state)[POSITION], self._rope, tensions,
            desired_wrench)))

    def _free_lengths(self, context):
        """(ℓ, ℓ̇) of the inner loops: the plant's or the observer's after this reading."""
        x = self._feedback.Eval(context)
        if not self._measured:
            m = self._m
            return self._unstretched - self._r * x[:m], -self._r * x[m:]
        held = context.get_discrete_state(self._held).value()
        return observer_step(held[self._slices["lengths"]], held[self._slices["rates"]], x,
                             self._period, self._l1, self._l2)

    def _now(self, free):
        """The observer's (ℓ̂, ℓ̂̇), of the last reading's time, predicted to now: the reading
        is one period old (the encoders sample at the controller's instants)."""
        ell, rate = free
        return (ell + self._period * rate, rate) if self._measured else free

    def _initialize(self, context, state):
        held = state.get_mutable_vector(self._held).get_mutable_value()
        if self._measured:  # the encoders are read at the first period: start at the set-point
            ell_d, rate_d = self._reference.at(context.get_time() - self._period)[:2]
            free = (ell_d.copy(), rate_d.copy())
        else:
            free = self._free_lengths(context)
        self._compute(context, held, free, 0.0)

    def _update(self, context, state):
        held = state.get_mutable_vector(self._held).get_mutable_value()
        if ENABLED:  # Drake hands the update the current state: the kernel updates it in place
            inputs = [port.Eval(context) for port in self._inputs.values()]
            if not cascade_step(context.get_time(), self._period, *inputs,
                                self._feedback.Eval(context), held, *self._reference.tables(),
                                self._constants, self._cables, self._scratch):
                return
        held[:] = context.get_discrete_state(self._held).value()
        self._compute(context, held, self._free_lengths(context), self._period)

    def _compute(self, context, held, free, dt):
        values = {name: port.Eval(context) for name, port in self._inputs.items()}
        for name, value in values.items():
            if not np.all(np.isfinite(value)):
                raise InputError(f"{name} = {value.tolist()}: must be finite")
        if self._measured:
            held[self._slices["lengths"]], held[self._slices["rates"]] = free
        ell, ell_rate = self._now(free)
        p_d, v_d = values["desired_position"], values["desired_velocity"]
        x = values["ee_state"]
        error = p_d - x[POSITION]
        integral = held[self._slices["integral"]] + dt * error
        held[self._slices["integral"]] = integral
        ell_d, rate_d, accel_d, tension_d, status = self._reference.at(context.get_time())
        gains = self._gains
        if gains.outer_kp or gains.outer_kv or gains.outer_ki:
            shift = outer_correction(gains, error, v_d - x[VELOCITY], integral)
            ell_d = ell_d + length_jacobian(self._geometry.unit_vectors(p_d)) @ shift
        held[self._slices["torques"]] = winch_torques((ell_d, rate_d, accel_d, tension_d), ell,
                                                      ell_rate, gains, self._r, self._J)
        held[self._slices["tensions"]] = self._reference.pulley_tensions(context.get_time())
        held[self._slices["wrench"]] = feedforward_wrench(values["desired_acceleration"],
                                                          self._mass, self._cg_offset)
        held[self._slices["static"]] = self._reference.wrench(context.get_time())
        held[self._slices["status"]] = status
