"""Scenario files: the YAML schema of one closed-loop simulation (Drake's hardware_sim style).

A scenario is a tree of dataclasses loaded with pydrake's `yaml_load_typed`, which rejects
unknown keys; `load_scenario` turns every loading mistake into one `InputError` naming the field.
Override fields in Python with `dataclasses.replace`, e.g.
`dataclasses.replace(scenario, duration=5.0)`, then call `scenario.validate()`.

(This module deliberately has no `from __future__ import annotations`: `yaml_load_typed` reads
the dataclass field types and does not resolve string annotations.)
"""

import dataclasses
import typing
from pathlib import Path
from typing import List, Optional, Union

import numpy as np
from pydrake.common.yaml import yaml_load, yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from c4drake.errors import InputError
from c4drake.geometry import C4Geometry
from c4drake.statics import PAPER_MASS
from c4drake.systems.cable_plant import inertia_matrix, positive_number, vector3
from c4drake.systems.computed_torque import ControllerGains
from c4drake.systems.tension_allocator import METHODS, SATURATIONS
from c4drake.trajectories import CircleTrajectory, ContourWallTrajectory, WaypointTrajectory

Trajectory = Union[CircleTrajectory, ContourWallTrajectory, WaypointTrajectory]


def _finite(value, field, unit, minimum=None, strict=False):
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = np.nan
    bad = not np.isfinite(number) or (minimum is not None and (
        number <= minimum if strict else number < minimum))
    if bad:
        allowed = "a finite number" if minimum is None else (
            f"a finite number {'>' if strict else '≥'} {minimum}")
        raise InputError(f"{field} = {value!r}: must be {allowed} ({unit})")
    return number


def _vector(value, field, size, unit):
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        v = np.empty(0)
    if v.size == 1 and size > 1:
        v = np.repeat(v, size)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise InputError(f"{field} = {value!r}: must be 1 or {size} finite numbers ({unit})")
    return v


@dataclasses.dataclass
class CableConfig:
    """Elastic steel wire rope on a winch, one per cable (`ElasticCablePlant`).

    Axial stiffness EA = E f π d² / 4 (`modulus` E, the rope's effective modulus on its metallic
    area; `fill_factor` f, metallic over nominal area; `diameter` d); `damping_ratio` ζ_c sets
    each cable's dashpot c_k = 2 ζ_c √(m EA / ℓ_k) (the end-effector mass m on that cable alone);
    `reel_inertia` J_r (kg·m², drum plus motor rotor as seen at the drum). The defaults are an
    8 mm 6×19-class steel wire rope with steel core (IWRC): minimum breaking force ≈ 40 kN
    (API 9A / EN 12385-4 tables), 4× the allocator's 10 kN t_max; E ≈ 100 GPa and f ≈ 0.58
    (metallic area ≈ 0.455 d²) are the usual manufacturers' figures for 6-strand IWRC ropes after
    bedding-in, giving EA ≈ 2.9 MN, 58 kN/m for 50 m of rope; ζ_c = 2 %, the few per cent of
    internal (inter-wire) friction damping of steel ropes; J_r = 0.2 kg·m², a ≈ 10 kg steel drum
    of radius 0.1 m plus a geared motor's rotor. All are assumptions to vary, not measurements.
    """

    diameter: float = 0.008
    modulus: float = 100.0e9
    fill_factor: float = 0.58
    damping_ratio: float = 0.02
    reel_inertia: float = 0.2

    def validate(self) -> None:
        positive_number(self.diameter, "plant.cable.diameter", "m")
        positive_number(self.modulus, "plant.cable.modulus", "Pa")
        fill = _finite(self.fill_factor, "plant.cable.fill_factor", "1", 0.0, strict=True)
        if fill > 1.0:
            raise InputError(f"plant.cable.fill_factor = {self.fill_factor!r}: must be in (0, 1]"
                             " (metallic over nominal cross-section)")
        _finite(self.damping_ratio, "plant.cable.damping_ratio", "1", 0.0)
        positive_number(self.reel_inertia, "plant.cable.reel_inertia", "kg·m²")

    def axial_stiffness(self) -> float:
        """EA = E f π d² / 4, N."""
        return self.modulus * self.fill_factor * np.pi * self.diameter**2 / 4.0


PLANT_MODELS = ("rigid", "elastic")


