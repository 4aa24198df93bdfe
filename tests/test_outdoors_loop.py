"""Issue 31 in the closed loop: the scenario's `wind` and `frame` sections, the wind's drag on the
end-effector (`WindLoad`, into the plant's `external_wrench` beside the print's loads, unknown
to the controllers) against ½ ρ C_d A |v| v written out here, and the frame's displaced pulleys
in the true plant against the cantilever formulas F L³ / 3EI, P a² (3L − a) / 6EI; without
either, today's loop and results bit for bit."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from c4drake.build import build_closed_loop, connect_external_wrench, make_plant
from c4drake.errors import InputError
from c4drake.model.frame import FrameConfig, pulley_towers
from c4drake.model.wind import GustSeries, WindConfig
from c4drake.model.wrench import required_wrench
from c4drake.run.simulation import simulate
from c4drake.scenario import load_scenario
from c4drake.scenario.resolve import resolve, static_wrench
from c4drake.systems.wind_load import WindLoad

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
CIRCLE = DIAGRAMS / "paper_circle.yaml"
RHO, CD, AREA = 1.225, 1.2, 1.0


def names(loop):
    return [s.get_name() for s in loop.diagram.GetSystems()]


# --- the scenario sections -----------------------------------------------------------------

def test_sections_default_to_still_air_and_a_rigid_frame():
    scenario = load_scenario(CIRCLE)
    assert scenario.wind == WindConfig() and scenario.wind.calm and scenario.frame is None
    r = resolve(scenario)
    assert r.plant_geometry is scenario.geometry and r.frame_iterations == 0
    given = load_scenario(CIRCLE, "{wind: {mean_speed: 12.5, direction: 30, profile: log, "
                                  "seed: 3}, frame: {outer_size: 0.8, wall: 0.015}}")
    assert given.wind == WindConfig(mean_speed=12.5, direction=30.0, profile="log", seed=3)
    assert given.frame == FrameConfig(outer_size=0.8, wall=0.015)     # steel, not rigid
    assert load_scenario(CIRCLE, "{frame: {modulus: .inf}}").frame.rigid


@pytest.mark.parametrize("overrides, message", [
    ("{wind: {mean_speed: -3}}", "wind.mean_speed = -3.0: must be a finite number ≥ 0 (m/s)"),
    ("{wind: {profile: cubic}}", "wind.profile = 'cubic': must be one of power, log, uniform"),
    ("{wind: {gust_time_step: 0}}", "wind.gust_time_step = 0.0: must be a positive number (s)"),
    ("{wind: {speed: 3}}", "unknown key 'wind.speed': wind has the keys mean_speed, direction"),
    ("{frame: {section: I_beam}}",
     "frame.section = 'I_beam': must be one of hollow_square, hollow_circle"),
    ("{frame: {modulus: -1}}", "frame.modulus = -1.0: must be a positive number (Pa), or inf"),
    ("{frame: {tower_height: 20}}", "frame.tower_height = 20.0: the pulleys' heights [0, 50] m "
                                    "must lie on the towers, in [0, 20]"),
])
def test_bad_sections_name_the_field_the_value_and_what_is_allowed(overrides, message):
    with pytest.raises(InputError) as error:
        load_scenario(CIRCLE, overrides)
    assert message in str(error.value)


# --- still air and a rigid frame: today's loop ---------------------------------------------

def test_still_air_and_a_rigid_frame_give_todays_results_bit_for_bit():
    today = load_scenario(CIRCLE, duration=0.05)
    explicit = load_scenario(CIRCLE, "{wind: {mean_speed: 0, turbulence_intensity: 0.3}, "
                                     "frame: {modulus: .inf}}", duration=0.05)
    assert names(build_closed_loop(today)) == names(build_closed_loop(explicit))
    assert resolve(explicit).plant_geometry is explicit.geometry
    a, b = simulate(today), simulate(explicit)
    for field in ("t", "position", "orientation", "tensions", "applied_tensions"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


# --- the wind's load -----------------------------------------------------------------------

def _state(p, v):
    x = np.zeros(12)
    x[:3], x[6:9] = p, v
    return x


@pytest.mark.parametrize("direction", [0.0, 130.0])
def test_wind_load_is_half_rho_cd_a_on_the_relative_velocity(direction):
    wind = WindConfig(mean_speed=15.0, direction=direction, profile="uniform",
                      turbulence_intensity=0.0)
    system = WindLoad(wind, 10.0, 10.0)
    context = system.CreateDefaultContext()
    e = np.array([np.cos(np.deg2rad(direction)), np.sin(np.deg2rad(direction)), 0.0])
    system.get_input_port().FixValue(context, _state([2.0, -1.0, 20.0], np.zeros(3)))
    expected = 0.5 * RHO * CD * AREA * 15.0 ** 2
    out = system.get_output_port().Eval(context)
    np.testing.assert_allclose(out, np.r_[expected * e, 0, 0, 0], rtol=0, atol=1e-9 * expected)
    # moving: the relative velocity U ê − v
    v = np.array([1.5, -2.0, 0.7])
    system.get_input_port().FixValue(context, _state([2.0, -1.0, 20.0], v))
    relative = 15.0 * e - v
    out = system.get_output_port().Eval(context)
    np.testing.assert_allclose(out[:3], 0.5 * RHO * CD * AREA * np.linalg.norm(relative)
                               * relative, rtol=0, atol=1e-9 * expected)
    assert np.all(out[3:] == 0.0)
    # moving with the wind: nothing
    system.get_input_port().FixValue(context, _state([2.0, -1.0, 20.0], 15.0 * e))
    assert np.all(system.get_output_port().Eval(context) == 0.0)


def test_wind_load_follows_the_profile_and_the_gusts():
    wind = WindConfig(mean_speed=11.0, direction=45.0, turbulence_intensity=0.18, seed=5)
    system = WindLoad(wind, 20.0, 12.0)
    gusts = GustSeries(wind, 20.0, 12.0)
    context = system.CreateDefaultContext()
    for t, z in ((0.0, 1.0), (3.37, 12.0), (17.91, 44.0)):
        p, v = np.array([1.0, 2.0, z]), np.array([0.3, 0.1, -0.2])
        context.SetTime(t)
        system.get_input_port().FixValue(context, _state(p, v))
        relative = wind.velocity(z, gusts.at(t)) - v
        expected = 0.5 * RHO * CD * AREA * np.linalg.norm(relative) * relative
        np.testing.assert_allclose(system.get_output_port().Eval(context)[:3], expected,
                                   rtol=1e-12, atol=1e-12)


def test_wind_load_differentiates_through_autodiff():
    wind = WindConfig(mean_speed=12.0, direction=20.0, turbulence_intensity=0.1)
    system = WindLoad(wind, 5.0, 10.0)
    ad = system.ToAutoDiffXd()
    x = _state([1.0, 2.0, 18.0], [0.4, -0.3, 0.2])
    context = ad.CreateDefaultContext()
    context.SetTime(1.3)
    ad.get_input_port().FixValue(context, InitializeAutoDiff(x).ravel())
    gradient = ExtractGradient(ad.get_output_port().Eval(context))
    float_context = system.CreateDefaultContext()
    float_context.SetTime(1.3)

    def f(y):
        system.get_input_port().FixValue(float_context, y)
        return system.get_output_port().Eval(float_context).copy()

    h = 1e-6
    numeric = np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(12)])
    np.testing.assert_allclose(gradient, numeric, rtol=1e-6, atol=1e-6)
    assert np.any(gradient[:3, 2] != 0.0)                       # dU/dz of the power profile


def test_the_wind_and_the_prints_loads_are_summed_into_the_plant():
    scenario = load_scenario(CIRCLE)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem("plant", make_plant(scenario))
    first = builder.AddSystem(ConstantVectorSource(np.arange(6.0)))
    second = builder.AddSystem(ConstantVectorSource(np.full(6, 0.5)))
    connect_external_wrench(builder, first.get_output_port())
    connect_external_wrench(builder, second.get_output_port())
    builder.ExportInput(plant.get_command_input_port(), "command")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    wrench = plant.GetInputPort("external_wrench").Eval(plant.GetMyContextFromRoot(context))
    np.testing.assert_array_equal(wrench, np.arange(6.0) + 0.5)
    assert diagram.HasSubsystemNamed("external_wrenches")


def test_the_wind_pushes_the_robot_downwind_unknown_to_the_controller():
    # holding a point at z = 10 m (the wind's reference height) in a 15 m/s wind towards +y:
    # computed torque's PD (ω_n = 50 rad/s) settles where it balances the unknown 165 N,
    # F / (m ω_n²) = 0.65 mm downwind (after 15 time constants, to 1e-4 of it)
    calm = load_scenario(CIRCLE, "{trajectory: !CircleTrajectory {center: [0.0, 0.0, 10.0], "
                                 "radius: 0.01, period: 600.0}, initial_position: [0.01, 0, 10]}",
                         duration=0.3)
    windy = dataclasses.replace(calm, wind=WindConfig(mean_speed=15.0, direction=90.0,
                                                      turbulence_intensity=0.0))
    loop = build_closed_loop(windy)
    assert "wind_load" in names(loop)
    assert not loop.controller.HasInputPort("wind_wrench")
    a, b = simulate(calm), simulate(windy)
    force = 0.5 * RHO * CD * AREA * 15.0 ** 2
    expected = force / (calm.plant.mass * calm.controller.omega_n ** 2)
    np.testing.assert_allclose(b.position[-1] - a.position[-1], [0.0, expected, 0.0],
                               rtol=0, atol=1e-4 * expected)


# --- the frame -----------------------------------------------------------------------------

def _cantilever(F, a, x, EI):
    """Roark Table 8.1 case 1a: the deflection at height x of a force F at height a."""
    lo, hi = min(a, x), max(a, x)
    return F * lo * lo * (3.0 * hi - lo) / (6.0 * EI)


@pytest.mark.parametrize("overrides", ["{}", "{wind: {mean_speed: 12}}"])
def test_a_frame_that_bends_moves_the_plants_pulleys_by_the_beam_formula(overrides):
    scenario = dataclasses.replace(load_scenario(CIRCLE, overrides),
                                   frame=FrameConfig(outer_size=0.8, wall=0.012),
                                   initial_position=[6.0, -4.0, 8.0])
    frame, g, p = scenario.frame, scenario.geometry, scenario.start_position()
    r = resolve(scenario)
    moved = r.plant_geometry
    assert 2 <= r.frame_iterations <= 5
    # the cables' forces on the moved pulleys, independently: the allocator's tensions for the
    # static wrench (the mean wind's drag included), T along each cable plus T down the tower
    w = required_wrench(scenario.plant.mass)
    if not scenario.wind.calm:
        assert w[0] - static_wrench(scenario, p)[0] > 50.0
        w = static_wrench(scenario, p)
    J = moved.jacobian(p)
    T = np.maximum(scenario.allocator.make_method(12).solve(J, w).tensions, 0.0)
    np.testing.assert_allclose(J @ T, w, rtol=0, atol=1e-6)
    a = moved.anchor_points()
    chord = moved.attachment_points(p) - a
    F = T[:, None] * chord / np.linalg.norm(chord, axis=1)[:, None] - np.outer(T, [0, 0, 1.0])
    EI, EA = frame.bending_stiffness, frame.modulus * frame.area
    towers = pulley_towers(g, frame)
    nominal = g.anchor_points()
    for k in range(12):
        on = np.flatnonzero(towers == towers[k])
        z = nominal[k, 2]
        expected = [sum(_cantilever(F[j, i], nominal[j, 2], z, EI) for j in on) for i in (0, 1)]
        expected.append(sum(F[j, 2] * min(nominal[j, 2], z) for j in on) / EA)
        np.testing.assert_allclose(a[k] - nominal[k], expected, rtol=1e-6, atol=1e-12)
    # the loop: the plant on the moved pulleys, the controller's side on the nominal ones
    loop = build_closed_loop(scenario)
    assert np.array_equal(loop.plant.geometry.anchor_points(), a)
    x = np.r_[p, np.zeros(9)]
    np.testing.assert_array_equal(loop.allocator.jacobian(x), g.jacobian(p))
    assert 1e-3 < np.abs(a - nominal).max() < 0.2


def test_an_infinitely_stiff_frame_keeps_todays_pulleys_bit_for_bit():
    scenario = dataclasses.replace(load_scenario(CIRCLE), frame=FrameConfig(modulus=np.inf))
    r = resolve(scenario)
    assert r.plant_geometry is scenario.geometry and r.frame_iterations == 0
    assert build_closed_loop(scenario).plant.geometry.anchor_points().tobytes() == \
        scenario.geometry.anchor_points().tobytes()
