"""The regulating loop and its operating point: the pieces of the closed loop linearised by
Drake at an equilibrium, on which controller design (`c4drake.design.lqr_schedule`) and the
linearisation studies (`c4drake.studies.linearization`) work.

The regulating loop holds the end-effector at a fixed desired position p_d (q_d = p_d,
q̇_d = q̈_d = 0 in eq. 24): computed torque → tension allocation → plant, built by
`c4drake.build.add_control_loop` exactly as the simulated diagram. Its linearisation is
Drake's: `Linearize` on AutoDiffXd through every system (the allocator's QP differentiated on its
active set, `TensionAllocator.differentiable_tensions`).

Continuous control: `Linearize` of the whole diagram. Sampled control (period Δt > 0):
Drake cannot linearise a diagram with continuous and discrete state, so the discrete map is
assembled from Drake linearisations of the pieces at the same equilibrium — the plant
(Φ, Γ) = `DiscreteTimeApproximation` (zero-order hold) of its `Linearize`, and the
controller + allocator, a static map u = u* + K δx_ee sampled at t_k and held:
x_{k+1} = (Φ + Γ_u K C_ee) x_k + Γ_w W_k, the external wrench W held over each period too.

With the rigid exact model the loop is the designed one (eq. 25–27), poles −ζω_n ± ω_n√(ζ²−1)
on every axis; elastic cables, sampling and model error (`scenario.plant.model`,
`controller.period`, `controller.model`) are what move them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (Adder, ConstantVectorSource, Demultiplexer,
                                        FirstOrderTaylorApproximation, Linearize, LinearSystem,
                                        MatrixGain, Multiplexer)

from c4drake.build import add_control_loop, make_controller, make_plant, set_rest_state
from c4drake.model.cables import CABLE_MODELS
from c4drake.control.control_law import ControllerGains
from c4drake.errors import InputError, SaturatedAllocation
from c4drake.scenario import Scenario
from c4drake.scenario.resolve import resolve
from c4drake.model.tensions import STATUS_NAMES, NonSmoothAllocation
from c4drake.validation import finite_number, vector3

#: Rows of the linear model's output: position error e = p_d − p (3), then the cable tensions (m,
#: 12 for the C4).
ERROR, TENSIONS = slice(0, 3), slice(3, 15)


def gains_for(scenario: Scenario, omega_n=None, zeta=None) -> ControllerGains:
    """The scenario's gains, or k_p = ω_n², k_v = 2ζω_n on all six axes (eq. 26–27)."""
    if omega_n is None and zeta is None:
        return scenario.controller.gains()
    return ControllerGains.from_natural_frequency(
        scenario.controller.omega_n if omega_n is None else omega_n,
        scenario.controller.zeta if zeta is None else zeta)


@dataclasses.dataclass
class Regulator:
    """The continuous regulating loop at `position` and handles on its systems.

    Diagram input 0: `external_wrench` W_R (6); output 0: [e = p_d − p (3) ; tensions (12)].
    p_d is the parameter of the `setpoint` source (`set_position`), so one diagram serves any
    point.
    """

    diagram: object
    plant: object
    controller: object
    allocator: object
    setpoint: object
    position: np.ndarray
    #: The scenario's `CableFaults` (None without faults) and the time the loop is taken at:
    #: the faults scheduled by then are active (`CableFaults.StartFaults`).
    faults: object = None
    time: float = 0.0
    #: The `StateEstimator` between the plant and the controller (`estimator.source`
    #: "estimate"), else None.
    estimator: object = None
    _autodiff: tuple = None

    def autodiff(self):
        """The diagram on AutoDiffXd and a context of it, built once."""
        if self._autodiff is None:
            diagram = self.diagram.ToAutoDiffXd()
            self._autodiff = (diagram, diagram.CreateDefaultContext())
        return self._autodiff

    def set_position(self, context, position=None) -> None:
        """p_d in the root `context` := `position` (default: `self.position`)."""
        if position is not None:
            self.position = vector3(position, "position")
        source_context = self.setpoint.GetMyMutableContextFromRoot(context)
        self.setpoint.get_mutable_source_value(source_context).SetFromVector(self.position)


