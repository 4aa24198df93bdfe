"""The scenario's sensing and faults sections: the encoders, load cells and pose tracker
(`sensors`), the external pose sensors — total stations, laser trackers, an IMU — with their
sources (`sensors.total_station`, `laser_tracker`, `imu`), the state estimator (`estimator`)
and the injected cable faults (`faults`).

(No `from __future__ import annotations`: see `c4drake.scenario.schema`.)
"""

import dataclasses
from typing import List, Optional, Union

from c4drake.model.cables import FAULT_KINDS, SENSOR_DRIFT
from c4drake.errors import InputError
from c4drake.model.external_sensing import ARCSECOND
from c4drake.validation import finite_number, one_of, positive_number, vector, vector3


#: Where the controller's state comes from (`estimator.source`).
ESTIMATOR_SOURCES = ("true_state", "estimate")


@dataclasses.dataclass
class EncoderConfig:
    """Winch encoders (`WinchEncoders`): `counts_per_turn` N (the reel's radius is
    `plant.reel_radius`, so one count is Δ = 2π r / N of cable), read every `period` s (0:
    continuously), with a length noise of standard deviation `noise` (m; needs `period` > 0),
    seeded `seed`. The default, 4096 counts (12 bits) on a 0.1 m reel, resolves 0.15 mm."""

    counts_per_turn: float = 4096.0
    period: float = 0.001
    noise: float = 0.0
    seed: int = 0

    def validate(self) -> None:
        positive_number(self.counts_per_turn, "sensors.encoders.counts_per_turn", "counts")
        finite_number(self.period, "sensors.encoders.period", "s; 0 reads continuously", 0.0)
        finite_number(self.noise, "sensors.encoders.noise", "m", 0.0)
        if self.noise > 0.0 and self.period == 0.0:
            raise InputError(f"sensors.encoders.noise = {self.noise!r}: needs sampled encoders "
                             "(sensors.encoders.period > 0)")


@dataclasses.dataclass
class LoadCellConfig:
    """Load cells at the pulleys (`LoadCells`), `enabled` or not: read every `period` s with a
    `bias` (N, 1 or 12 values) and a Gaussian `noise` (N, standard deviation), seeded `seed`;
    a `sensor_drift` fault's drift adds to what they read."""

    enabled: bool = False
    period: float = 0.001
    noise: float = 0.0
    bias: List[float] = dataclasses.field(default_factory=lambda: [0.0])
    seed: int = 1

    def validate(self, num_cables: int) -> None:
        finite_number(self.period, "sensors.load_cells.period", "s", 0.0, strict=True)
        finite_number(self.noise, "sensors.load_cells.noise", "N", 0.0)
        vector(self.bias, "sensors.load_cells.bias", num_cables, "N")


@dataclasses.dataclass
class PoseSensorConfig:
    """An external pose sensor (`PoseSensor`, a laser tracker say), `enabled` or not: the pose
    every `period` s with Gaussian noise `position_noise` (m) and `orientation_noise` (rad),
    seeded `seed`. The defaults: 10 Hz, 0.1 mm and 0.1 mrad."""

    enabled: bool = False
    period: float = 0.1
    position_noise: float = 1.0e-4
    orientation_noise: float = 1.0e-4
    seed: int = 2

    def validate(self) -> None:
        finite_number(self.period, "sensors.pose_sensor.period", "s", 0.0, strict=True)
        finite_number(self.position_noise, "sensors.pose_sensor.position_noise", "m", 0.0)
        finite_number(self.orientation_noise, "sensors.pose_sensor.orientation_noise", "rad",
                      0.0)


def _positions(value, field: str) -> list:
    """One or more 3-vectors (m): where each instrument stands in the frame."""
    if not isinstance(value, (list, tuple)) or not value:
        raise InputError(f"{field} = {value!r}: must be a list of one or more [x, y, z] "
                         "positions (m, the frame's base frame)")
    return [vector3(row, f"{field}[{k}]") for k, row in enumerate(value)]


