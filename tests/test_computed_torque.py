"""ComputedTorqueController: gains (eq. 25–27), exact linearisation (eq. 18–24), closed loop."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RollPitchYaw
from pydrake.solvers import MathematicalProgram, Solve
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from c4drake.control.control_law import ControllerGains, computed_torque
from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.wrench import PAPER_MASS
from c4drake.systems.cable_plant import C4CablePlant
from c4drake.systems.computed_torque import ComputedTorqueController

GEOMETRY = C4Geometry()
MASS = PAPER_MASS
CUBE_INERTIA = np.full(3, MASS / 6.0)
_Q = RollPitchYaw(0.3, -0.2, 0.5).ToRotationMatrix().matrix()
FULL_INERTIA = _Q @ np.diag([14.0, 17.0, 21.0]) @ _Q.T
CG_OFFSET = np.array([0.05, -0.08, -0.12])
#: Homogeneous term of eq. 6 that keeps every tension positive in these tests' poses.
TENSION_BIAS = np.full(12, 3000.0)


def allocate(x, wrench):
    """Exact allocation J T = w: eq. 6, T = J⁺ w + (I − J⁺ J) T_bias, at the pose in x."""
    R = RollPitchYaw(x[3:6]).ToRotationMatrix().matrix()
    J = GEOMETRY.jacobian(x[:3], R)
    J_pinv = np.linalg.pinv(J)
    return J_pinv @ wrench + (np.eye(12) - J_pinv @ J) @ TENSION_BIAS


def max_min_allocation(x, wrench):
    """Exact allocation J T = w whose homogeneous term maximises the smallest tension (an LP)."""
    R = RollPitchYaw(x[3:6]).ToRotationMatrix().matrix()
    J = GEOMETRY.jacobian(x[:3], R)
    particular = np.linalg.pinv(J) @ wrench
    null_basis = np.linalg.svd(J)[2][6:].T
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(6, "z")
    t = prog.NewContinuousVariables(1, "t")
    prog.AddLinearConstraint(np.hstack([null_basis, -np.ones((12, 1))]), -particular,
                             np.full(12, np.inf), np.concatenate([z, t]))
    prog.AddBoundingBoxConstraint(-1e4, 1e4, z)
    prog.AddBoundingBoxConstraint(-1e4, 1e4, t)
    prog.AddLinearCost(-t[0])
    result = Solve(prog)
    assert result.is_success()
    return particular + null_basis @ result.GetSolution(z)


class PinvAllocator(LeafSystem):
    """Test-local allocator: desired_wrench, ee_state → cable_tensions by `allocate`."""

    def __init__(self):
        super().__init__()
        self._wrench = self.DeclareVectorInputPort("desired_wrench", 6)
        self._state = self.DeclareVectorInputPort("ee_state", 12)
        self.DeclareVectorOutputPort("cable_tensions", 12, self._calc,
                                     prerequisites_of_calc={self.all_input_ports_ticket()})

    def _calc(self, context, output):
        output.SetFromVector(allocate(self._state.Eval(context), self._wrench.Eval(context)))


@pytest.mark.parametrize("omega_n, zeta, kp, kv", [
    (10.0, 1.0, 100.0, 20.0), (50.0, 1.0, 2500.0, 100.0), (250.0, 1.0, 62500.0, 500.0),
    (10.0, 0.7, 100.0, 14.0)])
def test_gains_from_natural_frequency_eq_26_27(omega_n, zeta, kp, kv):
    gains = ControllerGains.from_natural_frequency(omega_n, zeta)
    for values, expected in ((gains.kp, kp), (gains.kv, kv), (gains.kp_rotation, kp),
                             (gains.kv_rotation, kv)):
        np.testing.assert_allclose(values, [expected] * 3, rtol=1e-15)
    rotation = ControllerGains.from_natural_frequency(omega_n, zeta, omega_n_rotation=5.0,
                                                      zeta_rotation=2.0)
    np.testing.assert_allclose(rotation.kp_rotation, [25.0] * 3, rtol=1e-15)
    np.testing.assert_allclose(rotation.kv_rotation, [20.0] * 3, rtol=1e-15)
    np.testing.assert_allclose(rotation.kp, [kp] * 3, rtol=1e-15)


def test_gains_per_axis_and_bad_gains():
    gains = ControllerGains.from_natural_frequency([10.0, 20.0, 30.0])
    np.testing.assert_allclose(gains.kp, [100.0, 400.0, 900.0], rtol=1e-15)
    np.testing.assert_allclose(gains.kv, [20.0, 40.0, 60.0], rtol=1e-15)
    with pytest.raises(InputError, match="omega_n"):
        ControllerGains.from_natural_frequency(0.0)
    with pytest.raises(InputError, match="gains.kv"):
        ControllerGains(kv=[1.0, -1.0, 1.0])
    with pytest.raises(InputError, match="gains.kp"):
        ControllerGains(kp=[1.0, 2.0])
    with pytest.raises(InputError, match="controller mass"):
        ComputedTorqueController(0.0, CUBE_INERTIA)


@pytest.mark.parametrize("inertia, cg_offset", [
    (CUBE_INERTIA, np.zeros(3)), (FULL_INERTIA, np.zeros(3)), (FULL_INERTIA, CG_OFFSET)])
def test_controller_linearises_the_plant(inertia, cg_offset):
    gains = ControllerGains(kp=[100.0, 144.0, 81.0], kv=[20.0, 24.0, 18.0],
                            kp_rotation=[50.0, 60.0, 70.0], kv_rotation=[15.0, 16.0, 17.0])
    controller = ComputedTorqueController(MASS, inertia, cg_offset, gains)
    plant = C4CablePlant(GEOMETRY, MASS, inertia, cg_offset=cg_offset, actuation="tensions")
    controller_context = controller.CreateDefaultContext()
    plant_context = plant.CreateDefaultContext()
    rng = np.random.default_rng(17)
    for _ in range(5):
        x = np.concatenate([[rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(4, 20)],
                            rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.3, 0.3, 3),
                            rng.uniform(-0.2, 0.2, 3)])
        p_d = x[:3] + rng.uniform(-0.03, 0.03, 3)
        v_d, a_d = rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.5, 0.5, 3)
        for port, value in zip(("desired_position", "desired_velocity", "desired_acceleration",
                                "ee_state"), (p_d, v_d, a_d, x)):
            controller.GetInputPort(port).FixValue(controller_context, value)
        wrench = controller.GetOutputPort("desired_wrench").Eval(controller_context)
        kp, kv = gains.diagonals()
        # The system's float fast path is the same equations on Python floats: equal to
        # round-off.
        expected = computed_torque(x, p_d, v_d, a_d, kp, kv, MASS, controller._inertia, cg_offset)
        np.testing.assert_allclose(wrench, expected, rtol=0.0, atol=1e-13 * np.abs(expected).max())
        tensions = max_min_allocation(x, wrench)
        assert tensions.min() > 10.0
        plant_context.SetContinuousState(x)
        plant.get_input_port(0).FixValue(plant_context, tensions)
        xdot = plant.EvalTimeDerivatives(plant_context).CopyToVector()
        a_expected = a_d + kv[:3] * (v_d - x[6:9]) + kp[:3] * (p_d - x[:3])
        alpha_expected = -kv[3:] * x[9:12] - kp[3:] * x[3:6]
        np.testing.assert_allclose(xdot[6:9], a_expected, rtol=0, atol=1e-9)
        np.testing.assert_allclose(xdot[9:12], alpha_expected, rtol=0, atol=1e-9)


def test_zero_offset_wrench_is_paper_eq_19():
    # CG at P, ω = 0: w = [m] (ẍ_d + k_v ė + k_p e) − m g and I (−k_p θ) (eq. 19 × 1/r, before J⁺).
    gains = ControllerGains.from_natural_frequency(50.0)
    kp, kv = gains.diagonals()
    x = np.r_[1.0, 2.0, 3.0, 0.0, 0.0, 0.02, 0.4, -0.2, 0.1, 0.0, 0.0, 0.0]
    p_d, v_d, a_d = np.array([1.1, 1.9, 3.05]), np.zeros(3), np.array([0.0, 0.5, 0.0])
    wrench = computed_torque(x, p_d, v_d, a_d, kp, kv, MASS, np.diag(CUBE_INERTIA))
    a = a_d + 100.0 * (v_d - x[6:9]) + 2500.0 * (p_d - x[:3])
    np.testing.assert_allclose(wrench[:3], MASS * a + MASS * np.array([0, 0, 9.81]), rtol=1e-14)
    np.testing.assert_allclose(wrench[3:], CUBE_INERTIA * (-2500.0 * x[3:6]), rtol=0,
                               atol=1e-10)


def test_autodiff_controller_matches_finite_differences():
    gains = ControllerGains.from_natural_frequency(50.0, 0.8, omega_n_rotation=20.0)
    controller = ComputedTorqueController(MASS, FULL_INERTIA, CG_OFFSET, gains)
    ad_controller = controller.ToAutoDiffXd()
    x = np.r_[1.0, -2.0, 7.0, 0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7, -0.8, 0.9]
    p_d, v_d, a_d = np.array([1.1, -2.1, 7.2]), np.array([0.2, 0.0, -0.1]), np.ones(3)
    kp, kv = gains.diagonals()
    context = ad_controller.CreateDefaultContext()
    for port, value in (("desired_position", p_d), ("desired_velocity", v_d),
                        ("desired_acceleration", a_d)):
        ad_controller.GetInputPort(port).FixValue(context, np.array([AutoDiffXd(v)
                                                                     for v in value]))
    ad_controller.GetInputPort("ee_state").FixValue(context, InitializeAutoDiff(x).reshape(-1))
    wrench = ad_controller.GetOutputPort("desired_wrench").Eval(context)

    def w(state):
        return computed_torque(state, p_d, v_d, a_d, kp, kv, MASS, FULL_INERTIA, CG_OFFSET)

    np.testing.assert_allclose(ExtractValue(wrench).reshape(-1), w(x), rtol=1e-14, atol=1e-9)
    h = 1e-6
    numeric = np.column_stack([(w(x + h * e) - w(x - h * e)) / (2 * h) for e in np.eye(12)])
    np.testing.assert_allclose(ExtractGradient(wrench), numeric, rtol=1e-7, atol=1e-4)


def closed_loop(p_d, x0, gains, moment=None, duration=1.5):
    builder = DiagramBuilder()
    plant = builder.AddSystem(C4CablePlant(GEOMETRY, MASS, CUBE_INERTIA, actuation="tensions"))
    controller = builder.AddSystem(ComputedTorqueController(MASS, CUBE_INERTIA, gains=gains))
    allocator = builder.AddSystem(PinvAllocator())
    for name, value in (("desired_position", p_d), ("desired_velocity", np.zeros(3)),
                        ("desired_acceleration", np.zeros(3))):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), controller.GetInputPort(name))
    builder.Connect(plant.GetOutputPort("ee_state"), controller.GetInputPort("ee_state"))
    builder.Connect(plant.GetOutputPort("ee_state"), allocator.GetInputPort("ee_state"))
    builder.Connect(controller.GetOutputPort("desired_wrench"),
                    allocator.GetInputPort("desired_wrench"))
    builder.Connect(allocator.GetOutputPort("cable_tensions"),
                    plant.GetInputPort("cable_tensions"))
    if moment is not None:
        disturbance = builder.AddSystem(TrajectorySource(moment))
        builder.Connect(disturbance.get_output_port(), plant.GetInputPort("external_wrench"))
    logger = LogVectorOutput(plant.GetOutputPort("ee_state"), builder, publish_period=0.01)
    tension_logger = LogVectorOutput(plant.GetOutputPort("slack"), builder, publish_period=0.01)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ResetIntegratorFromFlags(simulator, "runge_kutta5", 0.1)
    simulator.get_mutable_integrator().set_target_accuracy(1e-10)
    context = simulator.get_mutable_context()
    plant.SetState(plant.GetMyMutableContextFromRoot(context), *np.split(x0, 4))
    simulator.AdvanceTo(duration)
    log = logger.FindLog(context)
    slack = tension_logger.FindLog(context).data()
    return log.sample_times(), log.data(), slack


def critically_damped(e0, edot0, omega, t):
    """e(t) of ë + 2ω ė + ω² e = 0 (ζ = 1, eq. 25)."""
    return (e0[:, None] + (edot0 + omega * e0)[:, None] * t) * np.exp(-omega * t)


def test_closed_loop_regulation_is_critically_damped():
    omega = 10.0
    p_d = np.array([1.0, -2.0, 8.0])
    e0, edot0 = np.array([0.2, -0.1, 0.1]), np.array([0.1, 0.1, -0.1])
    x0 = np.r_[p_d - e0, np.zeros(3), -edot0, np.zeros(3)]
    t, x, slack = closed_loop(p_d, x0, ControllerGains.from_natural_frequency(omega, 1.0))
    assert t[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(p_d[:, None] - x[:3], critically_damped(e0, edot0, omega, t),
                               rtol=0, atol=1e-6)
    assert np.abs(x[3:6]).max() < 1e-9
    assert np.abs(x[9:12]).max() < 1e-9
    assert slack.max() == 0.0


@pytest.mark.parametrize("moment, tolerance", [([0.0, 0.0, 50.0], 1e-6),
                                               ([30.0, -40.0, 50.0], 1e-3)])
def test_disturbance_moment_is_rejected(moment, tolerance):
    # A moment M for 0.6 s. About z alone, with an isotropic inertia, the yaw loop is exactly
    # θ̈ + 2ω θ̇ + ω² θ = M / I, so θ(t) = (M / I ω²) [s(t) − s(t − 0.6)], s the step response;
    # a tilting moment follows it to first order in θ (roll-pitch-yaw rates ≠ ω).
    omega, t_off = 10.0, 0.6
    p_d = np.array([0.5, 0.5, 6.0])
    profile = PiecewisePolynomial.ZeroOrderHold(
        [0.0, t_off, 10.0], np.array([[0, 0, 0, *moment], [0] * 6, [0] * 6], dtype=float).T)
    t, x, slack = closed_loop(p_d, np.r_[p_d, np.zeros(9)],
                              ControllerGains.from_natural_frequency(omega, 1.0), profile,
                              duration=2.0)

    def step(s):
        s = np.maximum(s, 0.0)
        return 1.0 - (1.0 + omega * s) * np.exp(-omega * s)

    theta = (np.array(moment)[:, None] / (CUBE_INERTIA[2] * omega**2)
             * (step(t) - step(t - t_off)))
    assert np.abs(x[3:6]).max() > 0.025
    np.testing.assert_allclose(x[3:6], theta, rtol=0, atol=tolerance)
    assert np.abs(x[3:6, -1]).max() < 1e-6
    np.testing.assert_allclose(x[:3], np.repeat(p_d[:, None], len(t), axis=1), rtol=0,
                               atol=1e-9)
    assert slack.max() == 0.0


def test_gains_and_model_are_context_parameters(rng):
    """One controller, its gains and model set in the Context, gives what a controller built
    with them gives (float and AutoDiffXd), and the defaults are the constructor's."""
    default = ComputedTorqueController(MASS, CUBE_INERTIA)
    gains = ControllerGains.from_natural_frequency([30.0, 40.0, 50.0], 0.7)
    model = (1.1 * MASS, np.diag([20.0, 30.0, 40.0]), [0.01, -0.02, 0.05])
    built = ComputedTorqueController(*model, gains=gains)
    inputs = [rng.normal(size=3), rng.normal(size=3), rng.normal(size=3),
              np.concatenate([rng.normal(size=3), 0.1 * rng.normal(size=3), rng.normal(size=6)])]
    for system, reference in ((default, built), (default.ToAutoDiffXd(), built.ToAutoDiffXd())):
        context, reference_context = system.CreateDefaultContext(), reference.CreateDefaultContext()
        for port, value in enumerate(inputs):
            system.get_input_port(port).FixValue(context, value)
            reference.get_input_port(port).FixValue(reference_context, value)
        before = system.get_output_port().Eval(context).copy()
        system.SetGains(context, gains)
        system.SetModel(context, *model)
        after = system.get_output_port().Eval(context)
        expected = reference.get_output_port().Eval(reference_context)
        if after.dtype == object:
            after, expected, before = (np.array([v.value() for v in a])
                                       for a in (after, expected, before))
        np.testing.assert_allclose(after, expected, rtol=1e-14, atol=1e-12)
        assert np.abs(before - after).max() > 1.0
        assert system.GetGains(context) == gains
    with pytest.raises(InputError, match="controller mass"):
        default.SetModel(default.CreateDefaultContext(), -1.0, CUBE_INERTIA)
