"""The composite (singular-perturbation) controller as a Drake system (the law is
`c4drake.control.composite`)."""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.control.composite import composite_reel_torques
from c4drake.control.control_law import ControllerGains, commanded_acceleration, computed_torque
from c4drake.errors import InputError
from c4drake.model.rigid_body import ORIENTATION, inertia_matrix, rotation_matrix
from c4drake.validation import finite_number, positive_number, vector3


@TemplateSystem.define("CompositeController_", T_list=(float, AutoDiffXd))
def CompositeController_(T):

    class Impl(LeafSystem_[T]):
        """Computed torque on the slow (rigid) model plus a fast term damping the cables'
        stretch (`c4drake.control.composite`).

        @system
        name: CompositeController
        input_ports:
        - desired_position
        - desired_velocity
        - desired_acceleration
        - ee_state
        - reel_state
        output_ports:
        - desired_wrench
        - reel_torques
        @endsystem

        `desired_wrench`: computed torque's w (eq. 18–24, `gains`, the model `mass`,
        `inertia`, `cg_offset`), for the tension allocator (τ = r T, eq. 5). `reel_torques`
        (m): the torques added to r T at the reels, −(J_r / r) L̈(Ẍ_cmd) − k_f δ̇
        (`composite_reel_torques`), from the reel rates of `reel_state` [θ (m) ; θ̇ (m)] and
        the reels' `reel_radius`, `reel_inertia` and the cables' `axial_stiffness`;
        `fast_damping` ζ_f, `reel_feedforward` as there. Both outputs are direct-feedthrough,
        `desired_wrench` from every input but `reel_state`.
        """

        def _construct(self, geometry, mass, inertia, cg_offset, gains, reel_radius,
                       reel_inertia, axial_stiffness, fast_damping=1.0, reel_feedforward=True,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(gains, ControllerGains):
                raise InputError(f"gains = {gains!r}: must be a ControllerGains")
            gains.validate()
            self._args = (geometry, mass, inertia, cg_offset, gains, reel_radius, reel_inertia,
                          axial_stiffness, fast_damping, reel_feedforward)
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            self._body_points = np.array(geometry.body_points(), dtype=float)
            self._mass = positive_number(mass, "controller mass", "kg")
            self._inertia = inertia_matrix(inertia, "controller inertia")
            self._cg_offset = vector3(cg_offset, "controller cg_offset")
            self._kp, self._kv = gains.diagonals()
            self._reel_radius = positive_number(reel_radius, "reel_radius", "m")
            self._reel_inertia = positive_number(reel_inertia, "reel_inertia", "kg·m²")
            self._axial_stiffness = positive_number(axial_stiffness, "axial_stiffness", "N")
            self._fast_damping = finite_number(fast_damping, "controller.composite.fast_damping",
                                               "1", 0.0)
            self._reel_feedforward = bool(reel_feedforward)
            m = geometry.num_cables
            self._inputs = tuple(self.DeclareVectorInputPort(name, size) for name, size in (
                ("desired_position", 3), ("desired_velocity", 3), ("desired_acceleration", 3),
                ("ee_state", 12), ("reel_state", 2 * m)))
            self.DeclareVectorOutputPort("desired_wrench", 6, self._calc_desired_wrench,
                                         prerequisites_of_calc={
                                             port.ticket() for port in self._inputs[:4]})
            self.DeclareVectorOutputPort("reel_torques", m, self._calc_reel_torques,
                                         prerequisites_of_calc={self.all_input_ports_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, *copy.deepcopy(other._args), converter=converter)

        def _values(self, context, count):
            values = [port.Eval(context) for port in self._inputs[:count]]
            if T is float:
                for port, value in zip(self._inputs, values):
                    if not np.all(np.isfinite(value)):
                        raise InputError(f"{port.get_name()} = {value.tolist()}: must be finite")
            return values

        def _calc_desired_wrench(self, context, output):
            *desired, ee_state = self._values(context, 4)
            output.SetFromVector(computed_torque(ee_state, *desired, self._kp, self._kv,
                                                 self._mass, self._inertia, self._cg_offset))

        def _calc_reel_torques(self, context, output):
            *desired, ee_state, reel_state = self._values(context, 5)
            m = len(self._anchors)
            acceleration = commanded_acceleration(ee_state, *desired, self._kp, self._kv)
            output.SetFromVector(composite_reel_torques(
                self._anchors, self._body_points, ee_state,
                rotation_matrix(ee_state[ORIENTATION]), acceleration, reel_state[m:],
                self._reel_radius, self._reel_inertia, self._axial_stiffness,
                self._fast_damping, self._reel_feedforward))

    return Impl


CompositeController = CompositeController_[None]
