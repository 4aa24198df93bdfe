"""The cascade controller of a cable robot on winches, as pure functions: joint-space set-points
from the inverse kinematics with sag, per-winch inner loops, an outer task-space loop.

This is the structure real cable robots run (IPAnema, CoGiRo): a planner turns the task-space
path into each winch's cable length and tension; every winch's servo tracks its length; a slow
outer loop corrects the set-points from the end-effector's measured pose.

- **Set-points** (`joint_reference`). At the path's samples, the wrench the cables must supply
  is eq. 24's feed-forward without its PD term, w_d = [m (q̈_d − g) ; c × m (q̈_d − g)] (eq. 20,
  level end-effector), and the unstretched lengths ℓ_d and pulley tensions T_d for which elastic
  catenaries supply it at q_d are the inverse kinematics with sag (`sagging_equilibrium`, within
  [t_min, t_max]); ℓ_d(t) is a C² cubic spline through them (Drake's `PiecewisePolynomial`,
  not-a-knot ends), so ℓ̇_d and ℓ̈_d are its derivatives.
- **Inner loop** (`winch_torques`), per winch, on its free length ℓ = ℓ0 − r θ (eq. 5's reel):
  J_r θ̈ = τ − r T, so ℓ̈ = −(r / J_r)(τ − r T). The law
      τ = r T_d − (J_r / r) ℓ̈_d + (J_r / r) [k_p (ℓ − ℓ_d) + k_d (ℓ̇ − ℓ̇_d)]
  gives the error e = ℓ − ℓ_d the dynamics ë + k_d ė + k_p e = (r² / J_r)(T − T_d), with
  k_p = ω_i², k_d = 2 ζ_i ω_i.
- **Outer loop** (`outer_correction`): the set-point pose moves by
  δq = k_p,o (q_d − q̂) + k_v,o (q̇_d − q̂̇) + k_i,o ∫ (q_d − q̂) dt, and the lengths with it to first
  order, ℓ_d + ∂ℓ/∂q δq with ∂ℓ_k/∂q = −L̂_kᵀ (eq. 4's unit vectors, towards the pulley): the
  integral removes the steady error that model error leaves.
- **Reel observer** (`observer_step`): the free lengths' rates from the encoders, an α–β filter
  (ℓ̂, ℓ̂̇) of bandwidth ω_o: predict ℓ̂ + Δt ℓ̂̇, correct by l₁ = 2 ζ_o ω_o Δt, l₂ = ω_o² Δt on
  the reading's innovation.

(No `from __future__ import annotations`: the scenario's `CascadeConfig` extends `CascadeGains`,
and `yaml_load_typed` reads the field types.)
"""

import dataclasses

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from c4drake.errors import InputError
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.tensions import STATUS_CODES
from c4drake.model.wrench import GRAVITY

#: Status codes of the set-points (the `allocation_status` output): the allocator's.
OK, INFEASIBLE = float(STATUS_CODES["ok"]), float(STATUS_CODES["infeasible"])


@dataclasses.dataclass
class CascadeGains:
    """The inner loops' ω_i (rad/s) and ζ_i; the outer loop's k_p,o (1), k_v,o (s) and k_i,o
    (1/s); the reel observer's ω_o (rad/s) and ζ_o."""

    inner_bandwidth: float = 100.0
    inner_damping: float = 1.0
    outer_kp: float = 0.0
    outer_kv: float = 0.0
    outer_ki: float = 0.0
    observer_bandwidth: float = 300.0
    observer_damping: float = 1.0

    @property
    def kp(self) -> float:
        return self.inner_bandwidth**2

    @property
    def kd(self) -> float:
        return 2.0 * self.inner_damping * self.inner_bandwidth


def feedforward_wrench(acceleration, mass, cg_offset=(0.0, 0.0, 0.0), g=GRAVITY) -> np.ndarray:
    """w_d = [m (a − g) ; c × m (a − g)] (eq. 20 and 24 without the PD term, level and not
    rotating), for accelerations a (3,) or (n, 3)."""
    a = np.asarray(acceleration, dtype=float)
    force = float(mass) * (a - np.array([0.0, 0.0, -g]))
    return np.concatenate([force, np.cross(np.asarray(cg_offset, dtype=float), force)], axis=-1)


