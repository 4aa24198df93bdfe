"""Forward kinematics (`c4drake.model.kinematics`): the pose from the twelve cable lengths, the inverse
of the geometry's lengths, with a status wherever the lengths fit no pose."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RollPitchYaw

from c4drake.errors import InputError
from c4drake.model.cables import ElasticCatenary
from c4drake.model.geometry import C4Geometry
from c4drake.model.kinematics import (INCONSISTENT, OK, SLACK, UNSTABLE, catenary_wrench,
                                      forward_kinematics, length_sensitivity, rotate,
                                      worst_case_position_error)
from c4drake.studies.sensing import sagging_lengths

GEOMETRY = C4Geometry()


def rotation_angle(Ra, Rb) -> float:
    """The angle of Ra Rbᵀ (rad), accurate for small angles (from its skew part)."""
    D = Ra @ Rb.T
    return float(np.linalg.norm([D[2, 1] - D[1, 2], D[0, 2] - D[2, 0], D[1, 0] - D[0, 1]]) / 2)


def random_poses(n, seed=16, max_angle=0.1):
    """Poses across the workspace: |x|, |y| ≤ 20 m, 4 m ≤ z ≤ 46 m, rotations up to ~6°."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(4, 46)])
        yield p, RollPitchYaw(rng.uniform(-max_angle, max_angle, 3)).ToRotationMatrix().matrix()


def unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def test_recovers_random_poses_from_a_guess_1m_and_5deg_off():
    rng = np.random.default_rng(1)
    for p, R in random_poses(200):
        guess = (p + unit(rng), rotate(np.deg2rad(5.0) * unit(rng), R))
        fk = forward_kinematics(GEOMETRY, GEOMETRY.cable_lengths(p, R), guess=guess)
        assert fk.status == OK
        assert np.linalg.norm(fk.position - p) < 1e-9
        assert rotation_angle(fk.rotation, R) < 1e-9
        assert fk.max_residual < 1e-9


def test_without_a_guess_from_the_lengths_alone():
    for p, R in random_poses(50, seed=3):
        fk = forward_kinematics(GEOMETRY, GEOMETRY.cable_lengths(p, R))
        assert fk.status == OK
        assert np.linalg.norm(fk.position - p) < 1e-9 and rotation_angle(fk.rotation, R) < 1e-9


def test_forward_and_inverse_are_each_others_inverse():
    """lengths(FK(ℓ)) = ℓ for lengths of a pose, and FK(lengths(pose)) = pose (rpy too)."""
    for p, R in random_poses(30, seed=5):
        lengths = GEOMETRY.cable_lengths(p, R)
        fk = forward_kinematics(GEOMETRY, lengths, guess=p)
        np.testing.assert_allclose(GEOMETRY.cable_lengths(fk.position, fk.rotation), lengths,
                                   rtol=0, atol=1e-10)
        np.testing.assert_allclose(fk.rpy, RollPitchYaw(R).vector(), rtol=0, atol=1e-9)


def test_tracking_warm_start_takes_few_iterations():
    """From the previous sample's pose on the paper's circle at 1 kHz (≈ 1.6 mm a sample)."""
    t = np.arange(0.0, 0.2, 1e-3)
    angle = 2.0 * np.pi * t / 60.0
    path = np.column_stack([15 * np.cos(angle), 15 * np.sin(angle), np.full_like(t, 3.0)])
    fk = forward_kinematics(GEOMETRY, GEOMETRY.cable_lengths(path[0]))
    for p in path[1:]:
        fk = forward_kinematics(GEOMETRY, GEOMETRY.cable_lengths(p), guess=fk)
        assert fk.status == OK and fk.iterations <= 3
        assert np.linalg.norm(fk.position - p) < 1e-9


@pytest.mark.parametrize("cable", [0, 5, 9])
def test_a_cable_too_short_for_any_pose_is_inconsistent(cable):
    p, R = np.array([2.0, -3.0, 12.0]), np.eye(3)
    lengths = GEOMETRY.cable_lengths(p, R)
    lengths[cable] -= 0.3
    fk = forward_kinematics(GEOMETRY, lengths, guess=p)
    assert fk.status == INCONSISTENT and not fk.ok
    assert fk.max_residual > 1e-3


