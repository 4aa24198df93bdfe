"""TensionAllocator: J T = w against an independent J, bounds, methods, saturation, sampling."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import Simulator

from c4drake.errors import InputError
from c4drake.model.allocation import WrenchScaling
from c4drake.model.geometry import C4Geometry
from c4drake.model.rigid_body import rotation_matrix
from c4drake.model.tensions import METHODS, STATUS_CODES, STATUS_NAMES, TensionQP
from c4drake.model.wrench import PAPER_MASS, required_wrench
import c4drake.systems.tension_allocator as tension_allocator
from c4drake.systems.tension_allocator import TensionAllocator

R_REEL = 0.1
RPY = np.array([0.02, -0.015, 0.03])


def independent_jacobian(geometry, p, rpy):
    """J (eq. 4) from Drake's RollPitchYaw and per-cable numpy cross products."""
    R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
    r = geometry.body_points() @ R.T
    L = geometry.anchor_points() - (p + r)
    L /= np.linalg.norm(L, axis=1)[:, None]
    return np.vstack([L.T, np.array([np.cross(rk, lk) for rk, lk in zip(r, L)]).T])


def state(p, rpy=RPY):
    return np.concatenate([p, rpy, np.zeros(6)])


def outputs(allocator, x, w):
    context = allocator.CreateDefaultContext()
    allocator.GetInputPort("ee_state").FixValue(context, x)
    allocator.GetInputPort("desired_wrench").FixValue(context, w)
    return (allocator.GetOutputPort("cable_tensions").Eval(context),
            allocator.GetOutputPort("actuator_torques").Eval(context),
            int(allocator.GetOutputPort("allocation_status").Eval(context)[0]))


@pytest.fixture
def geometry():
    return C4Geometry()


def test_rotation_matrix_is_drakes_roll_pitch_yaw(rng):
    for rpy in rng.uniform(-1.2, 1.2, size=(20, 3)):
        np.testing.assert_allclose(rotation_matrix(rpy),
                                   RollPitchYaw(rpy).ToRotationMatrix().matrix(), atol=1e-15)


def test_status_codes_map_to_the_tension_result_strings():
    assert set(STATUS_NAMES) == set(STATUS_CODES)
    for name, code in STATUS_CODES.items():
        assert STATUS_NAMES[code] == name


def test_qp_supplies_the_wrench_within_bounds(geometry, rng):
    """J T = w to 1e-6 N (J built independently), t_min ≤ T ≤ t_max, τ = r T (eq. 5)."""
    allocator = TensionAllocator(geometry, "qp", t_min=50.0, t_max=10_000.0,
                                 reel_radius=R_REEL, saturation="closest")
    for _ in range(10):
        p = np.array([*rng.uniform(-15, 15, 2), rng.uniform(6, 40)])
        w = required_wrench(PAPER_MASS) + np.r_[rng.normal(0, 200, 3), rng.normal(0, 20, 3)]
        T, tau, status = outputs(allocator, state(p), w)
        assert STATUS_NAMES[status] == "ok"
        np.testing.assert_allclose(independent_jacobian(geometry, p, RPY) @ T, w, atol=1e-6)
        assert T.min() >= 50.0 - 1e-9 and T.max() <= 10_000.0 + 1e-9
        np.testing.assert_allclose(tau, R_REEL * T, rtol=1e-15)


def test_paper_methods(geometry):
    """Eq. 6–8 and lsqnonneg through the system, on the tension study's circle (h = 3, z = 5)."""
    p = np.array([15.0, 0.0, 5.0])
    x = state(p, np.zeros(3))
    w = required_wrench(PAPER_MASS)
    J = independent_jacobian(geometry, p, np.zeros(3))

    T, _, status = outputs(TensionAllocator(geometry, "particular"), x, w)
    np.testing.assert_allclose(T, np.linalg.pinv(J) @ w, atol=1e-9)      # eq. 6–7
    assert STATUS_NAMES[status] == "negative"                           # the paper's figure 5
    assert T[8:].min() < 0 < T[:8].min()

    h = np.full(12, 800.0)
    T, _, status = outputs(TensionAllocator(geometry, "homogeneous", null_vector=h), x, w)
    np.testing.assert_allclose(T, np.linalg.pinv(J) @ w + (np.eye(12) - np.linalg.pinv(J) @ J) @ h,
                               atol=1e-9)
    np.testing.assert_allclose(J @ T, w, atol=1e-6)
    assert STATUS_NAMES[status] == ("ok" if T.min() >= 0 else "negative")

    T, _, _ = outputs(TensionAllocator(geometry, "specified_values",
                                       lower_tensions=[100.0] * 4), x, w)
    np.testing.assert_allclose(T[8:], 100.0)
    np.testing.assert_allclose(J @ T, w, atol=1e-6)                      # eq. 8

    T, _, _ = outputs(TensionAllocator(geometry, "nnls"), x, w)
    assert T.min() >= 0.0
    np.testing.assert_allclose(J @ T, w, atol=1e-6)

    T, _, status = outputs(TensionAllocator(geometry, "particular", t_max=100.0), x, w)
    assert STATUS_NAMES[status] == "negative"
    T, _, status = outputs(TensionAllocator(geometry, "nnls", t_max=100.0), x, w)
    assert STATUS_NAMES[status] == "above_max" and T.max() > 100.0


