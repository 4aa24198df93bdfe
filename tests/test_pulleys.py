"""Swivelling pulleys (`c4drake.model.pulleys`) against independent constructions: the tangent
from a point to a circle by Thales' theorem in a sheave plane turned by scipy's rotations, and
the shortest path over the sheave by scipy.optimize; the point pulley
at r = 0; virtual work (∂L/∂pose = −Jᵀ) by central differences; the forward kinematics'
round trip; the sagging exit points' fixed point."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from c4drake.errors import InputError
from c4drake.model.catenary import ElasticCatenary
from c4drake.model.geometry import C4Geometry
from c4drake.model.kinematics import INCONSISTENT, OK, rotate
from c4drake.model.pulleys import (PulleyConfig, cable_lengths_with_pulleys,
                                   default_swivel_axes, forward_kinematics_with_pulleys,
                                   inverse_kinematics_with_pulleys, pulley_exit_points,
                                   reference_directions, sagging_exit_points,
                                   sagging_lengths_with_pulleys, structure_matrix_with_pulleys)
from c4drake.model.ropes import steel_wire_rope


def random_poses(rng, n, tilt=0.05):
    """Positions inside the C4's frame, above its lower pulleys, and small rotations."""
    p = np.column_stack([rng.uniform(-18.0, 18.0, (n, 2)), rng.uniform(4.0, 40.0, n)])
    R = Rotation.from_rotvec(rng.uniform(-tilt, tilt, (n, 3))).as_matrix()
    return p, R


def random_config(rng, m=12, tilted=True):
    """Random radii (0.02–0.3 m) and swivel axes within 30° of the C4's defaults (or these)."""
    axes = default_swivel_axes(C4Geometry())
    if tilted:
        axes = Rotation.from_rotvec(rng.uniform(-0.3, 0.3, (m, 3))).apply(axes)
    return PulleyConfig(radius=rng.uniform(0.02, 0.3, m).tolist(), swivel_axis=axes.tolist())


def thales(a, n, ref, r, b):
    """One cable by plane geometry: the sheave's plane is ref turned about n (a scipy rotation)
    to hold b; in it (x along the turned ref, y along n) the tangent points from b to the circle
    of centre (r, 0) are where it meets the circle on the diameter from the centre to b; the one
    the cable leaves from turns counter-clockwise from the incoming tangent point (0, 0).
    Returns (length, exit point, wrap angle, swivel angle)."""
    w = b - a
    phi = np.arctan2(np.cross(ref, w) @ n, ref @ (w - (w @ n) * n))
    e = Rotation.from_rotvec(phi * n).apply(ref)
    q = np.array([w @ e, w @ n])
    centre = np.array([r, 0.0])
    mid, half = 0.5 * (centre + q), 0.5 * np.linalg.norm(q - centre)
    d = np.linalg.norm(mid - centre)
    along = (r * r - half * half + d * d) / (2.0 * d)
    height = np.sqrt(r * r - along * along)
    unit = (mid - centre) / d
    normal = np.array([-unit[1], unit[0]])
    for point in (centre + along * unit + height * normal, centre + along * unit - height * normal):
        radial = point - centre
        tangent = np.array([-radial[1], radial[0]])
        if tangent @ (q - point) > 0.0:
            wrap = np.mod(np.arctan2(radial[1], radial[0]) - np.pi, 2.0 * np.pi)
            return (r * wrap + np.linalg.norm(q - point), a + point[0] * e + point[1] * n, wrap,
                    phi)
    raise AssertionError("no tangent point")


def test_exit_points_equal_the_plane_construction(rng):
    g = C4Geometry(lower_pulley_heights=[2.0, 3.0, 1.0, 0.0])
    positions, rotations = random_poses(rng, 20)
    for p, R in zip(positions, rotations):
        config = random_config(rng)
        b = g.attachment_points(p, R)
        exits = pulley_exit_points(g, config, b)
        axes, radii = config.axes(g), config.radii(12)
        refs = reference_directions(g.anchor_points(), axes)
        for k in range(12):
            L, c, beta, phi = thales(g.anchor_points()[k], axes[k], refs[k], radii[k], b[k])
            assert exits.lengths[k] == pytest.approx(L, abs=1e-9)
            np.testing.assert_allclose(exits.exit_points[k], c, rtol=0, atol=1e-9)
            assert exits.wrap_angles[k] == pytest.approx(beta, abs=1e-9)
            assert exits.swivel_angles[k] == pytest.approx(phi, abs=1e-9)
        np.testing.assert_allclose(cable_lengths_with_pulleys(g, config, p, R), exits.lengths,
                                   rtol=0, atol=1e-12)


