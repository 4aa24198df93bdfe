"""The scenario's sensing and faults sections: the encoders, load cells and pose tracker
(`sensors`), the state estimator (`estimator`) and the injected cable faults (`faults`).

(No `from __future__ import annotations`: see `c4drake.scenario.schema`.)
"""

import dataclasses
from typing import List, Optional, Union

from c4drake.model.cables import FAULT_KINDS, SENSOR_DRIFT
from c4drake.errors import InputError
from c4drake.validation import finite_number, one_of, positive_number, vector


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


@dataclasses.dataclass
class SensorsConfig:
    """What the robot measures: `encoders`, `load_cells`, `pose_sensor`."""

    encoders: EncoderConfig = dataclasses.field(default_factory=EncoderConfig)
    load_cells: LoadCellConfig = dataclasses.field(default_factory=LoadCellConfig)
    pose_sensor: PoseSensorConfig = dataclasses.field(default_factory=PoseSensorConfig)

    def validate(self, num_cables: int) -> None:
        for name, kind in (("encoders", EncoderConfig), ("load_cells", LoadCellConfig),
                           ("pose_sensor", PoseSensorConfig)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"sensors.{name} = {getattr(self, name)!r}: must be a "
                                 f"{kind.__name__}")
        self.encoders.validate()
        self.load_cells.validate(num_cables)
        self.pose_sensor.validate()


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
