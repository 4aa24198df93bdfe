"""The compiled forward kinematics (`c4drake.model.kinematics_kernels`) against the numpy
reference in `c4drake.model.kinematics`: rigid, the same poses within 1e-12 m (and rad), the
same statuses, slack sets and iteration counts on a tracked circle and on random, slack and
inconsistent lengths; with sag, poses within 1e-9 m and residuals within 1e-6 N."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.math import RollPitchYaw

from c4drake.model import catenary_kernels as cat
from c4drake.model import kinematics
from c4drake.model import kinematics_kernels as kernels
from c4drake.model.cables import ElasticCatenary
from c4drake.model.geometry import C4Geometry
from c4drake.model.jit import ENABLED
from c4drake.model.kinematics import forward_kinematics, rotate
from c4drake.studies.sensing import sagging_lengths

pytestmark = pytest.mark.skipif(not ENABLED, reason="compiled kernels off (C4DRAKE_JIT=0)")

GEOMETRY = C4Geometry()
#: Kernel and reference differ by rounding only: the same steps in another summation order.
POSE_TOLERANCE = 1e-12


def both(monkeypatch, *args, **kwargs):
    """`forward_kinematics(*args, **kwargs)` by the kernel and by the numpy reference."""
    compiled = forward_kinematics(*args, **kwargs)
    monkeypatch.setattr(kinematics, "ENABLED", False)
    reference = forward_kinematics(*args, **kwargs)
    monkeypatch.setattr(kinematics, "ENABLED", True)
    return compiled, reference


def assert_same(compiled, reference, tolerance=POSE_TOLERANCE):
    assert compiled.status == reference.status
    assert compiled.iterations == reference.iterations
    np.testing.assert_array_equal(compiled.slack, reference.slack)
    np.testing.assert_allclose(compiled.position, reference.position, rtol=0, atol=tolerance)
    np.testing.assert_allclose(compiled.rotation, reference.rotation, rtol=0, atol=tolerance)
    np.testing.assert_allclose(compiled.residual, reference.residual, rtol=0, atol=tolerance)


def test_tracking_the_circle_at_1khz_matches_the_reference(monkeypatch):
    """The bench's W8 path (the paper's circle at 1 kHz with an orientation wobble), each
    solve warm-started from the previous one's result: the pose chains stay together."""
    from c4drake.bench.workloads import tracking_poses  # the bench's recorded path

    poses = tracking_poses(quick=True)
    previous = [forward_kinematics(GEOMETRY, GEOMETRY.cable_lengths(*poses[0]))] * 2
    for p, R in poses[1:]:
        lengths = GEOMETRY.cable_lengths(p, R)
        compiled = forward_kinematics(GEOMETRY, lengths, guess=previous[0])
        monkeypatch.setattr(kinematics, "ENABLED", False)
        reference = forward_kinematics(GEOMETRY, lengths, guess=previous[1])
        monkeypatch.setattr(kinematics, "ENABLED", True)
        assert_same(compiled, reference)
        assert compiled.status == "ok" and np.linalg.norm(compiled.position - p) < 1e-9
        previous = [compiled, reference]


def test_random_poses_and_guesses_match_the_reference(monkeypatch):
    rng = np.random.default_rng(28)
    for _ in range(60):
        p = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(4, 46)])
        R = RollPitchYaw(rng.uniform(-0.1, 0.1, 3)).ToRotationMatrix().matrix()
        lengths = GEOMETRY.cable_lengths(p, R) + rng.uniform(-1e-7, 1e-7, 12)
        offset = rng.normal(size=3)
        guess = (p + offset, rotate(0.05 * rng.normal(size=3), R))
        assert_same(*both(monkeypatch, GEOMETRY, lengths, guess=guess))
    for _ in range(10):  # no guess: the position from the squared lengths
        p = np.array([rng.uniform(-15, 15), rng.uniform(-15, 15), rng.uniform(5, 40)])
        assert_same(*both(monkeypatch, GEOMETRY, GEOMETRY.cable_lengths(p)))


@pytest.mark.parametrize("change", [{3: 0.5}, {2: 0.4, 11: 0.6}, {5: -0.3}, {0: 0.02, 7: -0.02}])
def test_slack_and_inconsistent_lengths_match_the_reference(monkeypatch, change):
    p = np.array([-4.0, 6.0, 20.0])
    R = RollPitchYaw([0.02, -0.01, 0.03]).ToRotationMatrix().matrix()
    lengths = GEOMETRY.cable_lengths(p, R)
    for cable, delta in change.items():
        lengths[cable] += delta
    compiled, reference = both(monkeypatch, GEOMETRY, lengths, guess=p + 0.5)
    assert_same(compiled, reference, 1e-9)
    assert compiled.status in ("slack", "inconsistent")


