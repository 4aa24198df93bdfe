"""A scenario resolved once into what its closed loop is built from (`resolve`): two sides —
the true plant, with its deviations (`plant.deviations`, applied here and nowhere else:
`c4drake.scenario.deviations.true_scenario`), and the controller's model of it, built from
`controller.model` and the nominal plant alone (`Scenario.controller_view`) — and the loop's
common settings. The
build steps (`c4drake.build`) read this record, not the scenario's sections' defaults; an
override is `dataclasses.replace` on it (or on the scenario before resolving).

As Drake's hardware_sim keeps the scenario pure data and CASPR builds its model objects once
for the solver and the controller."""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.model.cables import CABLE_MODELS
from c4drake.control.control_law import ControllerGains
from c4drake.errors import InputError
from c4drake.model.frame import displaced_geometry, straight_pulley_forces
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.tensions import limits_text
from c4drake.model.wind import platform_wind_force
from c4drake.model.wrench import required_wrench
from c4drake.scenario.deviations import true_scenario


@dataclasses.dataclass(frozen=True)
class Side:
    """One side's model of the robot: the end-effector's `mass` (kg), principal moments
    `inertia` (kg·m², about the CG) and `cg_offset` (m); the ropes' `axial_stiffness` EA (N),
    `damping_ratio` ζ_c and `weight_per_length` w (N/m); the reels' `reel_radius` r (m) and
    `reel_inertia` J_r (kg·m²); `cable_model`, the registered class of `plant.model` (its
    capabilities: `on_winches`, `sags`, `has_state`, `takes_faults`, `straight_twin`); and
    `scenario`, the scenario this side's cable models are built from (`cable`): the true
    robot's (`true_scenario`: the scenario itself unless it has deviations) for the true plant,
    its `controller_view` for the controller's model."""

    scenario: object
    cable_model: type
    mass: float
    inertia: np.ndarray
    cg_offset: np.ndarray
    axial_stiffness: float
    damping_ratio: float
    reel_radius: float
    reel_inertia: float

    @property
    def weight_per_length(self) -> float:
        """w of the ropes (N per unstretched metre, `CableConfig.weight`)."""
        return self.scenario.plant.cable.weight()

    @property
    def geometry(self):
        """This side's geometry (the true one, with its anchors moved, for the plant)."""
        return self.scenario.geometry

    @property
    def model(self) -> str:
        """The registered name of the cable model (`plant.model`)."""
        return self.cable_model.name

    def cable(self, position, model=None):
        """This side's cables (`CableModel.from_scenario`) built for the end-effector at
        `position`, by the registered model `model` (default this side's)."""
        cls = self.cable_model if model is None else CABLE_MODELS[model]
        return cls.from_scenario(self.scenario, position)


def _side(scenario) -> Side:
    """The `Side` of `scenario`'s plant section as it stands (the true plant, or the
    controller's model once `controller_view` made it the plant)."""
    plant, geometry = scenario.plant, scenario.geometry
    cable = plant.cable
    return Side(scenario, CABLE_MODELS[plant.model], plant.mass,
                plant.inertia_moments(geometry.ee_side),
                np.asarray(plant.cg_offset, dtype=float), cable.axial_stiffness(),
                cable.damping_ratio, plant.reel_radius, cable.reel_inertia)


