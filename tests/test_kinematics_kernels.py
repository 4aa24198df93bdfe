"""The compiled forward kinematics (`c4drake.model.kinematics_kernels`) against the numpy
reference in `c4drake.model.kinematics`: same poses within 1e-12 m (and rad), same statuses,
slack sets and iteration counts, on a tracked circle and on random, slack and inconsistent
lengths."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.math import RollPitchYaw

from c4drake.model import kinematics
from c4drake.model import kinematics_kernels as kernels
from c4drake.model.geometry import C4Geometry
from c4drake.model.jit import ENABLED
from c4drake.model.kinematics import forward_kinematics, rotate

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


def test_the_kernel_rejects_non_finite_lengths_before_solving():
    anchors = np.ascontiguousarray(GEOMETRY.anchor_points())
    body = np.ascontiguousarray(GEOMETRY.body_points())
    for bad in (np.nan, np.inf, 0.0, -1.0):
        lengths = np.full(12, 20.0)
        lengths[4] = bad
        out = kernels.solve_pose(anchors, body, lengths, np.zeros(3), np.eye(3), 50, 1e-6, 1e-2)
        assert out[5] == -1
