"""The sampled loops on cables that sag linearised at a point, for the certification
(`c4drake.studies.certify`): the cascade's (`cascade_loop`) and the paper's computed torque with
the sagging allocation (`computed_torque_on_sag`).

At rest at p the plant (Drake's `Linearize` of the scenario's plant at the set-point's
equilibrium, zero-order hold over the period: Φ, Γ) is closed by the cascade's law
(`c4drake.control.cascade`), linear in its state: with the inner loops on the reel state,

    τ_k = τ* − J_r k_p (θ − θ*) − J_r k_d θ̇ + (J_r k_p / r) L̂ δq,
    δq = −k_p,o (q − p) − k_v,o q̇ + k_i,o z_{k+1},   z_{k+1} = z_k + Δt (p − q_k)

(θ_d moves by L̂ δq / r with the outer loop's shift of the lengths, ℓ_d − L̂ δq). With measured
feedback (`estimator.source: estimate`) the inner loops read the encoders one period late
(the reading r_{k+1} = ℓ(t_k)) through the α–β observer, predicted one period ahead: the
loop's state gains r (m), ℓ̂ and ℓ̂̇ (m each). The outer loop's pose is taken as the plant's (the
estimator's error: µm in the runs; its dynamics are not in the certificate). The loop is
returned as (Φ_a, Γ_a, K_a) with u_k − u* = K_a s_k on the augmented state s, the form
`c4drake.studies.certify` takes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import Linearize, LinearSystem

from c4drake.build import make_allocator, make_cascade, make_plant, set_rest_state
from c4drake.control.cascade import observer_gains
from c4drake.control.control_law import computed_torque
from c4drake.design.linearization import SaturatedPoint
from c4drake.model.rigid_body import NUM_EE_STATES, POSITION, VELOCITY
from c4drake.scenario import Scenario
from c4drake.model.wrench import required_wrench


def plant_at_rest(scenario: Scenario, position):
    """(Φ, Γ) of the plant's zero-order-hold map over `controller.period`, linearised at rest
    at `position` with the cascade's set-point there (the reels holding its tensions), and the
    cascade (`make_cascade`, regulating to `position`)."""
    p = np.asarray(position, dtype=float)
    plant = make_plant(scenario, p)
    cascade = make_cascade(scenario, plant.cable, hold=p)
    if not cascade.reference.ok.all():
        raise SaturatedPoint(f"no set-point at {p.tolist()}")
    context = plant.CreateDefaultContext()
    set_rest_state(plant, cascade, context, p,
                   required_wrench(scenario.plant.mass, scenario.plant.cg_offset))
    tensions = plant.GetOutputPort("applied_tensions").Eval(context)
    plant.GetInputPort("external_wrench").FixValue(context, np.zeros(6))
    command = plant.GetInputPort("actuator_torques")
    command.FixValue(context, plant.cable.reel_radius * tensions)
    linear = Linearize(plant, context, command.get_index(),
                       plant.GetOutputPort("ee_state").get_index(),
                       equilibrium_check_tolerance=1e-6 * max(1.0, float(tensions.max())))
    discrete = DiscreteTimeApproximation(
        LinearSystem(linear.A(), linear.B(), linear.C(), linear.D()), scenario.controller.period)
    return discrete.A(), discrete.B(), cascade, plant


def cascade_loop(scenario: Scenario, position):
    """(Φ_a, Γ_a, K_a) of the cascade's sampled loop at `position` (module docstring)."""
    Phi, Gamma, cascade, plant = plant_at_rest(scenario, position)
    m = scenario.geometry.num_cables
    n = Phi.shape[0]
    dt = scenario.controller.period
    gains = cascade.gains
    r, J = cascade.reel_radius, cascade.reel_inertia
    U = scenario.geometry.unit_vectors(np.asarray(position, dtype=float))
    angle = slice(NUM_EE_STATES, NUM_EE_STATES + m)
    rate = slice(NUM_EE_STATES + m, NUM_EE_STATES + 2 * m)
    outer = (J * gains.kp / r) * U                                       # τ per δq (m, 3)
    K_x = np.zeros((m, n))
    K_x[:, POSITION] -= (gains.outer_kp + dt * gains.outer_ki) * outer   # z_k + Δt e_k
    K_x[:, VELOCITY] -= gains.outer_kv * outer
    K_z = gains.outer_ki * outer
    q = 3 if gains.outer_ki > 0.0 else 0                                  # the integral's states
    if not cascade.measured:
        K_x[:, angle] -= J * gains.kp * np.eye(m)
        K_x[:, rate] -= J * gains.kd * np.eye(m)
        Phi_a = np.block([[Phi, np.zeros((n, q))],
                          [-dt * np.eye(q, n), np.eye(q)]])
        return Phi_a, np.vstack([Gamma, np.zeros((q, m))]), np.hstack([K_x, K_z[:, :q]])
    # s = [x ; reading r (m) ; ℓ̂ (m) ; ℓ̂̇ (m) ; z (3)], ℓ = ℓ0 − r θ: δℓ = −r δθ
    l1, l2 = observer_gains(gains, dt)
    C_ell = np.zeros((m, n))
    C_ell[:, angle] = -r * np.eye(m)
    I = np.eye(m)
    # the observer after reading r: ℓ̂⁺ = (1 − l1)(ℓ̂ + Δt ℓ̂̇) + l1 r, ℓ̂̇⁺ = ℓ̂̇ + l2 (r − ℓ̂ − Δt ℓ̂̇)
    upd = np.block([[l1 * I, (1 - l1) * I, (1 - l1) * dt * I],
                    [l2 * I, -l2 * I, (1 - l2 * dt) * I]])                 # (2m, 3m) on [r, ℓ̂, ℓ̂̇]
    now = np.hstack([I, dt * I])                                         # ℓ̂ + Δt ℓ̂̇
    # τ = … + (J_r / r)(k_p δℓ_now + k_d δℓ̂̇⁺)
    K_obs = (J / r) * (gains.kp * now @ upd + gains.kd * upd[m:])        # (m, 3m)
    N = n + 3 * m + q
    Phi_a = np.zeros((N, N))
    Phi_a[:n, :n] = Phi
    Phi_a[n:n + m, :n] = C_ell                                            # next reading ℓ(t_k)
    Phi_a[n + m:n + 3 * m, n:n + 3 * m] = upd
    Phi_a[n + 3 * m:, :n] = -dt * np.eye(q, n)
    Phi_a[n + 3 * m:, n + 3 * m:] = np.eye(q)
    Gamma_a = np.vstack([Gamma, np.zeros((N - n, m))])
    K_a = np.hstack([K_x, K_obs, K_z[:, :q]])
    return Phi_a, Gamma_a, K_a