def _sampling(config, where: str) -> None:
    """The fields every external sensor has: period, latency, dropout probability."""
    finite_number(config.period, f"{where}.period", "s", 0.0, strict=True)
    finite_number(config.latency, f"{where}.latency", "s", 0.0)
    finite_number(config.dropout_probability, f"{where}.dropout_probability", "1", 0.0,
                  maximum=1.0)
    if not isinstance(config.enabled, bool):
        raise InputError(f"{where}.enabled = {config.enabled!r}: must be true or false")


def _instrument(config, where: str, target: str) -> None:
    """The fields a total station and a laser tracker share."""
    _sampling(config, where)
    _positions(config.positions, f"{where}.positions")
    vector3(getattr(config, target), f"{where}.{target}")
    vector(config.bias, f"{where}.bias", 3, "m, rad, rad: distance, Hz, V", broadcast=False)
    for name, unit in (("range_noise", "m"), ("range_ppm", "1: 1.5e-6 for 1.5 ppm"),
                       ("angle_noise", "rad"), ("margin", "m")):
        finite_number(getattr(config, name), f"{where}.{name}", unit, 0.0)


@dataclasses.dataclass
class TotalStationConfig:
    """Robotic total stations tracking a 360° prism on the end-effector (`TotalStation`, one per
    entry of `positions`, the instruments' centres in the frame, m), `enabled` or not. The
    defaults are a Leica Nova MS60-class instrument (the data sheet's figures as standard
    deviations, ISO 17123-3/-4): distance `range_noise` 1 mm + `range_ppm` 1.5 ppm, angles
    `angle_noise` 1″ (0.5 mm at 100 m); a reading every `period` 0.1 s (10 Hz; 10–20 Hz in
    tracking); `latency` 0.24 s, the delay Zhu, Nan & Zhai measured on the three Leica total
    stations of FAST's scale model (Proc. SPIE 6723, 67234S, 2008, static RMS < 0.4 mm); a
    360° prism at `prism_offset` (m, end-effector frame; on a 0.1 m rod above the 1 m cube, an
    assumption) adding `prism_error` 2 mm (Leica GRZ122's centring accuracy; GRZ4: 5 mm;
    `c4drake.model.external_sensing.prism_error_offset`); a constant `bias` [d, Hz, V] (m, rad,
    rad); readings lost at random with `dropout_probability`, and wherever the line of sight
    passes within a cable's radius plus `margin` (m, the beam's half-width, an assumption) of
    a cable, or within `margin` of the printed part; seeded `seed` (instrument i: `seed` + i).
    The default position, 30 m outside the frame's −x side and 10 m up, an assumption."""

    enabled: bool = False
    positions: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[-55.0, 0.0, 10.0]])
    prism_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.6])
    period: float = 0.1
    latency: float = 0.24
    range_noise: float = 1.0e-3
    range_ppm: float = 1.5e-6
    angle_noise: float = ARCSECOND
    bias: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    prism_error: float = 2.0e-3
    dropout_probability: float = 0.0
    margin: float = 0.01
    seed: int = 3

    def validate(self) -> None:
        _instrument(self, "sensors.total_station", "prism_offset")
        finite_number(self.prism_error, "sensors.total_station.prism_error", "m", 0.0)