@pytest.mark.parametrize("cables", [[3], [8], [2, 11]])
def test_slack_cables_are_named_and_the_pose_comes_from_the_taut_ones(cables):
    p = np.array([-4.0, 6.0, 20.0])
    R = RollPitchYaw([0.02, -0.01, 0.03]).ToRotationMatrix().matrix()
    lengths = GEOMETRY.cable_lengths(p, R)
    lengths[cables] += 0.5
    fk = forward_kinematics(GEOMETRY, lengths, guess=p + 0.5)
    assert fk.status == SLACK and fk.ok
    assert np.flatnonzero(fk.slack).tolist() == sorted(cables)
    assert np.linalg.norm(fk.position - p) < 1e-9 and rotation_angle(fk.rotation, R) < 1e-9
    assert np.all(fk.residual[cables] < -0.4)


def test_noisy_lengths_within_the_tolerance_are_ok():
    rng = np.random.default_rng(7)
    p = np.array([5.0, 5.0, 10.0])
    lengths = GEOMETRY.cable_lengths(p) + rng.uniform(-1e-4, 1e-4, 12)
    assert forward_kinematics(GEOMETRY, lengths, guess=p).status == INCONSISTENT
    fk = forward_kinematics(GEOMETRY, lengths, guess=p, tolerance=2e-4)
    assert fk.status == OK
    assert np.linalg.norm(fk.position - p) <= worst_case_position_error(GEOMETRY, p, 1e-4)


@pytest.mark.parametrize("lengths, what", [
    (np.full(11, 20.0), "12"), (np.r_[np.full(11, 20.0), np.nan], "finite"),
    (np.r_[np.full(11, 20.0), -1.0], "positive")])
def test_bad_lengths_raise_one_clear_error(lengths, what):
    with pytest.raises(InputError, match=rf"cable_lengths = .*{what}"):
        forward_kinematics(GEOMETRY, lengths)


def test_autodiff_pose_derivative_is_the_length_sensitivity():
    """d(P, φ)/dℓ of an AutoDiffXd solve against central differences of float solves."""
    p = np.array([3.0, -7.0, 15.0])
    lengths = GEOMETRY.cable_lengths(p)
    fk = forward_kinematics(GEOMETRY, InitializeAutoDiff(lengths).reshape(-1), guess=p)
    np.testing.assert_allclose(ExtractValue(fk.position).ravel(), p, atol=1e-10)
    h = 1e-6
    numeric = np.empty((3, 12))
    for k in range(12):
        step = np.zeros(12)
        step[k] = h
        numeric[:, k] = (forward_kinematics(GEOMETRY, lengths + step, guess=p).position
                         - forward_kinematics(GEOMETRY, lengths - step, guess=p).position) / (2 * h)
    np.testing.assert_allclose(ExtractGradient(fk.position), numeric, rtol=0, atol=1e-6)
    np.testing.assert_allclose(length_sensitivity(GEOMETRY, p)[:3], numeric, rtol=0, atol=1e-6)
    rpy_gradient = ExtractGradient(fk.rpy)
    for k in (0, 8):
        step = np.zeros(12)
        step[k] = h
        d_rpy = (forward_kinematics(GEOMETRY, lengths + step, guess=p).rpy
                 - forward_kinematics(GEOMETRY, lengths - step, guess=p).rpy) / (2 * h)
        np.testing.assert_allclose(rpy_gradient[:, k], d_rpy, rtol=0, atol=1e-6)


def test_worst_case_position_error_bounds_random_length_errors():
    rng = np.random.default_rng(11)
    p = np.array([-12.0, 10.0, 30.0])
    bound = worst_case_position_error(GEOMETRY, p, 1e-3)
    G = length_sensitivity(GEOMETRY, p)[:3]
    errors = [np.linalg.norm(G @ rng.choice([-1e-3, 1e-3], 12)) for _ in range(500)]
    assert max(errors) <= bound
    assert max(errors) > 0.3 * bound


# --- Sagging, stretching cables: the elasto-geometric forward kinematics ----------------------

#: An 8 mm steel wire rope: 0.25 kg/m, EA ≈ 2.9 MN.
ROPE = ElasticCatenary(weight_per_length=2.45, axial_stiffness=2.92e6)