def test_infeasible_command_scaled_towards_the_static_wrench(geometry):
    """Saturation 'scale': J T = w_0 + s (w − w_0) for the largest feasible s, bounds kept."""
    p = np.array([16.0, 0.0, 3.0])
    x = state(p, np.zeros(3))
    w0 = required_wrench(PAPER_MASS)
    w = w0 + np.r_[-4.0e5, 1.0e4, 0.0, 0.0, 0.0, 0.0]   # the paper's start: m k_p e ≈ 400 kN
    allocator = TensionAllocator(geometry, "qp", t_min=0.0, t_max=10_000.0, saturation="scale",
                                 mass=PAPER_MASS)
    T, _, status = outputs(allocator, x, w)
    assert STATUS_NAMES[status] == "infeasible"
    assert T.min() >= 0.0 and T.max() <= 10_000.0
    J = independent_jacobian(geometry, p, np.zeros(3))
    d = w - w0
    s = (J @ T - w0) @ d / (d @ d)
    assert 0.0 < s < 1.0
    np.testing.assert_allclose(J @ T, w0 + s * d, atol=1e-5 * np.linalg.norm(w0 + s * d))
    qp = TensionQP(0.0, 10_000.0)
    assert qp.solve(J, w0 + 0.999 * s * d).status == "ok"
    assert qp.solve(J, w0 + 1.01 * s * d).status == "infeasible"     # s is the largest


def test_infeasible_command_closest_wrench(geometry):
    p = np.array([16.0, 0.0, 3.0])
    w = required_wrench(PAPER_MASS) + np.r_[-4.0e5, 1.0e4, 0.0, 0.0, 0.0, 0.0]
    T, _, status = outputs(TensionAllocator(geometry, "qp", saturation="closest"),
                           state(p, np.zeros(3)), w)
    assert STATUS_NAMES[status] == "infeasible"
    assert T.min() >= 0.0 and T.max() <= 10_000.0
    assert np.isclose(T.max(), 10_000.0)      # the lateral pull saturates some cables
    # The closest wrench: scipy's bounded least squares finds no tensions in the box that do
    # better (to 1e-6 of the shortfall), and the allocation is not far worse either.
    from scipy.optimize import lsq_linear
    J = independent_jacobian(geometry, p, np.zeros(3))
    best = lsq_linear(J, w, bounds=(0.0, 10_000.0), tol=1e-12)
    shortfall = np.linalg.norm(J @ best.x - w)
    assert shortfall > 1e3
    assert np.linalg.norm(J @ T - w) == pytest.approx(shortfall, rel=1e-6)


def test_warm_start_does_not_change_the_answer(geometry, rng):
    """The active set kept in the cache entry is a warm start only: same tensions as cold."""
    allocator = TensionAllocator(geometry, "qp", saturation="closest")
    context = allocator.CreateDefaultContext()
    w = required_wrench(PAPER_MASS)
    for k in range(30):
        th = 2 * np.pi * k / 30
        x = state(np.array([15 * np.cos(th), 15 * np.sin(th), 3.0]), np.zeros(3))
        allocator.GetInputPort("ee_state").FixValue(context, x)
        allocator.GetInputPort("desired_wrench").FixValue(context, w)
        warm = allocator.GetOutputPort("cable_tensions").Eval(context)
        cold, _, _ = outputs(allocator, x, w)
        np.testing.assert_allclose(warm, cold, atol=1e-8)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "reference"])
