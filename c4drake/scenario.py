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
import warnings
from pathlib import Path
from typing import Dict, List, Optional, Union

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from c4drake import ropes
from c4drake.allocation import DEFAULT_SATURATION, SATURATIONS
from c4drake.cables import (ACTUATIONS, CABLE_MODELS, DEFAULT_ACTUATION, FAULT_KINDS,
                            SENSOR_DRIFT, wire_rope_axial_stiffness)
from c4drake.cascade import CascadeGains
from c4drake.catenary import ElasticCatenary
from c4drake.control_law import ControllerGains
from c4drake.errors import InputError
from c4drake.geometry import C4Geometry
from c4drake.printing import PrintConfig
from c4drake.rigid_body import inertia_matrix
from c4drake.robots import GenericRobot
from c4drake.sensing import encoder_resolution
from c4drake.statics import GRAVITY as GRAVITY_ACCELERATION, PAPER_MASS
from c4drake.tensions import (METHODS, SpecifiedValues, get_method, limits_text,
                              method_options)
from c4drake.time_scaling import PrintTrajectory
from c4drake.trajectories import (CircleTrajectory, ContourWallTrajectory, OrientationProfile,
                                  WaypointTrajectory)
from c4drake.validation import (finite_number, one_of, parse_yaml, positive_number, read_text,
                                vector, vector3, written_tag, yaml_repr)

#: The longest run, s: 11.6 days of simulated time, about 4 days of computing for the paper's
#: circle (real-time factor ≈ 3); the clock still resolves 1e-10 s (one ulp of 1e6 s).
MAX_DURATION = 1.0e6
#: The most log samples a simulation keeps (≈ 5 GB: 62 numbers a sample, in memory).
MAX_LOG_SAMPLES = 10_000_000


def _check_duration(value, field: str) -> float:
    """`value` (s) unless it is not a finite number in (0, `MAX_DURATION`]."""
    duration = finite_number(value, field, "s", 0.0, strict=True)
    if duration > MAX_DURATION:
        raise InputError(f"{field} = {value!r}: must be at most {MAX_DURATION:g} s (11.6 days "
                         "of simulated time, days of computing)")
    return duration

Trajectory = Union[CircleTrajectory, ContourWallTrajectory, WaypointTrajectory,
                   PrintTrajectory]