def build_regulator(scenario: Scenario, position, gains=None, time=0.0) -> Regulator:
    """The closed loop of `scenario` (continuous control) regulating to the fixed `position`,
    with the scenario's faults scheduled by `time` active. Cables that sag (`plant.model`
    catenary or lumped_mass) are not linearised here: InputError."""
    if CABLE_MODELS[scenario.plant.model].sags:
        raise InputError(f"plant.model = {scenario.plant.model!r}: the closed-loop linearisation "
                         "takes rigid or elastic cables (with sag the massless allocator's loop "
                         "need not have an equilibrium, and the sagging allocator has no "
                         "derivative yet); linearise the plant alone with Drake's Linearize")
    p = vector3(position, "position")
    builder = DiagramBuilder()
    # The continuous loop (its encoders read continuously) holding p.
    plant, controller, allocator = add_control_loop(builder, dataclasses.replace(
        resolve(scenario), gains=gains_for(scenario) if gains is None else gains, period=0.0,
        encoder_period=0.0, reference_position=p, hold=p))
    setpoint = builder.AddNamedSystem("desired_position", ConstantVectorSource(p))
    builder.Connect(setpoint.get_output_port(), controller.GetInputPort("desired_position"))
    for name in ("desired_velocity", "desired_acceleration"):
        source = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
        builder.Connect(source.get_output_port(), controller.GetInputPort(name))
    position_of = builder.AddSystem(MatrixGain(np.hstack([-np.eye(3), np.zeros((3, 9))])))
    builder.Connect(plant.GetOutputPort("ee_state"), position_of.get_input_port())
    error = builder.AddSystem(Adder(2, 3))
    builder.Connect(setpoint.get_output_port(), error.get_input_port(0))
    builder.Connect(position_of.get_output_port(), error.get_input_port(1))
    outputs = builder.AddSystem(Multiplexer([3, scenario.geometry.num_cables]))
    builder.Connect(error.get_output_port(), outputs.get_input_port(0))
    builder.Connect(plant.GetOutputPort("applied_tensions"), outputs.get_input_port(1))
    builder.ExportInput(plant.GetInputPort("external_wrench"), "external_wrench")
    builder.ExportOutput(outputs.get_output_port(), "position_error_and_tensions")
    diagram = builder.Build()
    diagram.set_name("c4_regulator")
    faults = diagram.GetSubsystemByName("cable_faults") if scenario.faults else None
    estimator = (diagram.GetSubsystemByName("state_estimator")
                 if scenario.estimator.source == "estimate" else None)
    return Regulator(diagram, plant, controller, allocator, setpoint, p, faults,
                     finite_number(time, "time", "s", 0.0), estimator)


def _rest_state(regulator: Regulator, context) -> None:
    """The end-effector at rest at p_d, the cables carrying the tensions the controller and
    allocator command there (the exact model's equilibrium)."""
    plant, p = regulator.plant, regulator.position
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetState(plant_context, p)
    estimator = regulator.estimator
    if estimator is not None:
        estimator.SetEstimate(estimator.GetMyMutableContextFromRoot(context),
                              plant.GetOutputPort("ee_state").Eval(plant_context))
    wrench = regulator.controller.GetOutputPort("desired_wrench").Eval(
        regulator.controller.GetMyContextFromRoot(context))
    set_rest_state(plant, regulator.allocator, plant_context, p, wrench)
    if regulator.faults is not None:
        context.SetTime(regulator.time)
        regulator.faults.StartFaults(regulator.faults.GetMyMutableContextFromRoot(context),
                                     regulator.time)


def taylor_approximation(regulator: Regulator, context):
    """(A, B, C, D) of the regulating loop at `context`: ẋ and output 0 differentiated on
    AutoDiffXd with respect to the continuous state and W_R — what Drake's `Linearize` gives,
    also for a loop with faults, whose discrete state (piecewise constant: it changes only at
    the faults' times) is held."""
    if regulator.faults is None:
        linear = FirstOrderTaylorApproximation(regulator.diagram, context)
        return linear.A(), linear.B(), linear.C(), linear.D()
    ad, ad_context = regulator.autodiff()
    x = context.get_continuous_state_vector().CopyToVector()
    n = len(x)
    ad_context.SetTimeStateAndParametersFrom(context)
    seeded = InitializeAutoDiff(np.concatenate([x, np.zeros(6)]), np.eye(n + 6))
    ad_context.SetContinuousState(seeded[:n, 0])
    ad.get_input_port(0).FixValue(ad_context, seeded[n:, 0])
    f = ExtractGradient(ad.EvalTimeDerivatives(ad_context).CopyToVector())
    g = ExtractGradient(ad.get_output_port(0).Eval(ad_context))
    return f[:, :n], f[:, n:], g[:, :n], g[:, n:]


class NoEquilibrium(RuntimeError):
    """The regulating loop's equilibrium search did not converge near p_d."""


class SaturatedPoint(SaturatedAllocation):
    """No tensions within the allocator's bounds hold the end-effector at rest at p_d: the
    loop has no equilibrium with an exact allocation there, so nothing to linearise."""