def test_a_capped_solve_reports_not_converged_as_the_reference(monkeypatch):
    p = np.array([3.0, -2.0, 10.0])
    compiled, reference = both(monkeypatch, GEOMETRY, GEOMETRY.cable_lengths(p),
                               guess=p + 3.0, max_iterations=2)
    assert compiled.status == reference.status == "not_converged"
    assert_same(compiled, reference)


def test_autodiff_lengths_take_the_reference_path():
    """AutoDiffXd lengths (Linearize, certification) are solved by the numpy code: the same
    derivative whether the kernels are on or not."""
    p = np.array([1.0, 2.0, 15.0])
    lengths = InitializeAutoDiff(GEOMETRY.cable_lengths(p)).reshape(-1)
    fk = forward_kinematics(GEOMETRY, lengths, guess=p + 0.1)
    G = ExtractGradient(fk.position)
    np.testing.assert_allclose(G, kinematics.length_sensitivity(GEOMETRY, p)[:3], rtol=0,
                               atol=1e-9)


def test_solve_small_matches_numpy():
    rng = np.random.default_rng(6)
    for n in (3, 6):
        for _ in range(20):
            A = rng.normal(size=(n, n))
            A = A @ A.T + 0.1 * np.eye(n) if rng.uniform() < 0.5 else A
            b = rng.normal(size=n)
            np.testing.assert_allclose(kernels.solve_small(A, b), np.linalg.solve(A, b),
                                       rtol=1e-10, atol=1e-10)
    # a singular matrix (numpy raises LinAlgError): NaN, not numba's ZeroDivisionError
    assert np.isnan(kernels.solve_small(np.ones((6, 6)), np.ones(6))).all()


def test_the_kernel_rejects_non_finite_lengths_before_solving():
    anchors = np.ascontiguousarray(GEOMETRY.anchor_points())
    body = np.ascontiguousarray(GEOMETRY.body_points())
    for bad in (np.nan, np.inf, 0.0, -1.0):
        lengths = np.full(12, 20.0)
        lengths[4] = bad
        out = kernels.solve_pose(anchors, body, lengths, np.zeros(3), np.eye(3), 50, 1e-6, 1e-2)
        assert out[5] == -1


#: An 8 mm steel wire rope: 0.25 kg/m, EA ≈ 2.9 MN.
ROPE = ElasticCatenary(weight_per_length=2.45, axial_stiffness=2.92e6)


def both_sagging(monkeypatch, *args, **kwargs):
    """`sagging_forward_kinematics` by the kernel and by the numpy reference, each from no kept
    catenary."""
    kinematics._ROPE_GUESSES.clear()
    compiled = kinematics.sagging_forward_kinematics(*args, **kwargs)
    kinematics._ROPE_GUESSES.clear()
    monkeypatch.setattr(kinematics, "ENABLED", False)
    reference = kinematics.sagging_forward_kinematics(*args, **kwargs)
    monkeypatch.setattr(kinematics, "ENABLED", True)
    return compiled, reference


def assert_same_sagging(compiled, reference):
    """Poses within 1e-9 m (and rad), the balance's residual within 1e-6 N (N·m); the same
    status and, for a converged fit, the same Levenberg–Marquardt iterations."""
    assert compiled.status == reference.status
    np.testing.assert_allclose(compiled.position, reference.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.rotation, reference.rotation, rtol=0, atol=1e-9)
    np.testing.assert_allclose(compiled.residual, reference.residual, rtol=0, atol=1e-6)
    if reference.status == "ok":
        assert compiled.iterations == reference.iterations