def test_lengths_are_the_shortest_path_leaving_the_sheave_tangentially(rng):
    """The taut cable is the shortest path r β + ‖b − c(φ, β)‖ from the incoming tangent point
    over the sheave whose free span leaves it tangentially, (b − c)·(c − m) = 0 (as an
    inequality, not cutting through the sheave, the length is flat to third order beyond the
    exit and optimisers stop mm short): SLSQP over the swivel angle φ and the wrap angle
    β ∈ [0, 2π] from the point pulley's swivel angle and a quarter wrap. (Its line search ends
    at rounding level, so its success flag is not asked; 30 iterations reach 1e-12 m.)"""
    g = C4Geometry()
    positions, rotations = random_poses(rng, 3)
    for p, R in zip(positions, rotations):
        config = random_config(rng)
        b = g.attachment_points(p, R)
        lengths = cable_lengths_with_pulleys(g, config, p, R)
        axes, radii = config.axes(g), config.radii(12)
        refs = reference_directions(g.anchor_points(), axes)
        for k in range(12):
            a, n, ref, r = g.anchor_points()[k], axes[k], refs[k], radii[k]
            side = np.cross(n, ref)

            def sheave(x):
                e = np.cos(x[0]) * ref + np.sin(x[0]) * side
                centre = a + r * e
                return centre, centre - r * (np.cos(x[1]) * e + np.sin(x[1]) * n)

            def path(x):
                return r * x[1] + np.linalg.norm(b[k] - sheave(x)[1])

            def outside(x):
                centre, c = sheave(x)
                return (b[k] - c) @ (c - centre) / r

            w = b[k] - a
            phi0 = np.arctan2(side @ w, ref @ w)
            best = minimize(path, [phi0, 0.5 * np.pi], method="SLSQP",
                            bounds=[(phi0 - 1.0, phi0 + 1.0), (0.0, 2.0 * np.pi)],
                            constraints=[{"type": "eq", "fun": outside}],
                            options={"ftol": 1e-13, "maxiter": 30})
            assert abs(outside(best.x)) < 1e-9
            assert lengths[k] == pytest.approx(best.fun, abs=1e-9)


def test_zero_radius_is_the_point_pulley(rng):
    g = C4Geometry()
    positions, rotations = random_poses(rng, 10)
    for radius in (0.0, 1e-13):
        config = PulleyConfig(radius=radius)
        for p, R in zip(positions, rotations):
            np.testing.assert_allclose(cable_lengths_with_pulleys(g, config, p, R),
                                       g.cable_lengths(p, R), rtol=0, atol=1e-12)
            np.testing.assert_allclose(structure_matrix_with_pulleys(g, config, p, R),
                                       g.jacobian(p, R), rtol=0, atol=1e-12)
        np.testing.assert_allclose(cable_lengths_with_pulleys(g, config, positions),
                                   [g.cable_lengths(p) for p in positions], rtol=0, atol=1e-12)
        np.testing.assert_allclose(structure_matrix_with_pulleys(g, config, positions),
                                   g.jacobians(positions), rtol=0, atol=1e-12)


def test_length_derivative_is_minus_the_structure_matrix(rng):
    """Virtual work: dL = −Jᵀ (dP, δφ), R ← exp([δφ]×) R, by central differences (step 1e-5;
    truncation ~1e-11, rounding ~1e-11 of lengths ~40 m)."""
    g = C4Geometry()
    positions, rotations = random_poses(rng, 5)
    step = 1e-5
    for p, R in zip(positions, rotations):
        config = random_config(rng)
        J = structure_matrix_with_pulleys(g, config, p, R)
        numeric = np.empty((12, 6))
        for i in range(6):
            d = np.zeros(6)
            d[i] = step
            ends = [cable_lengths_with_pulleys(g, config, p + s * d[:3], rotate(s * d[3:], R))
                    for s in (1.0, -1.0)]
            numeric[:, i] = (ends[0] - ends[1]) / (2.0 * step)
        np.testing.assert_allclose(numeric, -J.T, rtol=0, atol=1e-8)


