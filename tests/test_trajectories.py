"""Desired trajectories (paper eq. 14): derivatives against finite differences, geometry against
independent formulas, and the Drake source against `evaluate`."""

import dataclasses
import typing

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from c4drake.errors import InputError
from c4drake.model.trajectories import (CircleTrajectory, ContourWallTrajectory, OrientationProfile,
                                        WaypointTrajectory, ramp_progress, start_stop_progress)
from c4drake.systems.trajectory_source import OUTPUT_PORTS, make_trajectory_source

H = 1e-4  # finite-difference step (s)


def central_differences(config, t, h=H):
    """(p(t+h) − p(t−h))/2h and (v(t+h) − v(t−h))/2h."""
    p_plus, v_plus, _ = config.evaluate(t + h)
    p_minus, v_minus, _ = config.evaluate(t - h)
    return (p_plus - p_minus) / (2 * h), (v_plus - v_minus) / (2 * h)


def assert_derivatives_match(config, t, atol, h=H):
    _, v, a = config.evaluate(t)
    v_fd, a_fd = central_differences(config, t, h)
    np.testing.assert_allclose(v, v_fd, rtol=0, atol=atol)
    np.testing.assert_allclose(a, a_fd, rtol=0, atol=atol)


def rounded_rectangle_distance(xy, center, length, width, radius):
    """Signed distance from the boundary of a rounded rectangle (independent closed form)."""
    q = np.abs(xy - center) - (0.5 * np.array([length, width]) - radius)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    return outside + np.minimum(q.max(axis=-1), 0.0) - radius


def join_times(wall):
    """Times at which the nozzle crosses a line/arc join, at full speed (after the start ramp)."""
    path = wall.planar_path()
    scale = wall.num_layers * path.length / wall.path_length()
    u = (np.arange(wall.num_layers)[:, None] * path.length + path.breaks[None, 1:-1]).ravel()
    return 0.5 * wall.ramp_time + u / scale / wall.nozzle_speed


def away_from(times, joins, margin):
    return times[np.min(np.abs(times[:, None] - joins[None, :]), axis=1) > margin]


# --- the smooth ramp ------------------------------------------------------------------------

def test_ramp_progress_is_consistent_and_reaches_the_rate():
    rate, tau = 0.7, 4.0
    t = np.linspace(-1.0, 10.0, 221)
    s, sdot, sddot = ramp_progress(t, rate, tau)
    sp, vp, _ = ramp_progress(t + 1e-4, rate, tau)
    sm, vm, _ = ramp_progress(t - 1e-4, rate, tau)
    np.testing.assert_allclose(sdot, (sp - sm) / 2e-4, atol=1e-8)
    np.testing.assert_allclose(sddot, (vp - vm) / 2e-4, atol=1e-8)
    # At rest before t = 0; full rate after τ with the lag τ/2; s̈ continuous at both ends.
    assert np.all(s[t <= 0] == 0) and np.all(sdot[t <= 0] == 0)
    np.testing.assert_allclose(s[t >= tau], rate * (t[t >= tau] - tau / 2), atol=1e-12)
    np.testing.assert_allclose(sdot[t >= tau], rate, atol=1e-15)
    for edge in (0.0, tau):
        a_minus = ramp_progress(edge - 1e-9, rate, tau)[2]
        a_plus = ramp_progress(edge + 1e-9, rate, tau)[2]
        assert abs(a_plus - a_minus) < 1e-8


def test_start_stop_progress_ends_at_rest_at_the_total():
    rate, tau, total = 0.2, 5.0, 12.0
    end = total / rate + tau
    s, sdot, sddot = start_stop_progress(np.array([end - tau - 1.0, end, end + 3.0]), rate,
                                         tau, total)
    np.testing.assert_allclose(s[1:], total, atol=1e-12)
    np.testing.assert_allclose(sdot[1:], 0.0, atol=1e-15)
    np.testing.assert_allclose(sddot[1:], 0.0, atol=1e-15)
    np.testing.assert_allclose(sdot[0], rate, atol=1e-15)


# --- the paper's circle ---------------------------------------------------------------------

