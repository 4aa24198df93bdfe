"""Time scaling of a print: the feed rate on straight print moves, the acceleration and jerk
limits on print moves (a ramp set by the acceleration, an arc that caps the rate), tensions
within [t_min, t_max] along the whole path (allocated), and travel no slower than the fastest
feasible constant-speed plan."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model.tensions import get_method
from c4drake.model.wrench import required_wrench
from c4drake.printing.gcode import parse_gcode, read_gcode
from c4drake.printing.planning import plan_print
from c4drake.printing.time_scaling import ChainPiece, TravelPiece, reachability_profile
from c4drake.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parent.parent / "diagrams" / "house_print.yaml"
FEED = 0.25
#: Two layers of a 2 m square with a travel between them, then an arc of radius 0.5 m and a
#: straight move without a corner between them (one chain, E continuous).
TOOLPATH = ("G21\nG90\nM83\n" + "".join(
    f"G0 X-1000 Y-1000 Z{z}\nG1 X1000 E3000 F15000\nG1 Y1000 E3000\nG1 X-1000 E3000\n"
    f"G1 Y-1000 E3000\n" for z in (50, 100))
    + "G0 X0 Y-500 Z150\nG1 X500 E750\nG3 X500 Y500 I0 J500 E2356.194490\n")


@pytest.fixture(scope="module")
def planned():
    scenario = load_scenario(SCENARIO, check_motion=False)
    toolpath = parse_gcode(TOOLPATH, "square.gcode")
    plan = plan_print(toolpath, scenario.geometry, scenario.plant.mass, scenario.plant.cg_offset,
                      scenario.allocator.t_min, scenario.allocator.t_max, scenario.printing)
    assert plan.failure is None
    return scenario, toolpath, plan


def _pieces(plan, kind):
    trajectory = plan.trajectory
    return [(trajectory.piece_start(k), p) for k, p in enumerate(trajectory.pieces)
            if isinstance(p, kind)]


def test_straight_print_moves_run_at_the_feed_rate(planned):
    _, _, plan = planned
    checked = 0
    for start, piece in _pieces(plan, ChainPiece):
        assert piece.rate == FEED
        tau = np.linspace(piece.ramp, piece.length / piece.rate, 2001)
        s = piece.progress(tau)[0]
        k = np.searchsorted(piece.path.breaks, s, side="right") - 1
        straight = piece.path.curvatures[np.clip(k, 0, len(k) - 1)] == 0.0
        speed = np.linalg.norm(plan.trajectory.evaluate(start + tau[straight])[1], axis=1)
        np.testing.assert_allclose(speed, FEED, rtol=1e-6)
        checked += straight.sum()
    assert checked > 3000


def test_print_moves_keep_the_acceleration_and_jerk_limits(planned):
    scenario, _, plan = planned
    a_max, j_max = scenario.printing.max_acceleration, scenario.printing.max_jerk
    for start, piece in _pieces(plan, ChainPiece):
        tau = np.linspace(0.0, piece.duration, 20001)
        _, v, a = piece.evaluate(tau)
        speed = np.linalg.norm(v, axis=1)
        moving = speed > 1e-9
        tangent = v[moving] / speed[moving, None]
        along = (a[moving] * tangent).sum(axis=1)
        normal = np.linalg.norm(a[moving] - along[:, None] * tangent, axis=1)
        assert np.abs(along).max() <= a_max * (1 + 1e-9)
        assert normal.max() <= a_max * (1 + 1e-9)
        h = 1e-4
        jerk = (piece.progress(tau + h)[2] - piece.progress(tau - h)[2]) / (2 * h)
        assert np.abs(jerk).max() <= j_max * (1 + 1e-3)
    # The 0.5 m arc allows √(a_max r) = 0.707 m/s > the feed: the arc chain keeps the feed too.
    assert {round(p.rate, 12) for _, p in _pieces(plan, ChainPiece)} == {FEED}


def test_tensions_stay_within_the_limits_along_the_whole_path(planned):
    scenario, _, plan = planned
    trajectory = plan.trajectory
    t_min, t_max = scenario.allocator.t_min, scenario.allocator.t_max
    method = get_method("qp", t_min=t_min, t_max=t_max)
    mass, cg = scenario.plant.mass, np.asarray(scenario.plant.cg_offset)
    t = np.linspace(0.0, trajectory.duration(), 6001)
    p, _, a = trajectory.evaluate(t)
    heights = plan.pulley_heights(t)
    worst_low, worst_high = np.inf, -np.inf
    for i in range(len(t)):
        g = scenario.geometry.with_lower_pulley_heights(heights[i])
        force = mass * a[i]
        w = required_wrench(mass, cg, trajectory.external_wrench(t[i])) + np.concatenate(
            [force, np.cross(cg, force)])
        result = method.solve(g.jacobian(p[i]), w)
        assert result.status == "ok", (t[i], result.status)
        assert result.residual < 1e-6
        worst_low = min(worst_low, result.tensions.min())
        worst_high = max(worst_high, result.tensions.max())
    assert worst_low >= t_min - 1e-6 and worst_high <= t_max + 1e-6
    # The travel moves use the tension range: far above the static tensions (≈ 1 kN).
    assert worst_high > 3000.0


def test_travel_is_no_slower_than_the_constant_speed_plan(planned):
    scenario, _, plan = planned
    travels = [p for _, p in _pieces(plan, TravelPiece)]
    assert len(travels) == 2
    for piece in travels:
        assert piece.length / scenario.printing.travel_speed < piece.duration
        assert piece.duration < piece.constant_speed_duration
    factor = sum(p.constant_speed_duration for p in travels) / sum(p.duration for p in travels)
    assert factor > 1.0


def test_reachability_profile_is_the_analytic_bang_bang():
    """Constant bounds a ∈ [−2, 3] m/s² over 4 m with a 10 m/s cap: the time-optimal profile
    accelerates at 3 and brakes at 2, meeting at v² = 2·4·3·2/(3 + 2) = 9.6."""
    n = 4000
    times, s, v, u = reachability_profile(4.0, np.full(n + 1, -2.0), np.full(n + 1, 3.0), 10.0)
    peak = math.sqrt(9.6)
    assert v.max() == pytest.approx(peak, rel=1e-3)
    assert times[-1] == pytest.approx(peak / 3.0 + peak / 2.0, rel=1e-3)
    on_bound = np.isclose(u, 3.0, rtol=1e-9) | np.isclose(u, -2.0, rtol=1e-9)
    assert on_bound.sum() >= n - 1                  # all but the switching interval


def test_extrusion_follows_the_arc_length(planned):
    _, toolpath, plan = planned
    trajectory = plan.trajectory
    t = np.linspace(0.0, trajectory.duration(), 4001)
    _, v, _ = trajectory.evaluate(t)
    e, rate = trajectory.extrusion(t)
    speed = np.linalg.norm(v, axis=1)
    on = trajectory.printing(t)
    np.testing.assert_allclose(rate[on] / speed[on], 1.5, rtol=1e-9)    # E per m of path
    assert np.all(rate[~on] == 0.0)
    # The last chain (line + tangent arc, no corner) lays exactly the G-code's E.
    start, last = _pieces(plan, ChainPiece)[-1]
    laid = trajectory.extrusion(start + last.duration)[0] - trajectory.extrusion(start)[0]
    assert laid == pytest.approx(sum(m.extrusion for m in toolpath.moves[-2:]), abs=1e-9)


def test_travel_high_above_the_floor_is_no_slower_either():
    """5 m up the cables allow large accelerations: the speed cap is reached within a few
    centimetres, where a coarse grid lost more than the constant-speed plan's ramps cost."""
    scenario = load_scenario(SCENARIO, "{printing: {nozzle_offset: [0.0, 0.0, -5.0]}}",
                             check_motion=False)
    plan = plan_print(read_gcode(SCENARIO.parent / "house.gcode"), scenario.geometry,
                      scenario.plant.mass, scenario.plant.cg_offset, scenario.allocator.t_min,
                      scenario.allocator.t_max, scenario.printing)
    for _, piece in _pieces(plan, TravelPiece):
        assert piece.duration <= piece.constant_speed_duration


