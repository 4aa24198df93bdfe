"""The YAML schema of one closed-loop simulation (Drake's hardware_sim style).

A scenario is a tree of dataclasses loaded with pydrake's `yaml_load_typed`, which rejects
unknown keys; `load_scenario` (`c4drake.scenario.loading`) turns every loading mistake into one
`InputError` naming the field. Each section's `validate` checks its fields; the checks relating
sections are `c4drake.scenario.checks`.
Override fields in Python with `dataclasses.replace`, e.g.
`dataclasses.replace(scenario, duration=5.0)`, then call `scenario.validate()`.

(This module deliberately has no `from __future__ import annotations`: `yaml_load_typed` reads
the dataclass field types and does not resolve string annotations.)
"""

import dataclasses
import typing
from typing import Dict, List, Optional, Union

import numpy as np
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from c4drake.model import ropes
from c4drake.model.allocation import DEFAULT_SATURATION, SATURATIONS
from c4drake.model.cables import (ACTUATIONS, CABLE_MODELS, DEFAULT_ACTUATION,
                            wire_rope_axial_stiffness)
from c4drake.control.cascade import CascadeGains
from c4drake.model.catenary import ElasticCatenary
from c4drake.control.registry import CONTROLLERS
from c4drake.control.control_law import ControllerGains
from c4drake.errors import InputError
from c4drake.model.frame import FrameConfig, check_pulleys_on_towers
from c4drake.model.geometry import C4Geometry
from c4drake.printing import PrintConfig
from c4drake.model.rigid_body import inertia_matrix
from c4drake.model.robots import GenericRobot
from c4drake.scenario.checks import (check_controller, check_fault_plant, check_log_size,
                                     check_motion, check_robot_values,
                                     tension_limit_warnings)
from c4drake.scenario.deviations import DeviationsConfig
from c4drake.scenario.sensing import EstimatorConfig, FaultConfig, SensorsConfig
from c4drake.model.sensing import encoder_resolution
from c4drake.model.wrench import PAPER_MASS
from c4drake.model.tensions import METHODS, SpecifiedValues, get_method, method_options
from c4drake.printing.time_scaling import PrintTrajectory
from c4drake.model.trajectories import (CircleTrajectory, ContourWallTrajectory, OrientationProfile,
                                  WaypointTrajectory)
from c4drake.model.wind import WindConfig
from c4drake.validation import finite_number, one_of, positive_number, vector, vector3

#: The longest run, s: 11.6 days of simulated time, about 4 days of computing for the paper's
#: circle (real-time factor ≈ 3); the clock still resolves 1e-10 s (one ulp of 1e6 s).
MAX_DURATION = 1.0e6


