"""Sensors and the state estimator (`c4drake.model.sensing`, `c4drake.systems.winch_encoders`,
`load_cells`, `pose_sensor`, `state_estimator`) and the loop they drive."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.systems.analysis import Simulator

from c4drake import load_scenario, simulate
from c4drake.build import build_closed_loop
from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.sensing import (encoder_resolution, observer_covariance, observer_poles,
                                   quantized_lengths, sample_noise)
from c4drake.scenario import FaultConfig
from c4drake.studies.sensing import estimator_poles, with_estimator
from c4drake.systems.load_cells import LoadCells
from c4drake.systems import state_estimator
from c4drake.systems.pose_sensor import PoseSensor
from c4drake.systems.state_estimator import StateEstimator
from c4drake.systems.winch_encoders import WinchEncoders

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
GEOMETRY = C4Geometry()


def test_quantised_lengths_are_within_half_a_count_and_keep_the_derivative():
    resolution = encoder_resolution(0.1, 4096)
    assert resolution == pytest.approx(2 * np.pi * 0.1 / 4096, rel=1e-15)
    home = GEOMETRY.cable_lengths(np.array([0.0, 0.0, 10.0]))
    rng = np.random.default_rng(0)
    lengths = home + rng.uniform(-2.0, 2.0, 12)
    read = quantized_lengths(lengths, home, resolution)
    assert np.abs(read - lengths).max() <= resolution / 2 + 1e-12
    counts = (read - home) / resolution
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    ad = quantized_lengths(InitializeAutoDiff(lengths).reshape(-1), home, resolution)
    np.testing.assert_array_equal(ExtractValue(ad).ravel(), read)
    np.testing.assert_array_equal(ExtractGradient(ad), np.eye(12))


def test_noise_is_a_pure_function_of_seed_and_sample():
    np.testing.assert_array_equal(sample_noise(3, 17, 0.5, 12), sample_noise(3, 17, 0.5, 12))
    assert not np.array_equal(sample_noise(3, 17, 0.5, 12), sample_noise(3, 18, 0.5, 12))
    draws = np.concatenate([sample_noise(1, k, 2.0, 12) for k in range(500)])
    assert abs(draws.std() - 2.0) < 0.1 and abs(draws.mean()) < 0.15


def _fixed(system, name, value):
    context = system.CreateDefaultContext()
    system.GetInputPort(name).FixValue(context, value)
    return context


def test_sampled_encoders_hold_between_readings_and_read_noise():
    home = GEOMETRY.cable_lengths(np.array([0.0, 0.0, 10.0]))
    encoders = WinchEncoders(home, 0.1, 4096, period=0.01, noise=1e-3, seed=4)
    context = _fixed(encoders, "cable_lengths", home + 0.05)
    simulator = Simulator(encoders, context)
    simulator.Initialize()
    first = encoders.GetOutputPort("measured_lengths").Eval(context).copy()
    simulator.AdvanceTo(0.005)
    np.testing.assert_array_equal(encoders.GetOutputPort("measured_lengths").Eval(context), first)
    simulator.AdvanceTo(0.015)
    second = encoders.GetOutputPort("measured_lengths").Eval(context)
    assert not np.array_equal(second, first)
    assert np.abs(second - (home + 0.05)).max() < 5e-3
    angles = encoders.GetOutputPort("winch_angles").Eval(context)
    np.testing.assert_allclose(angles, (second - home) / 0.1, rtol=1e-12)


def test_continuous_encoders_cannot_have_noise():
    with pytest.raises(InputError, match="sensors.encoders.noise"):
        WinchEncoders(np.ones(12), 0.1, 4096, period=0.0, noise=1e-4)


def test_load_cells_read_bias_and_noise_at_their_rate():
    cells = LoadCells(12, period=0.001, noise=5.0, bias=[2.0] * 12, seed=9)
    tensions = np.linspace(100.0, 1200.0, 12)
    context = _fixed(cells, "tensions", tensions)
    simulator = Simulator(cells, context)
    readings = []
    for k in range(300):
        simulator.AdvanceTo(k * 0.001)
        readings.append(cells.GetOutputPort("measured_tensions").Eval(context).copy())
    error = np.array(readings) - tensions
    assert abs(error.mean() - 2.0) < 0.3 and abs(error.std() - 5.0) < 0.3


def test_pose_sensor_measures_at_its_rate_with_noise():
    sensor = PoseSensor(period=0.1, position_noise=1e-3, orientation_noise=2e-3, seed=5)
    state = np.r_[1.0, 2.0, 3.0, 0.01, 0.02, 0.03, np.zeros(6)]
    context = _fixed(sensor, "ee_state", state)
    simulator = Simulator(sensor, context)
    poses = []
    for k in range(400):
        simulator.AdvanceTo(0.1 * k + 0.05)
        poses.append(sensor.GetOutputPort("measured_pose").Eval(context).copy())
    error = np.array(poses) - state[:6]
    np.testing.assert_allclose(error.std(axis=0), [1e-3] * 3 + [2e-3] * 3, rtol=0.12)


def test_observer_covariance_solves_the_lyapunov_equation():
    from scipy.linalg import solve_continuous_lyapunov

    omega, zeta, r, q = 150.0, 0.8, 1e-9, 4e-3
    l1, l2 = 2 * zeta * omega, omega**2
    A = np.array([[-l1, 1.0], [-l2, 0.0]])
    Q = r * np.outer([l1, l2], [l1, l2]) + q * np.diag([0.0, 1.0])
    np.testing.assert_allclose(observer_covariance(omega, zeta, r, q),
                               solve_continuous_lyapunov(A, -Q), rtol=1e-10)
    np.testing.assert_allclose(np.sort(observer_poles(100.0, 1.0).real), [-100.0, -100.0])


def test_the_true_state_stays_the_default():
    scenario = load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml")
    assert scenario.estimator.source == "true_state"
    loop = build_closed_loop(scenario)
    names = {loop.diagram.GetSystems()[i].get_name() for i in range(len(loop.diagram.GetSystems()))}
    assert names.isdisjoint({"winch_encoders", "state_estimator", "load_cells", "pose_sensor"})
    assert loop.estimator is None


@pytest.mark.parametrize("text, field", [
    ("{estimator: {source: encoders}}", "estimator.source"),
    ("{estimator: {source: estimate}, plant: {model: lumped_mass}}", "estimator.source"),
    ("{sensors: {encoders: {period: 0.0, noise: 1.0e-4}}}", "sensors.encoders.noise"),
    ("{sensors: {encoders: {counts_per_turn: 0}}}", "sensors.encoders.counts_per_turn"),
    ("{sensors: {load_cells: {bias: [1, 2]}}}", "sensors.load_cells.bias"),
    ("{estimator: {bandwidth: -3}}", "estimator.bandwidth")])
def test_bad_sensing_settings_name_the_field(text, field):
    with pytest.raises(InputError, match=field.replace(".", r"\.")):
        load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml", text=text)


def quantisation_bound(geometry, positions, resolution) -> float:
    """The largest position error forward kinematics can make from length errors of at most
    half a count: per axis Σ_k |G_ik| Δ/2 with G the pseudo-inverse of −Jᵀ (translation
    rows), combined over the axes, maxed over `positions` — from the structure matrix alone."""
    worst = 0.0
    for p in positions:
        G = np.linalg.pinv(-geometry.jacobian(p).T)[:3]
        worst = max(worst, float(np.linalg.norm(np.abs(G).sum(axis=1) * resolution / 2)))
    return worst


def test_estimator_in_the_loop_is_bounded_by_the_quantisation():
    """The paper's circle started on the path with the ramp-in, encoders of 1024 counts a turn
    (0.61 mm of cable a count) read at 1 kHz, no noise: 3 s of the ramp-in."""
    base = load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml", duration=3.0,
                         text="{simulator: {use_error_control: false, max_step_size: 0.001}}")
    scenario = with_estimator(base, counts_per_turn=1024)
    result = simulate(scenario)
    assert result.status_counts()["ok"] == len(result.t)
    bound = quantisation_bound(scenario.geometry, result.desired_position[::20],
                               scenario.encoder_resolution())
    true_state = simulate(base)
    error = np.linalg.norm(result.position_error(), axis=1).max()
    assert np.linalg.norm(true_state.position_error(), axis=1).max() < 1e-6
    assert error <= bound
    estimate = result.signals["estimated_state"]
    assert np.linalg.norm(estimate[:, :3] - result.position, axis=1).max() <= bound
    assert error > 1e-3 * bound                      # the quantisation is felt: not the true state


def test_sampling_alone_costs_next_to_nothing():
    """With a resolution far below a micrometre the sampled (1 kHz) loop tracks as the true
    state does: the estimator compares each reading with the estimate at its time."""
    base = load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml", duration=2.0,
                         text="{simulator: {use_error_control: false, max_step_size: 0.001}}")
    result = simulate(with_estimator(base, counts_per_turn=1e12))
    assert np.linalg.norm(result.position_error(), axis=1).max() < 1e-6


@pytest.mark.parametrize("name, position", [
    ("paper_circle.yaml", (50 / 3, 0.0, 3.0)),
    ("paper_circle_h15_z18.yaml", (50 / 3, 0.0, 18.0)),
    ("paper_circle_h30_z33.yaml", (50 / 3, 0.0, 33.0))])
def test_linearised_loop_with_the_estimator_has_controller_and_observer_poles(name, position):
    """At the paper's three layers: 24 poles, twelve at the computed-torque design −ω_n (the
    exact model), twelve near the observer's −ω_f (moved a little: the allocator works with the
    estimated pose, which couples the estimate's error into the plant)."""
    scenario = load_scenario(DIAGRAMS / name)
    poles = estimator_poles(scenario, position)
    omega_n, omega_f = scenario.controller.omega_n, scenario.estimator.bandwidth
    assert len(poles) == 24 and poles.real.max() < 0
    controller = np.abs(poles + omega_n) < 1e-3 * omega_n
    assert controller.sum() == 12
    np.testing.assert_allclose(np.abs(poles[~controller]), omega_f, rtol=0.05)