def test_paper_circle_radius_period_and_start():
    circle = CircleTrajectory(center=[0.0, 0.0, 3.0])
    np.testing.assert_allclose(circle.start_position(), [15.0, 0.0, 3.0], atol=1e-12)
    t = np.linspace(0.0, 120.0, 481)
    p, v, a = circle.evaluate(t)
    assert p.shape == v.shape == a.shape == (481, 3)
    np.testing.assert_allclose(np.linalg.norm(p[:, :2], axis=1), 15.0, atol=1e-12)
    np.testing.assert_allclose(p[:, 2], 3.0)
    omega = 2 * np.pi / 60.0
    # The paper's desired point moves at full speed from t = 0 (no ramp by default).
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 15.0 * omega, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 15.0 * omega ** 2, atol=1e-12)
    np.testing.assert_allclose(circle.evaluate(t + 60.0)[0], p, atol=1e-9)
    # A quarter period later the point is a quarter turn further, counter-clockwise.
    np.testing.assert_allclose(circle.evaluate(15.0)[0], [0.0, 15.0, 3.0], atol=1e-9)
    assert circle.duration() is None


def test_circle_with_ramp_starts_at_rest_and_keeps_its_period():
    circle = CircleTrajectory(period=40.0, ramp_time=8.0, start_angle=0.3, direction="clockwise")
    p0, v0, a0 = circle.evaluate(0.0)
    np.testing.assert_allclose(p0, circle.start_position())
    np.testing.assert_allclose(p0, [15 * np.cos(0.3), 15 * np.sin(0.3), 5.0], atol=1e-12)
    np.testing.assert_allclose(v0, 0.0, atol=1e-15)
    np.testing.assert_allclose(a0, 0.0, atol=1e-15)
    t = np.linspace(8.0, 100.0, 200)
    p, v, _ = circle.evaluate(t)
    np.testing.assert_allclose(np.linalg.norm(p[:, :2], axis=1), 15.0, atol=1e-12)
    np.testing.assert_allclose(circle.evaluate(t + 40.0)[0], p, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 15 * 2 * np.pi / 40.0, atol=1e-12)
    # Clockwise, lagging the un-ramped motion by ramp_time / 2: θ = 0.3 − ω (t − 4).
    theta = 0.3 - 2 * np.pi / 40.0 * (t - 4.0)
    np.testing.assert_allclose(p[:, :2], 15 * np.column_stack([np.cos(theta), np.sin(theta)]),
                               atol=1e-9)


@pytest.mark.parametrize("ramp_time", [0.0, 8.0])
def test_circle_derivatives_match_finite_differences(ramp_time):
    circle = CircleTrajectory(period=30.0, ramp_time=ramp_time)
    t = np.concatenate([np.linspace(0.01, 20.0, 97), [7.999, 8.0, 8.001, 4.0]])
    assert_derivatives_match(circle, t, atol=1e-7)


# --- the contour-crafting wall --------------------------------------------------------------

@pytest.fixture
def wall():
    return ContourWallTrajectory(center=[1.0, -2.0], length=8.0, width=5.0, corner_radius=1.2,
                                 nozzle_speed=0.25, layer_height=0.04, num_layers=3,
                                 base_height=3.0, ramp_time=4.0)


def test_wall_length_duration_and_end_points(wall):
    lap = 2 * (8.0 + 5.0) - 8 * 1.2 + 2 * np.pi * 1.2
    np.testing.assert_allclose(wall.lap_length(), lap, rtol=1e-14)
    np.testing.assert_allclose(wall.path_length(), 3 * np.hypot(lap, 0.04), rtol=1e-14)
    np.testing.assert_allclose(wall.duration(), 3 * np.hypot(lap, 0.04) / 0.25 + 4.0, rtol=1e-14)
    # Starts at the midpoint of the +x side, at rest; ends above it, at rest, 3 layers higher.
    np.testing.assert_allclose(wall.start_position(), [5.0, -2.0, 3.0], atol=1e-12)
    for t, z in [(0.0, 3.0), (wall.duration(), 3.12), (wall.duration() + 5.0, 3.12)]:
        p, v, a = wall.evaluate(t)
        np.testing.assert_allclose(p, [5.0, -2.0, z], atol=1e-9)
        np.testing.assert_allclose(v, 0.0, atol=1e-12)
        np.testing.assert_allclose(a, 0.0, atol=1e-12)