def test_catenary_wrench_kernel_matches_the_reference():
    rng = np.random.default_rng(12)
    anchors = np.ascontiguousarray(GEOMETRY.anchor_points())
    body = np.ascontiguousarray(GEOMETRY.body_points())
    for _ in range(10):
        p = np.array([rng.uniform(-12, 12), rng.uniform(-12, 12), rng.uniform(5, 35)])
        R = RollPitchYaw(rng.uniform(-0.05, 0.05, 3)).ToRotationMatrix().matrix()
        L0 = GEOMETRY.cable_lengths(p, R) * (1.0 + rng.uniform(-2e-4, 2e-3, 12))
        wrench, J, T, dT, _ = kinematics.catenary_wrench(GEOMETRY, ROPE, L0, p, R)
        rows, vec = np.empty((cat.NUM_ROWS, 12)), np.empty((3, 12, 3))
        out = np.empty(6), np.empty((6, 6)), np.empty((12, 6))
        status = kernels.catenary_wrench(anchors, body, L0, ROPE.weight_per_length,
                                         ROPE.compliance, p, R, np.empty((0, 0)), rows, vec,
                                         np.empty((12, 3)), *out)
        assert status == cat.OK
        scale = np.abs(J).max()
        np.testing.assert_allclose(out[0], wrench, rtol=0, atol=1e-6)
        np.testing.assert_allclose(out[1], J, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(rows[cat.ROW_TB], T, rtol=0, atol=1e-6)
        np.testing.assert_allclose(out[2], dT, rtol=0, atol=1e-10 * np.abs(dT).max())


def test_sagging_forward_kinematics_along_the_circle_matches_the_reference(monkeypatch):
    """The bench's W7 path (the paper's circle at z = 5 m, 8 mm steel): the unstretched lengths
    of `sagging_equilibrium` at each point, solved from the previous point's pose."""
    from c4drake.model.sagging import sagging_equilibrium

    theta = np.radians(np.arange(0.0, 8.0, 0.5))
    poses = np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(theta.size, 5.0)], 1)
    previous = None
    for k, p in enumerate(poses):
        previous = sagging_equilibrium(GEOMETRY, p, ROPE, warm_start=previous)
        guess = (poses[max(k - 1, 0)], np.zeros(3))
        compiled, reference = both_sagging(monkeypatch, GEOMETRY,
                                           previous.unstretched_lengths, ROPE, guess)
        assert_same_sagging(compiled, reference)
        assert compiled.status == "ok" and np.linalg.norm(compiled.position - p) < 1e-6


def test_sagging_forward_kinematics_on_random_poses_and_tensions_matches_the_reference(
        monkeypatch):
    rng = np.random.default_rng(29)
    for _ in range(6):
        p = np.array([rng.uniform(-12, 12), rng.uniform(-12, 12), rng.uniform(6, 35)])
        R = RollPitchYaw(rng.uniform(-0.04, 0.04, 3)).ToRotationMatrix().matrix()
        L0, solution = sagging_lengths(GEOMETRY, ROPE, p, R)
        guess = (p + 0.3 * rng.normal(size=3), rotate(0.03 * rng.normal(size=3), R))
        assert_same_sagging(*both_sagging(monkeypatch, GEOMETRY, L0, ROPE, guess))
        measured = solution.tension_at_end + rng.uniform(-1e-4, 1e-4, 12)
        assert_same_sagging(*both_sagging(monkeypatch, GEOMETRY, L0, ROPE, guess,
                                          tensions=measured))
        measured[rng.integers(12)] += 40.0
        compiled, reference = both_sagging(monkeypatch, GEOMETRY, L0, ROPE, guess,
                                           tensions=measured)
        assert compiled.status == "inconsistent"
        assert_same_sagging(compiled, reference)


def test_an_unstable_balance_is_unstable_in_the_kernel_too(monkeypatch):
    """The soft cord of test_kinematics' tipping case: UNSTABLE by both; the steel rope OK."""
    p = np.array([0.0, 0.0, 20.0])
    for axial_stiffness, status in ((1e4, "unstable"), (2.92e6, "ok")):
        rope = ElasticCatenary(weight_per_length=2.45, axial_stiffness=axial_stiffness)
        L0, _ = sagging_lengths(GEOMETRY, rope, p, t_min=2000.0)
        compiled, reference = both_sagging(monkeypatch, GEOMETRY, L0, rope, p)
        assert compiled.status == status
        assert_same_sagging(compiled, reference)


def test_the_next_solve_starts_from_the_last_catenary(monkeypatch):
    """The kept catenary only warms the next call up: with and without it the same pose."""
    p = np.array([4.0, -6.0, 15.0])
    L0, _ = sagging_lengths(GEOMETRY, ROPE, p)
    kinematics._ROPE_GUESSES.clear()
    cold = kinematics.sagging_forward_kinematics(GEOMETRY, L0, ROPE, p + 0.01)
    warm = kinematics.sagging_forward_kinematics(GEOMETRY, L0, ROPE, p + 0.01)
    assert kinematics._last_rope_guess(GEOMETRY, ROPE, 12, True) is not None
    np.testing.assert_allclose(warm.position, cold.position, rtol=0, atol=1e-9)
    monkeypatch.setattr(kinematics, "ENABLED", False)
    reference = kinematics.sagging_forward_kinematics(GEOMETRY, L0, ROPE, p + 0.01)
    np.testing.assert_allclose(reference.position, cold.position, rtol=0, atol=1e-9)
