"""The gain-scheduled LQR as a Drake system (the law is `c4drake.control.lqr`)."""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.control.computed_torque_compiled import pack_model
from c4drake.control.control_law import computed_torque
from c4drake.control.lqr import (GainSchedule, desired_cable_state, desired_ee_state, length_rates,
                                 lqr_wrench)
from c4drake.control.lqr_compiled import (desired_wrench_slice, lqr_update, tensions_slice,
                                          work_buffer)
from c4drake.errors import InputError
from c4drake.model.allocation import Allocator
from c4drake.model.cables import ElasticWinchCable
from c4drake.model.geometry import cyclic_rows
from c4drake.model.jit import ENABLED as JIT_ENABLED
from c4drake.model.rigid_body import RigidBodyModel
from c4drake.model.tensions import TensionQP
from c4drake.model.tensions.compiled import pack_parameters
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
        law with respect to the state). On floats with the kernels (`c4drake.model.jit`) a period
        is one compiled call (`lqr_update`) for cables without state and `ElasticWinchCable`;
        the numpy code (`desired_state`, `lqr_wrench`) is the reference and the AutoDiffXd path.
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
            self._compiled = T is float and JIT_ENABLED and self._setup_compiled(tension_method)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *other._args, converter=converter)

        def _setup_compiled(self, tension_method):
            """The constants of the compiled path (`lqr_update`): the packed rigid-body model
            with zero gains (w_ff), the cable's [EA, r, ℓ0], the schedule's arrays, the
            geometry's points and, for the QP, its packed parameters (`qp_at_pose`); False for
            a cable model with state other than `ElasticWinchCable` (the reference path)."""
            cable, geometry = self._cable, self._geometry
            m = geometry.num_cables
            if not cable.state_names:
                cable_params = np.zeros(0)
            elif type(cable) is ElasticWinchCable:
                cable_params = np.concatenate([[cable.axial_stiffness, cable.reel_radius],
                                               cable.unstretched_lengths])
            else:
                return False
            inertia = np.diag(self._inertia) if self._inertia.ndim == 1 else self._inertia
            model = RigidBodyModel(self._mass, inertia, self._cg_offset)
            anchors = np.asarray(geometry.anchor_points(), dtype=float)
            body = np.asarray(geometry.body_points(), dtype=float)
            qp = np.zeros((0, m))
            if type(tension_method) is TensionQP and tension_method.shortcuts:
                qp = pack_parameters(
                    cyclic_rows(anchors), np.ascontiguousarray(body.T), tension_method.t_min,
                    tension_method.t_max, tension_method.t_ref, 1.0 / tension_method.weights)
            self._constants = (pack_model(model, [0.0] * 6, [0.0] * 6), cable_params, qp,
                               np.ascontiguousarray(np.concatenate([anchors.T, body.T])),
                               np.ascontiguousarray(self._schedule.gains),
                               *(np.ascontiguousarray(a) for a in self._schedule.axes))
            self._no_reel = [] if cable.state_names else [np.zeros(0)]
            self._work = work_buffer(m, self._schedule.num_states)
            self._wrench = np.zeros(6)
            return True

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

        def _fast_wrench(self, values, output) -> bool:
            """The period in one compiled call (`lqr_update`), with the reference allocation
            where the QP kernel does not answer; False (nothing done) for a non-finite input.
            x_d's QP starts from the last call's tensions (kept in the work buffer): the
            optimum is unique, so the start changes the iterations only."""
            inputs = (*self._constants, *values, *self._no_reel)
            code = lqr_update(*inputs, False, self._work, self._wrench)
            if code == 2:
                w = self._work[desired_wrench_slice()].copy()
                self._work[tensions_slice(self._geometry.num_cables)] = self._allocator.allocate(
                    self._geometry.jacobian(values[0]), w).tensions
                code = lqr_update(*inputs, True, self._work, self._wrench)
            if code:
                return False
            output.SetFromVector(self._wrench)
            return True

        def _calc_desired_wrench(self, context, output):
            values = [port.Eval(context) for port in self._inputs]
            if self._compiled and self._fast_wrench(values, output):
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