def test_wall_speed_layers_and_outline(wall):
    t = np.linspace(0.0, wall.duration(), 4001)
    p, v, a = wall.evaluate(t)
    distance = rounded_rectangle_distance(p[:, :2], np.array([1.0, -2.0]), 8.0, 5.0, 1.2)
    assert np.max(np.abs(distance)) <= 1e-9
    cruise = (t >= wall.ramp_time) & (t <= wall.duration() - wall.ramp_time)
    np.testing.assert_allclose(np.linalg.norm(v[cruise], axis=1), 0.25, rtol=0, atol=1e-9)
    assert np.all(np.linalg.norm(v, axis=1) <= 0.25 + 1e-12)
    # One lap later: the same (x, y), exactly one layer higher.
    lap_time = np.hypot(wall.lap_length(), 0.04) / 0.25
    t_lap = t[(t >= wall.ramp_time) & (t + lap_time <= wall.duration() - wall.ramp_time)]
    np.testing.assert_allclose(wall.evaluate(t_lap + lap_time)[0] - wall.evaluate(t_lap)[0],
                               np.tile([0.0, 0.0, 0.04], (len(t_lap), 1)), rtol=0, atol=1e-9)
    assert np.all(np.diff(p[:, 2]) >= 0)
    np.testing.assert_allclose(v[cruise, 2], 0.25 * 0.04 / np.hypot(wall.lap_length(), 0.04),
                               rtol=1e-12)


def test_wall_derivatives_match_finite_differences(wall, rng):
    joins = join_times(wall)
    lap_time = np.hypot(wall.lap_length(), 0.04) / 0.25
    end = wall.duration()
    t = np.concatenate([
        rng.uniform(0.0, end, 400),
        np.linspace(0.0, 1.5 * wall.ramp_time, 40),                # start ramp
        np.linspace(end - 1.5 * wall.ramp_time, end, 40),          # stop ramp
        (joins[:, None] + np.array([-0.01, -3 * H, 3 * H, 0.01])).ravel(),  # both sides of joins
        wall.ramp_time / 2 + lap_time * np.array([1.0, 2.0]) + 1e-4,         # layer changes
    ])
    assert_derivatives_match(wall, away_from(t, joins, 2 * H), atol=1e-7)


def test_wall_is_continuous_at_joins_with_the_centripetal_jump(wall):
    joins = join_times(wall)
    eps = 1e-7
    p_minus, v_minus, a_minus = wall.evaluate(joins - eps)
    p_plus, v_plus, a_plus = wall.evaluate(joins + eps)
    udot = 0.25 * wall.lap_length() / np.hypot(wall.lap_length(), 0.04)   # horizontal speed
    # Over 2ε, p moves by at most 2ε·speed and v by at most 2ε·|a|, |a| = u̇²/r on the arcs.
    np.testing.assert_allclose(p_plus, p_minus, rtol=0, atol=2 * eps * 0.25 + 1e-12)
    np.testing.assert_allclose(v_plus, v_minus, rtol=0, atol=2 * eps * udot ** 2 / 1.2 + 1e-12)
    # A line meets an arc: the acceleration jumps by the centripetal u̇²/r.
    np.testing.assert_allclose(np.linalg.norm(a_plus - a_minus, axis=1), udot ** 2 / 1.2,
                               rtol=1e-6)