@dataclasses.dataclass(frozen=True)
class Resolved:
    """What the closed loop of `scenario` is built from (`resolve`).

    `plant`, `controller_model`: the two `Side`s (nothing on the controller's side reads
    `plant`). `t_min`, `t_max`: the tension bounds, one per cable (N); `tension_method`: the
    allocator's method name. `start_position`: where the end-effector starts at rest;
    `reference_position`: where cable models built for a reference pose are built (the start).
    `period`: the control loop's sampling period (s; 0 continuous); `encoder_period`: the
    encoders' (the loop linearised continuously reads them continuously, 0). `gains`: computed
    torque's gains; `schedule`: the scheduled LQR's gains (designed before the build,
    `c4drake.design.design_controller`; None for the other controllers). `duration`,
    `log_period`: the run's (s). `hold`: the fixed position a regulating loop holds (None: the
    path; a regulator sets it and `reference_position` to its point). `plant_geometry`: the true
    plant's robot, its pulleys displaced by a frame that bends (`start_pulleys`; the scenario's
    geometry itself for a rigid frame, and what every controller-side step keeps), and
    `frame_iterations`, the fixed-point steps that took (0 for a rigid frame)."""

    scenario: object
    plant: Side
    controller_model: Side
    t_min: np.ndarray
    t_max: np.ndarray
    tension_method: str
    start_position: np.ndarray
    reference_position: np.ndarray
    period: float
    encoder_period: float
    gains: ControllerGains
    duration: float
    log_period: float
    schedule: object = None
    hold: object = None
    plant_geometry: object = None
    frame_iterations: int = 0

    @property
    def geometry(self):
        """The nominal geometry, the controller's (the true plant's: `plant.geometry`)."""
        return self.scenario.geometry

    @property
    def num_cables(self) -> int:
        return self.scenario.geometry.num_cables


def static_wrench(scenario, position) -> np.ndarray:
    """The wrench the true plant's cables hold at rest at `position` (eq. 3): the end-effector's
    weight and the mean wind's drag on it at rest (`wind`; none in still air)."""
    plant = scenario.plant
    if scenario.wind.calm:
        return required_wrench(plant.mass, plant.cg_offset)
    drag = platform_wind_force(scenario.wind, position)
    return required_wrench(plant.mass, plant.cg_offset, np.concatenate([drag, np.zeros(3)]))


def start_pulleys(scenario, position):
    """(the true plant's geometry, the iterations) with the frame (`frame`) bent by the cables'
    forces at rest at `position` (`c4drake.model.frame.displaced_geometry`): the cables holding
    `static_wrench` on the displaced pulleys, by the scenario's allocator method on straight
    cables (`straight_pulley_forces`), or as the true plant's catenaries where its cables sag
    (`sagging_equilibrium` within the allocator's bounds: each cable's `force_on_end` plus the
    winch-side run's (0, 0, −T) at its pulley tension). The scenario's geometry itself and 0
    for a rigid frame."""
    geometry, frame = scenario.geometry, scenario.frame
    if frame is None or frame.rigid:
        return geometry, 0
    p = np.asarray(position, dtype=float)
    w = static_wrench(scenario, p)
    m = geometry.num_cables
    t_min, t_max = scenario.allocator.bounds(m)
    if CABLE_MODELS[scenario.plant.model].sags:
        rope = scenario.plant.cable.catenary()

        def forces(current):
            equilibrium = sagging_equilibrium(current, p, rope, w, t_min, t_max)
            if not equilibrium.ok:
                raise InputError(f"frame: the sagging cables have no static equilibrium at the "
                                 f"start {p.tolist()} within {limits_text(t_min, t_max)} "
                                 f"({equilibrium.status}) to load the towers with")
            F = np.array(equilibrium.catenary.force_on_end, dtype=float)
            F[:, 2] -= equilibrium.pulley_tensions
            return F
    else:
        method = scenario.allocator.make_method(m)

        def forces(current):
            tensions = np.maximum(method.solve(current.jacobian(p), w).tensions, 0.0)
            return straight_pulley_forces(current.anchor_points(),
                                          current.attachment_points(p), tensions)
    return displaced_geometry(geometry, frame, forces)


def resolve(scenario, schedule=None) -> Resolved:
    """The `Resolved` record of a validated `scenario` (with the LQR's `schedule`, if designed)."""
    start = scenario.start_position()
    t_min, t_max = scenario.allocator.bounds(scenario.geometry.num_cables)
    true = true_scenario(scenario)
    plant_geometry, iterations = start_pulleys(true, start)
    return Resolved(scenario, _side(true), _side(scenario.controller_view()), t_min, t_max,
                    scenario.allocator.method, start, start, scenario.controller.period,
                    scenario.sensors.encoders.period, scenario.controller.gains(),
                    scenario.simulation_duration(), scenario.log_period, schedule,
                    plant_geometry=plant_geometry, frame_iterations=iterations)
