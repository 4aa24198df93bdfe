"""StateEstimator: the end-effector's state from the winch encoders, for the controller
(forward kinematics, `c4drake.model.kinematics`, and the observer of `c4drake.model.sensing`)."""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.common.value import AbstractValue
from pydrake.math import RollPitchYaw_
from pydrake.systems.framework import LeafSystem_, ValueProducer
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.jit import ENABLED
from c4drake.model.kinematics import (INCONSISTENT, NOT_CONVERGED, OK, SLACK, UNSTABLE,
                                      forward_kinematics, sagging_forward_kinematics)
from c4drake.model.observer_kernels import model_array, observer_derivatives
from c4drake.model.rigid_body import (ANGULAR_VELOCITY, NUM_EE_STATES, ORIENTATION, POSITION,
                                      VELOCITY, RigidBodyModel, inertia_matrix,
                                      rigid_body_acceleration, rotation_rows, rpy_rates)
from c4drake.model.sensing import observer_gains
from c4drake.validation import finite_number, positive_number, vector3

#: The `kinematics_status` output's codes.
STATUS_CODES = {OK: 0.0, SLACK: 1.0, INCONSISTENT: 2.0, NOT_CONVERGED: 3.0, UNSTABLE: 4.0}


def _values(x):
    return np.asarray(x if x.dtype != object else ExtractValue(x)[:, 0], dtype=float)