def test_outline_rectangle_equals_the_rectangle(wall):
    corners = wall.vertices()
    as_outline = dataclasses.replace(wall, outline=corners.tolist())
    t = np.linspace(-1.0, wall.duration() + 1.0, 777)
    for ours, theirs in zip(as_outline.evaluate(t), wall.evaluate(t)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
    # A repeated closing vertex is accepted.
    closed = dataclasses.replace(wall, outline=corners.tolist() + [corners[0].tolist()])
    np.testing.assert_allclose(closed.evaluate(100.0)[0], wall.evaluate(100.0)[0], atol=1e-12)


@pytest.mark.parametrize("outline, turning", [
    # Concave L-shape, counter-clockwise: five left turns and one right turn (total 2π).
    ([[0, 0], [6, 0], [6, 3], [3, 3], [3, 6], [0, 6]], 2 * np.pi + np.pi),
    # Triangle, clockwise.
    ([[0, 0], [0, 5], [6, 0]], 2 * np.pi),
    # A collinear vertex (no fillet there) on a quadrilateral.
    ([[0, 0], [2, 0], [5, 0], [5, 4], [0, 4]], 2 * np.pi),
])
def test_polygon_outline(outline, turning, rng):
    r = 0.5
    wall = ContourWallTrajectory(outline=outline, corner_radius=r, nozzle_speed=0.3,
                                 layer_height=0.05, num_layers=2, base_height=1.0, ramp_time=2.0)
    v = np.array(outline, dtype=float)
    edges = np.roll(v, -1, axis=0) - v
    e = edges / np.linalg.norm(edges, axis=1)[:, None]
    e_in = np.roll(e, 1, axis=0)
    cos_turn = np.clip((e * e_in).sum(axis=1), -1, 1)
    half_turn = 0.5 * np.arccos(cos_turn)
    # Lap = perimeter − 2 r Σ tan(|δ|/2) + r Σ |δ|.
    perimeter = np.linalg.norm(edges, axis=1).sum()
    np.testing.assert_allclose(wall.lap_length(),
                               perimeter - 2 * r * np.tan(half_turn).sum() + r * turning,
                               rtol=1e-13)
    end = wall.duration()
    t = np.linspace(0.0, end, 3001)
    p, vel, _ = wall.evaluate(t)
    cruise = (t >= 2.0) & (t <= end - 2.0)
    np.testing.assert_allclose(np.linalg.norm(vel[cruise], axis=1), 0.3, atol=1e-9)
    np.testing.assert_allclose(p[-1], p[0] + [0, 0, 0.1], atol=1e-9)
    # The start: the midpoint of the straight part of the first edge.
    d0, d1 = r * np.tan(half_turn[0]), r * np.tan(half_turn[1])
    straight = np.linalg.norm(edges[0]) - d0 - d1
    np.testing.assert_allclose(wall.start_position()[:2], v[0] + (d0 + straight / 2) * e[0],
                               atol=1e-12)
    joins = join_times(wall)
    assert straight / 2 > 0.3 * 2.0 / 2  # no join inside a ramp, so join_times is exact
    samples = away_from(np.concatenate([rng.uniform(0, end, 300), joins + 3 * H, joins - 3 * H]),
                        joins, 2 * H)
    assert_derivatives_match(wall, samples, atol=1e-7)


# --- general waypoints ----------------------------------------------------------------------

WAYPOINTS = dict(times=[0.0, 2.0, 3.5, 6.0],
                 positions=[[0, 0, 3], [2, 1, 3], [3, 3, 4], [5, 3, 4.5]])


@pytest.mark.parametrize("interpolation", ["cubic", "pchip", "linear"])
def test_waypoints(interpolation, rng):
    traj = WaypointTrajectory(**WAYPOINTS, interpolation=interpolation)
    p, v, a = traj.evaluate(np.array(WAYPOINTS["times"]))
    np.testing.assert_allclose(p, WAYPOINTS["positions"], atol=1e-12)
    np.testing.assert_allclose(traj.start_position(), [0, 0, 3])
    assert traj.duration() == 6.0
    t = away_from(rng.uniform(0.0, 6.0, 200), np.array(WAYPOINTS["times"]), 2 * H)
    assert_derivatives_match(traj, t, atol=1e-6)
    if interpolation == "linear":
        np.testing.assert_allclose(traj.evaluate(1.0)[1], [1.0, 0.5, 0.0], atol=1e-12)
    else:
        np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-12)
    if interpolation == "cubic":   # C²: the acceleration is continuous at interior waypoints
        for tk in WAYPOINTS["times"][1:-1]:
            np.testing.assert_allclose(traj.evaluate(tk - 1e-9)[2], traj.evaluate(tk + 1e-9)[2],
                                       atol=1e-6)
    # Outside [t_0, t_f]: held at the end waypoints, at rest.
    p, v, a = traj.evaluate(np.array([-1.0, 7.0]))
    np.testing.assert_allclose(p, [WAYPOINTS["positions"][0], WAYPOINTS["positions"][-1]])
    assert np.all(v == 0) and np.all(a == 0)


# --- the Drake source -----------------------------------------------------------------------