#: The robot: the C4 (untagged, as always) or any cable robot (`!GenericRobot`).
Geometry = Union[C4Geometry, GenericRobot]
#: A tension limit: one number for every cable or one per cable, N. (int is listed so that
#: `t_min: 100` loads: pydrake's Union takes a scalar only of a listed type.)
TensionLimit = Union[List[float], float, int]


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
    `EA` gives the axial stiffness directly (a Monte-Carlo draw, the controller's model).
    """

    diameter: float = 0.008
    modulus: float = 100.0e9
    fill_factor: float = 0.58
    damping_ratio: float = 0.02
    reel_inertia: float = 0.2
    #: A rope of the catalogue (`c4drake.ropes.ROPES`, e.g. "hmpe_12strand_8mm"): its weight and
    #: EA replace `diameter`, `modulus` and `fill_factor`.
    rope: Optional[str] = None
    #: w (N per unstretched metre) for the sagging cables; None: the rope's, or a 6×19 IWRC steel
    #: rope's of `diameter` (EN 12385-4, `c4drake.ropes.steel_wire_rope`).
    weight_per_length: Optional[float] = None
    #: The axial stiffness EA (N) given directly; None: the rope's, or E f π d² / 4.
    EA: Optional[float] = None

    def validate(self) -> None:
        if self.rope is not None:
            ropes.rope(self.rope, "plant.cable.rope")
        if self.weight_per_length is not None:
            positive_number(self.weight_per_length, "plant.cable.weight_per_length", "N/m")
        if self.EA is not None:
            positive_number(self.EA, "plant.cable.EA", "N")
        positive_number(self.diameter, "plant.cable.diameter", "m")
        positive_number(self.modulus, "plant.cable.modulus", "Pa")
        fill = finite_number(self.fill_factor, "plant.cable.fill_factor", "1", 0.0, strict=True)
        if fill > 1.0:
            raise InputError(f"plant.cable.fill_factor = {self.fill_factor!r}: must be in (0, 1]"
                             " (metallic over nominal cross-section)")
        finite_number(self.damping_ratio, "plant.cable.damping_ratio", "1", 0.0)
        positive_number(self.reel_inertia, "plant.cable.reel_inertia", "kg·m²")

    def axial_stiffness(self) -> float:
        """EA: `EA` if given, else the catalogue rope's, else E f π d² / 4, N."""
        if self.EA is not None:
            return float(self.EA)
        if self.rope is not None:
            return ropes.rope(self.rope).axial_stiffness
        return wire_rope_axial_stiffness(self.diameter, self.modulus, self.fill_factor)

    def weight(self) -> float:
        """w, N per unstretched metre (`weight_per_length`)."""
        if self.weight_per_length is not None:
            return float(self.weight_per_length)
        if self.rope is not None:
            return ropes.rope(self.rope).weight_per_length
        return ropes.steel_wire_rope(self.diameter * 1000.0).weight_per_length

    def catenary(self):
        """The cable as an `ElasticCatenary` (w, EA)."""
        return ElasticCatenary(self.weight(), self.axial_stiffness())


@dataclasses.dataclass
class PlantConfig:
    """The simulated end-effector (paper eq. 9–12): `mass` (kg), principal moments `inertia`
    (kg·m² about the CG; None: a solid cube, m s²/6), `cg_offset` ^P P_CG (m, end-effector
    frame, eq. 2), `reel_radius` r (m, eq. 5) and `actuation`: "torques" (the allocator's τ = r T
    drives the plant, T = τ / r, eq. 12 — the paper's control variables) or "tensions".
    `model`: "rigid" (the paper's inextensible cables, `C4CablePlant`), "elastic" (elastic
    cables on reels driven by the torques, `ElasticCablePlant`, with `cable`'s rope and reels),
    "catenary" (elastic catenaries with weight on those reels, quasi-static,
    `c4drake.cables.CatenaryWinchCable`) or "lumped_mass" (chains of point masses on those
    reels, `LumpedMassPlant`)."""

    mass: float = PAPER_MASS
    inertia: Optional[list[float]] = None
    cg_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    reel_radius: float = 0.1
    actuation: str = DEFAULT_ACTUATION
    model: str = "rigid"
    cable: CableConfig = dataclasses.field(default_factory=CableConfig)
    #: Segments per cable of the lumped-mass plant (`plant.model: lumped_mass`).
    num_segments: int = 10

    def validate(self) -> None:
        positive_number(self.mass, "plant.mass", "kg")
        if self.inertia is not None:
            inertia_matrix(self.inertia, "plant.inertia")
        vector3(self.cg_offset, "plant.cg_offset")
        positive_number(self.reel_radius, "plant.reel_radius", "m")
        one_of(self.actuation, "plant.actuation", ACTUATIONS)
        if self.model not in CABLE_MODELS:
            raise InputError(f"plant.model = {self.model!r}: must be one of "
                             f"{', '.join(CABLE_MODELS)}")
        if CABLE_MODELS[self.model].command_port == "actuator_torques" \
                and self.actuation != "torques":
            raise InputError(f"plant.actuation = {self.actuation!r}: the {self.model} plant's "
                             "reels are driven by motor torques, so it needs 'torques'")
        if isinstance(self.num_segments, bool) or not isinstance(self.num_segments, int) \
                or self.num_segments < 2:
            raise InputError(f"plant.num_segments = {self.num_segments!r}: must be an integer "
                             "≥ 2 (segments per lumped-mass cable)")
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
    """The controller's model of the plant, from which everything on the controller's side is
    built (gains and their design, allocator, set-points, estimator, print planning): the
    end-effector's `mass` (kg), principal moments `inertia` (kg·m², about the CG) and
    `cg_offset` (m, end-effector frame), and the ropes and reels (below); each None (the
    default) takes the plant's value — the exact model. `plant_config` is this model as a
    plant."""

    mass: Optional[float] = None
    inertia: Optional[list[float]] = None
    cg_offset: Optional[list[float]] = None
    #: The ropes' EA (N) and the reels' J_r (kg·m²); None: the plant's (`plant.cable`).
    axial_stiffness: Optional[float] = None
    reel_inertia: Optional[float] = None
    #: The ropes' weight w (N per unstretched metre, sagging cables) and the cables' damping
    #: ratio ζ_c; None: the plant's (`plant.cable`).
    weight_per_length: Optional[float] = None
    damping_ratio: Optional[float] = None

    def validate(self) -> None:
        if self.axial_stiffness is not None:
            positive_number(self.axial_stiffness, "controller.model.axial_stiffness", "N")
        if self.reel_inertia is not None:
            positive_number(self.reel_inertia, "controller.model.reel_inertia", "kg·m²")
        if self.weight_per_length is not None:
            positive_number(self.weight_per_length, "controller.model.weight_per_length", "N/m")
        if self.damping_ratio is not None:
            finite_number(self.damping_ratio, "controller.model.damping_ratio", "1", 0.0)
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
        return all(getattr(self, f.name) is None for f in dataclasses.fields(self))

    def rope(self, plant: "PlantConfig"):
        """(EA, J_r) of the controller's model of the ropes and reels."""
        EA = (plant.cable.axial_stiffness() if self.axial_stiffness is None
              else float(self.axial_stiffness))
        J = plant.cable.reel_inertia if self.reel_inertia is None else float(self.reel_inertia)
        return EA, J

    def resolved(self, plant: "PlantConfig", ee_side: float) -> "ControllerModelConfig":
        """This model with every field given: the plant's values where it has None (a model
        that stays put when the plant changes, `c4drake.studies.monte_carlo.perturbed`)."""
        mass, inertia, cg = self.resolve(plant, ee_side)
        EA, J = self.rope(plant)
        cable = plant.cable
        return ControllerModelConfig(
            float(mass), np.asarray(inertia, dtype=float).tolist(),
            np.asarray(cg, dtype=float).tolist(), EA, J,
            cable.weight() if self.weight_per_length is None else float(self.weight_per_length),
            cable.damping_ratio if self.damping_ratio is None else float(self.damping_ratio))

    def plant_config(self, plant: "PlantConfig", ee_side: float) -> "PlantConfig":
        """The controller's model as a plant: `plant` (its cable model, reel radius, actuation)
        with this model's end-effector, ropes and reels; `plant` itself for the exact model."""
        if self.is_exact():
            return plant
        model = self.resolved(plant, ee_side)
        cable = dataclasses.replace(plant.cable, EA=model.axial_stiffness,
                                    reel_inertia=model.reel_inertia,
                                    weight_per_length=model.weight_per_length,
                                    damping_ratio=model.damping_ratio)
        return dataclasses.replace(plant, mass=model.mass, inertia=model.inertia,
                                   cg_offset=model.cg_offset, cable=cable)


#: The controllers a scenario chooses from (`controller.kind`).
CONTROLLER_KINDS = ("computed_torque", "lqr_scheduled", "cascade", "composite")


@dataclasses.dataclass
class CascadeConfig(CascadeGains):
    """The cascade (`controller.kind: cascade`, `c4drake.cascade`): its `CascadeGains` — per-winch
    inner loops of bandwidth `inner_bandwidth` ω_i (rad/s) and damping `inner_damping` ζ_i on the
    free lengths, at `controller.period`; the outer loop's gains `outer_kp` (1), `outer_kv` (s),
    `outer_ki` (1/s) on the end-effector's (estimated) pose; the reel observer's
    `observer_bandwidth` ω_o (rad/s) and `observer_damping` ζ_o (with measured feedback) — and
    the set-points from the inverse kinematics with sag every `setpoint_spacing` s along the
    path, splined in between."""

    setpoint_spacing: float = 0.02

    def validate(self) -> None:
        for name, unit in (("inner_bandwidth", "rad/s"), ("inner_damping", "1"),
                           ("observer_bandwidth", "rad/s"), ("observer_damping", "1"),
                           ("setpoint_spacing", "s")):
            positive_number(getattr(self, name), f"controller.cascade.{name}", unit)
        for name, unit in (("outer_kp", "1"), ("outer_kv", "s"), ("outer_ki", "1/s")):
            finite_number(getattr(self, name), f"controller.cascade.{name}", unit, 0.0)

    def gains(self) -> CascadeGains:
        """The `CascadeGains` of these settings."""
        return CascadeGains(**{f.name: getattr(self, f.name)
                               for f in dataclasses.fields(CascadeGains)})


@dataclasses.dataclass
class ScheduleConfig:
    """Where the scheduled LQR's gains are computed (`c4drake.design.lqr_schedule`): a
    `grid` × `grid` square of nodes over |x|, |y| ≤ `extent` (m; None: a/2 − s, the whole
    frame) at each of `heights` (m; None: the trajectory's start height), interpolated in
    between (`c4drake.lqr.GainSchedule`)."""

    grid: int = 5
    extent: Optional[float] = None
    heights: Optional[list[float]] = None

    def validate(self) -> None:
        if isinstance(self.grid, bool) or not isinstance(self.grid, int) or self.grid < 2:
            raise InputError(f"controller.schedule.grid = {self.grid!r}: must be an integer "
                             "≥ 2 (nodes per side)")
        if self.extent is not None:
            positive_number(self.extent, "controller.schedule.extent", "m")
        if self.heights is not None:
            h = np.asarray(self.heights, dtype=float).reshape(-1)
            if h.size == 0 or not np.all(np.isfinite(h)) or np.any(np.diff(h) <= 0.0):
                raise InputError(f"controller.schedule.heights = {self.heights!r}: must be "
                                 "ascending finite numbers (m)")


@dataclasses.dataclass
class CompositeConfig:
    """The composite controller's fast term (`c4drake.composite`): `fast_damping` ζ_f, the
    damping ratio k_f = 2 ζ_f √(J_r EA / ℓ) gives each reel on its cable (0: no fast term);
    `reel_feedforward`: add the reels' inertia, −(J_r / r) L̈, to the slow command."""

    fast_damping: float = 1.0
    reel_feedforward: bool = True

    def validate(self) -> None:
        finite_number(self.fast_damping, "controller.composite.fast_damping", "1", 0.0)
        if not isinstance(self.reel_feedforward, bool):
            raise InputError(f"controller.composite.reel_feedforward = "
                             f"{self.reel_feedforward!r}: must be true or false")


#: The plants whose cables are wound on winches (`reel_state`, `free_lengths`): elastic cables,
#: straight or sagging.
WINCH_PLANTS = ("elastic", "catenary")

#: The plants the composite controller runs on: elastic cables on reels (`reel_state`).
COMPOSITE_PLANTS = WINCH_PLANTS


@dataclasses.dataclass
class ControllerConfig:
    """Computed-torque gains (eq. 24–27) and sampling.

    k_p = ω_n², k_v = 2 ζ ω_n for translation and rotation (eq. 26–27), unless `kp`, `kv`,
    `kp_rotation` or `kv_rotation` (1 or 3 numbers, 1/s² and 1/s) are given — each given one
    replaces the value from ω_n and ζ. `period` = 0: continuous control; > 0: the controller
    and the allocator are sampled every `period` seconds with a zero-order hold. `model`: the
    controller's model of the plant (`ControllerModelConfig`; default: the plant's, exact).
    """

    omega_n: float = 50.0
    zeta: float = 1.0
    kp: Optional[list[float]] = None
    kv: Optional[list[float]] = None
    kp_rotation: Optional[list[float]] = None
    kv_rotation: Optional[list[float]] = None
    period: float = 0.0
    model: ControllerModelConfig = dataclasses.field(default_factory=ControllerModelConfig)
    #: "computed_torque" (the paper's, eq. 24), "lqr_scheduled" (`c4drake.lqr`: LQR with
    #: computed torque's inverse-optimal weights at `omega_n`, `zeta`, on the linearised
    #: plant + allocator, gains scheduled over the workspace by `schedule`), "cascade"
    #: (`c4drake.cascade`: winch loops on the set-points of the inverse kinematics with sag,
    #: under an outer loop, settings in `cascade`; cables on winches, sampled) or "composite"
    #: (`c4drake.composite`: computed torque at `omega_n`, `zeta` plus the fast term of
    #: `composite`).
    kind: str = "computed_torque"
    schedule: ScheduleConfig = dataclasses.field(default_factory=ScheduleConfig)
    #: The cascade's loops (`controller.kind: cascade`).
    cascade: CascadeConfig = dataclasses.field(default_factory=CascadeConfig)
    #: The fast term of `kind: composite` (computed torque plus stretch damping).
    composite: CompositeConfig = dataclasses.field(default_factory=CompositeConfig)

    def validate(self) -> None:
        one_of(self.kind, "controller.kind", CONTROLLER_KINDS)
        if not isinstance(self.cascade, CascadeConfig):
            raise InputError(f"controller.cascade = {self.cascade!r}: must be a CascadeConfig")
        self.cascade.validate()
        if not isinstance(self.schedule, ScheduleConfig):
            raise InputError(f"controller.schedule = {self.schedule!r}: must be a "
                             "ScheduleConfig")
        self.schedule.validate()
        if not isinstance(self.composite, CompositeConfig):
            raise InputError(f"controller.composite = {self.composite!r}: must be a "
                             "CompositeConfig")
        self.composite.validate()
        finite_number(self.omega_n, "controller.omega_n", "rad/s", 0.0, strict=True)
        finite_number(self.zeta, "controller.zeta", "1", 0.0, strict=True)
        for name in ("kp", "kv", "kp_rotation", "kv_rotation"):
            value = getattr(self, name)
            if value is not None:
                vector(value, f"controller.{name}", 3, "1/s²" if "kp" in name else "1/s",
                       minimum=0.0)
        finite_number(self.period, "controller.period", "s; 0 means continuous", 0.0)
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
                setattr(gains, name, list(vector(value, f"controller.{name}", 3, "")))
        gains.validate()
        return gains


@dataclasses.dataclass
class AllocatorConfig:
    """Tension allocation (`TensionAllocator`): `method` one of `c4drake.tensions.METHODS`:
    "qp" (default), "particular", "homogeneous" (needs `null_vector`, the paper's {w} of eq. 6:
    1 or 12 values, N), "nnls" or "specified_values" (needs `lower_tensions` t_5 … t_8, eq. 8:
    1 or 4 values, N);
    bounds `t_min`, `t_max` (N; 1 value for every cable or one per cable, t_min < t_max for
    each; a generic robot's own fill them); for the QP, `t_ref` and `weights` (1 or 12 values) of
    min Σ q_k (T_k − T_ref,k)² (T_ref defaults to t_min), and `saturation`, what the QP does
    with a wrench it cannot supply within the bounds: "scale" (the largest feasible step from
    the static wrench towards it, same direction) or "closest" (the least-squares closest).
    `options`: the method's further options by name (numbers; `c4drake.tensions.method_options`),
    e.g. `{method: p_norm, options: {p: 4}}`. `cables`: the allocator's model of the cables,
    "straight" (massless, eq. 3–4: `method` on J) or "catenary" (the elastic catenaries of
    `plant.cable`, `SaggingAllocator` by `c4drake.statics.sagging_equilibrium`, within t_min,
    t_max; `method` and its options unused; no faults)."""

    method: str = "qp"
    t_min: TensionLimit = 0.0
    t_max: TensionLimit = 10_000.0
    t_ref: Optional[list[float]] = None
    weights: Optional[list[float]] = None
    null_vector: Optional[list[float]] = None
    lower_tensions: Optional[list[float]] = None
    saturation: str = DEFAULT_SATURATION
    options: Dict[str, float] = dataclasses.field(default_factory=dict)
    cables: str = "straight"

    CABLES = ("straight", "catenary")

    def sizes(self, num_cables: int) -> dict[str, int]:
        """How many values each per-cable option holds for a robot of `num_cables` cables."""
        lower = num_cables - SpecifiedValues.NUM_UPPER
        return {"t_ref": num_cables, "weights": num_cables, "null_vector": num_cables,
                "lower_tensions": lower}

    def validate(self, num_cables: int) -> None:
        one_of(self.cables, "allocator.cables", self.CABLES)
        one_of(self.method, "allocator.method", METHODS)
        one_of(self.saturation, "allocator.saturation", SATURATIONS)
        self.bounds(num_cables)
        if self.cables == "catenary":
            self.uniform_bounds(num_cables, "the catenary allocator (allocator.cables: catenary)")
        for name, size in self.sizes(num_cables).items():
            value = getattr(self, name)
            if value is not None:
                v = vector(value, f"allocator.{name}", size, "N" if name != "weights" else "1")
                if name == "weights" and np.any(v <= 0):
                    raise InputError(f"allocator.weights = {value!r}: must be positive")
        self.make_method(num_cables)

    def make_method(self, num_cables: int):
        """The configured `TensionMethod` (`get_method`): the bounds, the cable count, the
        per-cable fields the method takes and `options` (InputError naming the field where one
        does not fit)."""
        takes = method_options(self.method)
        if not isinstance(self.options, dict):
            raise InputError(f"allocator.options = {self.options!r}: must be a mapping of "
                             "option names to numbers")
        for key, value in self.options.items():
            if key not in takes or key in self.sizes(num_cables):
                allowed = [name for name in takes if name not in self.sizes(num_cables)]
                raise InputError(f"allocator.options.{key} = {value!r}: not an option of method "
                                 f"{self.method!r}; its options are "
                                 f"{', '.join(allowed) or 'none'}")
            finite_number(value, f"allocator.options.{key}", "the method's option")
        arguments = {name: self.vector(name, size) for name, size in
                     self.sizes(num_cables).items() if name in takes}
        arguments.update(self.options)
        try:
            return get_method(self.method, t_min=self.t_min, t_max=self.t_max,
                              num_cables=num_cables, **arguments)
        except InputError as error:  # "FIELD = value: …" of the method's own option
            raise InputError(f"allocator.{error}") from None

    def vector(self, name: str, size: int):
        """Field `name` broadcast to `size` values, or None."""
        value = getattr(self, name)
        return None if value is None else vector(value, f"allocator.{name}", size, "")

    def bounds(self, num_cables: int) -> tuple[np.ndarray, np.ndarray]:
        """(t_min, t_max) as (m,) arrays, each from 1 or m values: t_min ≥ 0, t_max finite and
        t_min < t_max for every cable (InputError naming the field, the value and the limits)."""
        if np.ndim(self.t_min) == 0 and np.ndim(self.t_max) == 0:
            t_min = finite_number(self.t_min, "allocator.t_min", "N", 0.0)
            t_max = finite_number(self.t_max, "allocator.t_max", "N", 0.0, strict=True)
            if t_max <= t_min:
                raise InputError(f"allocator.t_min = {self.t_min!r}, allocator.t_max = "
                                 f"{self.t_max!r}: must have t_min < t_max (N)")
        t_min = vector(self.t_min, "allocator.t_min", num_cables, "N; cables cannot push",
                       minimum=0.0)
        t_max = vector(self.t_max, "allocator.t_max", num_cables, "N")
        bad = np.flatnonzero(t_max <= t_min)
        if bad.size:
            k = bad[0]
            raise InputError(f"allocator.t_min = {self.t_min!r}, allocator.t_max = "
                             f"{self.t_max!r}: must have t_min < t_max for every cable (cable "
                             f"{k + 1} of {num_cables}: {t_min[k]:g} ≥ {t_max[k]:g} N)")
        return t_min, t_max

    def uniform_bounds(self, num_cables: int, what: str) -> tuple[float, float]:
        """(t_min, t_max) as two floats when they are one value for every cable; InputError
        saying that `what` (a study or model) takes one value otherwise."""
        t_min, t_max = self.bounds(num_cables)
        for name, value in (("t_min", t_min), ("t_max", t_max)):
            if np.ptp(value) != 0.0:
                raise InputError(f"allocator.{name} = {getattr(self, name)!r}: {what} takes "
                                 f"one {name} for every cable")
        return float(t_min[0]), float(t_max[0])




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
    plants with winches, `WINCH_PLANTS`, that of the reels' free lengths with the ropes' stretch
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


@dataclasses.dataclass
class Scenario:
    """One closed-loop simulation: robot, trajectory, controller, allocator and integrator.

    `initial_position`: where the end-effector starts, at rest (None: the trajectory's start).
    `duration` (s; None: the trajectory's own duration, one period for the circle).
    `log_period` (s): the loggers sample every `log_period` seconds (0: every integrator
    step — memory then grows with the number of steps). `faults`: injected cable faults
    (`FaultConfig`), rigid plant only. `orientation`: the platform's orientation profile
    (`OrientationProfile`; None: held level, the paper's translation-only motion).
    `sensors`: what the robot measures (`SensorsConfig`); `estimator`: whether the controller sees
    the true state or the estimate (`EstimatorConfig`; default the true state). `printing`: how
    `c4drake print` prints a G-code toolpath (`c4drake.printing.PrintConfig`; its trajectory
    replaces `trajectory`).
    """

    geometry: Geometry = dataclasses.field(default_factory=C4Geometry)
    plant: PlantConfig = dataclasses.field(default_factory=PlantConfig)
    trajectory: Trajectory = dataclasses.field(default_factory=CircleTrajectory)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    allocator: AllocatorConfig = dataclasses.field(default_factory=AllocatorConfig)
    simulator: SimulatorConfig = dataclasses.field(default_factory=SimulatorConfig)
    duration: Optional[float] = None
    initial_position: Optional[list[float]] = None
    log_period: float = 0.01
    faults: List[FaultConfig] = dataclasses.field(default_factory=list)
    orientation: Optional[OrientationProfile] = None
    sensors: SensorsConfig = dataclasses.field(default_factory=SensorsConfig)
    estimator: EstimatorConfig = dataclasses.field(default_factory=EstimatorConfig)
    printing: PrintConfig = dataclasses.field(default_factory=PrintConfig)

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        for name in ("geometry", "plant", "trajectory", "controller", "allocator"):
            value = getattr(self, name)
            expected = (typing.get_args(Trajectory) if name == "trajectory" else
                        typing.get_args(Geometry) if name == "geometry" else
                        (_FIELD_TYPES[name],))
            if not isinstance(value, expected):
                raise InputError(f"{name} = {value!r}: must be a "
                                 f"{' or '.join(t.__name__ for t in expected)}")
            if name == "allocator":
                value.validate(self.geometry.num_cables)
            else:
                value.validate()
        if isinstance(self.geometry, GenericRobot):
            _check_robot_values(self)
        self._validate_simulator()
        _check_duration(self.simulation_duration(), "duration")
        if self.initial_position is not None:
            vector3(self.initial_position, "initial_position")
        finite_number(self.log_period, "log_period", "s; 0 logs every integrator step", 0.0)
        duration = self.simulation_duration()
        if self.controller.period > duration:
            raise InputError(f"controller.period = {self.controller.period!r}: must not exceed "
                             f"the duration, {duration:g} s")
        self._validate_faults(duration)
        if not isinstance(self.printing, PrintConfig):
            raise InputError(f"printing = {self.printing!r}: must be a PrintConfig")
        self.printing.validate()
        if self.allocator.cables == "catenary" and self.faults:
            raise InputError("allocator.cables = 'catenary': takes no faults (the sagging "
                             "allocator has no cable_available input); use 'straight'")
        if self.orientation is not None:
            if not isinstance(self.orientation, OrientationProfile):
                raise InputError(f"orientation = {self.orientation!r}: must be an "
                                 "OrientationProfile (times, rpy)")
            self.orientation.validate()
        self._validate_sensing()
        self._validate_composite()

    def _validate_composite(self) -> None:
        if self.controller.kind != "composite":
            return
        if self.plant.model not in COMPOSITE_PLANTS:
            raise InputError(f"controller.kind = 'composite': needs cables on reels, "
                             f"plant.model one of {list(COMPOSITE_PLANTS)} (got "
                             f"{self.plant.model!r})")
        if self.orientation is not None:
            raise InputError("controller.kind = 'composite': takes no orientation profile "
                             "(the platform is held level, θ_d = 0)")

    def _validate_sensing(self) -> None:
        for name, kind in (("sensors", SensorsConfig), ("estimator", EstimatorConfig)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"{name} = {getattr(self, name)!r}: must be a {kind.__name__}")
        self.sensors.validate(self.geometry.num_cables)
        self.estimator.validate()
        if self.controller.kind == "cascade":
            self._validate_cascade()
        elif self.estimator.source == "estimate" and self.plant.model not in (
                ("rigid",) + WINCH_PLANTS):
            raise InputError(f"estimator.source = 'estimate': needs plant.model one of "
                             f"{['rigid', *WINCH_PLANTS]} (got {self.plant.model!r}: the "
                             "estimator has no forward kinematics of lumped-mass chains)")

    def _validate_cascade(self) -> None:
        if self.plant.model not in ("elastic", "catenary"):
            raise InputError(f"controller.kind = 'cascade': needs cables on winches, plant.model "
                             f"'elastic' or 'catenary' (got {self.plant.model!r})")
        if not self.controller.period > 0.0:
            raise InputError(f"controller.period = {self.controller.period!r}: the cascade is "
                             "sampled; must be > 0 (s)")
        if self.faults:
            raise InputError("faults: the cascade takes no faults (its set-points are planned "
                             "for every cable)")
        if self.estimator.source == "estimate":
            if self.sensors.encoders.period != self.controller.period:
                raise InputError(f"sensors.encoders.period = {self.sensors.encoders.period!r}: "
                                 "the cascade reads its encoders at its own instants; must be "
                                 f"controller.period, {self.controller.period:g} s")
            period = self.estimator.period
            if period is not None and period < self.sensors.encoders.period:
                raise InputError(f"estimator.period = {period!r}: must be at least the encoders' "
                                 f"period, {self.sensors.encoders.period:g} s")

    def encoder_resolution(self) -> float:
        """Δ = 2π r / N, the cable length of one encoder count (m)."""
        return encoder_resolution(self.plant.reel_radius, self.sensors.encoders.counts_per_turn)

    def estimator_tolerance(self) -> float:
        """`estimator.tolerance`, or one encoder count plus four noise deviations (m)."""
        if self.estimator.tolerance is not None:
            return float(self.estimator.tolerance)
        return self.encoder_resolution() + 4.0 * self.sensors.encoders.noise

    def _validate_faults(self, duration) -> None:
        if not isinstance(self.faults, list):
            raise InputError(f"faults = {self.faults!r}: must be a list of faults")
        for k, fault in enumerate(self.faults):
            where = f"faults[{k}]"
            if not isinstance(fault, FaultConfig):
                raise InputError(f"{where} = {fault!r}: must be a fault (kind, cable, time, …)")
            fault.validate(self.geometry.cable_names, where)
            if fault.time >= duration:
                raise InputError(f"{where}.time = {fault.time!r}: must be before the end of the "
                                 f"run, {duration:g} s")
        if self.faults and self.plant.model != "rigid":
            raise InputError(f"plant.model = {self.plant.model!r}: fault injection needs the "
                             "rigid plant ('rigid')")

    def validate_log_size(self) -> None:
        """For a simulation: InputError if the loggers would hold more than `MAX_LOG_SAMPLES`
        samples (the run would not fit in memory)."""
        if self.log_period > 0.0:
            samples = self.simulation_duration() / self.log_period
            if samples > MAX_LOG_SAMPLES:
                raise InputError(
                    f"log_period = {self.log_period!r}: a {self.simulation_duration():g} s run "
                    f"would log {samples:.3g} samples, must be at most {MAX_LOG_SAMPLES:.0e} "
                    f"(about 0.5 kB each, in memory and again in result.npz); raise log_period "
                    "or shorten the run")

    def path_samples(self, duration=None, max_samples=2001):
        """(t, q_d, q̇_d, q̈_d) of the trajectory at evenly spaced times over the run."""
        duration = self.simulation_duration() if duration is None else duration
        t = np.linspace(0.0, duration, int(min(max_samples, max(101, duration / 0.05 + 1))))
        return (t, *self.trajectory.evaluate(t))

    def validate_motion(self) -> None:
        """For a simulation: raise InputError unless the start and the path (sampled over the
        run) lie inside the frame, |x|, |y| < a/2 − s/2 and max h_lower < z < H − s/2 (the
        end-effector centre; `diagrams/conventions.md`), naming the first offending point.

        Separate from `validate`: a workspace study may take an outline outside that range."""
        duration = self.simulation_duration()
        g = self.geometry
        if isinstance(g, GenericRobot):
            low, high = g.workspace_box()
            allowed = (f"must lie inside the robot's box (geometry.box), {low.tolist()} < "
                       f"(x, y, z) < {high.tolist()} m")

            def outside(p):
                p = np.atleast_2d(p)
                return np.any((p <= low) | (p >= high), axis=1)
        else:
            half = 0.5 * (g.frame_side - g.ee_side)
            z_lo, z_hi = max(g.lower_pulley_heights), g.frame_height - 0.5 * g.ee_side
            allowed = (f"must lie inside the frame, |x|, |y| < {half:g} m and "
                       f"{z_lo:g} m (highest lower pulley) < z < {z_hi:g} m")

            def outside(p):
                p = np.atleast_2d(p)
                return ((np.abs(p[:, 0]) >= half) | (np.abs(p[:, 1]) >= half)
                        | (p[:, 2] <= z_lo) | (p[:, 2] >= z_hi))

        if self.initial_position is not None and outside(vector3(
                self.initial_position, "initial_position"))[0]:
            raise InputError(f"initial_position = {self.initial_position!r}: {allowed}")
        t, p, _, _ = self.path_samples(duration)
        bad = np.flatnonzero(outside(p))
        if bad.size:
            i = bad[0]
            field = {"CircleTrajectory": "trajectory.center/radius",
                     "ContourWallTrajectory": "trajectory (outline, base_height, layers)",
                     "WaypointTrajectory": "trajectory.positions",
                     "PrintTrajectory": "trajectory (the planned print)"}[
                         type(self.trajectory).__name__]
            raise InputError(f"{field}: the path at t = {t[i]:.3g} s, point "
                             f"{np.round(p[i], 3).tolist()}, {allowed}")

    def tension_limit_warnings(self) -> list[str]:
        """Where the trajectory asks for more than the tension limits allow, as messages.

        The command checked is the computed-torque law (eq. 24) with the controller's model on
        the sampled path at rest orientation: w = [m (q̈_d + k_p e + k_v ė) − m g ;
        (R c) × m (q̈_d + …) − (R c) × m g] — e = 0 along the path, e_0 = q_d(0) − p_0 at
        t = 0 when the start is off the path — and its feasibility within [t_min, t_max] is the
        workspace LP's verdict (`FeasibilityLP`, eq. 3): a tension margin s* < 0 means the
        tension limits would have to widen by |s*| N. The rotational dynamics' ω × I ω and the
        pose's orientation are left out (the robot stays level along the planned path). The
        cascade's set-points are solved with sag where they are made (an infeasible one shows
        in its `allocation_status`), so the straight-cable check does not apply to it.
        """
        if self.controller.kind == "cascade":
            return []
        from c4drake.feasibility import FeasibilityLP

        mass, _, cg = self.controller.model.resolve(self.plant, self.geometry.ee_side)
        gains = self.controller.gains()
        t, p, _, a = self.path_samples(max_samples=601)
        a = a.copy()
        p0 = self.start_position()
        e0 = p[0] - p0
        positions = p.copy()
        positions[0] = p0
        a[0] += np.asarray(gains.kp) * e0 + np.asarray(gains.kv) * (
            self.trajectory.evaluate(0.0)[1])
        force = mass * (a - np.array([0.0, 0.0, -GRAVITY_ACCELERATION]))
        wrench = np.hstack([force, np.cross(cg, force)])
        t_min, t_max = self.allocator.bounds(self.geometry.num_cables)
        lp = FeasibilityLP(self.geometry.num_cables, t_min, t_max)
        Js = self.geometry.jacobians(positions)
        margins = np.array([lp.solve(J, w).margin for J, w in zip(Js, wrench)])
        messages = []
        off_path = np.linalg.norm(e0) > 0.0
        if margins[0] < 0.0 and off_path:
            messages.append(
                f"initial_position: the start is {np.linalg.norm(e0):.3g} m off the path, so the "
                f"command at t = 0 s (force {np.linalg.norm(force[0]) / 1e3:.4g} kN) exceeds the "
                f"tension limits {limits_text(t_min, t_max)} by "
                f"{-margins[0]:.4g} N; the allocator will saturate")
        bad = np.flatnonzero(margins[1:] < 0.0) + 1 if off_path else np.flatnonzero(margins < 0.0)
        if bad.size:
            messages.append(
                f"trajectory: from t = {t[bad[0]]:.3g} s ({bad.size} of {len(t)} samples up "
                f"to t = {t[bad[-1]]:.3g} s) the path's feedforward exceeds the tension limits "
                f"{limits_text(t_min, t_max)} by up to "
                f"{-margins[bad].min():.4g} N; the allocator will saturate")
        return messages

    def _validate_simulator(self) -> None:
        config = self.simulator
        if not isinstance(config, SimulatorConfig):
            raise InputError(f"simulator = {config!r}: must be a SimulatorConfig")
        schemes = GetIntegrationSchemes()
        if config.integration_scheme not in schemes:
            raise InputError(f"simulator.integration_scheme = {config.integration_scheme!r}: "
                             f"must be one of {', '.join(schemes)}")
        finite_number(config.max_step_size, "simulator.max_step_size", "s", 0.0, strict=True)
        finite_number(config.accuracy, "simulator.accuracy", "1", 0.0, strict=True)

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

    def controller_view(self) -> "Scenario":
        """The scenario as its controller sees it: the plant replaced by the controller's model
        (`ControllerModelConfig.plant_config`), which is then exact. Everything on the
        controller's side (gain design, allocator, set-points, the controller's cable and body
        models, estimator, print planning) is built from this view, never from `plant`; the
        scenario itself for the exact model."""
        model = self.controller.model
        if model.is_exact():
            return self
        return dataclasses.replace(
            self, plant=model.plant_config(self.plant, self.geometry.ee_side),
            controller=dataclasses.replace(self.controller, model=ControllerModelConfig()))


#: The robot's values a generic robot gives the plant and the allocator (`apply_robot`).
_ROBOT_FIELDS = (("plant.mass", "mass"), ("plant.cg_offset", "com"), ("plant.inertia", "inertia"),
                 ("allocator.t_min", "t_min"), ("allocator.t_max", "t_max"))


def _limit(limits: np.ndarray):
    """A robot's per-cable limits as the allocator's field: one number when all are equal."""
    return float(limits[0]) if np.ptp(limits) == 0.0 else limits.tolist()


def _robot_values(robot) -> dict:
    """{field: value} of a `CableRobot` for the scenario's plant and allocator (its tension
    limits one number when equal for every cable, else one per cable)."""
    return {"plant.mass": robot.mass, "plant.cg_offset": robot.com.tolist(),
            "plant.inertia": robot.inertia.tolist(), "allocator.t_min": _limit(robot.t_min),
            "allocator.t_max": _limit(robot.t_max)}


def _get(scenario, field):
    part, name = field.split(".")
    return getattr(getattr(scenario, part), name)


def _check_robot_values(scenario) -> None:
    """InputError unless the plant's and the allocator's values are the generic robot's."""
    for field, value in _robot_values(scenario.geometry.robot()).items():
        if not np.array_equal(np.asarray(_get(scenario, field), dtype=float), value):
            raise InputError(f"{field} = {_get(scenario, field)!r}: a generic robot gives it "
                             f"(geometry.{dict(_ROBOT_FIELDS)[field]} = {value!r}); leave "
                             f"{field} out (c4drake.scenario.apply_robot fills it)")


def apply_robot(scenario: "Scenario") -> "Scenario":
    """The scenario with a generic robot's mass, CoM, inertia and tension limits as the plant's
    and the allocator's (a C4 scenario unchanged). A field given both ways must agree; one left
    at its default takes the robot's."""
    if not isinstance(scenario.geometry, GenericRobot):
        return scenario
    values = _robot_values(scenario.geometry.robot())
    defaults = Scenario(geometry=scenario.geometry)
    changes = {"plant": {}, "allocator": {}}
    for field, value in values.items():
        given = _get(scenario, field)
        if given != _get(defaults, field) and not np.array_equal(
                np.asarray(given, dtype=float), value):
            raise InputError(f"{field} = {given!r}: a generic robot gives it (geometry."
                             f"{dict(_ROBOT_FIELDS)[field]} = {value!r}); leave {field} out")
        part, name = field.split(".")
        changes[part][name] = value
    return dataclasses.replace(
        scenario, plant=dataclasses.replace(scenario.plant, **changes["plant"]),
        allocator=dataclasses.replace(scenario.allocator, **changes["allocator"]))


def _relative_files(scenario: "Scenario", folder: Path) -> "Scenario":
    """A generic robot's CASPR file names taken relative to the scenario file's `folder`."""
    g = scenario.geometry
    if not isinstance(g, GenericRobot) or g.caspr_bodies is None and g.caspr_cables is None:
        return scenario
    files = {name: str(folder / getattr(g, name)) for name in ("caspr_bodies", "caspr_cables")
             if getattr(g, name) is not None}
    return dataclasses.replace(scenario, geometry=dataclasses.replace(g, **files))


_FIELD_TYPES = {"geometry": C4Geometry, "plant": PlantConfig, "controller": ControllerConfig,
                "allocator": AllocatorConfig}


def _schema_fields(schema):
    """{name: type} of a dataclass or of a pydrake struct bound with DefAttributesUsingSerialize."""
    if dataclasses.is_dataclass(schema):
        return {f.name: f.type for f in dataclasses.fields(schema)}
    bound = getattr(schema, "__fields__", None)
    return None if bound is None else {f.name: f.type for f in bound}


#: What a value of each primitive type must be, for the messages: (one, several).
_PRIMITIVES = {float: ("a number", "numbers"), int: ("an integer", "integers"),
               str: ("a string", "strings"), bool: ("true or false", "booleans")}


def _describe(kind, plural: bool = False) -> str:
    """What a value of the schema type `kind` must be, e.g. "a list of numbers"."""
    if kind in _PRIMITIVES:
        return _PRIMITIVES[kind][plural]
    args = [t for t in typing.get_args(kind) if t is not type(None)]
    if typing.get_origin(kind) is Union:
        return " or ".join(_describe(t, plural) for t in args if not (t is int and float in args))
    if typing.get_origin(kind) is list:
        return ("lists of " if plural else "a list of ") + _describe(args[0], plural=True)
    if typing.get_origin(kind) is dict:
        return ("mappings" if plural else "a mapping") + " of names to " + _describe(args[1], True)
    return f"{'mappings' if plural else 'a mapping'} of the keys {', '.join(_schema_fields(kind))}"


def _fits_primitive(value, kind) -> bool:
    """Whether `yaml_load_typed` takes the raw `value` for the primitive type `kind`."""
    if type(value) is kind or (kind is float and type(value) is int):
        return True
    if kind is int and type(value) is float:
        return value.is_integer()
    if kind in (float, int) and type(value) is str:
        try:
            kind(value)
        except ValueError:
            return False
        return True
    return kind is bool and value in ("true", "false")


def _check_value(value, kind, name: str) -> None:
    """InputError unless the raw YAML `value` (as `yaml_load` gives it) fits the schema type
    `kind` of the field `name` (its full path, e.g. `plant.mass`): the first unknown key, wrong
    type tag or value of the wrong type, named.

    Mirrors what `yaml_load_typed` accepts, so that its own messages are never the user's."""
    args = typing.get_args(kind)
    tag = value.get("_tag") if isinstance(value, dict) else None
    if typing.get_origin(kind) is Union:
        if value is None and type(None) in args:
            return
        options = [t for t in args if t is not type(None)]
        if tag is not None:
            tagged = [t for t in options if "!" + getattr(t, "__name__", "") == tag]
            if not tagged:
                raise InputError(f"{name}: unknown type tag {written_tag(tag)}; allowed: "
                                 f"{', '.join('!' + t.__name__ for t in options)}")
            value = {k: v for k, v in value.items() if k != "_tag"}
            options = tagged
        if all(t in _PRIMITIVES for t in options):
            if not (type(value) in options or _fits_primitive(value, options[0])):
                raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
            return
        scalars = [t for t in options if t in _PRIMITIVES]
        if scalars and typing.get_origin(options[0]) is list:  # a list, or one scalar
            # (of the scalar types exactly: pydrake would turn a string into its characters)
            if not isinstance(value, list) and type(value) not in scalars:
                raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
            if not isinstance(value, list):
                return
        _check_value(value, options[0], name)
    elif kind in _PRIMITIVES:
        if not _fits_primitive(value, kind):
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
    elif typing.get_origin(kind) is dict:
        if not isinstance(value, dict) or tag is not None:
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
        for key, item in value.items():
            if not isinstance(key, str) or not _fits_primitive(item, args[1]):
                raise InputError(f"{name}.{key} = {yaml_repr(item)}: must be "
                                 f"{_describe(args[1])}")
    elif typing.get_origin(kind) is list:
        if not isinstance(value, list):
            example = f", e.g. [{value!r}]" if type(value) in (int, float) else ""
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}{example}")
        if args[0] not in _PRIMITIVES:
            for i, item in enumerate(value):
                _check_value(item, args[0], f"{name}[{i}]")
        elif not all(_fits_primitive(item, args[0]) for item in value):
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
    else:
        fields = _schema_fields(kind)
        if not isinstance(value, dict):
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
        if tag is not None:
            raise InputError(f"{name}: type tag {written_tag(tag)}: not allowed here (only the "
                             "trajectory takes one)")
        for key, item in value.items():
            field = f"{name}.{key}" if name else str(key)
            if key not in fields:
                raise InputError(f"unknown key {field!r}: {name or 'a scenario'} has the keys "
                                 f"{', '.join(fields)}")
            _check_value(item, fields[key], field)