@dataclasses.dataclass
class LaserTrackerConfig:
    """Laser trackers following a reflector (an SMR) on the end-effector (`LaserTracker`, one
    per entry of `positions`, m), `enabled` or not. The defaults are a Leica AT960-class
    tracker, its maximum permissible errors (ISO 10360-10) halved as standard deviations (Leica:
    "typical results are half of the MPE values"; AT500 user manual §2.8): the absolute
    distance meter's ±10 µm + 0.3 µm/m as `range_noise` 5 µm + `range_ppm` 0.15 ppm, the
    transverse ±15 µm + 6 µm/m as `transverse_noise` 7.5 µm (m, across the beam) +
    `angle_noise` 3 µrad; a reading every `period` 1 ms (1 kHz) delivered `latency` 1 ms later
    (one sample, an assumption); the reflector at `reflector_offset` (m, end-effector frame); a
    constant `bias` [d, Hz, V]; dropouts at random (`dropout_probability`) and where the beam
    passes within a cable's radius plus `margin` (m, the beam's half-width) of a cable or within
    `margin` of the part; seeded `seed` (+ i). The default position (the −y side, 2 m up) is
    an assumption."""

    enabled: bool = False
    positions: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.0, -40.0, 2.0]])
    reflector_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.6])
    period: float = 0.001
    latency: float = 0.001
    range_noise: float = 5.0e-6
    range_ppm: float = 1.5e-7
    angle_noise: float = 3.0e-6
    transverse_noise: float = 7.5e-6
    bias: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    dropout_probability: float = 0.0
    margin: float = 0.005
    seed: int = 4

    def validate(self) -> None:
        _instrument(self, "sensors.laser_tracker", "reflector_offset")
        finite_number(self.transverse_noise, "sensors.laser_tracker.transverse_noise", "m",
                      0.0)


@dataclasses.dataclass
class ImuConfig:
    """An IMU at the end-effector's centre P, its axes the end-effector's (`Imu`), `enabled` or
    not. The defaults are an industrial MEMS IMU, the Analog Devices ADIS16470 (data sheet,
    Rev. C): gyro noise density `gyro_density` 0.008 °/s/√Hz (1.40e-4 rad/s/√Hz) and in-run
    bias stability `gyro_stability` 8 °/h (3.88e-5 rad/s); accelerometer in-run bias stability
    `accelerometer_stability` 13 µg (1.27e-4 m/s²); the accelerometer's noise density
    `accelerometer_density` 6e-4 m/s²/√Hz (≈ 60 µg/√Hz) is an assumption of that class (the
    data sheet's summary gives none), as are the biases' correlation time `bias_time` 100 s and
    the rate, `period` 5 ms (200 Hz, a decimation of its 2 kHz) with `latency` 0; constant
    turn-on biases `accelerometer_bias` (m/s²) and `gyro_bias` (rad/s); dropouts at random
    (`dropout_probability`); seeded `seed`."""

    enabled: bool = False
    period: float = 0.005
    latency: float = 0.0
    accelerometer_density: float = 6.0e-4
    gyro_density: float = 1.3962634015954637e-4
    accelerometer_stability: float = 1.2748645e-4
    gyro_stability: float = 3.878509448876288e-5
    bias_time: float = 100.0
    accelerometer_bias: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    gyro_bias: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    dropout_probability: float = 0.0
    seed: int = 5

    def validate(self) -> None:
        where = "sensors.imu"
        _sampling(self, where)
        for name, unit in (("accelerometer_density", "m/s²/√Hz"), ("gyro_density", "rad/s/√Hz"),
                           ("accelerometer_stability", "m/s²"), ("gyro_stability", "rad/s")):
            finite_number(getattr(self, name), f"{where}.{name}", unit, 0.0)
        positive_number(self.bias_time, f"{where}.bias_time", "s")
        vector3(self.accelerometer_bias, f"{where}.accelerometer_bias", "m/s²")
        vector3(self.gyro_bias, f"{where}.gyro_bias", "rad/s")