CONFIGS = [
    CircleTrajectory(ramp_time=5.0),
    ContourWallTrajectory(length=6.0, width=4.0, num_layers=2, ramp_time=2.0),
    WaypointTrajectory(**WAYPOINTS),
]


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: type(c).__name__)
def test_source_outputs_equal_evaluate(config):
    source = make_trajectory_source(config)
    assert [source.get_output_port(i).get_name() for i in range(3)] == list(OUTPUT_PORTS)
    context = source.CreateDefaultContext()
    for t in [0.0, 0.7, 2.0, 4.999, 5.5, 6.0, 30.0]:
        context.SetTime(t)
        for name, expected in zip(OUTPUT_PORTS, config.evaluate(t)):
            np.testing.assert_allclose(source.GetOutputPort(name).Eval(context), expected,
                                       rtol=0, atol=1e-12)
    # Scalar conversion (for Linearize of a closed loop that contains the source).
    autodiff = source.ToAutoDiffXd()
    ad_context = autodiff.CreateDefaultContext()
    ad_context.SetTime(2.0)
    value = [x.value() for x in autodiff.GetOutputPort("desired_velocity").Eval(ad_context)]
    np.testing.assert_allclose(value, config.evaluate(2.0)[1], atol=1e-12)


def test_source_in_a_simulation_logs_the_trajectory():
    config = ContourWallTrajectory(length=6.0, width=4.0, num_layers=1, ramp_time=2.0)
    builder = DiagramBuilder()
    source = builder.AddSystem(make_trajectory_source(config))
    loggers = [LogVectorOutput(source.GetOutputPort(name), builder, publish_period=0.5)
               for name in OUTPUT_PORTS]
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(10.0)
    for logger, expected_of in zip(loggers, range(3)):
        log = logger.FindLog(simulator.get_context())
        expected = config.evaluate(log.sample_times())[expected_of]
        np.testing.assert_allclose(log.data().T, expected, atol=1e-12)
    # The source evaluates a copy: changing the config afterwards does not change it.
    config.nozzle_speed = 1.0
    context = diagram.CreateDefaultContext()
    context.SetTime(5.0)
    assert np.linalg.norm(source.GetOutputPort("desired_velocity").Eval(
        source.GetMyContextFromRoot(context))) == pytest.approx(0.2, abs=1e-9)


def test_make_trajectory_source_rejects_other_objects():
    with pytest.raises(InputError, match="trajectory"):
        make_trajectory_source({"radius": 15})


# --- validation -----------------------------------------------------------------------------

INVALID = [
    (CircleTrajectory, dict(radius=0.0), "radius"),
    (CircleTrajectory, dict(period=-60.0), "period"),
    (CircleTrajectory, dict(center=[0.0, 0.0]), "center"),
    (CircleTrajectory, dict(center=[0.0, np.nan, 3.0]), "center"),
    (CircleTrajectory, dict(direction="ccw"), "direction"),
    (CircleTrajectory, dict(ramp_time=-1.0), "ramp_time"),
    (CircleTrajectory, dict(start_angle=np.inf), "start_angle"),
    (ContourWallTrajectory, dict(length=0.0), "length"),
    (ContourWallTrajectory, dict(width=-1.0), "width"),
    (ContourWallTrajectory, dict(center=[0.0, 0.0, 0.0]), "center"),
    (ContourWallTrajectory, dict(corner_radius=3.5), "corner_radius"),
    (ContourWallTrajectory, dict(corner_radius=0.0), "corner_radius"),
    (ContourWallTrajectory, dict(nozzle_speed=0.0), "nozzle_speed"),
    (ContourWallTrajectory, dict(layer_height=-0.05), "layer_height"),
    (ContourWallTrajectory, dict(num_layers=0), "num_layers"),
    (ContourWallTrajectory, dict(num_layers=2.5), "num_layers"),
    (ContourWallTrajectory, dict(base_height=np.nan), "base_height"),
    (ContourWallTrajectory, dict(ramp_time=1000.0), "ramp_time"),
    (ContourWallTrajectory, dict(outline=[[0, 0], [1, 0]]), "outline"),
    (ContourWallTrajectory, dict(outline=[[0, 0], [4, 0, 1], [0, 4]]), "outline"),
    (ContourWallTrajectory, dict(outline=[[0, 0], [4, 0], [4, 0], [0, 4]]), "outline"),
    (ContourWallTrajectory, dict(outline=[[0, 0], [4, 4], [4, 0], [0, 4]]), "outline"),  # bow tie
    (ContourWallTrajectory, dict(outline=[[0, 0], [4, 0], [2, 0]]), "outline"),  # folds back
    (ContourWallTrajectory,                                     # touches itself at (2, 2)
     dict(outline=[[0, 0], [4, 0], [4, 4], [2, 2], [0, 4], [2, 2]]), "outline"),
    (ContourWallTrajectory, dict(outline=[[0, 0], [4, 0], [0, 3]], corner_radius=1.5),
     "corner_radius"),
    (WaypointTrajectory, dict(times=[0.0]), "times"),
    (WaypointTrajectory, dict(times=[0.0, 2.0, 1.0],
                              positions=[[0, 0, 0], [1, 0, 0], [2, 0, 0]]), "times"),
    (WaypointTrajectory, dict(times=[-1.0, 2.0]), "times"),
    (WaypointTrajectory, dict(positions=[[0, 0, 0]]), "positions"),
    (WaypointTrajectory, dict(positions=[[0, 0], [1, 1]]), "positions"),
    (WaypointTrajectory, dict(interpolation="spline"), "interpolation"),
]