@dataclasses.dataclass
class JointReference:
    """The winches' set-points along a path: at `times` (n,), the unstretched lengths
    `free_lengths` ℓ_d and the pulley tensions `tensions` T_d (n, m), whether each sample's
    equilibrium was found (`ok`, n) and the wrench the cables' static forces supply there
    (`wrenches`, (n, 6)); `dashpots` (n, m; default none): the cables' dashpot forces along the
    path, which the winches hold on top of T_d. `at(t)` interpolates (held beyond the ends)."""

    times: np.ndarray
    free_lengths: np.ndarray
    tensions: np.ndarray
    ok: np.ndarray
    wrenches: np.ndarray
    dashpots: np.ndarray = None

    def __post_init__(self):
        self.times = np.asarray(self.times, dtype=float)
        self.free_lengths = np.asarray(self.free_lengths, dtype=float)
        self.tensions = np.asarray(self.tensions, dtype=float)
        self.ok = np.asarray(self.ok, dtype=bool)
        self.wrenches = np.asarray(self.wrenches, dtype=float).reshape(-1, 6)
        self.dashpots = (np.zeros_like(self.tensions) if self.dashpots is None
                         else np.asarray(self.dashpots, dtype=float))
        winch = self.tensions + self.dashpots
        if len(self.times) == 1:
            self._lengths = PiecewisePolynomial(self.free_lengths[0][:, None])
            self._tensions = PiecewisePolynomial(self.tensions[0][:, None])
            self._winch = PiecewisePolynomial(winch[0][:, None])
            self._wrenches = PiecewisePolynomial(self.wrenches[0][:, None])
        else:
            self._lengths = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                self.times, self.free_lengths.T, periodic_end_condition=False)
            self._tensions = PiecewisePolynomial.FirstOrderHold(self.times, self.tensions.T)
            self._winch = PiecewisePolynomial.FirstOrderHold(self.times, winch.T)
            self._wrenches = PiecewisePolynomial.FirstOrderHold(self.times, self.wrenches.T)
        self._rate = self._lengths.derivative(1)
        self._acceleration = self._lengths.derivative(2)
        self._tables = None

    @property
    def num_cables(self) -> int:
        return self.free_lengths.shape[1]

    def wrench(self, t: float) -> np.ndarray:
        """The cables' static wrench at time t (held beyond the ends)."""
        return self._wrenches.value(min(max(float(t), self.times[0]), self.times[-1]))[:, 0]

    def pulley_tensions(self, t: float) -> np.ndarray:
        """T_d at time t (held beyond the ends)."""
        return self._tensions.value(min(max(float(t), self.times[0]), self.times[-1]))[:, 0]

    def tables(self):
        """(times, ok, spline, holds) of `c4drake.control.cascade_kernels.setpoints`: each
        segment's polynomials with the coefficients Drake holds (ℓ_d's cubic; ℓ̇_d's and ℓ̈_d's
        as Drake's `derivative` makes them; the first-order holds' value and slope), built on
        the first call."""
        if self._tables is None:
            m, n = self.num_cables, len(self.times)
            samples = np.concatenate([self.tensions + self.dashpots, self.tensions,
                                      self.wrenches], axis=1)
            spline = np.zeros((max(n - 1, 1), m, 9))
            holds = np.zeros((max(n - 1, 1), 2 * m + 6, 2))
            holds[:, :, 0] = samples[:max(n - 1, 1)]
            if n == 1:
                spline[0, :, 0] = self.free_lengths[0]
            else:
                cubic = np.zeros((n - 1, m, 4))
                for i in range(n - 1):
                    for k, polynomial in enumerate(self._lengths.getPolynomialMatrix(i)[:, 0]):
                        c = polynomial.GetCoefficients()
                        cubic[i, k, :len(c)] = c
                spline[:, :, :4] = cubic
                spline[:, :, 4:7] = cubic[:, :, 1:] * np.array([1.0, 2.0, 3.0])
                spline[:, :, 7:] = (cubic[:, :, 2:] * np.array([2.0, 3.0])) * np.array([1.0, 2.0])
                holds[:, :, 1] = (samples[1:] - samples[:-1]) / (self.times[1:]
                                                                 - self.times[:-1])[:, None]
            self._tables = (self.times, self.ok, np.ascontiguousarray(spline),
                            np.ascontiguousarray(holds))
        return self._tables

    def at(self, t: float):
        """(ℓ_d, ℓ̇_d, ℓ̈_d, T_d + dashpots, status) at time t: the lengths, their rates (zero
        outside the samples) and the tensions the winches hold."""
        t = float(t)
        inside = self.times[0] <= t <= self.times[-1] and len(self.times) > 1
        tc = min(max(t, self.times[0]), self.times[-1])
        k = min(int(np.searchsorted(self.times, tc)), len(self.times) - 1)
        status = OK if self.ok[k] and self.ok[max(k - 1, 0)] else INFEASIBLE
        zero = np.zeros(self.num_cables)
        return (self._lengths.value(tc)[:, 0],
                self._rate.value(tc)[:, 0] if inside else zero,
                self._acceleration.value(tc)[:, 0] if inside else zero,
                self._winch.value(tc)[:, 0], status)


