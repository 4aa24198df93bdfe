"""The gain-scheduled LQR as a Drake system (the law is `c4drake.control.lqr`)."""

from __future__ import annotations

import copy
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.control.computed_torque_compiled import computed_torque_kernel, pack_model
from c4drake.control.control_law import computed_torque
from c4drake.control.lqr import (GainSchedule, desired_cable_state, desired_ee_state, length_rates,
                                 lqr_wrench)
from c4drake.control.lqr_compiled import FEEDBACK_SCRATCH, lqr_feedback
from c4drake.errors import InputError
from c4drake.model.allocation import Allocator
from c4drake.model.geometry import cyclic_rows, unit_vectors
from c4drake.model.jit import ENABLED as JIT_ENABLED
from c4drake.model.rigid_body import RigidBodyModel
from c4drake.model.tensions import TensionQP
from c4drake.model.tensions.compiled import pack_parameters, qp_at_pose
from c4drake.validation import positive_number, vector3

_NO_GAINS = np.zeros(6)


def _values(x):
    return x if x.dtype != object else ExtractValue(x)[:, 0]


@TemplateSystem.define("ScheduledLqrController_", T_list=(float, AutoDiffXd))
def ScheduledLqrController_(T):

    class Impl(LeafSystem_[T]):
        """w = w_ff − K(p_d) (x − x_d) (`c4drake.control.lqr`), the gains interpolated at p_d.

        @system
        name: ScheduledLqrController
        input_ports:
        - desired_position
        - desired_velocity
        - desired_acceleration
        - ee_state
        - reel_state (the cable model's `state_port`, when it has state)
        output_ports:
        - desired_wrench
        @endsystem

        `schedule`: a `GainSchedule` of K (6 × n, n = 12 + the cable states); `cable`: the
        controller's model of the plant's cables (the reel angles' zero); `tension_method` and `saturation`: the
        allocator's, for the tensions x_d carries; `mass`, `inertia`, `cg_offset`: the
        controller's model of the end-effector (w_ff is eq. 24 with k_p = k_v = 0). x_d and K
        depend on the desired inputs only (their values: a linearisation differentiates the
        law with respect to the state).
        """

        def _construct(self, geometry, schedule, cable, tension_method, saturation, mass,
                       inertia, cg_offset=(0.0, 0.0, 0.0), converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(schedule, GainSchedule):
                raise InputError(f"schedule = {schedule!r}: must be a c4drake.control.lqr.GainSchedule")
            n = 12 + cable.num_states(geometry.num_cables)
            if schedule.num_states != n:
                raise InputError(f"schedule: gains on {schedule.num_states} states, the plant "
                                 f"has {n}")
            self._args = (geometry, schedule, cable, tension_method, saturation, mass, inertia,
                          cg_offset)
            self._geometry = copy.deepcopy(geometry)
            self._schedule = schedule
            self._cable = cable
            self._mass = positive_number(mass, "controller mass", "kg")
            self._inertia = np.asarray(inertia, dtype=float)
            self._cg_offset = vector3(cg_offset, "controller cg_offset")
            self._allocator = Allocator(tension_method, saturation, mass,
                                        cg_offset)
            self._inputs = [self.DeclareVectorInputPort(name, size) for name, size in (
                ("desired_position", 3), ("desired_velocity", 3), ("desired_acceleration", 3),
                ("ee_state", 12))]
            if cable.state_names:
                self._inputs.append(self.DeclareVectorInputPort(
                    cable.state_port, cable.num_states(geometry.num_cables)))
            self.DeclareVectorOutputPort("desired_wrench", 6, self._calc_desired_wrench,
                                         prerequisites_of_calc={self.all_input_ports_ticket()})
            self._compiled = T is float and JIT_ENABLED
            if self._compiled:
                self._setup_compiled(tension_method)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _setup_compiled(self, tension_method):
            """The constants of the compiled path (`_fast_wrench`): the packed rigid-body model
            with zero gains (w_ff), the schedule's arrays and, for the QP, its packed
            parameters at the level pose (`qp_at_pose`)."""
            inertia = np.diag(self._inertia) if self._inertia.ndim == 1 else self._inertia
            model = RigidBodyModel(self._mass, inertia, self._cg_offset)
            self._packed_model = pack_model(model, [0.0] * 6, [0.0] * 6)
            self._gains = np.ascontiguousarray(self._schedule.gains)
            self._axes = tuple(np.ascontiguousarray(a) for a in self._schedule.axes)
            geometry = self._geometry
            self._anchors = np.asarray(geometry.anchor_points(), dtype=float)
            self._body = np.asarray(geometry.body_points(), dtype=float)
            self._qp = None
            if type(tension_method) is TensionQP and tension_method.shortcuts:
                self._qp = pack_parameters(
                    cyclic_rows(self._anchors), np.ascontiguousarray(self._body.T),
                    tension_method.t_min, tension_method.t_max, tension_method.t_ref,
                    1.0 / tension_method.weights)
            self._no_guess = np.zeros(0)
            self._buffers = (np.zeros(6), np.zeros(6), np.zeros(geometry.num_cables + 1),
                             np.zeros(6), np.zeros(FEEDBACK_SCRATCH * self._schedule.num_states))

        @property
        def schedule(self) -> GainSchedule:
            return self._schedule

        def _feedforward(self, ee_state, p_d, v_d, a_d):
            return computed_torque(ee_state, p_d, v_d, a_d, _NO_GAINS, _NO_GAINS, self._mass,
                                   self._inertia, self._cg_offset)

        def desired_state(self, p_d, v_d, a_d) -> np.ndarray:
            """x_d (float): the desired pose and rates, the cable state carrying the tensions
            allocated to w_ff at rest orientation there."""
            x_ee = desired_ee_state(p_d, v_d)
            if not self._cable.state_names:
                return x_ee
            w = self._feedforward(x_ee, p_d, v_d, a_d)
            tensions = np.maximum(self._allocator.allocate(
                self._geometry.jacobian(p_d), w).tensions, 0.0)
            unit = self._geometry.unit_vectors(p_d)
            lengths = self._geometry.cable_lengths(p_d)
            return np.concatenate([x_ee, desired_cable_state(
                self._cable, lengths, length_rates(unit, v_d), tensions)])

        def _fast_desired_state(self, p_d, v_d, a_d) -> np.ndarray:
            """`desired_state` with the compiled feed-forward and, for the QP, the compiled
            allocation where it answers (the reference `Allocator.allocate` otherwise)."""
            x_ee = desired_ee_state(p_d, v_d)
            if not self._cable.state_names:
                return x_ee
            w, _, sampled, _, _ = self._buffers
            computed_torque_kernel(self._packed_model, p_d, v_d, a_d, x_ee, w)
            if self._qp is not None and qp_at_pose(self._qp, x_ee, w, self._no_guess, 8,
                                                   sampled):
                tensions = np.maximum(sampled[:-1], 0.0)
            else:
                tensions = np.maximum(self._allocator.allocate(
                    self._geometry.jacobian(p_d), w.copy()).tensions, 0.0)
            unit, lengths = unit_vectors(self._anchors, np.asarray(p_d)[None, :] + self._body)
            return np.concatenate([x_ee, desired_cable_state(
                self._cable, lengths, length_rates(unit, v_d), tensions)])

        def _fast_wrench(self, context, output, values):
            """The float path with the compiled kernels: w_ff (`computed_torque_kernel`),
            x_d (`_fast_desired_state`) and w_ff − K(p_d) (x − x_d) (`lqr_feedback`)."""
            p_d, v_d, a_d, x = values[:4]
            _, wrench, _, feedforward, scratch = self._buffers
            computed_torque_kernel(self._packed_model, p_d, v_d, a_d, x, feedforward)
            state = np.concatenate(values[3:]) if len(values) > 4 else x
            lqr_feedback(self._gains, *self._axes, p_d, state,
                         self._fast_desired_state(p_d, v_d, a_d), feedforward, scratch, wrench)
            output.SetFromVector(wrench)

        def _calc_desired_wrench(self, context, output):
            values = [port.Eval(context) for port in self._inputs]
            if self._compiled:
                if not math.isfinite(math.fsum(v.sum() for v in values)):
                    for port, value in zip(self._inputs, values):
                        if not np.all(np.isfinite(value)):
                            raise InputError(f"{port.get_name()} = {value.tolist()}: must be "
                                             "finite")
                self._fast_wrench(context, output, values)
                return
            p_d, v_d, a_d = (_values(v) for v in values[:3])
            for port, value in zip(self._inputs, values):
                if T is float and not np.all(np.isfinite(value)):
                    raise InputError(f"{port.get_name()} = {value.tolist()}: must be finite")
            state = np.concatenate(values[3:])
            wrench = lqr_wrench(self._feedforward(values[3], p_d, v_d, a_d),
                                self._schedule.gain(p_d), state,
                                self.desired_state(p_d, v_d, a_d))
            output.SetFromVector(wrench)

    return Impl


ScheduledLqrController = ScheduledLqrController_[None]
