"""The float fast paths (Python floats, whole-row numpy) against the generic numpy / Drake code
they replace on the simulation's hot path: the same equations, equal to round-off."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import RollPitchYaw

from c4drake.model.geometry import (C4Geometry, cable_wrench_at, cyclic_rows, structure_matrix,
                                    structure_matrix_at, unit_vectors)
from c4drake.model.rigid_body import (RigidBodyModel, rigid_body_acceleration, rigid_body_wrench,
                                      rotation_rows, rpy_rates)
from c4drake.model.trajectories import CircleTrajectory
from c4drake.systems.cable_plant import C4CablePlant

GEOMETRY = C4Geometry(lower_pulley_heights=[3.0, 0.0, 7.0, 12.0])


def random_pose(rng):
    p = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(2, 45)])
    return p, rng.uniform(-0.6, 0.6, 3)


def test_rotation_rows_is_drakes_roll_pitch_yaw_matrix(rng):
    for _ in range(200):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        expected = RollPitchYaw(rpy).ToRotationMatrix().matrix()
        np.testing.assert_allclose(np.reshape(rotation_rows(*rpy), (3, 3)), expected,
                                   rtol=0, atol=1e-15)


def test_structure_matrix_and_cable_wrench_without_j_equal_the_generic_ones(rng):
    anchors = np.asarray(GEOMETRY.anchor_points(), dtype=float)
    body = np.asarray(GEOMETRY.body_points(), dtype=float)
    anchors5, body_t = cyclic_rows(anchors), np.ascontiguousarray(body.T)
    for _ in range(200):
        p, rpy = random_pose(rng)
        R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
        arms = body @ R.T
        J = structure_matrix(unit_vectors(anchors, p + arms)[0], arms)
        rows = rotation_rows(*rpy)
        np.testing.assert_allclose(structure_matrix_at(anchors5, body_t, tuple(p), rows), J,
                                   rtol=0, atol=1e-13)
        T = rng.uniform(0.0, 10_000.0, 12)
        f, M = cable_wrench_at(anchors5, body_t, tuple(p), rows, T)
        np.testing.assert_allclose(np.r_[f, M], J @ T, rtol=0, atol=1e-9)


def test_rigid_body_model_equals_newton_euler_both_ways(rng):
    """`RigidBodyModel` against `rigid_body_acceleration` / `rigid_body_wrench` (eq. 9), with
    and without a CG offset and a full inertia."""
    A = rng.normal(size=(3, 3))
    inertia = A @ A.T + 20.0 * np.eye(3)
    for cg in ([0.0, 0.0, 0.0], [0.05, -0.1, 0.2]):
        model = RigidBodyModel(101.9, inertia, cg)
        for _ in range(50):
            rpy, omega = rng.uniform(-0.6, 0.6, 3), rng.normal(size=3)
            R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
            rows = rotation_rows(*rpy)
            wrench = rng.normal(size=6) * 1000.0
            a, alpha = rigid_body_acceleration(R, omega, wrench, 101.9, inertia, np.array(cg))
            fast_a, fast_alpha = model.acceleration(rows, tuple(omega), tuple(wrench[:3]),
                                                    tuple(wrench[3:]))
            np.testing.assert_allclose(np.r_[fast_a, fast_alpha], np.r_[a, alpha], rtol=0,
                                       atol=1e-12 * (1.0 + np.abs(np.r_[a, alpha]).max()))
            w = rigid_body_wrench(R, omega, a, alpha, 101.9, inertia, np.array(cg))
            np.testing.assert_allclose(model.wrench(rows, tuple(omega), tuple(a), tuple(alpha)),
                                       w, rtol=0, atol=1e-12 * np.abs(w).max())


def test_rpy_rates_are_drakes_and_gimbal_lock_is_drakes_error(rng):
    for _ in range(200):
        rpy, omega = rng.uniform(-1.4, 1.4, 3), rng.normal(size=3)
        expected = RollPitchYaw(rpy).CalcRpyDtFromAngularVelocityInParent(omega)
        np.testing.assert_allclose(rpy_rates(tuple(rpy), tuple(omega)), expected, rtol=1e-14,
                                   atol=1e-14)
    with pytest.raises(RuntimeError, match="[Gg]imbal"):
        rpy_rates((0.1, np.pi / 2, 0.2), (0.1, 0.2, 0.3))


@pytest.mark.parametrize("ramp_time", [0.0, 5.0])
def test_circle_at_one_float_time_equals_the_vectorised_evaluation(ramp_time):
    circle = CircleTrajectory(center=[1.0, -2.0, 3.0], radius=15.0, period=60.0,
                              ramp_time=ramp_time, start_angle=0.3)
    t = np.linspace(-1.0, 70.0, 141)
    P, V, A = circle.evaluate(t)
    for k, tk in enumerate(t):
        p, v, a = circle.evaluate(float(tk))
        np.testing.assert_allclose(np.r_[p, v, a], np.r_[P[k], V[k], A[k]], rtol=0,
                                   atol=1e-13)


def test_plant_float_derivatives_equal_its_autodiff_values(rng):
    """The rigid plant's float fast path against its generic AutoDiffXd path (values only),
    with the external wrench connected and with CG offset."""
    plant = C4CablePlant(GEOMETRY, mass=101.9, inertia=[30.0, 35.0, 40.0],
                         cg_offset=[0.02, -0.03, 0.1], actuation="tensions")
    plant_ad = plant.ToAutoDiffXd()
    context, context_ad = plant.CreateDefaultContext(), plant_ad.CreateDefaultContext()
    for _ in range(20):
        p, rpy = random_pose(rng)
        x = np.r_[p, rpy, rng.normal(size=6)]
        T, W = rng.uniform(0.0, 5000.0, 12), rng.normal(size=6) * 100.0
        for system, ctx, cast in ((plant, context, float), (plant_ad, context_ad, AutoDiffXd)):
            ctx.SetContinuousState(np.array([cast(v) for v in x], dtype=object if
                                            cast is AutoDiffXd else float))
            system.get_command_input_port().FixValue(ctx, np.array(
                [cast(v) for v in T], dtype=object if cast is AutoDiffXd else float))
            system.GetInputPort("external_wrench").FixValue(ctx, np.array(
                [cast(v) for v in W], dtype=object if cast is AutoDiffXd else float))
        fast = plant.EvalTimeDerivatives(context).CopyToVector()
        generic = np.array([v.value() for v in
                            plant_ad.EvalTimeDerivatives(context_ad).CopyToVector()])
        np.testing.assert_allclose(fast, generic, rtol=0, atol=1e-12 * np.abs(generic).max())