def _check_not_saturated(regulator: Regulator, context) -> None:
    allocator = regulator.allocator
    status = allocator.GetOutputPort("allocation_status").Eval(
        allocator.GetMyContextFromRoot(context))[0]
    if STATUS_NAMES[int(status)] == "infeasible":
        w = allocator.GetInputPort("desired_wrench").Eval(allocator.GetMyContextFromRoot(context))
        t_min, t_max = allocator.tension_limits
        raise SaturatedPoint(
            f"the allocation is saturated at p_d = {regulator.position.tolist()} m: no tensions "
            f"within [{t_min:g}, {t_max:g}] N supply the wrench that holds "
            f"the end-effector at rest there ({np.round(w, 3).tolist()}), so the loop has no "
            "equilibrium to linearise")


def _state_jacobian(regulator: Regulator, context) -> np.ndarray:
    """∂f/∂x for Newton's method (`FirstOrderTaylorApproximation`); where the allocation is
    non-smooth, that of its first smooth piece (the root does not depend on the piece)."""
    try:
        return taylor_approximation(regulator, context)[0]
    except NonSmoothAllocation as error:
        allocator = regulator.allocator
        allocator_context = allocator.GetMyMutableContextFromRoot(context)
        allocator.set_derivative_active_set(allocator_context, error.structure.pieces[0])
        try:
            return taylor_approximation(regulator, context)[0]
        finally:
            allocator.set_derivative_active_set(allocator_context, None)


def equilibrium(regulator: Regulator, tolerance=1e-8, max_iterations=20, context=None):
    """A root context (`context` reused if given) at the loop's equilibrium near
    p_d = `regulator.position`, W_R = 0.

    The exact model's equilibrium is the rest state at p_d itself; with model error the
    end-effector settles elsewhere (e.g. z off by g (m/m_c − 1)/k_p for a wrong mass m_c), found
    by Newton's method on ẋ = f(x) with Drake's `FirstOrderTaylorApproximation` for ∂f/∂x.
    """
    diagram = regulator.diagram
    if context is None:
        context = diagram.CreateDefaultContext()
        diagram.get_input_port(0).FixValue(context, np.zeros(6))
    regulator.set_position(context)
    _rest_state(regulator, context)
    _check_not_saturated(regulator, context)
    for _ in range(max_iterations):
        f = diagram.EvalTimeDerivatives(context).CopyToVector()
        if np.max(np.abs(f)) <= tolerance:
            return context
        A = _state_jacobian(regulator, context)
        x = context.get_continuous_state_vector().CopyToVector()
        # Least squares: where A is singular (a slack cable's reel is free, so its angle is no
        # isolated equilibrium) the minimum-norm Newton step; elsewhere A⁻¹ f.
        step = np.linalg.lstsq(A, f, rcond=None)[0]
        context.SetContinuousState(x - step)
        if np.all(np.abs(step) <= 1e-13 * (1.0 + np.abs(x))):  # at round-off: converged
            return context
    raise NoEquilibrium(f"no equilibrium of the regulating loop found near p_d = "
                       f"{regulator.position.tolist()} (|ẋ| = {np.max(np.abs(f)):.3g} after "
                       f"{max_iterations} Newton steps)")


def residual_tolerance(system, context) -> float:
    """`Linearize`'s equilibrium check: 1e-6, or ten times the round-off left at the root."""
    return max(1e-6, 10.0 * np.max(np.abs(system.EvalTimeDerivatives(context).CopyToVector())))


#: Relative agreement (of the largest entry) at which the loop's linearisations on the pieces of a
#: non-smooth allocation count as one: the loop is then differentiable although the tensions are
#: not (rigid plant, exact model: J T = w on every piece).
PIECE_RTOL = 1e-8


def allocation_structure(regulator: Regulator, context):
    """The QP allocation's `ActiveSetStructure` at the root `context` (None for the paper's
    methods, which are smooth wherever they are defined)."""
    allocator = regulator.allocator
    own = allocator.GetMyContextFromRoot(context)
    return allocator.structure(allocator.GetInputPort("ee_state").Eval(own),
                               allocator.GetInputPort("desired_wrench").Eval(own))