def test_a_travel_arc_follows_its_arc():
    scenario = load_scenario(SCENARIO, check_motion=False)
    toolpath = parse_gcode("G21\nG90\nM83\nG0 X0 Y0 Z50\nG1 X1000 E1500 F15000\n"
                           "G3 X0 Y0 I-500 J0 F15000\nG1 Y1000 E1500\n", "arc.gcode")
    plan = plan_print(toolpath, scenario.geometry, scenario.plant.mass, scenario.plant.cg_offset,
                      scenario.allocator.t_min, scenario.allocator.t_max, scenario.printing)
    start, arc = [(s, p) for s, p in _pieces(plan, ChainPiece) if not p.prints][0]
    p = plan.trajectory.evaluate(start + 0.5 * arc.duration)[0]
    np.testing.assert_allclose(p[:2], [0.5, 0.5], atol=1e-9)        # the arc's top, not the chord
    assert not plan.trajectory.printing(start + 0.5 * arc.duration)


def test_travel_acceleration_caps_the_time_optimal_travel(planned):
    """`printing.travel_acceleration` bounds |s̈| of the travel (elastic cables cannot follow
    what the tensions allow): the default plan's travel exceeds 2 m/s², the capped one keeps it
    and stays time-optimal (the bang-bang at 2 m/s² where the speed cap is not reached)."""
    scenario, toolpath, plan = planned
    fast = [p for _, p in _pieces(plan, TravelPiece)]
    assert max(np.abs(p.accelerations).max() for p in fast) > 10.0
    config = dataclasses.replace(scenario.printing, travel_acceleration=2.0)
    capped = plan_print(toolpath, scenario.geometry, scenario.plant.mass,
                        scenario.plant.cg_offset, scenario.allocator.t_min,
                        scenario.allocator.t_max, config)
    travels = [p for _, p in _pieces(capped, TravelPiece)]
    assert len(travels) == len(fast) == 2
    for piece, before in zip(travels, fast):
        assert np.abs(piece.accelerations).max() <= 2.0 + 1e-9
        peak = min(math.sqrt(2.0 * piece.length), config.travel_speed)   # v² = a L
        assert piece.speeds.max() == pytest.approx(peak, rel=1e-3)
        assert piece.duration > before.duration
    with pytest.raises(InputError, match=r"printing\.travel_acceleration = 0\.0: must be a "
                                         r"positive"):
        load_scenario(SCENARIO, "{printing: {travel_acceleration: 0.0}}", check_motion=False)