def test_autodiff_lengths_have_the_structure_matrix_as_derivative(rng):
    g = C4Geometry()
    config = random_config(rng)
    p = np.array([3.0, -7.0, 12.0])
    position = InitializeAutoDiff(p).reshape(3)
    lengths = cable_lengths_with_pulleys(g, config, position)
    np.testing.assert_allclose(ExtractValue(lengths).reshape(-1),
                               cable_lengths_with_pulleys(g, config, p), rtol=0, atol=1e-12)
    np.testing.assert_allclose(ExtractGradient(lengths),
                               -structure_matrix_with_pulleys(g, config, p)[:3].T, rtol=0,
                               atol=1e-12)


def test_forward_kinematics_inverts_the_lengths(rng):
    g = C4Geometry()
    positions, rotations = random_poses(rng, 12)
    for p, R in zip(positions, rotations):
        config = random_config(rng)
        lengths = inverse_kinematics_with_pulleys(g, config, p, R)
        for guess in (None, (p + rng.normal(0.0, 0.3, 3), np.eye(3))):
            fk = forward_kinematics_with_pulleys(g, config, lengths, guess)
            assert fk.status == OK and fk.max_residual < 1e-9
            np.testing.assert_allclose(fk.position, p, rtol=0, atol=1e-9)
            assert np.linalg.norm(Rotation.from_matrix(fk.rotation.T @ R).as_rotvec()) < 1e-9
    lengths = cable_lengths_with_pulleys(g, config, p, R)
    lengths[4] += 0.01
    assert forward_kinematics_with_pulleys(g, config, lengths).status == INCONSISTENT


def test_sagging_exit_points_are_a_fixed_point_of_the_catenary_tangent(rng):
    """At the fixed point the catenary's tangent at its pulley end lies in the sheave's plane
    and is the sheave's tangent at the exit point, which is on the sheave; the winch lengths at
    given pulley tensions (`sagging_lengths_with_pulleys`) give those tensions back."""
    g = C4Geometry()
    rope = steel_wire_rope(8.0).catenary()
    config = random_config(rng)
    axes, radii = config.axes(g), config.radii(12)
    for p, tension in (([13.0, 7.5, 5.0], 400.0), ([-6.0, 11.0, 25.0], 3000.0)):
        b = g.attachment_points(np.array(p))
        inverse = sagging_lengths_with_pulleys(g, config, b, rope, tension)
        forward = sagging_exit_points(g, config, b, rope, inverse.unstretched_lengths)
        for s in (inverse, forward):
            assert s.iterations <= 6 and s.change <= 1e-10
            t = s.catenary.force_on_end / s.catenary.tension_at_end[:, None]
            radial = s.exit_points - s.centres
            np.testing.assert_allclose(np.linalg.norm(radial, axis=1), radii, rtol=0, atol=1e-12)
            plane = np.cross(s.swivel_directions, axes)
            np.testing.assert_allclose((t * plane).sum(axis=1), 0.0, atol=1e-9)
            np.testing.assert_allclose((t * radial).sum(axis=1), 0.0, atol=1e-9)
            np.testing.assert_allclose(s.catenary.end, s.exit_points, rtol=0, atol=0)
        np.testing.assert_allclose(forward.catenary.tension_at_end, tension, rtol=1e-8)
        np.testing.assert_allclose(forward.exit_points, inverse.exit_points, rtol=0, atol=1e-9)
        np.testing.assert_allclose(forward.unstretched_lengths - forward.free_unstretched_lengths,
                                   radii * forward.wrap_angles
                                   / (1.0 + rope.compliance * forward.catenary.tension_at_end),
                                   rtol=1e-12)


def test_a_light_taut_rope_leaves_where_the_straight_cable_does(rng):
    """1e-4 N/m at 1 kN over < 60 m turns the end tangent by < wL/T = 6e-6 rad."""
    g = C4Geometry()
    config = random_config(rng)
    b = g.attachment_points(np.array([4.0, -9.0, 15.0]))
    straight = pulley_exit_points(g, config, b)
    sag = sagging_lengths_with_pulleys(g, config, b, ElasticCatenary(1e-4, 1e8), 1000.0)
    np.testing.assert_allclose(sag.wrap_angles, straight.wrap_angles, rtol=0, atol=6e-6)
    np.testing.assert_allclose(sag.exit_points, straight.exit_points, rtol=0, atol=0.3 * 6e-6)


