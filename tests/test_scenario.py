"""Scenario files: the shipped ones load with the paper's values; mistakes name the field."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import SimulatorConfig

from c4drake.errors import InputError
from c4drake.model.trajectories import CircleTrajectory, ContourWallTrajectory
from c4drake.model.wrench import PAPER_MASS
from c4drake.scenario import Scenario, load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
SHIPPED = sorted(DIAGRAMS.glob("*.yaml"))

#: The paper's controller study (section 3.2): file → (h, z, ω_n).
PAPER = {
    "paper_circle": (0.0, 3.0, 50.0),
    "paper_circle_high_gain": (0.0, 3.0, 250.0),
    "paper_circle_h15_z18": (15.0, 18.0, 50.0),
    "paper_circle_h15_z18_high_gain": (15.0, 18.0, 250.0),
    "paper_circle_h30_z33": (30.0, 33.0, 50.0),
    "paper_circle_h30_z33_high_gain": (30.0, 33.0, 250.0),
}


def test_all_shipped_scenarios_are_there():
    assert {p.stem for p in SHIPPED} == set(PAPER) | {"contour_crafting_wall",
                                                      "paper_circle_ramp_in", "cable_break",
                                                      "sagging_circle", "house_print",
                                                      "lqr_circle_elastic",
                                                      "composite_circle_elastic",
                                                      "realistic_circle_z3", "realistic_circle_z18",
                                                      "realistic_circle_z33", "realistic_wall",
                                                      "house_print_realistic"}


def test_ramp_in_scenario_starts_on_the_path_at_rest():
    s = load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml")
    assert s.initial_position is None and s.trajectory.ramp_time > 0
    p, v, a = s.trajectory.evaluate(0.0)
    np.testing.assert_allclose(s.start_position(), [15.0, 0.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_scenarios(name):
    h, z, omega_n = PAPER[name]
    s = load_scenario(DIAGRAMS / f"{name}.yaml")
    assert s.geometry.lower_pulley_heights == [h] * 4
    assert isinstance(s.trajectory, CircleTrajectory)
    assert s.trajectory.center == [0.0, 0.0, z] and s.trajectory.radius == 15.0
    assert s.trajectory.period == 60.0 and s.trajectory.ramp_time == 0.0
    np.testing.assert_allclose(s.start_position(), [50.0 / 3.0, 0.0, z], rtol=1e-15)
    gains = s.controller.gains()
    np.testing.assert_allclose(gains.kp, omega_n**2)          # eq. 26
    np.testing.assert_allclose(gains.kv, 2.0 * omega_n)       # eq. 27, ζ = 1
    assert s.controller.period == 0.0
    assert np.isclose(s.plant.mass * 9.81, 1000.0)
    assert s.allocator.method == "qp" and s.allocator.t_max == 10_000.0
    assert s.simulation_duration() == 60.0
    assert s.simulator.integration_scheme == "runge_kutta3" and s.simulator.use_error_control


def test_wall_scenario():
    s = load_scenario(DIAGRAMS / "contour_crafting_wall.yaml")
    assert isinstance(s.trajectory, ContourWallTrajectory)
    assert s.controller.period > 0 and s.allocator.t_min > 0
    assert s.simulation_duration() == pytest.approx(s.trajectory.duration())


def test_defaults():
    s = Scenario()
    s.validate()
    assert s.simulator.integration_scheme == "runge_kutta3" and s.simulator.use_error_control
    assert s.plant.mass == PAPER_MASS
    np.testing.assert_allclose(s.plant.inertia_moments(1.0), PAPER_MASS / 6.0)
    assert s.simulation_duration() == s.trajectory.period     # one lap of the circle


def test_override_with_dataclasses_replace():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml")
    faster = dataclasses.replace(s, duration=2.0,
                                 controller=dataclasses.replace(s.controller, omega_n=10.0))
    faster.validate()
    assert faster.simulation_duration() == 2.0
    np.testing.assert_allclose(faster.controller.gains().kp, 100.0)
    assert s.controller.omega_n == 50.0                      # the original is unchanged
    with pytest.raises(InputError, match="controller.period"):
        dataclasses.replace(s, controller=dataclasses.replace(s.controller, period=-1.0)).validate()


def test_explicit_gains_replace_the_natural_frequency_ones(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("controller: {omega_n: 50, zeta: 1, kp: [400, 400, 900], kv_rotation: [7]}\n")
    gains = load_scenario(path).controller.gains()
    assert gains.kp == [400.0, 400.0, 900.0] and gains.kv == [100.0] * 3
    assert gains.kp_rotation == [2500.0] * 3 and gains.kv_rotation == [7.0] * 3


def test_yaml_overrides_text():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml", "{controller: {omega_n: 10}, duration: 1}")
    assert s.controller.omega_n == 10.0 and s.simulation_duration() == 1.0
    assert s.geometry.lower_pulley_heights == [0.0] * 4      # the file's values stay


@pytest.mark.parametrize("text, message", [
    ("plant: {masss: 3}", r"unknown key 'plant\.masss'.*mass, inertia"),
    ("bogus: 1", r"unknown key 'bogus'"),
    ("trajectory: !CircleTrajectory {radius: 3, speed: 1}", r"'trajectory\.speed'"),
    ("simulator: {acuracy: 1e-3}", r"'simulator\.acuracy'.*accuracy"),
    ("trajectory: !Spiral {}", r"trajectory: unknown type tag !Spiral.*!CircleTrajectory"),
    ("plant: {mass: heavy}", r"plant\.mass = 'heavy': must be a number"),
    ("plant: {mass: -1}", r"plant\.mass"),
    ("plant: {cg_offset: [0, 0]}", r"plant\.cg_offset"),
    ("plant: {inertia: [1, 1, 5]}", r"plant\.inertia.*triangle"),
    ("plant: {actuation: volts}", r"plant\.actuation"),
    ("geometry: {lower_pulley_heights: [3, 3, 3]}", r"geometry\.lower_pulley_heights"),
    ("controller: {omega_n: 0}", r"controller\.omega_n"),
    ("controller: {kp: [1, 2]}", r"controller\.kp"),
    ("controller: {kind: pid}", r"controller\.kind = 'pid'.*computed_torque, lqr_scheduled"),
    ("controller: {schedule: {grid: 1}}", r"controller\.schedule\.grid = 1"),
    ("controller: {schedule: {heights: [5, 3]}}", r"controller\.schedule\.heights"),
    ("allocator: {method: pinv}", r"allocator\.method"),
    ("allocator: {method: homogeneous}", r"allocator\.null_vector"),
    ("allocator: {t_min: 100, t_max: 50}", r"allocator\.t_max"),
    ("allocator: {saturation: clip}", r"allocator\.saturation"),
    ("simulator: {integration_scheme: rk45}", r"simulator\.integration_scheme"),
    ("duration: -5", r"duration"),
    ("initial_position: [1, 2]", r"initial_position"),
    ("log_period: -0.1", r"log_period"),
])
def test_mistakes_are_one_input_error_naming_the_field(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    with pytest.raises(InputError, match=message):
        load_scenario(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_scenario(tmp_path / "nope.yaml")


def test_simulator_config_is_pydrakes():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml", "{simulator: {accuracy: 1.0e-7}}")
    assert isinstance(s.simulator, SimulatorConfig) and s.simulator.accuracy == 1e-7


def test_allocator_options_reach_the_method(tmp_path):
    """`allocator.options` carries a method's own options from the file to the method object
    the builder gives the allocator system; a wrong one is one line naming it."""
    from c4drake.model import tensions
    from c4drake.build import make_allocator
    from c4drake.errors import InputError

    @tensions.register
    class Scaled(tensions.ParticularSolution):
        """The particular solution, scaled (a method with one numeric option)."""

        name = "scaled_particular"

        def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, scale=1.0):
            super().__init__(t_min, t_max, num_cables)
            self.scale = scale

    try:
        base = DIAGRAMS / "paper_circle_ramp_in.yaml"
        s = load_scenario(base, "{allocator: {method: scaled_particular, options: {scale: 2.5}}}")
        assert s.allocator.options == {"scale": 2.5}
        assert make_allocator(s).tension_method.scale == 2.5
        for text, message in (
                ("{allocator: {options: {scale: 2.5}}}",
                 "allocator.options.scale = 2.5: not an option of method 'qp'"),
                ("{allocator: {method: scaled_particular, options: {scale: [1, 2]}}}",
                 "allocator.options.scale = [1, 2]: must be a number"),
                ("{allocator: {method: scaled_particular, options: {scale: .nan}}}",
                 "allocator.options.scale = nan: must be a finite number"),
                ("{allocator: {method: homogeneous, options: {null_vector: 5}}}",
                 "allocator.options.null_vector = 5.0: not an option")):
            with pytest.raises(InputError, match=re.escape(message)):
                load_scenario(base, text)
    finally:
        del tensions._REGISTRY["scaled_particular"]
    assert np.isfinite(s.allocator.t_max)