def test_load_cells_see_the_drifting_cell_fault():
    scenario = load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml", duration=0.5,
                             text="{sensors: {load_cells: {enabled: true, period: 0.01}}}")
    scenario = dataclasses.replace(scenario, faults=[FaultConfig("sensor_drift", "5", 0.1,
                                                                 50.0, 0.0)])
    result = simulate(scenario)
    cells = result.signals["load_cell_tensions"]
    late = result.t > 0.2
    difference = (cells - result.applied_tensions)[late]   # held 10 ms: the tensions move by < 1 N
    np.testing.assert_allclose(difference[:, 8], 50.0, atol=1.0)
    np.testing.assert_allclose(np.delete(difference, 8, axis=1), 0.0, atol=1.0)


def test_quantisation_deviation_is_the_observer_covariance_of_white_quantisation_noise():
    from scipy.linalg import solve_continuous_lyapunov

    from c4drake.model.kinematics import length_sensitivity
    from c4drake.studies.sensing import quantisation_deviation

    scenario = with_estimator(load_scenario(DIAGRAMS / "paper_circle_ramp_in.yaml"),
                              counts_per_turn=2048)
    p = np.array([15.0, 0.0, 3.0])
    sigma = quantisation_deviation(scenario, p)
    G = length_sensitivity(scenario.geometry, p)[:3]
    r = ((G**2).sum(axis=1) * scenario.encoder_resolution() ** 2 / 12
         * scenario.sensors.encoders.period)
    omega, zeta = scenario.estimator.bandwidth, scenario.estimator.damping
    l1, l2 = 2 * zeta * omega, omega**2
    A = np.array([[-l1, 1.0], [-l2, 0.0]])
    expected = [np.sqrt(solve_continuous_lyapunov(A, -ri * np.outer([l1, l2], [l1, l2]))[0, 0])
                for ri in r]
    np.testing.assert_allclose(sigma, expected, rtol=1e-10)
    finer = with_estimator(scenario, counts_per_turn=8192)
    np.testing.assert_allclose(quantisation_deviation(finer, p), sigma / 4, rtol=1e-12)