def test_sagging_forward_kinematics_recovers_the_pose_from_unstretched_lengths():
    """Lengths built for equilibrium at a pose (the catenaries' L0 by Gauss–Newton on the wrench
    balance with ∂f/∂L0) give back that pose from a guess 1 m and 5° off, to 1e-6 m."""
    rng = np.random.default_rng(4)
    for p, R in random_poses(6, seed=8, max_angle=0.05):
        p = p * np.array([0.75, 0.75, 0.85]) + np.array([0.0, 0.0, 2.0])
        L0, solution = sagging_lengths(GEOMETRY, ROPE, p, R)
        assert solution.sag.max() > 0.5                        # the cables do sag
        guess = (p + unit(rng), rotate(np.deg2rad(5.0) * unit(rng), R))
        fk = forward_kinematics(GEOMETRY, L0, guess=guess, cable=ROPE)
        assert fk.status == OK
        assert np.linalg.norm(fk.position - p) < 1e-6
        assert rotation_angle(fk.rotation, R) < 1e-6
        rigid = forward_kinematics(GEOMETRY, L0, guess=p)
        assert not rigid.ok                                    # the rigid model says it fails
        assert np.linalg.norm(rigid.position - p) > 0.05       # and would be far off


def test_sagging_forward_kinematics_checks_measured_tensions():
    p = np.array([4.0, -6.0, 15.0])
    L0, solution = sagging_lengths(GEOMETRY, ROPE, p)
    measured = solution.tension_at_end.copy()
    fk = forward_kinematics(GEOMETRY, L0, guess=p + 0.5, cable=ROPE, tensions=measured)
    assert fk.status == OK and np.linalg.norm(fk.position - p) < 1e-6
    measured[3] += 50.0
    assert forward_kinematics(GEOMETRY, L0, guess=p, cable=ROPE,
                              tensions=measured).status == INCONSISTENT


def test_catenary_wrench_derivative_against_central_differences():
    p = np.array([-3.0, 5.0, 20.0])
    R = RollPitchYaw([0.02, 0.01, -0.03]).ToRotationMatrix().matrix()
    L0, _ = sagging_lengths(GEOMETRY, ROPE, p, R)
    _, J, _, dT, _ = catenary_wrench(GEOMETRY, ROPE, L0, p, R)
    h = 1e-6
    for i in range(6):
        step = np.zeros(6)
        step[i] = h
        plus = catenary_wrench(GEOMETRY, ROPE, L0, p + step[:3], rotate(step[3:], R))
        minus = catenary_wrench(GEOMETRY, ROPE, L0, p - step[:3], rotate(-step[3:], R))
        np.testing.assert_allclose(J[:, i], (plus[0] - minus[0]) / (2 * h), rtol=1e-5, atol=1e-3)
        np.testing.assert_allclose(dT[:, i], (plus[2] - minus[2]) / (2 * h), rtol=1e-5, atol=1e-3)


def test_a_balance_that_tips_over_is_unstable():
    """The upper cables pull up on the cube's bottom vertices, ee_side / 2 below P, and the
    lower ones down on its top edges, above P: tilting the end-effector, their tensions turn it
    further, and only the cables' stretch turns it back. A soft cord (EA = 10 kN) pretensioned
    to 2 kN at the frame's axis balances the load level, but a tilt of 1 mrad about x (P held)
    leaves a moment that tilts it further: the balance is unstable, so not the robot's pose,
    and said so. The steel rope (EA = 2.92 MN) at the same tensions turns it back (OK)."""
    p = np.array([0.0, 0.0, 20.0])
    tilt = 1e-3
    for axial_stiffness, status in ((1e4, UNSTABLE), (2.92e6, OK)):
        rope = ElasticCatenary(weight_per_length=2.45, axial_stiffness=axial_stiffness)
        L0, solution = sagging_lengths(GEOMETRY, rope, p, t_min=2000.0)
        assert solution.tension_at_end.min() == pytest.approx(2000.0, rel=1e-6)
        moments = [catenary_wrench(GEOMETRY, rope, L0, p, rotate([sign * tilt, 0.0, 0.0],
                                                                 np.eye(3)))[0][3]
                   for sign in (1.0, -1.0)]
        stiffness = -(moments[0] - moments[1]) / (2 * tilt)         # N·m/rad, > 0 restores
        fk = forward_kinematics(GEOMETRY, L0, guess=p, cable=rope)
        assert np.linalg.norm(fk.position - p) < 1e-6             # it is a balance
        assert rotation_angle(fk.rotation, np.eye(3)) < 1e-6
        assert np.abs(fk.residual).max() < 1e-3                    # N, N·m
        assert fk.status == status
        if status == UNSTABLE:
            assert stiffness < -500.0                              # −1 055 N·m/rad
            assert not fk.ok
        else:
            assert stiffness > 1e5 and fk.ok                       # 1.9e5 N·m/rad
