"""Geometry and structure matrix (eq. 4) against the spec and an independent per-cable computation."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

import c4drake
from c4drake.errors import InputError
from conftest import random_positions, random_rotation

SQ2 = np.sqrt(2.0)


def test_anchor_and_attachment_points_follow_the_spec(geometry):
    a, H, b, s = 50.0, 50.0, 1.0, 1.0
    A = geometry.anchor_points()
    # Crossbar 1: centre (a/2, a/2) − (b/2) d_1; pulley 1a at its +u_1 end lies on the member y = a/2.
    np.testing.assert_allclose(A[0], [a / 2 - b / SQ2, a / 2, H], atol=1e-12)
    np.testing.assert_allclose(A[1], [a / 2, a / 2 - b / SQ2, H], atol=1e-12)
    # Every upper pulley lies on a top frame member (|x| = a/2 or |y| = a/2) at height H.
    assert np.all(np.isclose(np.abs(A[:8, :2]), a / 2).any(axis=1))
    np.testing.assert_allclose(A[:8, 2], H)
    # Lower pulleys on the corner posts, counter-clockwise from (+, +), at the default 3 m.
    np.testing.assert_allclose(A[8:], [[a / 2, a / 2, 3], [-a / 2, a / 2, 3], [-a / 2, -a / 2, 3],
                                       [a / 2, -a / 2, 3]], atol=1e-12)
    B = geometry.body_points()
    # Upper cables at the four bottom vertices of the 45°-rotated cube, two cables per vertex.
    np.testing.assert_allclose(np.linalg.norm(B[:8, :2], axis=1), s / SQ2, atol=1e-12)
    np.testing.assert_allclose(B[:8, 2], -s / 2)
    vertices = {tuple(np.round(v, 12)) for v in B[:8]}
    assert len(vertices) == 4
    np.testing.assert_allclose(B[0], B[3], atol=1e-12)  # 1a and 2b share the vertex on +y
    # Lower cables at the midpoints of the top edges facing their corners.
    np.testing.assert_allclose(B[8], [s / (2 * SQ2), s / (2 * SQ2), s / 2], atol=1e-12)


def _independent_wrench(anchors, attachments, centre, tensions):
    force = np.zeros(3)
    moment = np.zeros(3)
    for a, q, t in zip(anchors, attachments, tensions):
        direction = (a - q) / np.sqrt(np.dot(a - q, a - q))
        force += t * direction
        moment += np.cross(q - centre, t * direction)
    return np.concatenate([force, moment])


def test_jacobian_columns_and_wrench_match_independent_sum(geometry, rng):
    for p in random_positions(rng, 50, geometry):
        R = random_rotation(rng)
        J = geometry.jacobian(p, R)
        L = J[:3]
        np.testing.assert_allclose(np.linalg.norm(L, axis=0), 1.0, atol=1e-14)
        r = geometry.attachment_points(p, R) - p
        np.testing.assert_allclose(J[3:], np.cross(r, L.T).T, atol=1e-12)
        T = rng.uniform(0.0, 1e4, 12)
        expected = _independent_wrench(geometry.anchor_points(), geometry.attachment_points(p, R),
                                       p, T)
        np.testing.assert_allclose(J @ T, expected, rtol=0, atol=1e-8)


def test_batched_jacobians_equal_single_pose(geometry, rng):
    P = random_positions(rng, 20, geometry)
    Js = geometry.jacobians(P)
    assert Js.shape == (20, 6, 12)
    for p, J in zip(P, Js):
        np.testing.assert_allclose(J, geometry.jacobian(p), atol=1e-15)


def test_upper_pairs_are_parallel_everywhere(rng):
    for heights in ([3.0] * 4, [0.0, 10.0, 20.0, 30.0], [40.0] * 4):
        g = c4drake.C4Geometry(lower_pulley_heights=heights)
        for p in random_positions(rng, 200, g, margin=1.0):
            L = g.unit_vectors(p)
            assert np.max(np.abs(L[0:8:2] - L[1:8:2])) < 1e-12


def test_pairs_not_parallel_when_crossbar_differs_from_ee(rng):
    g = c4drake.C4Geometry(crossbar_width=1.5)
    L = g.unit_vectors(np.array([5.0, -3.0, 10.0]))
    assert np.max(np.abs(L[0:8:2] - L[1:8:2])) > 1e-3


def test_lengths_and_vectors_consistent(geometry, rng):
    p = random_positions(rng, 1, geometry)[0]
    v = geometry.cable_vectors(p)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), geometry.cable_lengths(p), rtol=1e-15)
    np.testing.assert_allclose(geometry.unit_vectors(p) * geometry.cable_lengths(p)[:, None], v,
                               atol=1e-12)


def test_jacobian_is_gradient_of_cable_lengths(geometry, rng):
    """Virtual work: dL_k/dp = −L̂_k, so the force rows of J are minus the length gradient."""
    p = random_positions(rng, 1, geometry)[0]
    h = 1e-6
    grad = np.column_stack([(geometry.cable_lengths(p + h * e) - geometry.cable_lengths(p - h * e))
                            / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(-grad.T, geometry.jacobian(p)[:3], atol=1e-8)


def test_jacobian_autodiff_matches_finite_differences(geometry):
    p0 = np.array([4.0, -7.0, 12.0])
    p_ad = InitializeAutoDiff(p0).reshape(-1)
    J_ad = geometry.jacobian(p_ad)
    assert J_ad.dtype == object
    np.testing.assert_allclose(ExtractValue(J_ad), geometry.jacobian(p0), atol=1e-14)
    dJ = ExtractGradient(J_ad.reshape(-1))
    h = 1e-6
    fd = np.column_stack([((geometry.jacobian(p0 + h * e) - geometry.jacobian(p0 - h * e))
                           / (2 * h)).reshape(-1) for e in np.eye(3)])
    np.testing.assert_allclose(dJ, fd, atol=1e-8)


def test_generic_geometry_fits_an_eight_cable_robot(rng):
    """An IPAnema-like 8-cable robot: a box frame and a box platform, crossed attachment."""
    frame = np.array([[sx * 2.0, sy * 1.5, sz * 1.0 + 1.0] for sz in (-1, 1) for sx in (-1, 1)
                      for sy in (-1, 1)])
    platform = np.array([[sx * 0.1, -sy * 0.1, -sz * 0.05] for sz in (-1, 1) for sx in (-1, 1)
                         for sy in (-1, 1)])
    g = c4drake.CableRobotGeometry(frame, platform)
    assert g.num_cables == 8
    p = np.array([0.2, -0.1, 1.1])
    R = random_rotation(rng)
    J = g.jacobian(p, R)
    assert J.shape == (6, 8)
    T = rng.uniform(10, 100, 8)
    np.testing.assert_allclose(J @ T, _independent_wrench(frame, g.attachment_points(p, R), p, T),
                               atol=1e-10)
    assert np.linalg.matrix_rank(J) == 6


@pytest.mark.parametrize("field, value", [("frame_side", -1.0), ("frame_height", 0.0),
                                          ("ee_side", float("nan")), ("crossbar_width", 60.0),
                                          ("lower_pulley_heights", [3.0, 3.0, 3.0]),
                                          ("lower_pulley_heights", [3.0, 3.0, 3.0, 51.0])])
def test_invalid_geometry_names_the_field(field, value):
    with pytest.raises(InputError, match=field):
        c4drake.C4Geometry(**{field: value})
