"""Gain-scheduled LQR for the cable robot, as pure functions: the weights, Drake's (discrete)
Riccati solution, the gain schedule over the workspace and the control law.

The LQR acts through the same tension allocation as computed torque: it outputs the wrench the
cables must supply, w = w_ff − K (x − x_d), with the model-based feed-forward w_ff of eq. 24 (the
inverse dynamics at the desired acceleration, no PD term) and full-state feedback on
x = [p, θ, v, ω, cable state] (for cables on winches the reel angles and rates). x_d holds the
desired pose and rates and the cable state that carries the allocated tensions there at rest
(`desired_cable_state`). K comes from a linearisation of plant + allocator at workspace points
(`c4drake.design.lqr_schedule`) and is interpolated at the desired position (`GainSchedule`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.controllers import (DiscreteTimeLinearQuadraticRegulator,
                                         LinearQuadraticRegulator)

from c4drake.errors import InputError
from c4drake.model.rigid_body import NUM_EE_STATES, VELOCITY


def lqr_weights(mass, inertia_moments, omega_n, zeta, num_states) -> tuple:
    """(Q, R) for which LQR on the rigid end-effector (ẍ = u / m_i per axis) gives computed
    torque's k_p = ω_n², k_v = 2ζω_n (eq. 25–27): Q = diag(m_i² ω_n⁴ on the pose,
    m_i² (4ζ² − 2) ω_n² on the rates, 0 on the cable state), R = I. Needs ζ ≥ 1/√2."""
    if not zeta >= 1.0 / np.sqrt(2.0) - 1e-12:
        raise InputError(f"controller.zeta = {zeta!r}: the LQR weights need ζ ≥ 1/√2 ≈ 0.707")
    m_i = np.concatenate([np.full(3, float(mass)), np.asarray(inertia_moments, dtype=float)])
    q = np.zeros(int(num_states))
    q[:6] = m_i**2 * omega_n**4
    q[6:12] = m_i**2 * (4.0 * zeta**2 - 2.0) * omega_n**2
    return np.diag(q), np.eye(6)


def lqr_gain(A, B, Q, R, period=0.0) -> np.ndarray:
    """K of u = −K x: Drake's `LinearQuadraticRegulator` (continuous, `period` 0) or
    `DiscreteTimeLinearQuadraticRegulator` on the sampled (A, B) with the weights Q Δt, R Δt
    (the continuous cost over one period)."""
    if period > 0.0:
        K, _ = DiscreteTimeLinearQuadraticRegulator(A, B, Q * period, R * period)
    else:
        K, _ = LinearQuadraticRegulator(A, B, Q, R)
    return np.asarray(K)


@dataclasses.dataclass
class GainSchedule:
    """Gains K (6 × n) on a regular grid over the workspace, multilinear in the position.

    `axes`: the grid's x, y and z values (ascending; an axis of one value is constant);
    `gains`: (len(x), len(y), len(z), 6, n). Outside the grid the nearest edge's gains.
    """

    axes: tuple
    gains: np.ndarray

    def __post_init__(self):
        self.axes = tuple(np.asarray(a, dtype=float).reshape(-1) for a in self.axes)
        self.gains = np.asarray(self.gains, dtype=float)
        shape = tuple(len(a) for a in self.axes)
        if len(self.axes) != 3 or self.gains.shape[:3] != shape or self.gains.ndim != 5:
            raise InputError(f"gains: shape {self.gains.shape} does not fit the axes {shape}")
        if not np.all(np.isfinite(self.gains)):
            raise InputError("gains: must be finite")
        for axis in self.axes:
            if np.any(np.diff(axis) <= 0.0):
                raise InputError(f"axes: {axis.tolist()} must be ascending")

    @property
    def num_states(self) -> int:
        return self.gains.shape[-1]

    def gain(self, position) -> np.ndarray:
        """K at `position` (3, m): multilinear interpolation between the grid's nodes."""
        K = self.gains
        for axis, value in zip(self.axes, np.asarray(position, dtype=float)):
            if len(axis) == 1:
                K = K[0]
                continue
            i = int(np.clip(np.searchsorted(axis, value) - 1, 0, len(axis) - 2))
            s = float(np.clip((value - axis[i]) / (axis[i + 1] - axis[i]), 0.0, 1.0))
            K = (1.0 - s) * K[i] + s * K[i + 1]
        return K


def desired_cable_state(cable, lengths, length_rates, tensions) -> np.ndarray:
    """The cable state that carries `tensions` at the straight lengths L_k
    (`CableModel.rest_state`), with the rates that follow the lengths' rates L̇_k at those
    tensions (reel rate θ̇ = −L̇ EA / ((EA + T) r) for `ElasticWinchCable`); empty for a cable
    without state."""
    if not cable.state_names:
        return np.zeros(0)
    state = cable.rest_state(lengths, tensions)
    m = len(lengths)
    EA = cable.axial_stiffness
    state[m:] = -np.asarray(length_rates) * EA / ((EA + tensions) * cable.reel_radius)
    return state


def lqr_wrench(feedforward, K, state, desired_state) -> np.ndarray:
    """w = w_ff − K (x − x_d) (works on float and AutoDiffXd arrays of the state)."""
    return feedforward - K @ (state - desired_state)


def length_rates(unit, velocity) -> np.ndarray:
    """L̇_k = −L̂_k · v for a translating end-effector (L̂_k towards the pulley)."""
    return -(np.asarray(unit) @ np.asarray(velocity, dtype=float))


def desired_ee_state(position, velocity) -> np.ndarray:
    """[p_d, 0, v_d, 0]: the desired pose, level and not rotating."""
    x = np.zeros(NUM_EE_STATES)
    x[:3] = position
    x[VELOCITY] = velocity
    return x