def _derivatives(estimator, context, monkeypatch, compiled):
    monkeypatch.setattr(state_estimator, "ENABLED", compiled)
    derivatives = estimator.AllocateTimeDerivatives()
    estimator.CalcTimeDerivatives(context, derivatives)
    return derivatives.CopyToVector()


@pytest.mark.parametrize("cg_offset", [(0.0, 0.0, 0.0), (0.02, -0.01, 0.05)])
def test_compiled_observer_is_the_float_path(cg_offset, monkeypatch):
    """`observer_kernels.observer_derivatives` against `StateEstimator`'s float path, with a
    reading 3 ms old that fits a pose and one that fits none, and Drake's error at gimbal lock
    from both."""
    rng = np.random.default_rng(8)
    estimator = StateEstimator(GEOMETRY, 101.9, [12.0, 14.0, 20.0], cg_offset, 20.0, 0.9, 1e-6,
                               0.01)
    p = np.array([2.0, -3.0, 8.0])
    for lengths, fits in ((GEOMETRY.cable_lengths(p), True), (np.full(12, 0.1), False)):
        context = _fixed(estimator, "measured_lengths", lengths)
        estimator.GetInputPort("desired_wrench").FixValue(
            context, [5.0, -3.0, 1000.0, 2.0, 1.0, -0.5])
        x = np.concatenate([p + 1e-3 * rng.normal(size=3), 0.05 * rng.normal(size=3),
                            0.1 * rng.normal(size=6)])
        estimator.SetEstimate(context, x)
        context.SetDiscreteState(0, [0.004])
        context.SetTime(0.007)
        status = estimator.GetOutputPort("kinematics_status").Eval(context)[0]
        assert (status in (0.0, 1.0)) == fits           # ok or slack: the pose fits
        compiled = _derivatives(estimator, context, monkeypatch, True)
        reference = _derivatives(estimator, context, monkeypatch, False)
        np.testing.assert_allclose(compiled, reference, rtol=1e-13, atol=1e-12)
    estimator.SetEstimate(context, np.concatenate([p, [0.0, np.pi / 2, 0.0], np.ones(6)]))
    for compiled in (True, False):
        with pytest.raises(RuntimeError, match="gimbal"):
            _derivatives(estimator, context, monkeypatch, compiled)