#: The set-points' wrench tolerance, relative to |w|: 1e-8 of 1000 N moves the end-effector by
#: nanometres (its stiffness is ≥ 2.8 kN/m), where the Newton–SQP's floor can sit above 1e-10.
SETPOINT_TOLERANCE = 1e-8


def sagging_setpoints(geometry, rope, t_min=0.0, t_max=10_000.0, t_ref=None):
    """The set-point solver for elastic catenaries of `rope`: solve(q, w, warm) → (ℓ, T, ok,
    warm) by `sagging_equilibrium` (`kinematics.sagging_inverse_kinematics`: the pulley tensions
    within [t_min, t_max], nearest `t_ref`), to `SETPOINT_TOLERANCE`. A position solved before
    (in an earlier pass of `joint_reference`, or by the previous sample of a path that holds
    still) reuses that solve's taut limits (`limits_from`), which depend on the position alone."""
    solved = {}

    def solve(position, wrench, warm):
        key = np.asarray(position, dtype=float).tobytes()
        equilibrium = sagging_equilibrium(geometry, position, rope, wrench, t_min, t_max,
                                          warm_start=warm, t_ref=t_ref,
                                          tolerance=SETPOINT_TOLERANCE,
                                          limits_from=solved.pop(key, None))
        solved[key] = equilibrium.limits
        # the bounds hold to the solver's tolerance (≈ 1e-7 N): clipped onto them
        return (equilibrium.unstretched_lengths,
                np.clip(equilibrium.pulley_tensions, t_min, t_max), equilibrium.ok,
                equilibrium if equilibrium.ok else warm)

    return solve


def elastic_setpoints(geometry, allocator, axial_stiffness):
    """The set-point solver for straight elastic cables: T from `allocator`
    (`c4drake.model.allocation.Allocator`, J T = w, eq. 3) and ℓ_k = L_k EA / (EA + T_k)."""

    def solve(position, wrench, warm):
        allocation = allocator.allocate(geometry.jacobian(position), wrench)
        tensions = np.maximum(allocation.tensions, 0.0)
        lengths = geometry.cable_lengths(position) * axial_stiffness / (axial_stiffness
                                                                         + tensions)
        return lengths, tensions, allocation.status == "ok", None

    return solve


def dashpot_forces(geometry, damping, positions, velocities, free_length_rates):
    """The cables' dashpots d_k = c_k (L̇_k − ℓ̇_k) along the chords (`ElasticWinchCable`;
    `CatenaryWinchCable`'s act along the end tangents, a sag angle off the chord: this is its
    straight-cable approximation), L̇_k = −L̂_k · q̇ (n, m), and their wrench on the
    end-effector about P, [Σ d_k L̂_k ; Σ r_k × d_k L̂_k] (n, 6), for a level end-effector at
    `positions` (n, 3)."""
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    U = np.array([geometry.unit_vectors(p) for p in P])                  # (n, m, 3)
    rates = -np.einsum("nkj,nj->nk", U, np.asarray(velocities, dtype=float).reshape(-1, 3))
    d = np.asarray(damping, dtype=float) * (rates - free_length_rates)
    arms = geometry.body_points()
    force = U * d[:, :, None]
    wrench = np.concatenate([force.sum(axis=1), np.cross(arms[None], force).sum(axis=1)],
                            axis=1)
    return d, wrench


