"""Cable–cable and cable–tower distances (`c4drake.model.interference`) against independent
computations: for two segments, brute-force sampling of (s, t) on a grid refined by scipy's
bounded minimize; for two sagging cables, their polylines sampled densely, the nearest sampled
pair by a k-d tree, refined by minimize on the segments around it. Parallel, collinear, crossing,
skew and degenerate segments included; tolerance 1e-6 m."""

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial import cKDTree

from c4drake.model.catenary import ElasticCatenary
from c4drake.model.frame import FrameConfig
from c4drake.model.geometry import C4Geometry
from c4drake.model.interference import (cable_interference, interference, interference_map,
                                        polyline_distance, segment_distance, straight_cables)
from c4drake.model.wind import WindConfig, cable_wind_loads


def brute_force(p0, p1, q0, q1, grid=201):
    """min over [0, 1]² of |p(s) − q(t)|: the best of a grid, refined by L-BFGS-B with bounds."""
    u = np.linspace(0.0, 1.0, grid)
    P = p0 + u[:, None] * (p1 - p0)
    Q = q0 + u[:, None] * (q1 - q0)
    D = np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(D), D.shape)

    def squared(x):
        g = p0 + x[0] * (p1 - p0) - q0 - x[1] * (q1 - q0)
        return g @ g, 2.0 * np.array([g @ (p1 - p0), -(g @ (q1 - q0))])

    best = minimize(squared, [u[i], u[j]], jac=True, method="L-BFGS-B",
                    bounds=[(0, 1), (0, 1)], options={"ftol": 1e-30, "gtol": 1e-14})
    return min(np.sqrt(max(best.fun, 0.0)), D[i, j])


SPECIAL = {
    "crossing": ([0, 0, 0], [2, 0, 0], [1, -1, 0], [1, 1, 0]),               # 0 at (1, 0, 0)
    "skew": ([0, 0, 0], [2, 0, 0], [1, -1, 0.3], [1, 1, 0.3]),               # 0.3
    "parallel_overlapping": ([0, 0, 0], [4, 0, 0], [1, 0.5, 0], [6, 0.5, 0]),  # 0.5
    "parallel_apart": ([0, 0, 0], [1, 0, 0], [3, 0.5, 0.2], [5, 0.5, 0.2]),
    "antiparallel": ([0, 0, 0], [4, 0, 0], [6, 0.5, 0], [1, 0.5, 0]),
    "collinear_apart": ([0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]),
    "collinear_overlapping": ([0, 0, 0], [2, 2, 2], [1, 1, 1], [3, 3, 3]),   # 0
    "nearly_parallel": ([0, 0, 0], [50, 0, 0], [0, 0.1, 0], [50, 0.1 + 1e-7, 1e-7]),
    "t_shape": ([0, 0, 0], [2, 0, 0], [1, 0.25, 0], [1, 3, 0]),              # 0.25
    "point_and_segment": ([1, 1, 1], [1, 1, 1], [0, 0, 0], [2, 0, 0]),       # √2
    "two_points": ([1, 1, 1], [1, 1, 1], [0, 0, 0], [0, 0, 0]),              # √3
    "end_to_end": ([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 5, 2]),              # 0
}
EXACT = {"crossing": 0.0, "skew": 0.3, "parallel_overlapping": 0.5, "collinear_overlapping": 0.0,
         "t_shape": 0.25, "point_and_segment": np.sqrt(2.0), "two_points": np.sqrt(3.0),
         "end_to_end": 0.0, "parallel_apart": np.hypot(2.0, np.hypot(0.5, 0.2)),
         "antiparallel": 0.5, "collinear_apart": np.sqrt(3.0)}


@pytest.mark.parametrize("case", sorted(SPECIAL))
def test_special_segments(case):
    p0, p1, q0, q1 = (np.array(x, dtype=float) for x in SPECIAL[case])
    d, s, t = segment_distance(p0, p1, q0, q1)
    # the parameters give the distance, and both orders agree
    assert abs(np.linalg.norm(p0 + s * (p1 - p0) - q0 - t * (q1 - q0)) - d) <= 1e-12
    assert abs(segment_distance(q0, q1, p0, p1)[0] - d) <= 1e-12
    assert abs(d - brute_force(p0, p1, q0, q1)) <= 1e-6
    if case in EXACT:
        assert abs(d - EXACT[case]) <= 1e-12


