"""The end-effector on m cables with mass, each a chain of N point masses and axial
spring-dampers (`c4drake.model.lumped_mass`), on the winches of `c4drake.model.cables.ElasticWinchCable`:
the dynamic reference plant of issue 15 (item 5)."""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RollPitchYaw_
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.model.cables import LumpedMassCable
from c4drake.model.geometry import CableRobotGeometry, unit_vectors
from c4drake.model.lumped_mass import chain_accelerations, static_chain, static_chain_length
from c4drake.model.rigid_body import (ANGULAR_VELOCITY, NUM_EE_STATES, ORIENTATION, POSITION,
                                      VELOCITY, cross_rows, inertia_matrix, rigid_body_acceleration)
from c4drake.systems.cable_plant import external_wrench
from c4drake.systems.parameters import PlantProperties
from c4drake.validation import positive_number, vector, vector3


@TemplateSystem.define("LumpedMassPlant_", T_list=(float, AutoDiffXd))
def LumpedMassPlant_(T):

    class Impl(LeafSystem_[T], PlantProperties):
        """The end-effector (6 DoF, `c4drake.model.rigid_body`) on m lumped-mass cables on winches.

        @system
        name: LumpedMassPlant
        input_ports:
        - actuator_torques
        - external_wrench (optional; [F_R ; M_R] about P in {B}, zero when unconnected)
        output_ports:
        - ee_state
        - reel_state
        - cable_lengths
        - applied_tensions
        - slack
        - node_positions
        @endsystem

        State: [p, θ, v, ω (12), reel angles θ_k (m), reel rates (m), node positions
        (m (N−1) 3, cable by cable, from the attachment), node velocities (same)]. Reels:
        J_r θ̈_k = τ_k − r |F_N,k| (θ_k > 0 winds cable in, ℓ_k = ℓ0_k − r θ_k). The cables pull
        the end-effector with F_0,k at its attachment points (`c4drake.model.lumped_mass`).
        `cable_lengths` are the straight pulley-to-attachment lengths, `applied_tensions` the
        tensions at the pulleys |F_N,k| (what the winches and t_max see), `slack` 1.0 where the
        segment at the end-effector pulls nothing. `inertia` is about the CG (at P + R c).
        """

        def _construct(self, geometry, mass, inertia, cable, cg_offset=(0.0, 0.0, 0.0),
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(geometry, CableRobotGeometry):
                raise InputError(f"geometry = {geometry!r}: must be a CableRobotGeometry")
            if not isinstance(cable, LumpedMassCable):
                raise InputError(f"cable = {cable!r}: must be a LumpedMassCable")
            m = geometry.num_cables
            if cable.unstretched_lengths.size != m:
                raise InputError(f"unstretched_lengths = {cable.unstretched_lengths.tolist()}: "
                                 f"must be {m} positive numbers (m), one per cable")
            self._geometry = copy.deepcopy(geometry)
            self._cable = copy.deepcopy(cable)
            self._mass = positive_number(mass, "mass", "kg")
            self._inertia = inertia_matrix(inertia)
            self._inverse = np.linalg.inv(self._inertia)
            self._cg_offset = vector3(cg_offset, "cg_offset")
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._body_points = np.array(geometry.body_points(), dtype=float)
            self._m = m
            n = m * cable.num_nodes * 3
            self._slices = (slice(12, 12 + m), slice(12 + m, 12 + 2 * m),
                            slice(12 + 2 * m, 12 + 2 * m + n),
                            slice(12 + 2 * m + n, 12 + 2 * m + 2 * n))
            self._zero_wrench = np.zeros(6)
            self.DeclareContinuousState(NUM_EE_STATES + cable.num_states(m))
            self._command_port = self.DeclareVectorInputPort("actuator_torques", m)
            self._wrench_port = self.DeclareVectorInputPort("external_wrench", 6)
            state = {self.xc_ticket()}
            self.DeclareVectorOutputPort("ee_state", NUM_EE_STATES, self._calc_ee_state,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("reel_state", 2 * m, self._calc_reel_state,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("cable_lengths", m, self._calc_cable_lengths,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("applied_tensions", m, self._calc_applied_tensions,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("slack", m, self._calc_slack,
                                         prerequisites_of_calc=state)
            self.DeclareVectorOutputPort("node_positions", n, self._calc_nodes,
                                         prerequisites_of_calc=state)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._geometry, other._mass, other._inertia, other._cable,
                            other._cg_offset, converter=converter)

        def get_command_input_port(self):
            return self._command_port

        def state_slices(self):
            """Slices of the state: (reel angles, reel rates, node positions, node velocities)."""
            return self._slices

        def nodes(self, x):
            """The node positions (m, N−1, 3) in the state vector x."""
            return x[self._slices[2]].reshape(self._m, self._cable.num_nodes, 3)

        def SetStaticEquilibrium(self, context, p, tensions=None, unstretched_lengths=None):
            """At rest at P = p, orientation zero, every chain in static equilibrium
            (`static_chain`) with the given `unstretched_lengths` L0_k, or else with the lengths
            that carry `tensions` at the pulleys (`static_chain_length`). The end-effector is
            in equilibrium only if the chains' forces balance its load (e.g. L0 from
            `c4drake.model.sagging.sagging_equilibrium`)."""
            p = vector3(p, "position")
            cable, m = self._cable, self._m
            attachments = p[None, :] + self._body_points
            args = (cable.num_segments, cable.weight_per_length, cable.axial_stiffness)
            if unstretched_lengths is None:
                if tensions is None:
                    raise InputError("SetStaticEquilibrium: give tensions or unstretched_lengths")
                L0 = static_chain_length(attachments, self._anchors,
                                         vector(tensions, "tensions", m, "N"), *args)
            else:
                L0 = vector(unstretched_lengths, "unstretched_lengths", m, "m")
            nodes = static_chain(attachments, self._anchors, L0, *args)[0]
            x = np.zeros(self.num_continuous_states())
            x[POSITION] = p
            x[self._slices[0]] = (cable.unstretched_lengths - L0) / cable.reel_radius
            x[self._slices[2]] = nodes.reshape(-1)
            context.get_mutable_continuous_state_vector().SetFromVector(x)

        def _state(self, context):
            return context.get_continuous_state_vector().CopyToVector()

        def _pose(self, x):
            rpy = RollPitchYaw_[T](x[ORIENTATION])
            R = rpy.ToRotationMatrix().matrix()
            return rpy, R, self._body_points @ R.T

        def _chains(self, x):
            """(rpy, R, moment arms, node accelerations, forces on the attachments, pulley
            tensions, slack flags) at the state x."""
            cable, m = self._cable, self._m
            rpy, R, arms = self._pose(x)
            attachments = x[POSITION][None, :] + arms
            velocities = x[VELOCITY][None, :] + cross_rows(x[ANGULAR_VELOCITY][None, :], arms)
            r = cable.reel_radius
            k = cable.num_nodes
            nodes = x[self._slices[2]].reshape(m, k, 3)
            node_velocities = x[self._slices[3]].reshape(m, k, 3)
            accel, forces, tensions, first = chain_accelerations(
                nodes, node_velocities, attachments, velocities, self._anchors,
                cable.unstretched_lengths - r * x[self._slices[0]], -r * x[self._slices[1]],
                cable.num_segments, cable.weight_per_length, cable.axial_stiffness,
                cable.damping)
            slack = (first <= 0.0) if first.dtype != object else np.array(
                [t.value() <= 0.0 for t in first])
            return rpy, R, arms, accel, forces, tensions, slack.astype(float)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = self._state(context)
            command = self._command_port.Eval(context)
            if T is float and not np.all(np.isfinite(command)):
                raise InputError(f"actuator_torques = {command.tolist()}: must be finite")
            rpy, R, arms, accel, forces, tensions, _ = self._chains(x)
            wrench = np.concatenate([forces.sum(axis=0), cross_rows(arms, forces).sum(axis=0)])
            wrench = wrench + external_wrench(self._wrench_port, context, self._zero_wrench)
            omega = x[ANGULAR_VELOCITY]
            a, alpha = rigid_body_acceleration(
                R, omega, wrench, self._mass, self._inertia, self._cg_offset,
                inertia_inverse=self._inverse)
            cable = self._cable
            derivatives.get_mutable_vector().SetFromVector(np.concatenate([
                x[VELOCITY], rpy.CalcRpyDtFromAngularVelocityInParent(omega), a, alpha,
                x[self._slices[1]],
                (command - cable.reel_radius * tensions) / cable.reel_inertia,
                x[self._slices[3]], accel.reshape(-1)]))

        def _calc_ee_state(self, context, output):
            output.SetFromVector(self._state(context)[:NUM_EE_STATES])

        def _calc_reel_state(self, context, output):
            x = self._state(context)
            output.SetFromVector(x[NUM_EE_STATES:NUM_EE_STATES + 2 * self._m])

        def _calc_cable_lengths(self, context, output):
            x = self._state(context)
            _, _, arms = self._pose(x)
            output.SetFromVector(unit_vectors(self._anchors, x[POSITION][None, :] + arms)[1])

        def _calc_applied_tensions(self, context, output):
            output.SetFromVector(self._chains(self._state(context))[5])

        def _calc_slack(self, context, output):
            output.SetFromVector(self._chains(self._state(context))[6])

        def _calc_nodes(self, context, output):
            output.SetFromVector(self._state(context)[self._slices[2]])

    return Impl


LumpedMassPlant = LumpedMassPlant_[None]