def check_duration(value, field: str) -> float:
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
    #: A rope of the catalogue (`c4drake.model.ropes.ROPES`, e.g. "hmpe_12strand_8mm"): its weight and
    #: EA replace `diameter`, `modulus` and `fill_factor`.
    rope: Optional[str] = None
    #: w (N per unstretched metre) for the sagging cables; None: the rope's, or a 6×19 IWRC steel
    #: rope's of `diameter` (EN 12385-4, `c4drake.model.ropes.steel_wire_rope`).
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
    `c4drake.model.cables.CatenaryWinchCable`) or "lumped_mass" (chains of point masses on those
    reels, `LumpedMassPlant`). `deviations`: how the true robot differs from this nominal
    model (`DeviationsConfig`; the plant side only, `c4drake.scenario.deviations`)."""

    mass: float = PAPER_MASS
    inertia: Optional[list[float]] = None
    cg_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    reel_radius: float = 0.1
    actuation: str = DEFAULT_ACTUATION
    model: str = "rigid"
    cable: CableConfig = dataclasses.field(default_factory=CableConfig)
    #: Segments per cable of the lumped-mass plant (`plant.model: lumped_mass`).
    num_segments: int = 10
    deviations: DeviationsConfig = dataclasses.field(default_factory=DeviationsConfig)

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
        if not isinstance(self.deviations, DeviationsConfig):
            raise InputError(f"plant.deviations = {self.deviations!r}: must be a "
                             "DeviationsConfig")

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


#: The controllers a scenario chooses from (`controller.kind`, `c4drake.control.registry`).
CONTROLLER_KINDS = tuple(CONTROLLERS)


@dataclasses.dataclass
class CascadeConfig(CascadeGains):
    """The cascade (`controller.kind: cascade`, `c4drake.control.cascade`): its `CascadeGains` — per-winch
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
    between (`c4drake.control.lqr.GainSchedule`)."""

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
    """The composite controller's fast term (`c4drake.control.composite`): `fast_damping` ζ_f, the
    damping ratio k_f = 2 ζ_f √(J_r EA / ℓ) gives each reel on its cable (0: no fast term);
    `reel_feedforward`: add the reels' inertia, −(J_r / r) L̈, to the slow command."""

    fast_damping: float = 1.0
    reel_feedforward: bool = True

    def validate(self) -> None:
        finite_number(self.fast_damping, "controller.composite.fast_damping", "1", 0.0)
        if not isinstance(self.reel_feedforward, bool):
            raise InputError(f"controller.composite.reel_feedforward = "
                             f"{self.reel_feedforward!r}: must be true or false")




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
    #: "computed_torque" (the paper's, eq. 24), "lqr_scheduled" (`c4drake.control.lqr`: LQR with
    #: computed torque's inverse-optimal weights at `omega_n`, `zeta`, on the linearised
    #: plant + allocator, gains scheduled over the workspace by `schedule`), "cascade"
    #: (`c4drake.control.cascade`: winch loops on the set-points of the inverse kinematics with sag,
    #: under an outer loop, settings in `cascade`; cables on winches, sampled) or "composite"
    #: (`c4drake.control.composite`: computed torque at `omega_n`, `zeta` plus the fast term of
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
    """Tension allocation (`TensionAllocator`): `method` one of `c4drake.model.tensions.METHODS`:
    "qp" (default), "particular", "homogeneous" (needs `null_vector`, the paper's {w} of eq. 6:
    1 or 12 values, N), "nnls" or "specified_values" (needs `lower_tensions` t_5 … t_8, eq. 8:
    1 or 4 values, N);
    bounds `t_min`, `t_max` (N; 1 value for every cable or one per cable, t_min < t_max for
    each; a generic robot's own fill them); for the QP, `t_ref` and `weights` (1 or 12 values) of
    min Σ q_k (T_k − T_ref,k)² (T_ref defaults to t_min), and `saturation`, what the QP does
    with a wrench it cannot supply within the bounds: "scale" (the largest feasible step from
    the static wrench towards it, same direction) or "closest" (the least-squares closest).
    `options`: the method's further options by name (numbers; `c4drake.model.tensions.method_options`),
    e.g. `{method: p_norm, options: {p: 4}}`. `cables`: the allocator's model of the cables,
    "straight" (massless, eq. 3–4: `method` on J) or "catenary" (the elastic catenaries of
    `plant.cable`, `SaggingAllocator` by `c4drake.model.sagging.sagging_equilibrium`, within t_min,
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
    replaces `trajectory`). `wind`: the wind on the end-effector (`c4drake.model.wind.WindConfig`:
    mean speed and direction, height profile, Kaimal gusts with a seed, drag coefficients and
    areas; default `mean_speed: 0`, still air, today's results): the true plant's disturbance, an
    unknown one to the controllers, and the statics' steady load (`c4drake workspace`).
    `frame`: towers that bend (`c4drake.model.frame.FrameConfig`, e.g. `frame: {}` for the
    default steel towers; None, the default, or `modulus: .inf`: the rigid frame): the true
    plant's pulleys sit where the cables' forces at the start pose move them, the controllers
    keep the nominal ones (`c4drake.scenario.resolve`).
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
    wind: WindConfig = dataclasses.field(default_factory=WindConfig)
    frame: Optional[FrameConfig] = None

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        for name in ("geometry", "plant", "trajectory", "controller", "allocator"):
            value = getattr(self, name)
            expected = (typing.get_args(Trajectory) if name == "trajectory" else
                        typing.get_args(Geometry) if name == "geometry" else
                        (FIELD_TYPES[name],))
            if not isinstance(value, expected):
                raise InputError(f"{name} = {value!r}: must be a "
                                 f"{' or '.join(t.__name__ for t in expected)}")
            if name == "allocator":
                value.validate(self.geometry.num_cables)
            else:
                value.validate()
        if isinstance(self.geometry, GenericRobot):
            check_robot_values(self)
        self._validate_simulator()
        check_duration(self.simulation_duration(), "duration")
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
        self._validate_outdoors()
        self.plant.deviations.validate(self.geometry.num_cables)
        check_controller(self)

    def _validate_outdoors(self) -> None:
        if not isinstance(self.wind, WindConfig):
            raise InputError(f"wind = {self.wind!r}: must be a WindConfig (mean_speed, "
                             "direction, …)")
        self.wind.validate()
        if self.frame is None:
            return
        if not isinstance(self.frame, FrameConfig):
            raise InputError(f"frame = {self.frame!r}: must be a FrameConfig (section, "
                             "outer_size, wall, modulus, …) or left out (a rigid frame)")
        self.frame.validate()
        if not self.frame.rigid:
            check_pulleys_on_towers(self.geometry, self.frame)

    def frame_or_rigid(self) -> FrameConfig:
        """`frame`, or the rigid frame's towers (`modulus` inf) when it is left out: where the
        towers stand, for the cable–frame distances."""
        return self.frame if self.frame is not None else FrameConfig(modulus=np.inf)

    def _validate_sensing(self) -> None:
        for name, kind in (("sensors", SensorsConfig), ("estimator", EstimatorConfig)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"{name} = {getattr(self, name)!r}: must be a {kind.__name__}")
        self.sensors.validate(self.geometry.num_cables)
        self.estimator.validate()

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
        check_fault_plant(self)

    def validate_log_size(self) -> None:
        """For a simulation: InputError if the loggers would not fit (`checks.check_log_size`)."""
        check_log_size(self)

    def path_samples(self, duration=None, max_samples=2001):
        """(t, q_d, q̇_d, q̈_d) of the trajectory at evenly spaced times over the run."""
        duration = self.simulation_duration() if duration is None else duration
        t = np.linspace(0.0, duration, int(min(max_samples, max(101, duration / 0.05 + 1))))
        return (t, *self.trajectory.evaluate(t))

    def validate_motion(self) -> None:
        """For a simulation: InputError unless the start and the path lie inside the frame
        (`checks.check_motion`). Separate from `validate`: a workspace study may take an
        outline outside that range."""
        check_motion(self)

    def tension_limit_warnings(self) -> list[str]:
        """Where the trajectory asks for more than the tension limits allow, as messages
        (`checks.tension_limit_warnings`)."""
        return tension_limit_warnings(self)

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


FIELD_TYPES = {"geometry": C4Geometry, "plant": PlantConfig, "controller": ControllerConfig,
                "allocator": AllocatorConfig}
