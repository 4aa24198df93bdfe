"""The true robot differs from the model (`plant.deviations`, issue 30 item 4): applied to the
plant side only at resolve time (`c4drake.scenario.deviations`), the controller's side and the
estimator on the nominal model; zero deviations change nothing, bit for bit."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4drake.build import build_closed_loop, make_encoders, set_start_state
from c4drake.errors import InputError
from c4drake.model.deviations import DeviatedC4Geometry, deviated_geometry
from c4drake.model.geometry import C4Geometry
from c4drake.model.sensing import drum_readings, encoder_resolution, quantized_lengths
from c4drake.run.simulation import simulate
from c4drake.scenario import load_scenario
from c4drake.scenario.deviations import (DeviationsConfig, DeviationSpread, draw_deviations,
                                         true_scenario)
from c4drake.scenario.resolve import resolve

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
OFFSET = [0.01, -0.02, 0.005]


def _offsets(k=3, row=OFFSET, m=12):
    rows = np.zeros((m, 3))
    rows[k] = row
    return rows.tolist()


def _with(scenario, **deviations):
    return dataclasses.replace(scenario, plant=dataclasses.replace(
        scenario.plant, deviations=DeviationsConfig(**deviations)))


def _signals(result):
    arrays = [result.t, result.position, result.orientation, result.velocity, result.tensions,
              result.applied_tensions, *result.signals.values()]
    return arrays + ([] if result.motor_torques is None else [result.motor_torques])


@pytest.mark.parametrize("name", ["paper_circle", "realistic_circle_z3"])
def test_zero_deviations_give_bit_identical_runs(name):
    s = load_scenario(DIAGRAMS / f"{name}.yaml", "{duration: 0.2}")
    zeros = _with(s, anchor_offsets=np.zeros((12, 3)).tolist(),
                  attachment_offsets=np.zeros((12, 3)).tolist(), drum_radius_scales=[1.0] * 12,
                  encoder_offsets=[0.0], axial_stiffness_scale=1.0, weight_scale=1.0,
                  mass_scale=1.0, cg_error=[0.0, 0.0, 0.0], pulley_radii=[0.0])
    assert zeros.plant.deviations.is_nominal() and true_scenario(zeros) is zeros
    a, b = simulate(s), simulate(zeros)
    assert len(a.t) == 21
    for x, y in zip(_signals(a), _signals(b), strict=True):
        np.testing.assert_array_equal(x, y)


def test_the_deviated_readings_with_nothing_deviated_are_the_encoders_readings():
    home = np.linspace(20.0, 40.0, 12)
    lengths = home + np.random.default_rng(3).uniform(-2.0, 2.0, 12)
    delta = encoder_resolution(0.1, 4096)
    np.testing.assert_array_equal(drum_readings(lengths, home, home, delta, 1.0, 0.0),
                                  quantized_lengths(lengths, home, delta))


def test_an_anchor_offset_moves_the_plants_anchor_by_exactly_that_and_not_the_controllers():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml")
    deviated = _with(s, anchor_offsets=_offsets(), mass_scale=1.05, cg_error=[0.0, 0.0, 0.01])
    deviated.validate()
    r = resolve(deviated)
    nominal = s.geometry.anchor_points()
    moved = nominal.copy()
    moved[3] += OFFSET
    np.testing.assert_array_equal(r.plant.geometry.anchor_points(), moved)
    np.testing.assert_array_equal(r.controller_model.geometry.anchor_points(), nominal)
    np.testing.assert_array_equal(r.geometry.anchor_points(), nominal)
    assert r.plant.mass == s.plant.mass * 1.05 and r.controller_model.mass == s.plant.mass
    np.testing.assert_array_equal(r.plant.cg_offset, [0.0, 0.0, 0.01])
    np.testing.assert_array_equal(r.controller_model.cg_offset, [0.0, 0.0, 0.0])
    # the built plant's cable lengths are the true geometry's; the allocator's J the nominal's
    loop = build_closed_loop(deviated)
    context = loop.diagram.CreateDefaultContext()
    set_start_state(loop, deviated, context)
    p = deviated.start_position()
    plant_lengths = loop.plant.GetOutputPort("cable_lengths").Eval(
        loop.plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(plant_lengths, r.plant.geometry.cable_lengths(p), rtol=0,
                               atol=1e-12)
    assert abs(plant_lengths[3] - s.geometry.cable_lengths(p)[3]) > 5e-3
    J = loop.allocator.jacobian(np.r_[p, np.zeros(9)])
    np.testing.assert_allclose(J, s.geometry.jacobian(p), rtol=0, atol=1e-15)
    assert np.abs(J - r.plant.geometry.jacobian(p)).max() > 1e-4


def test_the_scales_reach_the_plants_ropes_only():
    s = load_scenario(DIAGRAMS / "realistic_circle_z3.yaml")
    r = resolve(_with(s, axial_stiffness_scale=0.9, weight_scale=1.1))
    EA, w = s.plant.cable.axial_stiffness(), s.plant.cable.weight()
    assert (r.plant.axial_stiffness, r.plant.weight_per_length) == (EA * 0.9, w * 1.1)
    assert (r.controller_model.axial_stiffness, r.controller_model.weight_per_length) == (EA, w)


def test_the_encoders_read_through_the_drums_and_offsets_from_the_models_home():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml", "{estimator: {source: estimate}}")
    scales = np.linspace(0.998, 1.002, 12)
    offsets = np.linspace(-1e-3, 1e-3, 12)
    deviated = _with(s, anchor_offsets=_offsets(), drum_radius_scales=scales.tolist(),
                     encoder_offsets=offsets.tolist())
    r = resolve(deviated)
    encoders = make_encoders(r)
    p = deviated.start_position()
    true_home = r.plant.geometry.cable_lengths(p)
    model_home = s.geometry.cable_lengths(p)
    context = encoders.CreateDefaultContext()
    moved = r.plant.geometry.cable_lengths(p + [0.5, -0.3, 0.2])
    for lengths in (true_home, moved):
        encoders.GetInputPort("cable_lengths").FixValue(context, lengths)
        encoders.ExecuteInitializationEvents(context)   # a reading
        read = encoders.GetOutputPort("measured_lengths").Eval(context)
        delta = encoders.resolution
        expected = model_home + offsets + delta * np.round((lengths - true_home) / scales / delta)
        np.testing.assert_allclose(read, expected, rtol=0, atol=1e-12)
    assert np.abs(read - moved).max() > 1e-3            # the drums' error on a 1 m move
    assert build_closed_loop(deviated).diagram.HasSubsystemNamed("drums")    # τ = r_k T
    tensions = dataclasses.replace(deviated, plant=dataclasses.replace(deviated.plant,
                                                                       actuation="tensions"))
    assert not build_closed_loop(tensions).diagram.HasSubsystemNamed("drums")
    drums = _with(load_scenario(DIAGRAMS / "realistic_circle_z3.yaml", "{duration: 0.05}"),
                  drum_radius_scales=scales.tolist())
    gain = build_closed_loop(drums).diagram.GetSubsystemByName("drums")
    gain_context = gain.CreateDefaultContext()
    gain.get_input_port().FixValue(gain_context, np.ones(12))
    np.testing.assert_array_equal(gain.get_output_port().Eval(gain_context), 1.0 / scales)


def test_a_deviated_plant_tracks_differently():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml", "{duration: 0.2}")
    a = simulate(s)
    b = simulate(_with(s, anchor_offsets=_offsets(row=[0.0, 0.0, 0.01])))
    assert np.abs(a.position - b.position).max() > 1e-7


@pytest.mark.parametrize("deviations, message", [
    ({"anchor_offsets": [[0.0, 0.0, 0.0]] * 11},
     "plant.deviations.anchor_offsets = [[0.0, 0.0, 0.0], "),
    ({"anchor_offsets": _offsets(row=[0.0, 2.0, 0.0])},
     "plant.deviations.anchor_offsets[3] = [0.0, 2.0, 0.0]: must be a 3-vector of finite numbers "
     "within ±1 m (the point's offset from the nominal model)"),
    ({"attachment_offsets": _offsets(k=7, row=[0.0, float("nan"), 0.0])},
     "plant.deviations.attachment_offsets[7] = [0.0, nan, 0.0]: must be a 3-vector"),
    ({"drum_radius_scales": [1.0, 1.0, 3.0] + [1.0] * 9},
     "plant.deviations.drum_radius_scales[2] = 3.0: must lie in [0.5, 2] (1, the true radius "
     "over plant.reel_radius)"),
    ({"encoder_offsets": [0.0] * 5},
     "plant.deviations.encoder_offsets = [0.0, 0.0, 0.0, 0.0, 0.0]: must be 1 or 12 finite "
     "numbers (m)"),
    ({"mass_scale": -1.0}, "plant.deviations.mass_scale = -1.0: must be a positive number"),
    ({"cg_error": [0.0, 0.0, 5.0]}, "plant.deviations.cg_error = [0.0, 0.0, 5.0]: must lie "
     "within ±1 m per axis"),
    ({"pulley_radii": [0.1]}, "plant.deviations.pulley_radii = [0.1]: the plants use point "
     "pulleys"),
])
def test_bad_deviations_name_the_field_the_value_and_what_is_allowed(deviations, message):
    s = _with(load_scenario(DIAGRAMS / "paper_circle.yaml"), **deviations)
    with pytest.raises(InputError) as error:
        s.validate()
    assert str(error.value).startswith(message), str(error.value)


def test_a_scenario_file_sets_them_and_an_unknown_key_is_named():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml",
                      "{plant: {deviations: {encoder_offsets: [0.001], mass_scale: 1.1}}}")
    assert s.plant.deviations.encoder_offsets == [0.001] and s.plant.deviations.mass_scale == 1.1
    with pytest.raises(InputError, match="plant.deviations.anchor_ofsets"):
        load_scenario(DIAGRAMS / "paper_circle.yaml",
                      "{plant: {deviations: {anchor_ofsets: []}}}")


def test_draws_are_seeded_within_their_spreads_and_valid():
    spread = DeviationSpread(mass=0.1, cg=0.05)
    a, b = draw_deviations(12, 7, spread), draw_deviations(12, 7, spread)
    assert a == b and a != draw_deviations(12, 8, spread)
    anchors = np.asarray(a.anchor_offsets)
    assert anchors.shape == (12, 3) and np.abs(anchors).max() <= 0.010
    assert np.abs(anchors).max() > 0.005                 # 36 draws fill the ±10 mm
    assert np.abs(np.asarray(a.drum_radius_scales) - 1.0).max() <= 0.002
    assert np.abs(np.asarray(a.encoder_offsets)).max() <= 0.001
    assert abs(a.mass_scale - 1.0) <= 0.1 and a.axial_stiffness_scale == 1.0
    a.validate(12)
    s = _with(load_scenario(DIAGRAMS / "paper_circle.yaml"), **dataclasses.asdict(a))
    s.validate()
    assert not s.plant.deviations.is_nominal()


def test_the_deviated_geometry_keeps_its_kind_and_offsets():
    g = C4Geometry()
    d = deviated_geometry(g, _offsets())
    assert isinstance(d, DeviatedC4Geometry) and deviated_geometry(g) is g
    lowered = d.with_lower_pulley_heights(10.0)
    np.testing.assert_array_equal(lowered.anchor_points()[3], g.anchor_points()[3] + OFFSET)
    assert lowered.anchor_points()[8, 2] == 10.0
    twice = deviated_geometry(d, _offsets())
    np.testing.assert_allclose(twice.anchor_points()[3] - g.anchor_points()[3],
                               2 * np.asarray(OFFSET), rtol=0, atol=1e-13)   # ulps of 50 m
