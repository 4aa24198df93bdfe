"""External pose sensors (issue 30 item 2): the measurement models against independent
computations, the noise's statistics within their sampling error, the latency exact in samples,
the dropouts exactly where a cable or the part blocks the line of sight, and the build (off by
default)."""

import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource

from c4drake.build import build_closed_loop
from c4drake.errors import InputError
from c4drake.model.external_sensing import (ARCSECOND, ImuSensor, Occluders,
                                            SphericalInstrument, gauss_markov_step,
                                            instrument_std, latency_split, prism_error_offset,
                                            segment_box_distance, spherical_measurement,
                                            spherical_point)
from c4drake.model import sight_kernels
from c4drake.model.geometry import C4Geometry
from c4drake.model.interference import segment_distance
from c4drake.printing.planning import Boxes
from c4drake.printing.planning import segment_box_distance as golden_section_distance
from c4drake.run.simulation import simulate
from c4drake.scenario import load_scenario
from c4drake.systems.imu import Imu
from c4drake.systems.laser_tracker import LaserTracker
from c4drake.systems.total_station import TotalStation

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
STATION = np.array([-55.0, 0.0, 10.0])
PRISM = np.array([0.0, 0.0, 0.6])


def _state(p, rpy=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0)):
    return np.concatenate([p, rpy, v, w]).astype(float)


