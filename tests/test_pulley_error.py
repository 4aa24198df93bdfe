"""The point pulley's error study (`c4drake.studies.pulley_error`): nothing at r = 0, and its
poses equal the linearised forward kinematics, δ(P, φ) = −(J Jᵀ)⁻¹ J δℓ with the pulleys' J and
δℓ the length error given, to second order (|δℓ|² / the cable lengths)."""

import numpy as np

from c4drake.model.geometry import C4Geometry
from c4drake.model.pulleys import PulleyConfig, structure_matrix_with_pulleys
from c4drake.studies.pulley_error import NOZZLE, circle_path, path_error


def test_point_pulleys_have_no_error():
    e = path_error("circle", circle_path(samples=8), 3.0, 0.0)
    for way in ("raw", "homed"):
        assert np.abs(e.pose_error[way]).max() < 1e-9 and e.tilt[way].max() < 1e-9
        assert np.abs(e.tip_error[way]).max() < 1e-9 and e.residual[way].max() < 1e-9
    assert np.abs(e.length_difference).max() < 1e-12


def test_pose_errors_are_the_linearised_forward_kinematics():
    positions = circle_path(samples=8)
    e = path_error("circle", positions, 3.0, 0.1)
    g = C4Geometry(lower_pulley_heights=[3.0] * 4)
    for i, p in enumerate(positions):
        J = structure_matrix_with_pulleys(g, PulleyConfig(radius=0.1), p)
        for way, error in (("raw", e.length_difference[i]),
                           ("homed", e.homed_length_difference[i])):
            delta = np.linalg.solve(J @ J.T, J @ error)        # −(J Jᵀ)⁻¹ J (−ΔL)
            bound = 2.0 * error @ error / 20.0 + 1e-12          # |δℓ|² over the shortest cable
            np.testing.assert_allclose(e.pose_error[way][i], delta[:3], rtol=0, atol=bound)
            assert abs(e.tilt[way][i] - np.linalg.norm(delta[3:])) < bound
            tip = delta[:3] + np.cross(delta[3:], NOZZLE)
            np.testing.assert_allclose(e.tip_error[way][i], tip, rtol=0, atol=2.0 * bound)
    s = e.summary()
    assert s["homed_pose_mm"] < s["raw_pose_mm"] and s["length_mm"].shape == (12,)