def test_sampled_allocator_holds_its_outputs(geometry, monkeypatch, compiled):
    """period > 0: the inputs are sampled every period (and at initialisation), then held; the
    held tensions, torques τ = r T and status, by the compiled sample and by the reference."""
    monkeypatch.setattr(tension_allocator, "JIT_ENABLED", compiled)
    period = 0.1
    allocator = TensionAllocator(geometry, "qp", reel_radius=R_REEL, period=period,
                                 saturation="closest")
    assert (allocator._compiled is not None) == compiled
    simulator = Simulator(allocator)
    context = simulator.get_mutable_context()
    x_port, w_port = allocator.GetInputPort("ee_state"), allocator.GetInputPort("desired_wrench")
    tensions = allocator.GetOutputPort("cable_tensions")
    w = required_wrench(PAPER_MASS)
    x1, x2 = state(np.array([10.0, 0.0, 5.0])), state(np.array([-10.0, 5.0, 8.0]))
    x_port.FixValue(context, x1)
    w_port.FixValue(context, w)
    simulator.Initialize()
    T1, _, _ = outputs(TensionAllocator(geometry, "qp", saturation="closest"), x1, w)
    np.testing.assert_allclose(tensions.Eval(context), T1, atol=1e-9)
    simulator.AdvanceTo(0.05)
    x_port.FixValue(context, x2)
    simulator.AdvanceTo(0.1)   # the sample at t = 0.1 is taken at the start of the next step
    np.testing.assert_allclose(tensions.Eval(context), T1, atol=1e-9)   # still held
    simulator.AdvanceTo(0.1 + 1e-6)
    T2, tau2, status2 = outputs(TensionAllocator(geometry, "qp", reel_radius=R_REEL,
                                                 saturation="closest"), x2, w)
    np.testing.assert_allclose(tensions.Eval(context), T2, atol=1e-9)
    assert np.abs(T2 - T1).max() > 1.0
    held = tensions.Eval(context)
    np.testing.assert_array_equal(allocator.GetOutputPort("actuator_torques").Eval(context),
                                  R_REEL * held)
    np.testing.assert_allclose(allocator.GetOutputPort("actuator_torques").Eval(context), tau2,
                               atol=1e-10)
    assert allocator.GetOutputPort("allocation_status").Eval(context)[0] == status2


@pytest.mark.parametrize("kwargs, field", [
    (dict(method="pinv"), "method"),
    (dict(method="homogeneous"), "null_vector"),
    (dict(method="specified_values"), "lower_tensions"),
    (dict(saturation="clip"), "saturation"),
    (dict(saturation="scale"), "mass"),
    (dict(t_min=-1.0), "t_min"),
    (dict(t_min=10.0, t_max=5.0), "t_max"),
    (dict(period=-0.1), "period"),
    (dict(reel_radius=0.0), "reel_radius"),
])
def test_bad_arguments_name_the_field(geometry, kwargs, field):
    with pytest.raises(InputError, match=field):
        TensionAllocator(geometry, **kwargs)


def test_non_finite_input_is_not_passed_on(geometry):
    with pytest.raises(RuntimeError, match="non-finite"):
        outputs(TensionAllocator(geometry, saturation="closest"),
                state(np.array([np.nan, 0.0, 5.0])),
                required_wrench(PAPER_MASS))


def test_every_method_is_constructible(geometry):
    extra = {"homogeneous": dict(null_vector=500.0), "specified_values": dict(lower_tensions=50.0)}
    for method in METHODS:
        assert TensionAllocator(geometry, method, mass=PAPER_MASS,
                                **extra.get(method, {})).method == method


def test_wrench_scaling_is_the_largest_feasible_step_by_bisection():
    """s* of `WrenchScaling` (Clp) against 50 bisection steps on the feasibility of
    J T = w_0 + s (w − w_0), 0 ≤ T ≤ 10 kN, decided independently by scipy's HiGHS; 20 random
    saturating commands on the paper's h = 0 layer (an interior-point solve was up to 23 % low)."""
    linprog = pytest.importorskip("scipy.optimize").linprog
    geometry = C4Geometry(lower_pulley_heights=[0.0] * 4)
    scaling = WrenchScaling(0.0, 10_000.0)
    rng = np.random.default_rng(7)
    w0 = required_wrench(PAPER_MASS)
    for _ in range(20):
        J = geometry.jacobian(np.array([*rng.uniform(-15.0, 15.0, 2), 3.0]), np.eye(3))
        w = w0 + rng.normal(size=6) * np.r_[1e5, 1e5, 1e5, 1e4, 1e4, 1e4]
        lo, hi = 0.0, 1.0
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            feasible = linprog(np.zeros(12), A_eq=J, b_eq=w0 + mid * (w - w0),
                               bounds=[(0.0, 10_000.0)] * 12, method="highs").status == 0
            lo, hi = (mid, hi) if feasible else (lo, mid)
        assert scaling.scale(J, w0, w) == pytest.approx(lo, rel=1e-6, abs=1e-9)
