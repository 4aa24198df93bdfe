"""SaggingAllocator: the closed loop's allocation with cables that sag, from a scenario."""

import numpy as np
import pytest

from c4drake.build import make_allocator
from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.rigid_body import rotation_matrix
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.scenario import load_scenario
from c4drake.systems.sagging_allocator import SaggingAllocator

SCENARIO = """
geometry: {lower_pulley_heights: [3.0, 3.0, 3.0, 3.0]}
plant: {model: catenary}
allocator: {t_min: 100.0, t_max: 10000.0, cables: catenary}
"""


@pytest.fixture
def scenario_path(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO)
    return path


def outputs(allocator, x, w):
    context = allocator.CreateDefaultContext()
    allocator.GetInputPort("ee_state").FixValue(context, x)
    allocator.GetInputPort("desired_wrench").FixValue(context, w)
    if allocator.period > 0:
        allocator.ExecuteInitializationEvents(context)
    return [allocator.GetOutputPort(name).Eval(context) for name in
            ("cable_tensions", "actuator_torques", "allocation_status")]


@pytest.mark.parametrize("period", [0.0, 0.01])
def test_allocation_is_the_sagging_equilibrium(scenario_path, period):
    """At a rotated pose and a wrench other than the weight, the pulley tensions are
    `sagging_equilibrium`'s, its cables' forces supply w to 1e-6 N (N·m), τ = r T."""
    scenario = load_scenario(scenario_path, f"{{controller: {{period: {period}}}}}")
    allocator = make_allocator(scenario)
    assert isinstance(allocator, SaggingAllocator) and allocator.period == period
    rope = scenario.plant.cable.catenary()
    x = np.r_[4.0, -3.0, 12.0, 0.02, -0.015, 0.03, np.zeros(6)]
    w = required_wrench(PAPER_MASS) + [30.0, -20.0, 50.0, 10.0, -5.0, 8.0]
    tensions, torques, status = outputs(allocator, x, w)
    equilibrium = allocator.equilibrium(x, w)
    assert status[0] == 0.0 and equilibrium.ok
    np.testing.assert_allclose(tensions, equilibrium.pulley_tensions, rtol=1e-12)
    np.testing.assert_allclose(torques, scenario.plant.reel_radius * tensions, rtol=1e-15)
    geometry = scenario.geometry
    R = rotation_matrix(x[3:6])
    start = geometry.attachment_points(x[:3], R)
    s = rope.solve(start, geometry.anchor_points(), equilibrium.unstretched_lengths)
    np.testing.assert_allclose(s.tension_at_end, tensions, rtol=1e-8)
    F = s.force_on_start
    supplied = np.r_[F.sum(axis=0), np.cross(start - x[:3], F).sum(axis=0)]
    np.testing.assert_allclose(supplied, w, rtol=0, atol=1e-6)
    assert np.all(tensions >= 100.0 - 1e-9)


def test_infeasible_wrench_is_reported(scenario_path):
    geometry = C4Geometry(lower_pulley_heights=[3.0] * 4)
    rope = load_scenario(scenario_path).plant.cable.catenary()
    allocator = SaggingAllocator(geometry, rope, 100.0, 400.0)
    tensions, _, status = outputs(allocator, np.r_[15.0, 0.0, 5.0, np.zeros(9)],
                                  required_wrench(PAPER_MASS) * 20)
    assert status[0] == 3.0 and np.all((tensions >= 100.0) & (tensions <= 400.0))
    assert not sagging_equilibrium(geometry, [15.0, 0.0, 5.0], rope,
                                   required_wrench(PAPER_MASS) * 20, 100.0, 400.0).ok


def test_bad_scenario_fields(scenario_path):
    with pytest.raises(InputError, match="allocator.cables = 'sagging': must be one of"):
        load_scenario(scenario_path, "{allocator: {cables: sagging}}")
    with pytest.raises(InputError, match="plant.num_segments = 1: must be an integer ≥ 2"):
        load_scenario(scenario_path, "{plant: {num_segments: 1}}")
    with pytest.raises(InputError, match="plant.actuation = 'tensions': the catenary plant"):
        load_scenario(scenario_path, "{plant: {actuation: tensions}}")


def test_the_closed_loop_linearisation_refuses_cables_that_sag(scenario_path):
    from c4drake.studies.linearization import closed_loop_poles
    with pytest.raises(InputError, match="plant.model = 'lumped_mass': the closed-loop "
                                         "linearisation takes rigid or elastic cables"):
        closed_loop_poles(load_scenario(scenario_path, "{plant: {model: lumped_mass}}"),
                          (15.0, 0.0, 5.0))