@dataclasses.dataclass
class PlantConfig:
    """The simulated end-effector (paper eq. 9–12): `mass` (kg), principal moments `inertia`
    (kg·m² about the CG; None: a solid cube, m s²/6), `cg_offset` ^P P_CG (m, end-effector
    frame, eq. 2), `reel_radius` r (m, eq. 5) and `actuation`: "torques" (the allocator's τ = r T
    drives the plant, T = τ / r, eq. 12 — the paper's control variables) or "tensions".
    `model`: "rigid" (the paper's inextensible cables, `C4CablePlant`) or "elastic" (elastic
    cables on reels driven by the torques, `ElasticCablePlant`, with `cable`'s rope and reels)."""

    mass: float = PAPER_MASS
    inertia: Optional[list[float]] = None
    cg_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    reel_radius: float = 0.1
    actuation: str = "torques"
    model: str = "rigid"
    cable: CableConfig = dataclasses.field(default_factory=CableConfig)

    def validate(self) -> None:
        positive_number(self.mass, "plant.mass", "kg")
        if self.inertia is not None:
            inertia_matrix(self.inertia, "plant.inertia")
        vector3(self.cg_offset, "plant.cg_offset")
        positive_number(self.reel_radius, "plant.reel_radius", "m")
        if self.actuation not in ("torques", "tensions"):
            raise InputError(f"plant.actuation = {self.actuation!r}: must be 'torques' or "
                             "'tensions'")
        if self.model not in PLANT_MODELS:
            raise InputError(f"plant.model = {self.model!r}: must be one of "
                             f"{', '.join(PLANT_MODELS)}")
        if self.model == "elastic" and self.actuation != "torques":
            raise InputError(f"plant.actuation = {self.actuation!r}: the elastic plant's reels "
                             "are driven by motor torques, so it needs 'torques'")
        if not isinstance(self.cable, CableConfig):
            raise InputError(f"plant.cable = {self.cable!r}: must be a CableConfig")
        self.cable.validate()

    def inertia_moments(self, ee_side: float) -> np.ndarray:
        """The principal moments, the solid cube's m s²/6 unless given."""
        if self.inertia is None:
            return np.full(3, self.mass * ee_side**2 / 6.0)
        return np.asarray(self.inertia, dtype=float)


@dataclasses.dataclass
class ControllerModelConfig:
    """The controller's model of the end-effector for computed torque (eq. 19–24): `mass` (kg),
    principal moments `inertia` (kg·m², about the CG) and `cg_offset` (m, end-effector frame);
    each None (the default) takes the plant's value — the exact model."""

    mass: Optional[float] = None
    inertia: Optional[list[float]] = None
    cg_offset: Optional[list[float]] = None

    def validate(self) -> None:
        if self.mass is not None:
            positive_number(self.mass, "controller.model.mass", "kg")
        if self.inertia is not None:
            inertia_matrix(self.inertia, "controller.model.inertia")
        if self.cg_offset is not None:
            vector3(self.cg_offset, "controller.model.cg_offset")

    def resolve(self, plant: "PlantConfig", ee_side: float):
        """(mass, principal moments, cg_offset) of the controller's model."""
        mass = plant.mass if self.mass is None else float(self.mass)
        inertia = (plant.inertia_moments(ee_side) if self.inertia is None
                   else np.asarray(self.inertia, dtype=float))
        cg = np.asarray(plant.cg_offset if self.cg_offset is None else self.cg_offset,
                        dtype=float)
        return mass, inertia, cg

    def is_exact(self) -> bool:
        return self.mass is None and self.inertia is None and self.cg_offset is None


@dataclasses.dataclass
class ControllerConfig:
    """Computed-torque gains (eq. 24–27) and sampling.

    k_p = ω_n², k_v = 2 ζ ω_n for translation and rotation (eq. 26–27), unless `kp`, `kv`,
    `kp_rotation` or `kv_rotation` (1 or 3 numbers, 1/s² and 1/s) are given — each given one
    replaces the value from ω_n and ζ. `period` = 0: continuous control; > 0: the controller
    and the allocator are sampled every `period` seconds with a zero-order hold. `model`: the
    controller's end-effector model (default: the plant's, exact).
    """

    omega_n: float = 50.0
    zeta: float = 1.0
    kp: Optional[list[float]] = None
    kv: Optional[list[float]] = None
    kp_rotation: Optional[list[float]] = None
    kv_rotation: Optional[list[float]] = None
    period: float = 0.0
    model: ControllerModelConfig = dataclasses.field(default_factory=ControllerModelConfig)

    def validate(self) -> None:
        _finite(self.omega_n, "controller.omega_n", "rad/s", 0.0, strict=True)
        _finite(self.zeta, "controller.zeta", "1", 0.0)
        for name in ("kp", "kv", "kp_rotation", "kv_rotation"):
            value = getattr(self, name)
            if value is not None:
                v = _vector(value, f"controller.{name}", 3, "1/s²" if "kp" in name else "1/s")
                if np.any(v < 0):
                    raise InputError(f"controller.{name} = {value!r}: gains must be ≥ 0")
        _finite(self.period, "controller.period", "s; 0 means continuous", 0.0)
        if not isinstance(self.model, ControllerModelConfig):
            raise InputError(f"controller.model = {self.model!r}: must be a "
                             "ControllerModelConfig")
        self.model.validate()

    def gains(self) -> ControllerGains:
        """The `ControllerGains` these settings describe."""
        gains = ControllerGains.from_natural_frequency(self.omega_n, self.zeta)
        for name in ("kp", "kv", "kp_rotation", "kv_rotation"):
            value = getattr(self, name)
            if value is not None:
                setattr(gains, name, list(_vector(value, f"controller.{name}", 3, "")))
        gains.validate()
        return gains


