"""CableFaults: injects a scenario's cable faults between the allocator and the plant.

A cable breaks (its tension is zero from then on), a winch sticks (its cable length is frozen),
or a load cell drifts (the winch's tension loop closes on a wrong reading). Each fault starts at
its time through a discrete update, so the integrator steps to it exactly.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.cables import CABLE_BREAK, SENSOR_DRIFT, WINCH_STICK, cable_damping
from c4drake.model.geometry import unit_vectors
from c4drake.model.rigid_body import (ANGULAR_VELOCITY, NUM_EE_STATES, ORIENTATION, POSITION,
                                      VELOCITY, cross_rows, rotation_matrix)


#: A period longer than any run: Drake has no one-shot timed event, so a periodic update with
#: this period and the fault time as its offset fires once.
_ONCE = 1.0e12


def cable_lengths_and_rates(anchors, body_points, ee_state):
    """ℓ_k = ‖A_k − a_k‖ and ℓ̇_k = −L̂_k · (v + ω × r_k), with a_k = p + r_k, r_k = R b_k (the
    geometry of eq. 4; L̂_k points from the end-effector to the pulley)."""
    R = rotation_matrix(ee_state[ORIENTATION])
    r = body_points @ R.T
    unit, lengths = unit_vectors(anchors, ee_state[POSITION] + r)
    velocity = ee_state[VELOCITY] + cross_rows(ee_state[ANGULAR_VELOCITY][None, :], r)
    return lengths, -(unit * velocity).sum(axis=1)


def stuck_winch_tension(length, rate, frozen_length, frozen_tension, stiffness, damping):
    """A stuck winch's cable as an elastic rope of fixed length (Hooke's law with a dashpot):
    T = max(0, T_f + k (ℓ − ℓ_f) + c ℓ̇), k = EA / ℓ_f, continuous at the moment it sticks
    (ℓ = ℓ_f, T = T_f); a rope cannot push."""
    return np.maximum(0.0, frozen_tension + stiffness * (length - frozen_length) + damping * rate)


def drifted_tension(commanded, drift):
    """The tension a winch applies when its load cell reads `drift` (N) too high and its tension
    loop makes the reading equal the command: max(0, T_cmd − d)."""
    return np.maximum(0.0, commanded - drift)


@TemplateSystem.define("CableFaults_", T_list=(float, AutoDiffXd))
def CableFaults_(T):

    class Impl(LeafSystem_[T]):
        """Applies the cable faults of a schedule to the allocator's tension command.

        Inputs: `commanded_tensions` (m, N) — the allocator's `cable_tensions` — and `ee_state`
        (12). Outputs: `cable_tensions` (m) — what the cables apply; `actuator_torques` (m) — the
        same as τ = r T (eq. 5), for a plant driven by torques; `measured_tensions` (m) — what the
        load cells read (the applied tension plus any drift); `cable_available` (m) — 1 for a cable
        that can carry tension, 0 once broken (the allocator's fault knowledge).

        `faults`: (kind, cable index, time, offset, rate) tuples. A break sets the cable's tension to
        zero; a stuck winch makes the tension `stuck_winch_tension` with stiffness EA / ℓ_f and the
        dashpot c = 2 ζ_c √(m EA / ℓ_f) of `cable_damping`; a drift d(t) = offset + rate (t − time)
        gives `drifted_tension`. Discrete state: a started flag per fault, then ℓ_f and T_f per
        cable (set for a stuck winch) — each fault's one-shot update at its time sets them.
        """

        def _construct(self, geometry, faults, reel_radius, axial_stiffness, damping_ratio, mass,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._geometry = geometry
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._body = np.array(geometry.body_points(), dtype=float)
            m = self._m = len(self._body)
            self._faults = [(str(kind), int(k), float(t0), float(offset), float(rate))
                            for kind, k, t0, offset, rate in faults]
            self._reel_radius = float(reel_radius)
            self._EA, self._zeta, self._mass = float(axial_stiffness), float(damping_ratio), float(mass)
            self._command = self.DeclareVectorInputPort("commanded_tensions", m)
            self._ee_state = self.DeclareVectorInputPort("ee_state", NUM_EE_STATES)
            self._state = self.DeclareDiscreteState(len(self._faults) + 2 * m)
            for i, (_, _, t0, _, _) in enumerate(self._faults):
                self.DeclarePeriodicDiscreteUpdateEvent(
                    _ONCE, t0, lambda context, state, i=i: self._start(context, state, i))
            self.DeclareVectorOutputPort("cable_tensions", m, self._calc_tensions)
            self.DeclareVectorOutputPort("actuator_torques", m, self._calc_torques)
            self.DeclareVectorOutputPort("measured_tensions", m, self._calc_measured)
            self.DeclareVectorOutputPort("cable_available", BasicVector_[T](m),
                                         self._calc_available, {self.xd_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._geometry, other._faults, other._reel_radius, other._EA,
                            other._zeta, other._mass, converter=converter)

        @property
        def faults(self):
            return list(self._faults)

        def StartFaults(self, context, time) -> None:
            """Start in `context` (this system's) every fault scheduled at or before `time`, as
            their events would (a stuck winch freezes its cable at the current pose and
            command): the state of the faults for a linearisation after them
            (`c4drake.studies.linearization`; the root context's time is the caller's)."""
            for i, (_, _, t0, _, _) in enumerate(self._faults):
                if t0 <= time:
                    self._start(context, context.get_mutable_discrete_state(), i)

        def _start(self, context, discrete_state, i):
            x = context.get_discrete_state(self._state).CopyToVector()
            kind, k = self._faults[i][:2]
            x[i] = 1.0
            if kind == WINCH_STICK:
                n = len(self._faults)
                lengths, _ = cable_lengths_and_rates(self._anchors, self._body,
                                                     self._ee_state.Eval(context))
                x[n + k] = lengths[k]
                x[n + self._m + k] = np.maximum(self._command.Eval(context)[k], 0.0)
            discrete_state.set_value(self._state, x)

        def _active(self, context):
            """The faults started by now, and the frozen lengths and tensions (m each)."""
            x = context.get_discrete_state(self._state).CopyToVector()
            n = len(self._faults)
            started = x[:n] if T is float else ExtractValue(x[:n])[:, 0]
            return ([f for f, on in zip(self._faults, started) if on > 0.5], x[n:n + self._m],
                    x[n + self._m:])

        def _applied_and_drift(self, context):
            active, frozen_length, frozen_tension = self._active(context)
            applied = np.array(self._command.Eval(context))
            drift = 0.0 * applied
            t = context.get_time()
            kinds = {}
            for kind, k, t0, offset, rate in active:
                kinds.setdefault(k, set()).add(kind)
                if kind == SENSOR_DRIFT:
                    drift[k] += offset + rate * (t - t0)
            stuck = [k for k, ks in kinds.items() if WINCH_STICK in ks and CABLE_BREAK not in ks]
            if stuck:
                lengths, rates = cable_lengths_and_rates(self._anchors, self._body,
                                                         self._ee_state.Eval(context))
                frozen = frozen_length[stuck]
                applied[stuck] = stuck_winch_tension(
                    lengths[stuck], rates[stuck], frozen, frozen_tension[stuck], self._EA / frozen,
                    cable_damping(self._EA, frozen, self._mass, self._zeta))
            drifting = [k for k, ks in kinds.items() if ks == {SENSOR_DRIFT}]
            applied[drifting] = drifted_tension(applied[drifting], drift[drifting])
            broken = [k for k, ks in kinds.items() if CABLE_BREAK in ks]
            applied[broken] = 0.0
            return applied, drift

        def _calc_tensions(self, context, output):
            output.SetFromVector(self._applied_and_drift(context)[0])

        def _calc_torques(self, context, output):
            output.SetFromVector(self._reel_radius * self._applied_and_drift(context)[0])

        def _calc_measured(self, context, output):
            applied, drift = self._applied_and_drift(context)
            output.SetFromVector(np.maximum(applied, 0.0) + drift)

        def _calc_available(self, context, output):
            available = np.ones(self._m)
            for kind, k, _, _, _ in self._active(context)[0]:
                if kind == CABLE_BREAK:
                    available[k] = 0.0
            output.SetFromVector(available)

    return Impl


CableFaults = CableFaults_[None]