@dataclasses.dataclass
class SensorsConfig:
    """What the robot measures: `encoders`, `load_cells`, `pose_sensor`, and the external
    sensors `total_station`, `laser_tracker`, `imu` (none enabled by default)."""

    encoders: EncoderConfig = dataclasses.field(default_factory=EncoderConfig)
    load_cells: LoadCellConfig = dataclasses.field(default_factory=LoadCellConfig)
    pose_sensor: PoseSensorConfig = dataclasses.field(default_factory=PoseSensorConfig)
    total_station: TotalStationConfig = dataclasses.field(default_factory=TotalStationConfig)
    laser_tracker: LaserTrackerConfig = dataclasses.field(default_factory=LaserTrackerConfig)
    imu: ImuConfig = dataclasses.field(default_factory=ImuConfig)

    def validate(self, num_cables: int) -> None:
        for name, kind in (("encoders", EncoderConfig), ("load_cells", LoadCellConfig),
                           ("pose_sensor", PoseSensorConfig),
                           ("total_station", TotalStationConfig),
                           ("laser_tracker", LaserTrackerConfig), ("imu", ImuConfig)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"sensors.{name} = {getattr(self, name)!r}: must be a "
                                 f"{kind.__name__}")
        self.encoders.validate()
        self.load_cells.validate(num_cables)
        self.pose_sensor.validate()
        self.total_station.validate()
        self.laser_tracker.validate()
        self.imu.validate()


@dataclasses.dataclass
class EstimatorConfig:
    """What the controller and the allocator see: `source` "true_state" (the plant's state, the
    paper's assumption) or "estimate" (`StateEstimator`: forward kinematics of the encoders and
    an observer of bandwidth `bandwidth` ω_f, rad/s, and damping `damping` ζ_f, using the
    controller's model; on the rigid plant the forward kinematics of the cable lengths, on the
    plants with winches (`CableModel.on_winches`), that of the reels' free lengths with the ropes' stretch
    and sag). `tolerance` (m;
    None: one encoder count plus four noise deviations): the largest cable-length residual
    forward kinematics accepts."""

    source: str = "true_state"
    bandwidth: float = 200.0
    damping: float = 1.0
    tolerance: Optional[float] = None
    #: The estimator reads the encoders every `period` s (held in between; None: at the
    #: encoders' period). The cascade's: its forward kinematics with sag costs ≈ 3 ms a reading.
    period: Optional[float] = None

    def validate(self) -> None:
        one_of(self.source, "estimator.source", ESTIMATOR_SOURCES)
        if self.period is not None:
            positive_number(self.period, "estimator.period", "s")
        finite_number(self.bandwidth, "estimator.bandwidth", "rad/s", 0.0, strict=True)
        finite_number(self.damping, "estimator.damping", "1", 0.0, strict=True)
        if self.tolerance is not None:
            positive_number(self.tolerance, "estimator.tolerance", "m")


@dataclasses.dataclass
class FaultConfig:
    """One injected fault (`c4drake.systems.cable_faults.CableFaults`), on cable `cable` (a name
    of the cable order, e.g. "1a" or 5) from `time` (s) on.

    `kind` "cable_break": the cable's tension is zero from `time`; the allocator knows it and
    distributes the wrench over the remaining cables. "winch_stick": the cable's winch is frozen:
    its cable becomes an elastic rope of fixed length (stiffness EA/ℓ of `plant.cable`, tension
    continuous at `time`); the allocator does not know. "sensor_drift": the cable's load cell
    reads `offset` + `rate` (t − `time`) too high (N, N/s); the winch's tension loop closes on
    that reading, so the cable carries that much less than commanded, while the reported
    (measured) tension still matches the command.
    """

    kind: str = "cable_break"
    cable: Union[int, str] = "5"
    time: float = 0.0
    offset: float = 0.0
    rate: float = 0.0

    def validate(self, names, where: str = "faults[0]") -> None:
        one_of(self.kind, f"{where}.kind", FAULT_KINDS)
        if str(self.cable) not in names:
            raise InputError(f"{where}.cable = {self.cable!r}: must be one of {', '.join(names)}")
        finite_number(self.time, f"{where}.time", "s", 0.0)
        finite_number(self.offset, f"{where}.offset", "N")
        finite_number(self.rate, f"{where}.rate", "N/s")
        if self.kind != SENSOR_DRIFT and (self.offset != 0.0 or self.rate != 0.0):
            raise InputError(f"{where}.offset/rate = {self.offset!r}/{self.rate!r}: only a "
                             "sensor_drift fault has them; must be 0")