def test_the_spherical_measurement_is_the_spherical_coordinates_by_hand():
    rng = np.random.default_rng(1)
    station = np.array([3.0, -4.0, 1.5])
    d = rng.uniform(1.0, 80.0, 200)
    hz = rng.uniform(-math.pi, math.pi, 200)
    v = rng.uniform(0.05, math.pi - 0.05, 200)
    points = station + d[:, None] * np.column_stack(
        [np.sin(v) * np.cos(hz), np.sin(v) * np.sin(hz), np.cos(v)])
    measured = spherical_measurement(station, points)
    np.testing.assert_allclose(measured, np.column_stack([d, hz, v]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(spherical_point(station, measured), points, rtol=0, atol=1e-12)
    # by hand: a 3-4-5 triangle level with the station, and a point straight above it
    np.testing.assert_allclose(spherical_measurement([1.0, 2.0, 3.0], [4.0, 6.0, 3.0]),
                               [5.0, math.atan2(4.0, 3.0), math.pi / 2], rtol=0, atol=1e-15)
    np.testing.assert_allclose(spherical_measurement([1.0, 2.0, 3.0], [1.0, 2.0, 10.0]),
                               [7.0, 0.0, 0.0], rtol=0, atol=0)


def test_the_noise_figures_are_the_data_sheets():
    # MS60: 1 mm + 1.5 ppm, 1″ (≈ 0.5 mm across the sight at 100 m)
    std = instrument_std(100.0, math.pi / 2, 1e-3, 1.5e-6, ARCSECOND)
    np.testing.assert_allclose(std, [1.15e-3, ARCSECOND, ARCSECOND], rtol=1e-12)
    assert 100.0 * ARCSECOND == pytest.approx(0.485e-3, abs=1e-6)
    # a tracker's transverse noise is across the beam: e_T / d in V, e_T / (d sin V) in Hz
    std = instrument_std(10.0, math.pi / 6, 5e-6, 1.5e-7, 3e-6, 7.5e-6)
    np.testing.assert_allclose(std, [5e-6 + 1.5e-6, 3e-6 + 7.5e-6 / 5.0, 3e-6 + 7.5e-7],
                               rtol=1e-12)


def test_the_readings_noise_has_its_standard_deviation_and_the_bias_its_mean():
    """10 000 readings: each channel's mean within 4 σ/√N of the bias, its standard deviation
    within 4 / √(2N) (2.8 %) of the model's, the channels' correlations within 4 / √N."""
    n = 10_000
    bias = np.array([2e-3, -5e-6, 1e-5])
    instrument = SphericalInstrument(STATION, PRISM, 1e-3, 1.5e-6, ARCSECOND, bias=bias, seed=9)
    x = _state([10.0, 3.0, 5.0])
    truth = spherical_measurement(STATION, x[:3] + PRISM)
    errors = np.array([instrument.reading(x, k)[0] for k in range(n)]) - truth
    std = instrument_std(truth[0], truth[2], 1e-3, 1.5e-6, ARCSECOND)
    assert np.all(np.abs(errors.mean(axis=0) - bias) < 4.0 * std / math.sqrt(n))
    np.testing.assert_allclose(errors.std(axis=0), std, rtol=4.0 / math.sqrt(2 * n))
    assert np.abs(np.corrcoef(errors.T) - np.eye(3)).max() < 4.0 / math.sqrt(n)
    again = SphericalInstrument(STATION, PRISM, 1e-3, 1.5e-6, ARCSECOND, bias=bias, seed=9)
    np.testing.assert_array_equal(again.reading(x, 17)[0], instrument.reading(x, 17)[0])


def test_the_360_prism_error_has_its_size_and_the_facets_period():
    target = np.array([0.0, 0.0, 5.6])
    offsets = [prism_error_offset(STATION, target, yaw, 2e-3)
               for yaw in np.linspace(0.0, math.pi / 3, 7)]
    assert all(np.linalg.norm(o) == pytest.approx(2e-3, rel=1e-12) for o in offsets)
    np.testing.assert_allclose(offsets[0], offsets[-1], rtol=0, atol=1e-15)   # 60° period
    assert offsets[0][2] == 0.0 and np.abs(offsets[0] - offsets[3]).max() > 3e-3
    # at ψ = 0 (the sight along the prism's axis) it lies along the sight, away from it
    np.testing.assert_allclose(offsets[0], [2e-3, 0.0, 0.0], rtol=0, atol=1e-17)


def test_the_exact_segment_box_distance_is_the_planners_golden_section():
    rng = np.random.default_rng(4)
    B = 40
    centres = rng.uniform(-2.0, 2.0, (B, 3))
    angle = rng.uniform(0.0, 2 * math.pi, B)
    axes = np.column_stack([np.cos(angle), np.sin(angle)])
    half = rng.uniform(0.05, 1.0, (B, 3))
    boxes = Boxes(centres, axes, half, np.zeros(B), np.zeros(B))
    for _ in range(30):
        p0, p1 = rng.uniform(-4.0, 4.0, (2, 3))
        np.testing.assert_allclose(segment_box_distance(p0, p1, centres, axes, half),
                                   golden_section_distance(p0[None], p1[None], boxes,
                                                           np.arange(B)),
                                   rtol=0, atol=1e-12)
    # through a box: 0; parallel to a face 0.3 m off it: 0.3
    np.testing.assert_array_equal(segment_box_distance([-3, 0, 0], [3, 0, 0], [[0, 0, 0]],
                                                       [[1, 0]], [[1, 1, 1]]), [0.0])
    np.testing.assert_allclose(segment_box_distance([-3, 0, 1.3], [3, 0, 1.3], [[0, 0, 0]],
                                                    [[1, 0]], [[1, 1, 1]]), [0.3], atol=1e-15)


def test_the_compiled_sight_test_is_the_reference():
    """The kernel (or its Python form without numba) against `segment_distance` on random
    segments, nearly parallel ones, segments sharing an end and points: to 1e-12 m (the
    segments are up to 100 m long; both are closed forms, only rounding differs)."""
    rng = np.random.default_rng(8)
    for case in range(200):
        start, end = rng.uniform(-50.0, 50.0, (2, 3))
        q0, q1 = rng.uniform(-50.0, 50.0, (2, 12, 3))
        if case % 4 == 1:                               # nearly parallel to the sight
            q1 = q0 + (end - start) * rng.uniform(0.2, 2.0) + rng.normal(0, 1e-9, (12, 3))
        elif case % 4 == 2:                             # sharing the sight's end
            q0[:3] = end
        elif case % 4 == 3:                             # a point of a cable
            q1[:2] = q0[:2]
        out = np.empty(12)
        least = sight_kernels.cable_distances(start, end, q0, q1, out)
        reference = segment_distance(start, end, q0, q1)[0]
        np.testing.assert_allclose(out, reference, rtol=0, atol=1e-12)
        assert least == out.min()


def _segment_distances(p0, p1, q0, q1):
    """An independent distance from the segment p0–p1 to the segments q0–q1 (k, 3): the
    distance from p(s) to a segment (the closed form of a point's projection) is convex in s,
    so a golden-section search over s finds the least (to 0.618⁸⁰ ≈ 2e-17 of the segment)."""
    d = q1 - q0

    def f(s):
        point = p0 + s[:, None] * (p1 - p0)
        t = np.clip(((point - q0) * d).sum(axis=1) / (d * d).sum(axis=1), 0.0, 1.0)
        return np.linalg.norm(point - q0 - t[:, None] * d, axis=1)

    golden = (math.sqrt(5.0) - 1.0) / 2.0
    lo, hi = np.zeros(len(q0)), np.ones(len(q0))
    for _ in range(80):
        a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
        left = f(a) <= f(b)
        hi, lo = np.where(left, b, hi), np.where(left, lo, a)
    return np.minimum.reduce([f(lo), f(hi), f(np.zeros(len(q0))), f(np.ones(len(q0)))])


def _run(system, trajectory, times):
    """The system's outputs at `times` on the ee_state of `trajectory`."""
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(trajectory))
    builder.AddSystem(system)
    builder.Connect(source.get_output_port(), system.GetInputPort("ee_state"))
    simulator = Simulator(builder.Build())
    context = system.GetMyContextFromRoot(simulator.get_mutable_context())
    out = []
    for t in times:
        simulator.AdvanceTo(t)
        out.append([system.GetOutputPort(n).Eval(context).copy()
                    for n in ("measurement", "valid", "time_stamp")])
    return out


def _line(start, velocity, duration):
    """A PiecewisePolynomial of ee_state moving at `velocity` from `start` (12 × 2 knots)."""
    a, b = _state(start, v=velocity), _state(np.add(start, np.multiply(velocity, duration)),
                                             v=velocity)
    return PiecewisePolynomial.FirstOrderHold([0.0, duration], np.column_stack([a, b]))


@pytest.mark.parametrize("latency", [0.24, 0.3, 0.0])
def test_the_latency_is_exact_in_samples(latency):
    period = 0.1
    d, r = latency_split(period, latency)
    assert (d, r) == {0.24: (2, pytest.approx(0.04)), 0.3: (3, 0.0), 0.0: (0, 0.0)}[latency]
    instrument = SphericalInstrument(STATION, PRISM, 1e-3, 1.5e-6, ARCSECOND, seed=2)
    trajectory = _line([10.0, 0.0, 5.0], [0.5, 0.2, 0.0], 2.0)
    j = np.arange(4, 12)
    delivered = j * period + latency
    before = _run(TotalStation(instrument, period, latency), trajectory, delivered - 1e-6)
    after = _run(TotalStation(instrument, period, latency), trajectory, delivered + 1e-6)
    for k, b, a in zip(j, before, after):
        taken = k * period
        assert a[2][0] == pytest.approx(taken, abs=1e-12)      # the reading of k Δt …
        assert b[2][0] == pytest.approx(taken - period, abs=1e-12)   # … not there before
        expected, valid = instrument.reading(trajectory.value(taken).ravel(), k)
        np.testing.assert_allclose(a[0], expected, rtol=0, atol=1e-12)
        assert a[1][0] == 1.0 and valid
    if latency > 0.0:
        early = _run(TotalStation(instrument, period, latency), trajectory,
                     [latency - 1e-6])[0]
        assert early[1][0] == 0.0 and early[2][0] == 0.0           # nothing delivered yet


def test_dropouts_are_exactly_where_a_cable_crosses_the_line_of_sight():
    geometry = C4Geometry()
    p0 = np.array([5.0, 3.0, 8.0])
    cable = 9                                      # cable 6 (corner 2)
    attachment = p0 + geometry.body_points()[cable]
    on_cable = attachment + 0.7 * (geometry.anchor_points()[cable] - attachment)
    prism = p0 + PRISM
    station = prism + 1.3 * (on_cable - prism)     # the sight through the cable at p0
    clearance = 0.004 + 0.01
    occluders = Occluders.of(geometry, clearance)
    instrument = SphericalInstrument(station, PRISM, 1e-3, 1.5e-6, ARCSECOND,
                                     occluders=occluders, seed=3)
    period, n = 0.05, 40
    velocity = np.array([0.0, 0.0, 1.0])           # sweeps the cable through the sight
    trajectory = _line(p0 - 20 * period * velocity, velocity, n * period)
    outputs = _run(LaserTracker(instrument, period, 0.0), trajectory,
                   (np.arange(n) + 0.5) * period)
    blocked = []
    for k in range(n):
        p = trajectory.value(k * period).ravel()[:3]
        attachments = p + geometry.body_points()
        distance = _segment_distances(station, p + PRISM, attachments,
                                      geometry.anchor_points()).min()
        assert abs(distance - clearance) > 1e-6, "a sample on the edge: move it"
        blocked.append(distance < clearance)
    valid = [o[1][0] for o in outputs]
    assert 3 <= sum(blocked) <= n - 3                # blocked around p0, clear further off
    assert valid == [0.0 if b else 1.0 for b in blocked]


def test_the_part_blocks_the_line_of_sight_where_a_box_is_on_it():
    geometry = C4Geometry()
    p = np.array([0.0, 0.0, 5.0])
    box = Boxes(np.array([[-20.0, 0.0, 7.0]]), np.array([[1.0, 0.0]]),
                np.array([[0.2, 0.2, 0.3]]), np.zeros(1), np.zeros(1))
    occluders = Occluders.of(geometry, 0.014, box, 0.01)
    ray_height = STATION[2] + (p[2] + PRISM[2] - STATION[2]) * 35.0 / 55.0   # at x = −20
    assert abs(ray_height - 7.0) < 0.3
    assert occluders.blocked(STATION, p + PRISM, p, np.eye(3))
    assert not Occluders.of(geometry, 0.014).blocked(STATION, p + PRISM, p, np.eye(3))


def test_the_imu_reads_gravity_and_the_motion_in_its_own_axes():
    sensor = ImuSensor(0.005, 0.0, 0.0, np.array([0.01, 0.0, 0.0]), np.array([0.0, 0.0, 1e-3]))
    memory = np.zeros(ImuSensor.MEMORY)
    level, valid, memory = sensor.reading(_state([0, 0, 5]), 0, memory)
    np.testing.assert_allclose(level, [0.01, 0.0, 9.81, 0.0, 0.0, 1e-3], rtol=0, atol=1e-15)
    # accelerating at a = (1, 0, 0) for one sample, turned 90° in yaw, turning about z
    x = _state([0, 0, 5], rpy=(0.0, 0.0, math.pi / 2), v=(0.005, 0.0, 0.0), w=(0.0, 0.0, 0.2))
    moving, _, memory = sensor.reading(x, 1, memory)
    np.testing.assert_allclose(moving, [0.01, -1.0, 9.81, 0.0, 0.0, 0.2 + 1e-3], rtol=0,
                               atol=1e-12)
    np.testing.assert_array_equal(memory[:3], x[6:9])


def test_the_imus_white_noise_and_bias_have_their_statistics():
    """10 000 readings at rest: the white noise's standard deviation N / √Δt within
    4 / √(2N) (4 %); a Gauss–Markov bias alone over 20 000 steps of Δt = 5 ms, τ = 0.05 s: its
    samples are correlated, N_eff = N (1 − φ) / (1 + φ) ≈ 1 000 of them independent, so its
    standard deviation within 4 / √(2 N_eff) (9 %) of σ_b and its lag-1 correlation within
    4 / √N_eff of φ = exp(−Δt/τ)."""
    n, period = 10_000, 0.005
    white = ImuSensor(period, 6e-4, 1.4e-4, seed=11)
    memory = np.zeros(ImuSensor.MEMORY)
    readings = []
    for k in range(n):
        values, _, memory = white.reading(_state([0, 0, 5]), k, memory)
        readings.append(values)
    noise = np.array(readings) - [0, 0, 9.81, 0, 0, 0]
    expected = np.r_[np.full(3, 6e-4), np.full(3, 1.4e-4)] / math.sqrt(period)
    np.testing.assert_allclose(noise.std(axis=0), expected, rtol=4.0 / math.sqrt(2 * n))
    tau, sigma = 0.05, 1e-3
    phi = math.exp(-period / tau)
    rng = np.random.default_rng(5)
    beta = [sigma * rng.standard_normal()]
    for w in rng.standard_normal(2 * n - 1):
        beta.append(float(gauss_markov_step(beta[-1], sigma, tau, period, w)))
    beta = np.array(beta)
    effective = 2 * n * (1 - phi) / (1 + phi)
    assert beta.std() == pytest.approx(sigma, rel=4.0 / math.sqrt(2 * effective))
    assert np.corrcoef(beta[:-1], beta[1:])[0, 1] == pytest.approx(
        phi, abs=4.0 / math.sqrt(effective))
    biased = ImuSensor(period, 0.0, 0.0, gyro_stability=1e-4, bias_time=100.0, seed=1)
    memory = np.zeros(ImuSensor.MEMORY)
    first, _, memory = biased.reading(_state([0, 0, 5]), 0, memory)
    second, _, memory = biased.reading(_state([0, 0, 5]), 1, memory)
    # the bias walks by σ_b √(1 − φ²) ≈ 1e-6 rad/s a step: within 5 of those
    assert 0.0 < abs(first[5]) < 5e-4 and abs(second[5] - first[5]) < 5e-6


def test_the_sensors_are_off_by_default_and_log_when_enabled():
    s = load_scenario(DIAGRAMS / "paper_circle.yaml")
    diagram = build_closed_loop(s).diagram
    assert not any(diagram.HasSubsystemNamed(n) for n in ("total_station_0", "laser_tracker_0",
                                                           "imu"))
    s = load_scenario(DIAGRAMS / "paper_circle.yaml",
                      "{duration: 0.3, sensors: {total_station: {enabled: true, positions: "
                      "[[-55, 0, 10], [0, 55, 20]]}, laser_tracker: {enabled: true}, "
                      "imu: {enabled: true}}}")
    result = simulate(s)
    signals = result.signals
    assert signals["total_station"].shape == (31, 10)
    assert signals["laser_tracker"].shape == (31, 5) and signals["imu"].shape == (31, 8)
    last = signals["total_station"][-1]
    assert last[3] == 1.0 and last[4] == pytest.approx(0.3 - 0.24 - 0.06, abs=1e-12)
    station = np.array([-55.0, 0.0, 10.0])
    truth = spherical_measurement(station, result.position[0] + PRISM)   # taken at 0
    assert abs(last[0] - truth[0]) < 0.01                 # 1 mm noise, 2 mm prism
    tracker = signals["laser_tracker"][-1]
    # the log at 0.3 s holds what was delivered before (a publish at t precedes the update at t)
    assert tracker[3] == 1.0 and tracker[4] == pytest.approx(0.298, abs=1e-12)


@pytest.mark.parametrize("system", ["total_station", "imu"])
def test_the_sensors_convert_to_autodiff_with_the_same_readings(system):
    if system == "imu":
        float_system = Imu(ImuSensor(0.005, 6e-4, 1.4e-4, seed=2), 0.01)
    else:
        float_system = TotalStation(SphericalInstrument(STATION, PRISM, 1e-3, 1.5e-6,
                                                        ARCSECOND, seed=2), 0.1, 0.2)
    trajectory = _line([10.0, 0.0, 5.0], [0.5, 0.2, 0.0], 1.0)
    times = [0.45, 0.55]
    a = _run(float_system, trajectory, times)
    b = _run(float_system.ToAutoDiffXd().ToScalarType[float](), trajectory, times)
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("text, message", [
    ("{sensors: {total_station: {positions: [[0, 0, 1], [0, 1]]}}}",
     "sensors.total_station.positions[1] = [0.0, 1.0]: must be 3 finite numbers (m)"),
    ("{sensors: {total_station: {positions: []}}}",
     "sensors.total_station.positions = []: must be a list of one or more [x, y, z]"),
    ("{sensors: {total_station: {latency: -0.1}}}",
     "sensors.total_station.latency = -0.1: must be a finite number ≥ 0 (s)"),
    ("{sensors: {laser_tracker: {period: 0.0}}}",
     "sensors.laser_tracker.period = 0.0: must be a finite number > 0 (s)"),
    ("{sensors: {imu: {dropout_probability: 1.5}}}",
     "sensors.imu.dropout_probability = 1.5: must be a finite number in [0, 1] (1)"),
    ("{sensors: {imu: {bias_time: 0.0}}}",
     "sensors.imu.bias_time = 0.0: must be a positive number (s)"),
    ("{sensors: {laser_tracker: {bias: [0, 0]}}}",
     "sensors.laser_tracker.bias = [0.0, 0.0]: must be 3 finite numbers"),
])
def test_bad_sensor_settings_name_the_field(text, message):
    with pytest.raises(InputError) as error:
        load_scenario(DIAGRAMS / "paper_circle.yaml", text)
    assert message in str(error.value), str(error.value)
