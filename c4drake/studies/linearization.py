"""Linearisation of the closed loop at workspace points: poles, margins, the LQR comparison and the
disturbance response (the gain sweeps over them are `c4drake.studies.gain_sweep`). The regulating
loop, its equilibrium and how the sampled loop is assembled from Drake's linearisations of its
pieces are `c4drake.design.linearization`, which controller design shares."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.primitives import Linearize, LinearSystem

# The regulating loop's pieces are design's (`c4drake.design.linearization`); the names the
# linearisation studies have always offered stay importable from here.
from c4drake.design.linearization import (ERROR, PIECE_RTOL, TENSIONS, NoEquilibrium,  # noqa: F401
                                          OperatingPoint, Regulator, SaturatedPoint,
                                          allocation_structure,
                                          build_regulator, equilibrium, gains_for,
                                          is_discrete, on_every_piece, residual_tolerance,
                                          stability_margin, taylor_approximation)
from c4drake.errors import InputError
from c4drake.scenario import Scenario
from c4drake.model.tensions import NonSmoothAllocation
from c4drake.validation import vector3


def linearize_closed_loop(scenario: Scenario, position, gains=None, period=None,
                          time=0.0) -> LinearSystem:
    """The closed loop regulating to `position`, linearised at its equilibrium (Drake).

    Input: the external wrench W_R (6, about P in {B}); output: [position error p_d − p (3) ;
    cable tensions (12)]. Continuous control (`period` 0, default the scenario's
    `controller.period`): `Linearize` of the whole diagram. Sampled control: the discrete
    zero-order-hold map with `time_period` = period (see the module docstring).

    Where the allocation's active set is degenerate (`TensionQP.structure`) the loop is
    linearised on every smooth piece of the allocation meeting there (`on_every_piece`): one
    answer if they agree, else `NonSmoothAllocation`. `SaturatedPoint` where the allocation
    cannot hold the end-effector at p_d. With faults (continuous control), the loop after those
    scheduled by `time` (`CableFaults.StartFaults`), their discrete state held
    (`taylor_approximation`; Drake's `Linearize` refuses mixed continuous and discrete state).
    """
    period = scenario.controller.period if period is None else float(period)
    if period != 0.0:
        if scenario.estimator.source == "estimate":
            raise InputError("estimator.source = 'estimate': a sampled loop with the estimator "
                             "cannot be linearised here (set controller.period to 0)")
        if scenario.faults:
            raise InputError("faults: a sampled loop with faults cannot be linearised here "
                             "(set controller.period to 0, or remove the faults)")
        return OperatingPoint(scenario, position, gains).closed_loop(gains, period)
    regulator = build_regulator(scenario, position, gains, time)
    context = equilibrium(regulator)

    def linearize():
        if regulator.faults is not None:
            return LinearSystem(*taylor_approximation(regulator, context))
        return Linearize(regulator.diagram, context,
                         equilibrium_check_tolerance=residual_tolerance(regulator.diagram,
                                                                         context))

    try:
        return linearize()
    except NonSmoothAllocation as error:
        allocator_context = regulator.allocator.GetMyMutableContextFromRoot(context)
        return on_every_piece(error, lambda piece: regulator.allocator.set_derivative_active_set(
            allocator_context, piece), linearize)


class ClosedLoopLinearizer:
    """`linearize_closed_loop` at many points, the diagram built and converted once.

    `linearize_closed_loop` builds the regulating loop, and Drake's `Linearize` converts it to
    AutoDiffXd, at every call (about 3.5 of its 6.5 ms, and pydrake never frees the Python
    systems it builds). This keeps one regulator and its `ToAutoDiffXd` copy and moves only the
    set point p_d (a source parameter): at each point the float loop is brought to its
    equilibrium (`equilibrium`), its time, state and parameters are copied into the AutoDiffXd
    context, and one evaluation with derivatives seeded on [x ; W_R] gives A, B (of ẋ) and C, D
    (of the output) — what `Linearize` computes, to round-off (tested).

    That needs a plant whose physics do not depend on where it was built: the rigid plant.
    The elastic plant's dashpots c_k are fixed by the cable lengths at its reference position,
    the encoders of a loop with the estimator are zeroed there, and a sampled loop
    (`period` > 0) is assembled from pieces (`OperatingPoint`); these go through
    `linearize_closed_loop` at every point.
    """

    def __init__(self, scenario: Scenario, gains=None, period=None):
        self.scenario = scenario
        self.gains = gains
        self.period = scenario.controller.period if period is None else float(period)
        self.regulator = build_regulator(scenario, scenario.start_position(), gains)
        self.reuses_diagram = (self.period == 0.0
                               and not self.regulator.plant.cable.built_for_reference
                               and self.regulator.estimator is None)
        if not self.reuses_diagram:
            return
        diagram = self.regulator.diagram
        self._context = diagram.CreateDefaultContext()
        diagram.get_input_port(0).FixValue(self._context, np.zeros(6))
        self._autodiff = diagram.ToAutoDiffXd()
        self._autodiff_context = self._autodiff.CreateDefaultContext()
        n = self._context.num_continuous_states()
        self._num_states = n
        self._seed = np.eye(n + 6)

    def linearize(self, position) -> LinearSystem:
        """The closed loop regulating to `position`, linearised at its equilibrium:
        input W_R (6), output [p_d − p (3) ; tensions (12)] (as `linearize_closed_loop`)."""
        if not self.reuses_diagram:
            return linearize_closed_loop(self.scenario, position, self.gains, self.period)
        self.regulator.position = vector3(position, "position")
        context = equilibrium(self.regulator, context=self._context)
        x = context.get_continuous_state_vector().CopyToVector()
        n = self._num_states
        ad, ad_context = self._autodiff, self._autodiff_context

        def linearize():
            ad_context.SetTimeStateAndParametersFrom(context)
            seeded = InitializeAutoDiff(np.concatenate([x, np.zeros(6)]), self._seed)
            ad_context.SetContinuousState(seeded[:n, 0])
            ad.get_input_port(0).FixValue(ad_context, seeded[n:, 0])
            f = ExtractGradient(ad.EvalTimeDerivatives(ad_context).CopyToVector())
            g = ExtractGradient(ad.get_output_port(0).Eval(ad_context))
            return LinearSystem(f[:, :n], f[:, n:], g[:, :n], g[:, n:])

        try:
            return linearize()
        except NonSmoothAllocation as error:
            allocator = self.regulator.allocator
            allocator_context = allocator.GetMyMutableContextFromRoot(context)
            return on_every_piece(error, lambda piece: allocator.set_derivative_active_set(
                allocator_context, piece), linearize)

    def poles(self, position) -> np.ndarray:
        """Eigenvalues of A at `position` (as `closed_loop_poles`)."""
        return np.linalg.eigvals(self.linearize(position).A())


def closed_loop_poles(scenario: Scenario, position, gains=None, period=None) -> np.ndarray:
    """Eigenvalues of `linearize_closed_loop`'s A: continuous poles, or the discrete map's.
    For many points use `ClosedLoopLinearizer`, which builds the diagram once."""
    return np.linalg.eigvals(linearize_closed_loop(scenario, position, gains, period).A())


def point_structure(scenario: Scenario, position):
    """The allocation's `ActiveSetStructure` at the regulating loop's equilibrium near
    `position` (continuous control; None for the paper's methods)."""
    regulator = build_regulator(scenario, position)
    return allocation_structure(regulator, equilibrium(regulator))


#: Imaginary parts below this fraction of |pole| are printed as 0: a defective double pole
#: (ζ = 1) computed from an A with round-off δ splits by about √δ (±5e-5j at ω_n = 50 rad/s).
POLE_PRINT_RTOL = 1e-4


def clean_poles(poles, rtol=POLE_PRINT_RTOL) -> np.ndarray:
    """`poles` with imaginary parts below `rtol` × |pole| set to zero (for printing), sorted
    by real then imaginary part."""
    poles = np.asarray(poles, dtype=complex)
    poles = np.where(np.abs(poles.imag) <= rtol * np.abs(poles), poles.real + 0j, poles)
    return poles[np.lexsort((poles.imag, poles.real))]


def is_stable(margin: float, discrete: bool, tolerance: float = 1e-9) -> bool:
    return bool(margin < 1.0 - tolerance if discrete else margin < -tolerance)


def damping_ratios(poles, period: float = 0.0) -> np.ndarray:
    """ζ = −Re s / |s| of each pole, s = ln(z) / Δt for discrete poles z."""
    poles = np.asarray(poles, dtype=complex)
    s = np.log(poles) / period if period > 0.0 else poles
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.abs(s) > 0.0, -s.real / np.abs(s), 1.0)


def frequency_response(system, omega, inputs=slice(0, 3), outputs=ERROR) -> np.ndarray:
    """H(jω) = C (sI − A)⁻¹ B + D at s = jω (continuous) or z = e^{jωΔt} (discrete, below the
    Nyquist frequency π/Δt), for the selected inputs and outputs; (len(omega), ny, nu) complex.

    The defaults are the disturbance response: external force F_R (N) → position error (m)."""
    A, B, C, D = system.A(), system.B()[:, inputs], system.C()[outputs], system.D()[outputs,
                                                                                     inputs]
    period = system.time_period()
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    s = np.exp(1j * omega * period) if period > 0.0 else 1j * omega
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(sk * np.eye(n) - A, B) + D for sk in s])