def test_the_c4_default_axes_are_vertical_towards_the_posts_feet_and_tops():
    g = C4Geometry()
    axes = PulleyConfig().axes(g)
    np.testing.assert_array_equal(axes[:8], np.tile([0.0, 0.0, -1.0], (8, 1)))
    np.testing.assert_array_equal(axes[8:], np.tile([0.0, 0.0, 1.0], (4, 1)))
    np.testing.assert_array_equal(PulleyConfig().axes(g.with_lower_pulley_heights(50.0)), axes)
    exits = pulley_exit_points(g, PulleyConfig(radius=0.1), g.attachment_points([0.0, 0.0, 5.0]))
    # the end-effector on the frame's axis: the lower sheaves face it (swivel angle zero), the
    # upper pairs turn by opposite angles towards their vertices off the diagonal
    np.testing.assert_allclose(exits.swivel_angles[8:], 0.0, atol=1e-12)
    np.testing.assert_allclose(exits.swivel_angles[:8:2], -exits.swivel_angles[1:8:2], atol=1e-12)
    assert 0.0 < exits.swivel_angles[0] < 0.02
    assert np.all(exits.wrap_angles[:8] > np.pi / 2) and np.all(exits.wrap_angles[8:] > np.pi / 2)


@pytest.mark.parametrize("config, field", [
    (dict(radius=-0.1), "pulleys.radius = -0.1"),
    (dict(radius=[0.1, float("nan")]), "pulleys.radius = [0.1, nan]"),
    (dict(radius="big"), "pulleys.radius = 'big'"),
    (dict(radius=True), "pulleys.radius = True"),
    (dict(swivel_axis=[0.0, 0.0, 0.0]), "pulleys.swivel_axis = [0.0, 0.0, 0.0]"),
    (dict(swivel_axis=[0.0, 1.0]), "pulleys.swivel_axis = [0.0, 1.0]"),
])
def test_bad_pulleys_name_the_field_and_what_is_allowed(config, field):
    with pytest.raises(InputError, match="must be") as error:
        PulleyConfig(**config)
    assert str(error.value).startswith(field)


def test_counts_and_poses_that_do_not_fit_are_refused():
    g = C4Geometry()
    with pytest.raises(InputError, match=r"pulleys.radius = \[0.1, 0.2\]: .* one per cable \(12\)"):
        cable_lengths_with_pulleys(g, PulleyConfig(radius=[0.1, 0.2]), [0.0, 0.0, 5.0])
    with pytest.raises(InputError, match="pulleys.swivel_axis"):
        PulleyConfig(swivel_axis=[[0.0, 0.0, 1.0]] * 3).axes(g)
    b = g.attachment_points([0.0, 0.0, 5.0])
    b[9] = g.anchor_points()[9] + [0.2, -0.2, 0.1]   # inside the 0.3 m sheave of cable 6
    with pytest.raises(InputError, match=r"cables \['6'\]: must lie outside"):
        pulley_exit_points(g, PulleyConfig(radius=0.3), b)
    with pytest.raises(InputError, match="cable_lengths"):
        forward_kinematics_with_pulleys(g, PulleyConfig(radius=0.1), [1.0] * 11)
    with pytest.raises(InputError, match="tensions"):
        sagging_lengths_with_pulleys(g, PulleyConfig(radius=0.1), b,
                                     steel_wire_rope(8.0).catenary(), -1.0)


def test_an_attachment_on_the_swivel_axis_keeps_the_reference_plane():
    """Where b lies on the axis the swivel angle is undefined: the sheave stays at its
    reference direction, and the length is the limit of the lengths beside the axis (the
    sheave's symmetry about its axis: to first order in the offset, 1e-9 m here)."""
    g = C4Geometry()
    config = PulleyConfig(radius=0.2)
    b = g.attachment_points([0.0, 0.0, 5.0])
    b[0] = g.anchor_points()[0] - [0.0, 0.0, 30.0]
    exits = pulley_exit_points(g, config, b)
    assert exits.swivel_angles[0] == 0.0 and np.all(np.isfinite(exits.lengths))
    beside = b.copy()
    beside[0] += [1e-9, -1e-9, 0.0]
    np.testing.assert_allclose(pulley_exit_points(g, config, beside).lengths, exits.lengths,
                               rtol=0, atol=1e-9)