@pytest.mark.parametrize("cls, kwargs, field", INVALID,
                         ids=[f"{c.__name__}-{f}-{i}" for i, (c, _, f) in enumerate(INVALID)])
def test_invalid_configs_raise_input_error(cls, kwargs, field):
    with pytest.raises(InputError, match=f"trajectory.{field} = "):
        cls(**kwargs)
    # Fields set after construction, as yaml_load_typed does, are caught by validate().
    config = cls()
    for name, value in kwargs.items():
        setattr(config, name, value)
    with pytest.raises(InputError, match=f"trajectory.{field} = "):
        config.validate()


def test_corner_radius_message_gives_the_limit():
    with pytest.raises(InputError, match=r"at most 3 m"):
        ContourWallTrajectory(length=10.0, width=6.0, corner_radius=3.01)
    ContourWallTrajectory(length=10.0, width=6.0, corner_radius=3.0, ramp_time=1.0)


def test_yaml_loading_with_tags():
    @dataclasses.dataclass
    class Schema:
        trajectory: typing.Union[CircleTrajectory, ContourWallTrajectory, WaypointTrajectory] = \
            dataclasses.field(default_factory=CircleTrajectory)

    data = """
    trajectory: !ContourWallTrajectory
      outline: [[0, 0], [4, 0], [4, 3], [2, 5], [0, 3]]
      corner_radius: 0.5
      num_layers: 2
    """
    wall = yaml_load_typed(schema=Schema, data=data).trajectory
    wall.validate()
    assert isinstance(wall, ContourWallTrajectory) and wall.outline[3] == [2.0, 5.0]
    waypoints = yaml_load_typed(schema=Schema, data="""
    trajectory: !WaypointTrajectory
      times: [0, 2]
      positions: [[0, 0, 3], [1, 0, 3]]
      interpolation: linear
    """).trajectory
    np.testing.assert_allclose(waypoints.evaluate(1.0)[0], [0.5, 0, 3])
    circle = yaml_load_typed(schema=Schema, data="trajectory: !CircleTrajectory {period: 30}")
    assert circle.trajectory.period == 30.0
    bad = yaml_load_typed(schema=Schema, data="trajectory: !CircleTrajectory {radius: -1}")
    with pytest.raises(InputError, match="trajectory.radius"):
        bad.trajectory.validate()


@pytest.mark.parametrize("times", [[0.0], [0.0, 1.0, 1.0], [-1.0, 2.0], [0.0, float("nan")],
                                   "soon", [[0.0, 1.0]]])
def test_waypoints_and_orientation_check_their_times_alike(times):
    """One check of knot times (`validation.increasing_times`) for both: the same bad times get
    the same one-line error, naming each its own field."""
    messages = []
    for make, field in ((lambda: WaypointTrajectory(times=times, positions=[[0.0, 0.0, 1.0]] * 2),
                         "trajectory.times"),
                        (lambda: OrientationProfile(times=times, rpy=[[0.0, 0.0, 0.0]] * 2),
                         "orientation.times")):
        with pytest.raises(InputError, match=f"^{field} = ") as error:
            make()
        messages.append(str(error.value).removeprefix(field))
    assert messages[0] == messages[1]
    assert "at least 2 finite times (s), from t ≥ 0, strictly increasing" in messages[0]