def test_random_segments_at_the_c4s_scale():
    rng = np.random.default_rng(31)
    n = 100
    ends = rng.uniform(-25.0, 25.0, size=(n, 4, 3))
    # half of them pushed to pass close: the second segment through a point near the first
    near = ends[: n // 2]
    mid = 0.5 * (near[:, 0] + near[:, 1]) + rng.normal(scale=0.05, size=(n // 2, 3))
    near[:, 3] = 2.0 * mid - near[:, 2]
    d, s, t = segment_distance(ends[:, 0], ends[:, 1], ends[:, 2], ends[:, 3])
    errors = [abs(d[k] - brute_force(*ends[k])) for k in range(n)]
    assert max(errors) <= 1e-6
    gap = ends[:, 0] + s[:, None] * (ends[:, 1] - ends[:, 0]) - ends[:, 2] - t[:, None] * (
        ends[:, 3] - ends[:, 2])
    np.testing.assert_allclose(np.linalg.norm(gap, axis=1), d, rtol=0, atol=1e-12)


def sagging_pair(slack=1.002, wind_speed=12.0):
    """Two sagging 8 mm steel cables in a 12 m/s wind whose chords pass 0.3 m apart."""
    starts = np.array([[-20.0, 0.0, 10.0], [0.0, -20.0, 20.3]])
    ends = np.array([[20.0, 0.0, 30.0], [0.0, 20.0, 20.3]])
    wind = WindConfig(mean_speed=wind_speed, direction=30.0)
    q = cable_wind_loads(wind, starts, ends) + [0.0, 0.0, -2.45]
    rope = ElasticCatenary(2.45, 2.92e6, load_per_length=q)
    return rope.solve(starts, ends, slack * np.linalg.norm(ends - starts, axis=1))


def polyline_brute_force(P, Q, per_segment=40):
    """The polylines sampled `per_segment` points per segment, the nearest sampled pair by a k-d
    tree, then `brute_force` on the 3 × 3 segments around it."""
    u = np.linspace(0.0, 1.0, per_segment, endpoint=False)

    def dense(X):
        pts = X[:-1, None, :] + u[None, :, None] * (X[1:] - X[:-1])[:, None, :]
        return np.vstack([pts.reshape(-1, 3), X[-1:]])

    d, k = cKDTree(dense(Q)).query(dense(P))
    a = int(np.argmin(d))
    i, j = min(a // per_segment, len(P) - 2), min(k[a] // per_segment, len(Q) - 2)
    best = d[a]
    for ii in range(max(i - 1, 0), min(i + 2, len(P) - 1)):
        for jj in range(max(j - 1, 0), min(j + 2, len(Q) - 1)):
            best = min(best, brute_force(P[ii], P[ii + 1], Q[jj], Q[jj + 1], grid=21))
    return best


@pytest.mark.parametrize("slack, wind_speed", [(1.0005, 0.0), (1.002, 12.0), (1.01, 20.0)])
def test_sagging_cables_in_the_wind_against_dense_sampling(slack, wind_speed):
    s = sagging_pair(slack, wind_speed)
    for n in (20, 50):
        points = s.points(n)
        d, on_p, on_q = polyline_distance(points[0], points[1])
        assert abs(d - polyline_brute_force(points[0], points[1])) <= 1e-6
        assert abs(np.linalg.norm(on_p - on_q) - d) <= 1e-12
    # the polyline of 50 points against the curve itself (a 400-point polyline, 64 times closer
    # to it): within the chord's sagitta, κ ℓ² / 8 (the docstring's ~1 mm)
    fine = s.points(400)
    assert abs(polyline_distance(fine[0], fine[1])[0] - d) < 2e-3


def test_the_c4s_cable_matrix():
    geometry, frame = C4Geometry(), FrameConfig()
    rng = np.random.default_rng(5)
    positions = np.column_stack([rng.uniform(-18, 18, 40), rng.uniform(-18, 18, 40),
                                 rng.uniform(4, 40, 40)])
    result = interference(geometry, frame, positions)
    D = result.cable_distance
    assert D.shape == (40, 12, 12) and np.array_equal(D, np.swapaxes(D, 1, 2))
    # each upper pair is a parallelogram (b = s): cable ib is cable ia moved by −u_i, so they
    # are √(1 − (u_i · ĉ)²) apart, ĉ their common direction
    lines = straight_cables(geometry, positions)
    for i in range(4):
        c = lines[:, 2 * i, 1] - lines[:, 2 * i, 0]
        u = np.array([-np.sin(np.pi / 4 * (2 * i + 1)), np.cos(np.pi / 4 * (2 * i + 1)), 0.0])
        along = c @ u / np.linalg.norm(c, axis=1)
        np.testing.assert_allclose(D[:, 2 * i, 2 * i + 1], np.sqrt(1.0 - along ** 2), rtol=0,
                                   atol=1e-12)
    # the pairs on one bottom vertex (ia with (i+1)b) and the diagonal are left out
    assert np.all(np.isinf(D[:, 0, 3])) and np.all(np.isinf(D[:, range(12), range(12)]))
    assert np.isfinite(D[:, 0, 1]).all()
    # closest points: on the two cables, that distance apart
    gap = np.linalg.norm(result.cable_points - np.swapaxes(result.cable_points, 1, 2), axis=-1)
    finite = np.isfinite(D)
    np.testing.assert_allclose(gap[finite], D[finite], rtol=0, atol=1e-12)
    # each entry against the brute force, at a few poses
    for k in (0, 21):
        for i in range(12):
            for j in range(i + 1, 12):
                if np.isfinite(D[k, i, j]):
                    assert abs(D[k, i, j] - brute_force(*lines[k, i], *lines[k, j])) <= 1e-6
    # towers: own tower left out, the others against the brute force
    assert np.all(np.isinf(result.tower_distance[:, [0, 1, 8], 0]))
    towers = np.array([[[25, 25, 0], [25, 25, 50]], [[-25, 25, 0], [-25, 25, 50]],
                       [[-25, -25, 0], [-25, -25, 50]], [[25, -25, 0], [25, -25, 50.0]]])
    for k in (0, 17):
        for i in (2, 9):
            assert abs(result.tower_distance[k, i, 0] - brute_force(*lines[k, i], *towers[0])) \
                <= 1e-6
    np.testing.assert_allclose(np.linalg.norm(result.tower_points - result.on_tower, axis=-1)[
        np.isfinite(result.tower_distance)], result.tower_distance[
        np.isfinite(result.tower_distance)], atol=1e-12)


def test_along_a_trajectory_and_with_sagging_cables():
    geometry, frame = C4Geometry(), FrameConfig()
    th = np.linspace(0.0, 2.0 * np.pi, 25)
    positions = np.column_stack([15 * np.cos(th), 15 * np.sin(th), np.full_like(th, 5.0)])
    stack = interference(geometry, frame, positions)
    one = [interference(geometry, frame, p) for p in positions]
    np.testing.assert_array_equal(stack.least_cable_distance,
                                  [r.least_cable_distance for r in one])
    np.testing.assert_array_equal(stack.closest_cables, [r.closest_cables for r in one])
    rope = ElasticCatenary(2.45, 2.92e6, load_per_length=[1.0, 0.5, -2.45])

    def sagging(p, R):
        a, b = geometry.attachment_points(p, R), geometry.anchor_points()
        return rope.solve(a, b, 1.0005 * np.linalg.norm(b - a, axis=1)).points(30)

    sag = interference(geometry, frame, positions[:3], cables=sagging)
    towers = [[[25, 25, 0], [25, 25, 50]], [[-25, 25, 0], [-25, 25, 50]],
              [[-25, -25, 0], [-25, -25, 50]], [[25, -25, 0], [25, -25, 50]]]
    direct = cable_interference(sagging(positions[1], None), towers,
                                [0, 0, 1, 1, 2, 2, 3, 3, 0, 1, 2, 3])
    np.testing.assert_array_equal(sag.cable_distance[1], direct.cable_distance)
    assert np.all(np.abs(sag.least_cable_distance - stack.least_cable_distance[:3]) < 0.5)


def test_workspace_map():
    geometry, frame = C4Geometry(), FrameConfig()
    x, y = np.linspace(-20.0, 20.0, 9), np.linspace(-15.0, 15.0, 7)
    result = interference_map(geometry, frame, x, y, 5.0, clearance=0.3)
    assert result.free.shape == (7, 9) and result.cable_distance.shape == (7, 9)
    for iy in (0, 3, 6):
        for ix in (0, 4, 8):
            r = interference(geometry, frame, [x[ix], y[iy], 5.0])
            assert result.cable_distance[iy, ix] == r.least_cable_distance
            assert result.free[iy, ix] == bool(r.clear(0.3))
    # the cables converge on the 1 m cube: beside it some two (without a shared end) are at
    # most 0.5 m apart at every position, so a clearance is a statement about crossings
    assert result.free.any() and result.cable_distance.max() <= 0.5 + 1e-12


def test_pruning_keeps_the_least_segment_pair():
    """The candidates' pruning against all segment pairs measured, on random wiggly polylines."""
    rng = np.random.default_rng(2)
    P = np.cumsum(rng.normal(size=(30, 25, 3)), axis=1)
    Q = np.cumsum(rng.normal(size=(30, 18, 3)), axis=1) + rng.normal(scale=3.0, size=(30, 1, 3))
    d, on_p, on_q = polyline_distance(P, Q)
    every = segment_distance(P[:, :-1, None], P[:, 1:, None], Q[:, None, :-1], Q[:, None, 1:])[0]
    np.testing.assert_array_equal(d, every.min(axis=(1, 2)))
    np.testing.assert_allclose(np.linalg.norm(on_p - on_q, axis=1), d, rtol=0, atol=1e-12)