def joint_reference(times, positions, accelerations, mass, solve, cg_offset=(0.0, 0.0, 0.0),
                    progress=None, geometry=None, damping=None, velocities=None,
                    passes=2) -> JointReference:
    """The set-points at the path's samples (`times`, `positions` and `accelerations`, (n, 3)):
    `solve(q, w, warm)` (`sagging_setpoints` or `elastic_setpoints`), each sample warm-started
    from the last, for the feed-forward wrench of eq. 24 (`feedforward_wrench`). With the
    cables' `damping` c_k (N·s/m) and the path's `velocities`, each further pass (`passes` in
    all) takes the dashpots along the previous pass's rates off the wrench (`dashpot_forces`)
    and adds them to the tensions the winches hold (a fixed-point iteration: one correction
    takes the dashpots of the circle at t_min = 500 N from 7.8 N to their change between the
    passes). `progress(k, n)` is called after each sample."""
    times = np.asarray(times, dtype=float).reshape(-1)
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    W = feedforward_wrench(np.asarray(accelerations, dtype=float).reshape(-1, 3), mass,
                           cg_offset)
    if not (len(times) == len(P) == len(W)) or len(times) == 0:
        raise InputError(f"times, positions, accelerations: {len(times)}, {len(P)}, {len(W)} "
                         "samples; must be as many, at least one")
    W0 = W
    passes = int(passes) if damping is not None and len(times) > 1 else 1
    dashpots = np.zeros((len(P), geometry.num_cables if geometry is not None else 0))
    first = None                            # the first sample's solution warm-starts a pass
    for k_pass in range(passes):
        lengths, tensions, ok = [], [], np.zeros(len(P), dtype=bool)
        warm = first
        for k, (p, w) in enumerate(zip(P, W)):
            ell, tension, ok[k], warm = solve(p, w, warm)
            if k == 0:
                first = warm
            lengths.append(ell)
            tensions.append(tension)
            if progress is not None:
                progress(k_pass * len(P) + k + 1, passes * len(P))
        reference = JointReference(times, np.array(lengths), np.array(tensions), ok, W)
        if k_pass + 1 < passes:
            rates = np.array([reference.at(t)[1] for t in times])
            dashpots, dashpot_wrench = dashpot_forces(geometry, damping, P, velocities, rates)
            W = W0 - dashpot_wrench
    if passes > 1:
        reference = JointReference(times, reference.free_lengths, reference.tensions, ok, W,
                                   dashpots)
    return reference


def winch_torques(reference, free_lengths, free_length_rates, gains: CascadeGains, reel_radius,
                  reel_inertia) -> np.ndarray:
    """τ = r T_d − (J_r / r) ℓ̈_d + (J_r / r) [k_p (ℓ − ℓ_d) + k_d (ℓ̇ − ℓ̇_d)] (module
    docstring), `reference` = (ℓ_d, ℓ̇_d, ℓ̈_d, T_d)."""
    ell_d, rate_d, accel_d, tension_d = reference
    scale = reel_inertia / reel_radius
    return (reel_radius * tension_d - scale * accel_d
            + scale * (gains.kp * (free_lengths - ell_d)
                       + gains.kd * (free_length_rates - rate_d)))


def length_jacobian(unit_vectors) -> np.ndarray:
    """∂ℓ/∂q = −L̂ᵀ rows (m, 3), L̂_k towards the pulley (eq. 4)."""
    return -np.asarray(unit_vectors, dtype=float)


def outer_correction(gains: CascadeGains, position_error, velocity_error, integral) -> np.ndarray:
    """δq = k_p,o e + k_v,o ė + k_i,o ∫e (m), e = q_d − q̂."""
    return (gains.outer_kp * np.asarray(position_error)
            + gains.outer_kv * np.asarray(velocity_error) + gains.outer_ki * np.asarray(integral))


def observer_gains(gains: CascadeGains, period: float) -> tuple[float, float]:
    """(l₁, l₂) = (2 ζ_o ω_o Δt, ω_o² Δt) of the α–β reel observer."""
    w, z = gains.observer_bandwidth, gains.observer_damping
    l1, l2 = 2.0 * z * w * period, w * w * period
    if not 0.0 < l1 < 2.0 or not 0.0 < l2 * period < 4.0 - 2.0 * l1:
        raise InputError(f"controller.cascade.observer_bandwidth = {w!r}: too high for the "
                         f"sampling period {period:g} s (the α–β filter would be unstable; "
                         f"need 2 ζ_o ω_o Δt < 2)")
    return l1, l2


def observer_step(estimate, rate, measured, period, l1, l2):
    """One α–β step: (ℓ̂, ℓ̂̇) after the reading `measured` (predict ℓ̂ + Δt ℓ̂̇, correct)."""
    predicted = estimate + period * rate
    innovation = measured - predicted
    return predicted + l1 * innovation, rate + l2 * innovation