def _chain(toolpath, **printing):
    """The one print chain of `toolpath` planned on the house scenario with `printing` set."""
    scenario = load_scenario(SCENARIO, check_motion=False)
    config = dataclasses.replace(scenario.printing, **printing)
    plan = plan_print(parse_gcode(toolpath, "chain.gcode"), scenario.geometry,
                      scenario.plant.mass, scenario.plant.cg_offset, scenario.allocator.t_min,
                      scenario.allocator.t_max, config)
    assert plan.failure is None
    (start, piece), = [(s, p) for s, p in _pieces(plan, ChainPiece) if p.prints]
    return config, plan, start, piece


def test_the_acceleration_limit_sets_the_ramp_where_it_binds():
    """a_max = 0.5 m/s², j_max = 5 m/s³ at 0.25 m/s: the acceleration, not the jerk, sets the
    ramp. Sampled along the ramp, |s̈| ≤ a_max and reaches it. For the one profile shape s̈
    scales as v / τ and the jerk as v / τ², so the shortest ramp within both limits is
    τ · max(A / a_max, √(J / j_max)) with A, J the sampled peaks at the ramp τ: the ramp is that
    one. No ramp within the limits beats the time-optimal jerk-limited S-curve's
    v / a_max + a_max / j_max (for v ≥ a_max² / j_max)."""
    a_max, j_max = 0.5, 5.0
    config, _, _, piece = _chain("G21\nG90\nM83\nG0 X-1000 Y0 Z50\nG1 X1000 E3000 F15000\n",
                                 max_acceleration=a_max, max_jerk=j_max)
    assert piece.rate == FEED
    tau = np.linspace(0.0, piece.ramp, 20001)
    _, _, accel = piece.progress(tau)
    h = 1e-5
    jerk = (piece.progress(tau + h)[2] - piece.progress(tau - h)[2]) / (2 * h)
    peak_accel, peak_jerk = np.abs(accel).max(), np.abs(jerk[1:-1]).max()
    assert peak_accel <= a_max * (1 + 1e-9)
    assert peak_accel >= a_max * (1 - 1e-6)                      # the limit is reached
    assert peak_jerk < 0.7 * j_max                               # the jerk does not bind
    shortest = piece.ramp * max(peak_accel / a_max, math.sqrt(peak_jerk / j_max))
    assert piece.ramp == pytest.approx(shortest, rel=1e-6)
    assert FEED >= a_max ** 2 / j_max
    assert piece.ramp >= FEED / a_max + a_max / j_max            # 0.9375 s ≥ 0.6 s


def test_a_tight_arc_caps_the_chain_rate():
    """A semicircle of R = 20 mm between two straight moves (one chain, tangent, no corner) at
    0.25 m/s: v²/R = 3.1 m/s² > a_max = 1, so the chain runs at √(a_max R) = 0.141 m/s; along
    the arc the speed is that rate and the normal acceleration v² / R reaches a_max, never more."""
    config, plan, start, piece = _chain(
        "G21\nG90\nM83\nG0 X-1000 Y0 Z50\nG1 X0 E1500 F15000\n"
        "G3 X0 Y40 I0 J20 E94.247780\nG1 X-1000 E1500\n")
    a_max, radius = config.max_acceleration, 0.02
    assert FEED ** 2 / radius > 3 * a_max
    assert piece.rate == pytest.approx(math.sqrt(a_max * radius), rel=1e-12)
    tau = np.linspace(piece.ramp, piece.length / piece.rate, 200001)
    s = piece.progress(tau)[0]
    k = np.clip(np.searchsorted(piece.path.breaks, s, side="right") - 1, 0,
                len(piece.path.curvatures) - 1)
    on_arc = np.isclose(np.abs(piece.path.curvatures[k]), 1.0 / radius, rtol=1e-9)
    assert on_arc.sum() > 1000
    _, v, a = plan.trajectory.evaluate(start + tau[on_arc])
    speed = np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(speed, math.sqrt(a_max * radius), rtol=1e-9)
    tangent = v / speed[:, None]
    normal = np.linalg.norm(a - (a * tangent).sum(axis=1)[:, None] * tangent, axis=1)
    np.testing.assert_allclose(normal, speed ** 2 / radius, rtol=1e-6)
    assert normal.max() <= a_max * (1 + 1e-9)
    assert normal.max() >= a_max * (1 - 1e-6)