def on_every_piece(error: NonSmoothAllocation, set_piece, linearize) -> LinearSystem:
    """`linearize()` with the allocator differentiated on each piece of `error.structure`
    (`set_piece(active_set)`): their common linearisation if A, B and the position-error rows of
    C, D agree to `PIECE_RTOL` (the tension rows are then the first piece's, one-sided), else
    `NonSmoothAllocation` saying how the pieces' loops differ."""
    systems = []
    try:
        for piece in error.structure.pieces:
            set_piece(piece)
            systems.append(linearize())
    finally:
        set_piece(None)
    first = systems[0]

    def parts(system):
        return (system.A(), system.B(), system.C()[ERROR], system.D()[ERROR])

    for other in systems[1:]:
        for a, b in zip(parts(first), parts(other)):
            if np.abs(a - b).max(initial=0.0) > PIECE_RTOL * max(1.0, np.abs(a).max(initial=0.0)):
                discrete = is_discrete(first)
                margins = [stability_margin(np.linalg.eigvals(s_.A()), discrete) for s_ in systems]
                name = "spectral radius" if discrete else "largest real part"
                raise NonSmoothAllocation(
                    f"{error}; the closed loop's linearisations on these pieces differ "
                    f"({name} {', '.join(f'{m:.6g}' for m in margins)}), so the loop is only "
                    "piecewise smooth here: no poles", error.structure) from None
    return first


def is_discrete(system) -> bool:
    return system.time_period() > 0.0


def stability_margin(poles, discrete: bool) -> float:
    """max Re λ (continuous; stable if < 0) or the spectral radius max |z| (stable if < 1)."""
    poles = np.asarray(poles)
    return float(np.max(np.abs(poles)) if discrete else np.max(poles.real))