def computed_torque_on_sag(scenario: Scenario, position, step=1e-6):
    """(Φ, Γ, K) of the paper's computed torque (eq. 24) on the sagging plant at `position`,
    its wrench allocated with sag (`SaggingAllocator`: the straight QP's loop has no
    equilibrium there), sampled every `controller.period`: the plant's (Φ, Γ) at the sagging
    rest (`plant_at_rest`, the allocator's tension bounds) and K = r ∂T/∂x_ee by central
    differences of `step` (m, rad, m/s, rad/s) of the law and the allocation (float only)."""

    p = np.asarray(position, dtype=float)
    Phi, Gamma, _, plant = plant_at_rest(scenario, p)
    allocator = make_allocator(dataclasses.replace(
        scenario, allocator=dataclasses.replace(scenario.allocator, cables="catenary")))
    mass, inertia, cg = scenario.controller.model.resolve(scenario.plant,
                                                          scenario.geometry.ee_side)
    kp, kv = scenario.controller.gains().diagonals()
    zero = np.zeros(3)
    x0 = np.concatenate([p, np.zeros(9)])
    rest = allocator.equilibrium(x0, computed_torque(x0, p, zero, zero, kp, kv, mass, inertia,
                                                     cg))
    if not rest.ok:
        raise SaturatedPoint(f"no sagging equilibrium at {p.tolist()}")

    def torques(x):
        w = computed_torque(x, p, zero, zero, kp, kv, mass, inertia, cg)
        equilibrium = allocator.equilibrium(x, w, rest)
        if not equilibrium.ok:
            raise SaturatedPoint(f"the allocation saturates near {p.tolist()}")
        return plant.cable.reel_radius * equilibrium.pulley_tensions

    K = np.zeros((scenario.geometry.num_cables, Phi.shape[0]))
    for i in range(NUM_EE_STATES):
        e = np.zeros(NUM_EE_STATES)
        e[i] = step
        K[:, i] = (torques(x0 + e) - torques(x0 - e)) / (2.0 * step)
    return Phi, Gamma, K