def structural_frequencies(operating_point: OperatingPoint) -> np.ndarray:
    """Undamped mode frequencies (rad/s) of the end-effector on its cables with the reels locked:
    √eig(−∂(v̇, ω̇)/∂(p, θ)) of the open-loop plant's linearisation, ascending. For the rigid
    plant the cables add no stiffness (the frequencies are those of gravity alone, ≈ 0)."""
    A = operating_point.plant.A()
    return np.sort(np.sqrt(np.linalg.eigvals(-A[6:12, 0:6]).real.clip(min=0.0)))


@dataclasses.dataclass
class LqrComparison:
    """Computed-torque PD against Drake's LQR on the same linearised plant (input: the desired
    wrench w, through the allocator; u = −K δx). `K_ct`, `K_lqr`: 6 × n gains;
    `poles_ct`, `poles_lqr`: the closed-loop poles; `Q`, `R`: the LQR weights."""

    K_ct: np.ndarray
    K_lqr: np.ndarray
    poles_ct: np.ndarray
    poles_lqr: np.ndarray
    Q: np.ndarray
    R: np.ndarray


def lqr_comparison(scenario: Scenario, position, omega_n=None, zeta=None) -> LqrComparison:
    """LQR with the weights for which computed torque is optimal on the rigid model.

    For ẍ = u / m_i per axis (m_i = m or a principal moment of the controller's model),
    LQR with Q = diag(m_i² ω_n⁴ on the pose, m_i² (4ζ² − 2) ω_n² on the rates), R = I gives
    exactly k_p = ω_n², k_v = 2ζω_n (needs ζ ≥ 1/√2); reel states get no weight. On the elastic
    plant the LQR, with full state feedback, shows what the cable dynamics allow.
    """
    gains = gains_for(scenario, omega_n, zeta)
    omega = np.sqrt(np.asarray(gains.kp, dtype=float)[0])
    zeta_value = float(gains.kv[0]) / (2.0 * omega)
    if zeta_value < 1.0 / np.sqrt(2.0) - 1e-12:
        raise InputError(f"zeta = {zeta_value!r}: the inverse-optimal LQR weights need "
                         "ζ ≥ 1/√2 ≈ 0.707")
    point = OperatingPoint(scenario, position, gains)
    A, B, C = point.plant.A(), point.plant.B(), point.plant.C()
    C_ee = C[:12]
    m = point.num_cables
    A_w = A + B[:, :m] @ point.allocator_state @ C_ee
    B_w = B[:, :m] @ point.allocator_wrench
    K_ct = -point.controller_jacobian(gains) @ C_ee
    mass, inertia, _ = scenario.controller.model.resolve(scenario.plant,
                                                         scenario.geometry.ee_side)
    m_i = np.concatenate([np.full(3, mass), inertia])
    q = np.zeros(A.shape[0])
    q[:6] = m_i**2 * omega**4
    q[6:12] = m_i**2 * (4.0 * zeta_value**2 - 2.0) * omega**2
    Q, R = np.diag(q), np.eye(6)
    K_lqr, _ = LinearQuadraticRegulator(A_w, B_w, Q, R)
    return LqrComparison(K_ct, K_lqr, np.linalg.eigvals(A_w - B_w @ K_ct),
                         np.linalg.eigvals(A_w - B_w @ K_lqr), Q, R)