@TemplateSystem.define("StateEstimator_", T_list=(float, AutoDiffXd))
def StateEstimator_(T):

    class Impl(LeafSystem_[T]):
        """The estimated end-effector state x̂ = [P̂, θ̂, v̂, ω̂] (12, as the plant's `ee_state`).

        @system
        name: StateEstimator
        input_ports:
        - measured_lengths
        - desired_wrench
        - balance_wrench (with a `rope` only)
        output_ports:
        - ee_state
        - measured_pose
        - kinematics_status
        @endsystem

        y = forward kinematics of `measured_lengths` (warm-started from x̂; `tolerance` m on the
        lengths' residual), compared with the estimate at the reading's time, q̂ − τ q̂_v, for
        encoders read every `sample_period` s (τ = t − t_k, the reading's age; the observer's
        innovation is then free of the hold's lag); the observer of `c4drake.model.sensing` with
        bandwidth ω_f (rad/s) and damping ζ_f, whose model acceleration comes from
        `desired_wrench` and the controller's model (`mass`, `inertia` about the CG,
        `cg_offset`; `rigid_body_acceleration`, eq. 9). With a `rope` (`ElasticCatenary`) the
        measured lengths are the reels' unstretched free lengths and y is the forward kinematics
        with sag, the pose where those catenaries supply the input `balance_wrench`
        (`sagging_forward_kinematics`; the cascade's `static_wrench`). Where the lengths fit no pose (`kinematics_status` ≠ ok or slack) the observer only
        predicts. `measured_pose` = [P ; θ] of y; `ee_state` depends on the state only.
        """

        def _construct(self, geometry, mass, inertia, cg_offset=(0.0, 0.0, 0.0),
                       bandwidth=200.0, damping=1.0, tolerance=1e-6, sample_period=0.0,
                       rope=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._geometry = copy.deepcopy(geometry)
            self._mass = positive_number(mass, "estimator mass", "kg")
            self._inertia = inertia_matrix(inertia, "estimator inertia")
            self._cg_offset = vector3(cg_offset, "estimator cg_offset")
            self._bandwidth, self._damping = float(bandwidth), float(damping)
            self._l1, self._l2 = observer_gains(bandwidth, damping)
            self._tolerance = positive_number(tolerance, "estimator tolerance", "m")
            self._sample_period = finite_number(sample_period, "estimator sample_period", "s",
                                                0.0)
            self._model = RigidBodyModel(self._mass, self._inertia, self._cg_offset)
            self._kernel_model = model_array(self._model, self._l1, self._l2)
            self._rope = rope
            self._rpy = RollPitchYaw_[T]
            m = geometry.num_cables
            self._state = self.DeclareContinuousState(NUM_EE_STATES)
            if self._sample_period > 0.0:
                self._reading_time = self.DeclareDiscreteState(1)
                self.DeclarePeriodicDiscreteUpdateEvent(self._sample_period, 0.0,
                                                        self._record_reading_time)
                self.DeclareInitializationDiscreteUpdateEvent(self._record_reading_time)
            self._lengths = self.DeclareVectorInputPort("measured_lengths", m)
            self._wrench = self.DeclareVectorInputPort("desired_wrench", 6)
            self._balance = (None if rope is None
                             else self.DeclareVectorInputPort("balance_wrench", 6))
            inputs = {self._lengths.ticket()} if rope is None else {self._lengths.ticket(),
                                                                   self._balance.ticket()}
            if self._sample_period > 0.0:
                inputs.add(self.discrete_state_ticket(self._reading_time))
            self._fk = self.DeclareCacheEntry(
                "forward kinematics of the measured lengths",
                ValueProducer(allocate=lambda: AbstractValue.Make(None), calc=self._calc_fk),
                prerequisites_of_calc=inputs)
            self.DeclareStateOutputPort("ee_state", self._state)
            self.DeclareVectorOutputPort("measured_pose", 6, self._calc_pose,
                                         prerequisites_of_calc={self._fk.ticket()})
            self.DeclareVectorOutputPort("kinematics_status", 1, self._calc_status,
                                         prerequisites_of_calc={self._fk.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._geometry, other._mass, other._inertia,
                            other._cg_offset, other._bandwidth, other._damping,
                            other._tolerance, other._sample_period, other._rope,
                            converter=converter)

        @property
        def gains(self) -> tuple[float, float]:
            """(l₁, l₂) = (2 ζ_f ω_f, ω_f²)."""
            return self._l1, self._l2

        def SetEstimate(self, context, ee_state) -> None:
            """x̂ := `ee_state` (12) in this system's `context` (e.g. the true start state)."""
            context.get_mutable_continuous_state_vector().SetFromVector(
                np.asarray(ee_state).reshape(NUM_EE_STATES))

        def _estimate(self, context):
            return context.get_continuous_state_vector().CopyToVector()

        def _calc_fk(self, context, value):
            """The cache: (the forward kinematics, for floats [fits, P, θ, t_k] of it with the
            reading's time t_k, `_age`)."""
            x = self._estimate(context)
            if T is not float:
                x = ExtractValue(x).reshape(-1)
            guess = (x[POSITION], x[ORIENTATION])
            if self._rope is not None:
                fk = sagging_forward_kinematics(
                    self._geometry, _values(self._lengths.Eval(context)), self._rope, guess,
                    wrench=_values(self._balance.Eval(context)))
            else:
                fk = forward_kinematics(self._geometry, self._lengths.Eval(context),
                                        guess=guess, tolerance=self._tolerance)
            measurement = (np.concatenate([[float(fk.ok)], fk.position, fk.rpy,
                                           [self._reading(context)]])
                           if T is float else None)
            value.set_value((fk, measurement))

        def _age(self, context):
            """τ = t − t_k, the age of the encoders' last reading (0 when read continuously):
            t_k is held in the discrete state by an update at the encoders' sampling times."""
            if self._sample_period == 0.0:
                return 0.0
            return context.get_time() - self._reading(context)

        def _reading(self, context) -> float:
            """t_k, the time of the encoders' last reading (0 when read continuously)."""
            if self._sample_period == 0.0:
                return 0.0
            return context.get_discrete_state(self._reading_time).get_value()[0]

        def _record_reading_time(self, context, discrete_state):
            discrete_state.set_value(self._reading_time, [context.get_time()])

        def _calc_pose(self, context, output):
            fk = self._fk.Eval(context)[0]
            output.SetFromVector(np.concatenate([fk.position, fk.rpy]))

        def _calc_status(self, context, output):
            output.SetFromVector([STATUS_CODES[self._fk.Eval(context)[0].status]])

        def DoCalcTimeDerivatives(self, context, derivatives):
            if T is float:
                self._float_derivatives(context, derivatives)
                return
            x = self._estimate(context)
            fk = self._fk.Eval(context)[0]
            p, theta = x[POSITION], x[ORIENTATION]
            if fk.ok:
                tau = self._age(context)
                e_p = fk.position - (p - tau * x[VELOCITY])
                e_theta = fk.rpy - (theta - tau * x[ANGULAR_VELOCITY])
            else:
                e_p = e_theta = 0.0 * p
            rpy = self._rpy(theta)
            omega = x[ANGULAR_VELOCITY]
            a, alpha = rigid_body_acceleration(rpy.ToRotationMatrix().matrix(), omega,
                                               self._wrench.Eval(context), self._mass,
                                               self._inertia, self._cg_offset)
            l1, l2 = self._l1, self._l2
            derivatives.get_mutable_vector().SetFromVector(np.concatenate([
                x[VELOCITY] + l1 * e_p,
                rpy.CalcRpyDtFromAngularVelocityInParent(omega) + l1 * e_theta,
                a + l2 * e_p, alpha + l2 * e_theta]))

        def _float_derivatives(self, context, derivatives):
            """DoCalcTimeDerivatives on Python floats (`RigidBodyModel`, `rpy_rates`): the
            same equations, to round-off; with `ENABLED` one compiled call
            (`c4drake.model.observer_kernels.observer_derivatives`, the same operations)."""
            if ENABLED:
                out = np.empty(NUM_EE_STATES)
                measurement = self._fk.Eval(context)[1]
                if observer_derivatives(
                        context.get_continuous_state_vector().CopyToVector(), measurement,
                        self._wrench.Eval(context),
                        context.get_time() - measurement[7] if self._sample_period else 0.0,
                        self._kernel_model, out):
                    derivatives.SetFromVector(out)
                    return
            x = context.get_continuous_state_vector().CopyToVector().tolist()
            fk = self._fk.Eval(context)[0]
            if fk.ok:
                tau = self._age(context)
                e = [y - (q - tau * rate) for y, q, rate in zip(
                    fk.position.tolist() + fk.rpy.tolist(), x[0:6], x[6:12])]
            else:
                e = [0.0] * 6
            omega = x[9:12]
            w = self._wrench.Eval(context).tolist()
            a, alpha = self._model.acceleration(rotation_rows(*x[3:6]), omega, w[:3], w[3:])
            rates = rpy_rates(x[3:6], omega)
            l1, l2 = self._l1, self._l2
            derivatives.SetFromVector(np.array(
                [x[6 + i] + l1 * e[i] for i in range(3)]
                + [rates[i] + l1 * e[3 + i] for i in range(3)]
                + [a[i] + l2 * e[i] for i in range(3)]
                + [alpha[i] + l2 * e[3 + i] for i in range(3)]))

    return Impl


StateEstimator = StateEstimator_[None]
