"""The elastic catenary under a distributed load off the vertical (`ElasticCatenary(…,
load_per_length=q)`, weight and steady wind together) against an independent solution: Irvine's
two equations for (H, V) written out here, in a load frame built here by Gram–Schmidt on the
chord (not the code's Rodrigues rotation), solved by scipy's fsolve. A load straight down must
give the vertical path's answers bit for bit."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from scipy.optimize import fsolve

from c4drake.errors import InputError
from c4drake.model.catenary import ElasticCatenary, LoadedCatenarySolution, load_rotations

EA = 2.92e6
W = 2.45
#: Steady wind on an 8 mm cable at 15 m/s across it, ½ ρ C_d d v² = 1.32 N/m.
WIND = 0.5 * 1.225 * 1.2 * 0.008 * 15.0 ** 2

CASES = {
    "rising": (np.array([15.0, 0.0, 5.0]), np.array([-25.0, 25.0, 50.0])),
    "falling": (np.array([-10.0, 5.0, 33.0]), np.array([25.0, -25.0, 0.2])),
    "horizontal": (np.array([-20.0, 0.0, 10.0]), np.array([25.0, 1.0, 10.05])),
}
LOADS = {
    "wind_and_weight": np.array([WIND, 0.3 * WIND, -W]),
    "wind_only": np.array([0.0, -WIND, 0.0]),   # a weightless fibre in the wind
    "upward": np.array([0.4, -0.2, 1.0]),        # lift-like: "down" is up
    "mostly_wind": np.array([-3.0 * WIND, 2.0 * WIND, -0.1 * W]),
}


def independent(start, end, L0, q, EA):
    """Forces on the start and the end of an elastic catenary of load q per unstretched metre:
    e3 = −q̂ ("up"), e1 the chord's part across q; Irvine (1981, eq. 2.21–2.22) in (e1, e3)
    solved by fsolve in (log H, V) from the straight stretched cable."""
    w = np.linalg.norm(q)
    e3 = -q / w
    d = end - start
    across = d - (d @ e3) * e3
    e1 = across / np.linalg.norm(across)
    l, h = d @ e1, d @ e3

    def residual(x):
        H, V = np.exp(x[0]), x[1]
        VB = V + w * L0
        span = H * L0 / EA + H / w * (np.arcsinh(VB / H) - np.arcsinh(V / H))
        rise = (V * L0 + 0.5 * w * L0 ** 2) / EA + (np.hypot(H, VB) - np.hypot(H, V)) / w
        return [span - l, rise - h]

    chord = np.hypot(l, h)
    T0 = max(EA * (chord / L0 - 1.0), w * L0)
    x, info, ok, message = fsolve(residual, [np.log(T0 * l / chord), T0 * h / chord - 0.5 * w * L0],
                                  xtol=1e-14, full_output=True)
    assert np.max(np.abs(residual(x))) < 1e-10 * L0, message  # xtol may stop it at round-off
    H, V = np.exp(x[0]), x[1]
    return H * e1 + V * e3, -H * e1 - (V + w * L0) * e3


@pytest.mark.parametrize("load", sorted(LOADS))
@pytest.mark.parametrize("slackness", [0.995, 1.0, 1.01, 1.2])
def test_end_forces_equal_an_independent_catenary_in_the_rotated_plane(load, slackness):
    q = LOADS[load]
    start = np.array([CASES[c][0] for c in sorted(CASES)])
    end = np.array([CASES[c][1] for c in sorted(CASES)])
    L0 = slackness * np.linalg.norm(end - start, axis=1)
    s = ElasticCatenary(W, EA, load_per_length=q).solve(start, end, L0)
    assert isinstance(s, LoadedCatenarySolution)
    for k in range(len(L0)):
        on_start, on_end = independent(start[k], end[k], L0[k], q, EA)
        np.testing.assert_allclose(s.force_on_start[k], on_start, rtol=0, atol=1e-6)
        np.testing.assert_allclose(s.force_on_end[k], on_end, rtol=0, atol=1e-6)
    # the cable carries its load: the forces it exerts on its ends add up to q L0
    balance = s.force_on_start + s.force_on_end - q * L0[:, None]
    assert np.abs(balance).max() <= 1e-9 * np.abs(s.force_on_start).max()
    np.testing.assert_allclose(s.tension_at_start, np.linalg.norm(s.force_on_start, axis=1),
                               rtol=1e-12)
    np.testing.assert_allclose(s.tension_at_end, np.linalg.norm(s.force_on_end, axis=1),
                               rtol=1e-12)


def test_one_load_per_cable():
    start = np.array([CASES[c][0] for c in sorted(CASES)])
    end = np.array([CASES[c][1] for c in sorted(CASES)])
    L0 = 1.01 * np.linalg.norm(end - start, axis=1)
    q = np.array([LOADS["wind_and_weight"], [0.0, 0.0, -W], LOADS["mostly_wind"]])
    s = ElasticCatenary(W, EA, load_per_length=q).solve(start, end, L0)
    for k in range(3):
        on_start, on_end = independent(start[k], end[k], L0[k], q[k], EA)
        np.testing.assert_allclose(s.force_on_start[k], on_start, rtol=0, atol=1e-6)
        np.testing.assert_allclose(s.force_on_end[k], on_end, rtol=0, atol=1e-6)
    # the vertical row, solved by the numpy path with R = I, is the vertical catenary's to 1e-12
    alone = ElasticCatenary(W, EA).solve(start[1:2], end[1:2], L0[1:2])
    np.testing.assert_allclose(s.force_on_start[1], alone.force_on_start[0], rtol=1e-12,
                               atol=1e-12 * alone.tension_at_start[0])
    with pytest.raises(InputError, match="load_per_length: 3 rows for 2 cables"):
        ElasticCatenary(W, EA, load_per_length=q).solve(start[:2], end[:2], L0[:2])


@pytest.mark.parametrize("load", [(0.0, 0.0, -W), [[0.0, 0.0, -W]] * 3, (-0.0, 0.0, -2.0 * W)])
def test_a_load_straight_down_is_the_vertical_path_bit_for_bit(load):
    start = np.array([CASES[c][0] for c in sorted(CASES)])
    end = np.array([CASES[c][1] for c in sorted(CASES)])
    L0 = 1.01 * np.linalg.norm(end - start, axis=1)
    loaded = ElasticCatenary(W, EA, load_per_length=load).solve(start, end, L0)
    plain = ElasticCatenary(-np.reshape(load, (-1, 3))[0, 2], EA).solve(start, end, L0)
    for field in ("force_on_start", "force_on_end", "tension_at_start", "tension_at_end", "sag",
                  "lowest_height", "stiffness", "d_force_d_length"):
        assert np.array_equal(getattr(loaded, field), getattr(plain, field)), field
    assert np.array_equal(loaded.points(20), plain.points(20))


def test_points_lie_in_the_plane_of_chord_and_load_and_end_at_the_ends():
    q = LOADS["wind_and_weight"]
    start, end = CASES["rising"]
    L0 = np.array([1.05 * np.linalg.norm(end - start)])
    s = ElasticCatenary(W, EA, load_per_length=q).solve(start, end, L0)
    points = s.points(2001)[0]
    normal = np.cross(end - start, q)
    normal /= np.linalg.norm(normal)
    assert np.abs((points - start) @ normal).max() < 1e-9
    np.testing.assert_allclose(points[0], start, atol=1e-12)
    np.testing.assert_allclose(points[-1], end, atol=1e-9 * L0[0])
    # the lowest world z: the closed form against the densest sampling (2 mm apart, the curve's
    # curvature ~ |q| / T ≈ 1e-3 1/m makes the sampled minimum high by < 1e-6 m)
    assert points[:, 2].min() - 1e-6 <= s.lowest_height[0] <= points[:, 2].min() + 1e-12
    # sag: the largest distance from the chord along q, in the plane
    chord = (end - start) / np.linalg.norm(end - start)
    down = q / np.linalg.norm(q)
    rel = points - start
    across = down - (down @ chord) * chord              # q's part across the chord, in plane
    offset = rel - np.outer(rel @ chord, chord)
    sag_sampled = np.max((offset @ across) / (across @ down))
    # (a sampled maximum lies below the true one, by < κ ds² / 8 ≈ 1e-5 m here)
    assert 0.0 <= s.sag[0] - sag_sampled < 1e-5


def test_rotations_take_the_load_to_minus_ez():
    rng = np.random.default_rng(3)
    q = np.vstack([rng.normal(size=(50, 3)), [[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]]])
    R = load_rotations(q)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    down = (R @ q[:, :, None])[:, :, 0] / np.linalg.norm(q, axis=1)[:, None]
    np.testing.assert_allclose(down, np.broadcast_to([0.0, 0.0, -1.0], down.shape), atol=1e-14)


def test_derivatives_under_a_lateral_load_match_finite_differences():
    q = LOADS["wind_and_weight"]
    start, end = CASES["falling"]
    L0 = np.array([1.01 * np.linalg.norm(end - start)])
    rope = ElasticCatenary(W, EA, load_per_length=q)
    s = rope.solve(start[None], end[None], L0)
    fd = np.empty((3, 3))
    fd_T = np.empty(3)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-4
        plus = rope.solve((start + e)[None], end[None], L0)
        minus = rope.solve((start - e)[None], end[None], L0)
        fd[:, j] = -(plus.force_on_start[0] - minus.force_on_start[0]) / 2e-4
        fd_T[j] = (plus.tension_at_end[0] - minus.tension_at_end[0]) / 2e-4
    scale = np.abs(fd).max()
    np.testing.assert_allclose(s.stiffness[0], fd, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(s.d_tension_at_end_d_start[0], fd_T, rtol=0, atol=1e-6 * scale)
    dL = 1e-4
    fd_L = (rope.solve(start[None], end[None], L0 + dL).force_on_start[0]
            - rope.solve(start[None], end[None], L0 - dL).force_on_start[0]) / (2 * dL)
    np.testing.assert_allclose(s.d_force_d_length[0], fd_L, rtol=0, atol=1e-6 * np.abs(fd_L).max())
    # AutoDiffXd start points carry −K
    ad = rope.solve(InitializeAutoDiff(start).reshape(1, 3), end[None], L0)
    np.testing.assert_allclose(ExtractValue(ad.force_on_start[0]).ravel(), s.force_on_start[0],
                               rtol=1e-12)
    np.testing.assert_allclose(ExtractGradient(ad.force_on_start[0]), -s.stiffness[0],
                               rtol=1e-9, atol=1e-9 * scale)


def test_inverse_problems_under_a_lateral_load():
    q = LOADS["mostly_wind"]
    start = np.array([CASES[c][0] for c in sorted(CASES)])
    end = np.array([CASES[c][1] for c in sorted(CASES)])
    rope = ElasticCatenary(W, EA, load_per_length=q)
    L0 = rope.unstretched_length(start, end, 1500.0)
    np.testing.assert_allclose(rope.solve(start, end, L0).tension_at_end, 1500.0, rtol=1e-9)
    s = rope.solve_for_horizontal_tension(start, end, np.full(3, 800.0))
    np.testing.assert_allclose(s.horizontal_tension, 800.0, rtol=1e-12)
    np.testing.assert_allclose(s.points(3)[:, -1], end, atol=1e-8)


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0), (1.0, np.nan, -2.0), (1.0, 2.0),
                                 [[1.0, 0.0, -1.0], [0.0, 0.0, 0.0]], np.ones((2, 2, 3)),
                                 "wind", True, (1.0, np.inf, 0.0)])
def test_a_bad_load_is_one_input_error(bad):
    with pytest.raises(InputError, match=r"load_per_length = .*: must be 3 finite numbers"):
        ElasticCatenary(W, EA, load_per_length=bad)