@dataclasses.dataclass
class AllocatorConfig:
    """Tension allocation (`TensionAllocator`): `method` one of "qp" (default), "particular",
    "homogeneous" (needs `null_vector`, the paper's {w} of eq. 6: 1 or 12 values, N),
    "nnls" or "specified_values" (needs `lower_tensions` t_5 … t_8, eq. 8: 1 or 4 values, N);
    bounds `t_min`, `t_max` (N); for the QP, `t_ref` and `weights` (1 or 12 values) of
    min Σ q_k (T_k − T_ref,k)² (T_ref defaults to t_min), and `saturation`, what the QP does
    with a wrench it cannot supply within the bounds: "scale" (the largest feasible step from
    the static wrench towards it, same direction) or "closest" (the least-squares closest)."""

    method: str = "qp"
    t_min: float = 0.0
    t_max: float = 10_000.0
    t_ref: Optional[list[float]] = None
    weights: Optional[list[float]] = None
    null_vector: Optional[list[float]] = None
    lower_tensions: Optional[list[float]] = None
    saturation: str = "scale"

    def validate(self) -> None:
        if self.method not in METHODS:
            raise InputError(f"allocator.method = {self.method!r}: must be one of "
                             f"{', '.join(METHODS)}")
        if self.saturation not in SATURATIONS:
            raise InputError(f"allocator.saturation = {self.saturation!r}: must be one of "
                             f"{', '.join(SATURATIONS)}")
        t_min = _finite(self.t_min, "allocator.t_min", "N", 0.0)
        _finite(self.t_max, "allocator.t_max", "N", t_min, strict=True)
        for name, size in (("t_ref", 12), ("weights", 12), ("null_vector", 12),
                           ("lower_tensions", 4)):
            value = getattr(self, name)
            if value is not None:
                v = _vector(value, f"allocator.{name}", size, "N" if name != "weights" else "1")
                if name == "weights" and np.any(v <= 0):
                    raise InputError(f"allocator.weights = {value!r}: must be positive")
        if self.method == "homogeneous" and self.null_vector is None:
            raise InputError("allocator.null_vector: method 'homogeneous' needs it (the paper's "
                             "{w} of eq. 6, 1 or 12 values in N)")
        if self.method == "specified_values" and self.lower_tensions is None:
            raise InputError("allocator.lower_tensions: method 'specified_values' needs it "
                             "(t_5 … t_8 of eq. 8, 1 or 4 values in N)")

    def vector(self, name: str, size: int):
        """Field `name` broadcast to `size` values, or None."""
        value = getattr(self, name)
        return None if value is None else _vector(value, f"allocator.{name}", size, "")


