"""The composite (singular-perturbation) controller for elastic cables on reels, as pure
functions (after Khosravi & Taghirad, "Dynamic modeling and control of parallel robots with
elastic cables: singular perturbation approach", IEEE T-RO 30(3), 2014: a rigid controller on
the slow model plus a corrective term that makes the fast dynamics asymptotically stable).

The plant (`c4drake.model.cables.ElasticWinchCable`): reel J_r θ̈_k = τ_k − r T_k, tension
T_k = EA δ_k / ℓ_k + c_k δ̇_k on the stretch δ_k = L_k − (ℓ0_k − r θ_k). Split by time scale:

- slow: the end-effector on rigid cables (δ constant) with its reels, θ̈_k = −L̈_k / r. The
  computed torque of eq. 24–27 (`c4drake.control.control_law.computed_torque`) gives the wrench
  w = M Ẍ_cmd + V − G, allocated to T with J T = w (eq. 3); the reel torques that drive the
  rigid model along Ẍ_cmd are then τ_s,k = r T_k − (J_r / r) L̈_k(Ẍ_cmd) (eq. 5 plus the reels'
  inertia the paper's rigid model lacks, `reel_feedforward_torques`);
- fast: each reel on its cable's stiffness with the end-effector frozen,
  J_r δ̈_k + r k_f,k δ̇_k + r² (EA / ℓ_k) δ_k = r τ_s,k under the corrective term
  τ_f,k = −k_f,k δ̇_k (`fast_torques`), δ̇_k = L̇_k + r θ̇_k (`stretch_rates`). The gain
  k_f,k = 2 ζ_f √(J_r EA / ℓ_k) gives that mode the damping ratio ζ_f (critical at ζ_f = 1;
  the rope's own dashpot c_k adds to it), `fast_damping_gains`.

The composite command is τ = τ_s + τ_f: the allocator supplies r T, `composite_reel_torques`
the rest, −(J_r / r) L̈(Ẍ_cmd) − k_f δ̇. Every function works on float arrays and on object
arrays of AutoDiffXd alike.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractValue

from c4drake.model.geometry import unit_vectors
from c4drake.model.rigid_body import ANGULAR_VELOCITY, POSITION, VELOCITY, cross_rows


def _values(x):
    x = np.asarray(x)
    return x if x.dtype != object else ExtractValue(x)[:, 0]


def fast_damping_gains(axial_stiffness, lengths, reel_inertia, damping_ratio=1.0):
    """k_f,k = 2 ζ_f √(J_r EA / ℓ_k) (N·s, torque per m/s of stretch rate): the damping ratio
    ζ_f of the fast mode of reel k on its cable, ω_f,k = r √(EA / (ℓ_k J_r)) (module
    docstring). `lengths` ℓ_k (m) are taken as values (gains, not states)."""
    k = float(axial_stiffness) / _values(lengths).astype(float)
    return 2.0 * float(damping_ratio) * np.sqrt(float(reel_inertia) * k)


def attachment_kinematics(anchors, body_points, ee_state, R):
    """(L̂ (m, 3), L (m,), r_k = R b_k (m, 3), v_k = v + ω × r_k (m, 3)) of the attachment
    points at the end-effector state [p, θ, v, ω] with rotation R."""
    arms = np.asarray(body_points) @ R.T
    unit, lengths = unit_vectors(anchors, ee_state[POSITION][None, :] + arms)
    velocity = ee_state[VELOCITY][None, :] + cross_rows(ee_state[ANGULAR_VELOCITY][None, :], arms)
    return unit, lengths, arms, velocity


def stretch_rates(unit, point_velocities, reel_rates, reel_radius):
    """δ̇_k = L̇_k + r θ̇_k with L̇_k = −L̂_k · v_k (L̂ towards the pulley, v_k the attachment
    point's velocity): the rate of the stretch δ_k = L_k − (ℓ0_k − r θ_k)."""
    return -(unit * point_velocities).sum(axis=1) + reel_radius * reel_rates


def length_accelerations(unit, lengths, arms, point_velocities, omega, acceleration,
                         angular_acceleration):
    """L̈_k = −L̂_k · a_k + (|v_k|² − (L̂_k · v_k)²) / L_k with
    a_k = a + α × r_k + ω × (ω × r_k): the straight lengths' accelerations for the
    end-effector's acceleration a and angular acceleration α (base frame)."""
    omega = omega[None, :]
    a_k = (acceleration[None, :] + cross_rows(angular_acceleration[None, :], arms)
           + cross_rows(omega, cross_rows(omega, arms)))
    along = (unit * point_velocities).sum(axis=1)
    return (-(unit * a_k).sum(axis=1)
            + ((point_velocities * point_velocities).sum(axis=1) - along * along) / lengths)


def reel_feedforward_torques(length_accelerations_, reel_radius, reel_inertia):
    """J_r θ̈_k = −(J_r / r) L̈_k: the reel torques that accelerate the reels of the rigid
    (slow) model, on which θ_k = (ℓ0_k − L_k + δ_k) / r with δ_k constant."""
    return -(float(reel_inertia) / float(reel_radius)) * length_accelerations_


def fast_torques(stretch_rates_, gains):
    """τ_f,k = −k_f,k δ̇_k: the corrective term that damps the cables' stretch."""
    return -gains * stretch_rates_


def composite_reel_torques(anchors, body_points, ee_state, R, commanded_acceleration,
                           reel_rates, reel_radius, reel_inertia, axial_stiffness,
                           fast_damping=1.0, reel_feedforward=True):
    """τ − r T = −(J_r / r) L̈_k(Ẍ_cmd) − k_f,k δ̇_k (m,): what the composite law adds to the
    allocator's reel torques r T (module docstring). `commanded_acceleration` [a ; α] (6,) is
    computed torque's Ẍ_cmd (`c4drake.control.control_law.commanded_acceleration`), `reel_rates` θ̇_k;
    ζ_f = `fast_damping` (0: no corrective term); `reel_feedforward` False drops the reels'
    inertia from the slow command."""
    unit, lengths, arms, velocity = attachment_kinematics(anchors, body_points, ee_state, R)
    gains = fast_damping_gains(axial_stiffness, lengths, reel_inertia, fast_damping)
    torques = fast_torques(stretch_rates(unit, velocity, reel_rates, reel_radius), gains)
    if reel_feedforward:
        torques = torques + reel_feedforward_torques(length_accelerations(
            unit, lengths, arms, velocity, ee_state[ANGULAR_VELOCITY],
            commanded_acceleration[:3], commanded_acceleration[3:]), reel_radius, reel_inertia)
    return torques