def _check_text(text: str, where: str) -> None:
    """InputError naming `where` (the file, or --set) unless `text` is YAML syntax whose raw
    mapping fits the `Scenario` schema."""
    raw = parse_yaml(text, where)
    if not isinstance(raw, dict):
        if where == "--set":
            what, example = f"--set = {text!r}", "'{controller: {omega_n: 250}}'"
        else:
            what = f"{where}: {'empty' if raw is None else f'the document is {raw!r}'}"
            example = "plant: {mass: 120}"
        raise InputError(f"{what}: must be a YAML mapping of the scenario's keys "
                         f"({', '.join(_schema_fields(Scenario))}), e.g. {example}")
    try:
        _check_value(raw, Scenario, "")
    except InputError as e:
        raise InputError(f"{where}: {e}") from None


def load_scenario(path, text: Optional[str] = None, check_motion: bool = True,
                  for_simulation: bool = False, duration: Optional[float] = None) -> Scenario:
    """Load a scenario from a YAML file, then apply the YAML `text` (overrides) if given, then
    `duration` (s) if given, before any check.

    Unknown keys, wrong types and out-of-range values raise one InputError naming the field and
    where it came from — the file, `--set` for `text` (the command line's option), `--duration`
    for `duration`; a YAML syntax error names the line and column, e.g. `FILE:3:15: …`. So do a
    start or a path outside the frame or below the lower pulleys (`Scenario.validate_motion`),
    unless `check_motion` is False (a workspace study asks about other pulley heights than the
    scenario's). `for_simulation` also checks that the log fits (`MAX_LOG_SAMPLES`) and warns,
    with a `TensionLimitWarning` (one per finding, with the time and the size of the excess),
    where the commands would exceed the tension limits (`Scenario.tension_limit_warnings`).
    """
    path = Path(path)
    if duration is not None:
        _check_duration(duration, "--duration")
    file_text = read_text(path, "scenario file", "YAML")
    _check_text(file_text, str(path))
    if text:
        _check_text(text, "--set")
    given = [option for option, value in (("--set", bool(text)),
                                          ("--duration", duration is not None)) if value]
    where = f"{path}{' with ' + ' and '.join(given) if given else ''}"
    try:
        scenario = yaml_load_typed(schema=Scenario, data=file_text, defaults=Scenario())
        if text:
            scenario = yaml_load_typed(schema=Scenario, data=text, defaults=scenario)
    except (RuntimeError, TypeError, ValueError, AssertionError, AttributeError) as e:
        raise InputError(f"{where}: {e}") from None
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=float(duration))
    try:
        scenario = apply_robot(_relative_files(scenario, path.parent))
        scenario.validate()
        if check_motion or for_simulation:
            scenario.validate_motion()
        if for_simulation:
            scenario.validate_log_size()
    except InputError as e:
        raise InputError(f"{where}: {e}") from None
    if for_simulation:
        for message in scenario.tension_limit_warnings():
            warnings.warn(TensionLimitWarning(f"{path}: {message}"), stacklevel=2)
    return scenario


class TensionLimitWarning(UserWarning):
    """The scenario's trajectory or start asks for more than the tension limits allow."""