class OperatingPoint:
    """The loop's pieces linearised (Drake `Linearize`) at its equilibrium near `position`.

    `plant`: LinearSystem with input [command u (m) ; W_R (6)], output [ee_state (12) ;
    tensions (m)] (m cables, 12 for the C4); `allocator_state`, `allocator_wrench`: ∂u/∂x_ee and ∂u/∂w of the allocator;
    `controller_jacobian(gains)`: ∂w/∂x_ee of computed torque. The equilibrium of the exact
    model does not depend on the gains, so one operating point serves a whole gain sweep.
    """

    def __init__(self, scenario: Scenario, position, gains=None):
        self.scenario = scenario
        self.gains = gains_for(scenario) if gains is None else gains
        self.regulator = build_regulator(scenario, position, self.gains)
        self.num_cables = scenario.geometry.num_cables
        self.context = equilibrium(self.regulator)
        reg, context = self.regulator, self.context
        plant, allocator = reg.plant, reg.allocator
        self.x_ee = plant.GetOutputPort("ee_state").Eval(plant.GetMyContextFromRoot(context))
        allocator_context = allocator.GetMyContextFromRoot(context)
        command = allocator.GetOutputPort(
            "cable_tensions" if scenario.plant.actuation == "tensions" else "actuator_torques")
        self.u = command.Eval(allocator_context).copy()
        self.w = allocator.GetInputPort("desired_wrench").Eval(allocator_context).copy()
        self.active_set = allocator.allocate(allocator.jacobian(self.x_ee), self.w).active_set

        builder = DiagramBuilder()
        plant_copy = builder.AddSystem(make_plant(scenario, reg.position))
        m = self.num_cables
        inputs = builder.AddSystem(Demultiplexer([m, 6]))
        builder.Connect(inputs.get_output_port(0), plant_copy.get_command_input_port())
        builder.Connect(inputs.get_output_port(1), plant_copy.GetInputPort("external_wrench"))
        outputs = builder.AddSystem(Multiplexer([12, m]))
        builder.Connect(plant_copy.GetOutputPort("ee_state"), outputs.get_input_port(0))
        builder.Connect(plant_copy.GetOutputPort("applied_tensions"), outputs.get_input_port(1))
        builder.ExportInput(inputs.get_input_port(), "command_and_external_wrench")
        builder.ExportOutput(outputs.get_output_port(), "ee_state_and_tensions")
        open_loop = builder.Build()
        open_context = open_loop.CreateDefaultContext()
        open_context.SetContinuousState(
            plant.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector())
        open_loop.get_input_port().FixValue(open_context, np.concatenate([self.u, np.zeros(6)]))
        self.x = open_context.get_continuous_state_vector().CopyToVector()
        self.plant = Linearize(open_loop, open_context, equilibrium_check_tolerance=(
            residual_tolerance(open_loop, open_context)))

        fixed = allocator.CreateDefaultContext()
        allocator.GetInputPort("ee_state").FixValue(fixed, self.x_ee)
        allocator.GetInputPort("desired_wrench").FixValue(fixed, self.w)

        def derivatives(piece=None):
            allocator.set_derivative_active_set(fixed, piece)
            return tuple(Linearize(allocator, fixed, allocator.GetInputPort(name).get_index(),
                                   command.get_index()).D()
                         for name in ("ee_state", "desired_wrench"))

        try:
            self.pieces = [derivatives()]
            self.non_smooth = None
        except NonSmoothAllocation as error:
            self.pieces = [derivatives(piece) for piece in error.structure.pieces]
            # Without its traceback: the frames would keep alive the Python side of the
            # AutoDiffXd allocator Drake's `Linearize` built and freed, and pydrake would then
            # hand that stale object out for a new system built at the same address.
            self.non_smooth = error.with_traceback(None)
            allocator.set_derivative_active_set(fixed, None)
        self.allocator_state, self.allocator_wrench = self.pieces[0]

    @property
    def exact(self) -> bool:
        return self.scenario.controller.model.is_exact()

    @property
    def num_states(self) -> int:
        return self.plant.A().shape[0]

    def controller_jacobian(self, gains=None) -> np.ndarray:
        """∂w/∂x_ee (6 × 12) of computed torque with `gains` at the equilibrium (Linearize)."""
        if self.scenario.controller.kind != "computed_torque":
            raise InputError(f"controller.kind = {self.scenario.controller.kind!r}: this "
                             "linearises computed torque with its gains; certify other "
                             "controllers with c4drake.studies.certify (c4drake certify)")
        controller = make_controller(self.scenario, self.gains if gains is None else gains)
        context = controller.CreateDefaultContext()
        for name, value in (("desired_position", self.regulator.position),
                            ("desired_velocity", np.zeros(3)),
                            ("desired_acceleration", np.zeros(3)), ("ee_state", self.x_ee)):
            controller.GetInputPort(name).FixValue(context, value)
        return Linearize(controller, context, controller.GetInputPort("ee_state").get_index(),
                         controller.GetOutputPort("desired_wrench").get_index()).D()

    def feedback(self, gains=None, piece=0) -> np.ndarray:
        """K = ∂u/∂x_ee + ∂u/∂w ∂w/∂x_ee, the controller + allocator's static map (m × 12)
        (on the allocation's smooth piece `piece` where it is non-smooth)."""
        state, wrench = self.pieces[piece]
        return state + wrench @ self.controller_jacobian(gains)

    def closed_loop(self, gains=None, period=0.0) -> LinearSystem:
        """The linear closed loop: input W_R (6), output [e (3) ; tensions (12)]; continuous for
        `period` = 0, else the zero-order-hold discrete map with that period. Where the
        allocation is non-smooth: the common linearisation of its pieces, or
        `NonSmoothAllocation` if they differ (`on_every_piece`)."""
        if self._rebuilt_for(gains):
            return OperatingPoint(self.scenario, self.regulator.position, gains).closed_loop(
                gains, period)
        loops = iter(self.closed_loops(gains, period))
        if self.non_smooth is None:
            return next(loops)
        return on_every_piece(self.non_smooth, lambda _: None, lambda: next(loops))

    def closed_loops(self, gains=None, period=0.0) -> list:
        """`closed_loop` on each smooth piece of the allocation (one where it is smooth)."""
        if self._rebuilt_for(gains):
            return OperatingPoint(self.scenario, self.regulator.position, gains).closed_loops(
                gains, period)
        if not (np.isfinite(period) and period >= 0.0):
            raise InputError(f"period = {period!r}: must be 0 (continuous) or a positive "
                             "sampling period (s)")
        return [self._closed_loop(gains, period, k) for k in range(len(self.pieces))]

    def _rebuilt_for(self, gains) -> bool:
        """With model error the equilibrium depends on the gains: other gains, another point."""
        return gains is not None and not self.exact and gains != self.gains

    def _closed_loop(self, gains, period, piece):
        A, B, C, D = self.plant.A(), self.plant.B(), self.plant.C(), self.plant.D()
        m = self.num_cables
        C_ee = C[:12]
        KC = self.feedback(gains, piece) @ C_ee
        Cy = np.vstack([-C_ee[:3], C[12:]]) + np.vstack([-D[:3, :m], D[12:, :m]]) @ KC
        Dy = np.vstack([-D[:3, m:], D[12:, m:]])
        if period == 0.0:
            return LinearSystem(A + B[:, :m] @ KC, B[:, m:], Cy, Dy)
        discrete = DiscreteTimeApproximation(LinearSystem(A, B, C, D), period)
        Phi, Gamma = discrete.A(), discrete.B()
        return LinearSystem(Phi + Gamma[:, :m] @ KC, Gamma[:, m:], Cy, Dy, period)