@dataclasses.dataclass
class Scenario:
    """One closed-loop simulation: robot, trajectory, controller, allocator and integrator.

    `initial_position`: where the end-effector starts, at rest (None: the trajectory's start).
    `duration` (s; None: the trajectory's own duration, one period for the circle).
    `log_period` (s): the loggers sample every `log_period` seconds (0: every integrator
    step — memory then grows with the number of steps).
    """

    geometry: C4Geometry = dataclasses.field(default_factory=C4Geometry)
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    trajectory: Trajectory = dataclasses.field(default_factory=CircleTrajectory)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    allocator: AllocatorConfig = dataclasses.field(default_factory=AllocatorConfig)
    simulator: SimulatorConfig = dataclasses.field(default_factory=SimulatorConfig)
    duration: Optional[float] = None
    initial_position: Optional[list[float]] = None
    log_period: float = 0.01

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        for name in ("geometry", "plant", "trajectory", "controller", "allocator"):
            value = getattr(self, name)
            expected = typing.get_args(Trajectory) if name == "trajectory" else (
                _FIELD_TYPES[name],)
            if not isinstance(value, expected):
                raise InputError(f"{name} = {value!r}: must be a "
                                 f"{' or '.join(t.__name__ for t in expected)}")
            value.validate()
        self._validate_simulator()
        _finite(self.simulation_duration(), "duration", "s", 0.0, strict=True)
        if self.initial_position is not None:
            vector3(self.initial_position, "initial_position")
        _finite(self.log_period, "log_period", "s; 0 logs every integrator step", 0.0)

    def _validate_simulator(self) -> None:
        config = self.simulator
        if not isinstance(config, SimulatorConfig):
            raise InputError(f"simulator = {config!r}: must be a SimulatorConfig")
        schemes = GetIntegrationSchemes()
        if config.integration_scheme not in schemes:
            raise InputError(f"simulator.integration_scheme = {config.integration_scheme!r}: "
                             f"must be one of {', '.join(schemes)}")
        _finite(config.max_step_size, "simulator.max_step_size", "s", 0.0, strict=True)
        _finite(config.accuracy, "simulator.accuracy", "1", 0.0, strict=True)

    def simulation_duration(self) -> float:
        """`duration`, or the trajectory's duration (one period for the circle)."""
        if self.duration is not None:
            return self.duration
        own = self.trajectory.duration()
        return own if own is not None else self.trajectory.period

    def start_position(self) -> np.ndarray:
        """The end-effector's initial position (it starts at rest, orientation zero)."""
        if self.initial_position is None:
            return np.asarray(self.trajectory.start_position(), dtype=float)
        return vector3(self.initial_position, "initial_position")


_FIELD_TYPES = {"geometry": C4Geometry, "plant": PlantConfig, "controller": ControllerConfig,
                "allocator": AllocatorConfig}


def _schema_fields(schema):
    """{name: type} of a dataclass or of a pydrake struct bound with DefAttributesUsingSerialize."""
    if dataclasses.is_dataclass(schema):
        return {f.name: f.type for f in dataclasses.fields(schema)}
    bound = getattr(schema, "__fields__", None)
    return None if bound is None else {f.name: f.type for f in bound}


def _check_keys(raw, schema, where="") -> None:
    """InputError for the first unknown key, unknown type tag or non-number where a number goes.

    Walks the raw YAML (as `yaml_load` gives it) beside the schema, so that the message names
    the full field path, e.g. `plant.mass`.
    """
    fields = _schema_fields(schema)
    if fields is None or not isinstance(raw, dict):
        return
    for key, value in raw.items():
        if key == "_tag":
            continue
        name = f"{where}{key}"
        if key not in fields:
            raise InputError(f"unknown key {name!r}: {where.rstrip('.') or 'a scenario'} has "
                             f"the keys {', '.join(fields)}")
        options = [t for t in typing.get_args(fields[key]) if t is not type(None)]
        if typing.get_origin(fields[key]) is not Union:
            options = [fields[key]]
        if isinstance(value, dict) and "_tag" in value:
            tag = value["_tag"][1:]
            tagged = [t for t in options if getattr(t, "__name__", "") == tag]
            if not tagged:
                raise InputError(f"{name}: unknown type tag !{tag}; allowed: "
                                 f"{', '.join('!' + t.__name__ for t in options)}")
            options = tagged
        if value is None and type(None) in typing.get_args(fields[key]):
            continue
        kind = options[0]
        numbers = [value] if kind in (float, int) else (
            value if isinstance(value, list) and typing.get_args(kind) in ((float,), (int,))
            else [])
        for number in numbers:
            try:
                float(number)
            except (TypeError, ValueError):
                raise InputError(f"{name} = {value!r}: must be "
                                 f"{'a number' if kind in (float, int) else 'a list of numbers'}"
                                 ) from None
        _check_keys(value, kind, f"{name}.")


def load_scenario(path, text: Optional[str] = None) -> Scenario:
    """Load a scenario from a YAML file, then apply the YAML `text` (overrides) if given.

    Unknown keys, wrong types and out-of-range values raise one InputError naming the field.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"scenario file {str(path)!r}: no such file")
    try:
        _check_keys(yaml_load(filename=str(path)), Scenario)
        if text:
            _check_keys(yaml_load(data=text), Scenario)
        scenario = yaml_load_typed(schema=Scenario, filename=str(path), defaults=Scenario())
        if text:
            scenario = yaml_load_typed(schema=Scenario, data=text, defaults=scenario)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    except (RuntimeError, TypeError, ValueError, AssertionError, AttributeError) as e:
        raise InputError(f"{path}: {e}") from None
    try:
        scenario.validate()
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    return scenario
