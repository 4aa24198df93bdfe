"""The closed loop of the paper's figure 8 as a Drake Diagram, built from a scenario.

    trajectory_source ──q_d, q̇_d, q̈_d──▶ controller ──w──▶ allocator ──τ = r T──▶ plant
                                              ▲                ▲                   │
                                              └──── ee_state ──┴───────────────────┘

`build_closed_loop(scenario)` wires the systems with a `DiagramBuilder` and logs with
`VectorLogSink`s; each `make_*` builds one system from its part of the scenario, the plant's
cables by the cable model registered under `plant.model` (`c4drake.cables.CABLE_MODELS`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from c4drake.cables import CABLE_MODELS
from c4drake.scenario import Scenario
from c4drake.statics import required_wrench
from c4drake.systems.cable_faults import CableFaults
from c4drake.systems.cable_plant import CablePlant
from c4drake.systems.computed_torque import ComputedTorqueController
from c4drake.systems.scheduled_lqr import ScheduledLqrController
from c4drake.systems.tension_allocator import TensionAllocator
from c4drake.systems.trajectory_source import make_trajectory_source


@dataclasses.dataclass
class ClosedLoop:
    """The built diagram and handles on its systems and loggers."""

    diagram: Diagram
    plant: object
    controller: object
    allocator: object
    trajectory_source: object
    loggers: dict[str, VectorLogSink]
    visualizer: object = None
    faults: object = None


def make_plant(scenario: Scenario, reference_position=None):
    """The scenario's `CablePlant`: its end-effector on the cables of `plant.model`
    (`c4drake.cables.CABLE_MODELS`), built for the end-effector at `reference_position`
    (default: the start position) where the cable model needs one."""
    geometry, config = scenario.geometry, scenario.plant
    p = scenario.start_position() if reference_position is None else reference_position
    cable = CABLE_MODELS[config.model].from_scenario(scenario, p)
    return CablePlant(geometry, config.mass, config.inertia_moments(geometry.ee_side), cable,
                      config.cg_offset)


def make_controller(scenario: Scenario, gains=None, reference_position=None, schedule=None):
    """The scenario's controller (`controller.kind`) with the controller's model
    (`controller.model`; default the plant's, exact): computed torque (eq. 24) with `gains`
    (default the scenario's), or the scheduled LQR with `schedule` (default: designed for the
    scenario, `c4drake.studies.lqr_schedule.design_schedule`) for the plant built at
    `reference_position` (`make_plant`)."""
    mass, inertia, cg = scenario.controller.model.resolve(scenario.plant,
                                                          scenario.geometry.ee_side)
    if scenario.controller.kind == "lqr_scheduled":
        if schedule is None:
            from c4drake.studies.lqr_schedule import design_schedule
            schedule = design_schedule(scenario)
        p = scenario.start_position() if reference_position is None else reference_position
        allocation = scenario.allocator
        return ScheduledLqrController(
            scenario.geometry, schedule,
            CABLE_MODELS[scenario.plant.model].from_scenario(scenario, p),
            allocation.make_method(scenario.geometry.num_cables), allocation.saturation, mass,
            inertia, cg)
    return ComputedTorqueController(mass, inertia, cg, scenario.controller.gains()
                                    if gains is None else gains)


def make_allocator(scenario: Scenario, period=None):
    """The scenario's `TensionAllocator`, sampled every `period` s (default the controller's)."""
    allocation, plant_config = scenario.allocator, scenario.plant
    return TensionAllocator(
        scenario.geometry, allocation.make_method(scenario.geometry.num_cables),
        allocation.t_min, allocation.t_max, plant_config.reel_radius,
        scenario.controller.period if period is None else period,
        saturation=allocation.saturation, mass=plant_config.mass,
        cg_offset=plant_config.cg_offset)


def add_control_loop(builder, scenario: Scenario, gains=None, period=None,
                     reference_position=None, schedule=None):
    """Add plant, controller and allocator to `builder`, wired as in the paper's figure 8:
    ee_state → controller → desired_wrench → allocator → τ = r T (or T) → plant, with the
    scenario's `faults` (if any) applied by a `CableFaults` system "cable_faults" between the
    allocator and the plant; the plant's cable state feeds a controller that reads it (the
    scheduled LQR, with `schedule`). The controller's desired_* inputs are left for the
    caller. Returns (plant, controller, allocator)."""
    plant = builder.AddNamedSystem("plant", make_plant(scenario, reference_position))
    controller = builder.AddNamedSystem("controller", make_controller(
        scenario, gains, reference_position, schedule))
    allocator = builder.AddNamedSystem("allocator", make_allocator(scenario, period))
    ee_state = plant.GetOutputPort("ee_state")
    builder.Connect(ee_state, controller.GetInputPort("ee_state"))
    state_port = plant.cable.state_port
    if state_port is not None and controller.HasInputPort(state_port):
        builder.Connect(plant.GetOutputPort(state_port), controller.GetInputPort(state_port))
    builder.Connect(ee_state, allocator.GetInputPort("ee_state"))
    builder.Connect(controller.GetOutputPort("desired_wrench"),
                    allocator.GetInputPort("desired_wrench"))
    command = "cable_tensions" if scenario.plant.actuation == "tensions" else "actuator_torques"
    if scenario.faults:
        faults = builder.AddNamedSystem("cable_faults", make_faults(scenario))
        builder.Connect(allocator.GetOutputPort("cable_tensions"),
                        faults.GetInputPort("commanded_tensions"))
        builder.Connect(ee_state, faults.GetInputPort("ee_state"))
        builder.Connect(faults.GetOutputPort("cable_available"),
                        allocator.GetInputPort("cable_available"))
        builder.Connect(faults.GetOutputPort(command), plant.GetInputPort(command))
    else:
        builder.Connect(allocator.GetOutputPort(command), plant.GetInputPort(command))
    return plant, controller, allocator


def make_faults(scenario: Scenario) -> CableFaults:
    """The scenario's `faults` as a `CableFaults` system (a stuck winch's rope: `plant.cable`)."""
    cable = scenario.plant.cable
    return CableFaults(scenario.geometry,
                       [(f.kind, scenario.geometry.cable_names.index(str(f.cable)), f.time,
                         f.offset, f.rate) for f in scenario.faults],
                       scenario.plant.reel_radius, cable.axial_stiffness(), cable.damping_ratio,
                       scenario.plant.mass)


def build_closed_loop(scenario: Scenario, visualize: bool = False, meshcat=None,
                      visualizer_config=None) -> ClosedLoop:
    """The Diagram of `scenario`: trajectory → computed torque (eq. 24) → allocation → plant.

    The plant is rigid or elastic (`plant.model`); the controller's model of the end-effector is
    `controller.model` (default the plant's, the exact model). With
    `controller.period` > 0 the allocator samples its inputs — and so the controller, which is
    direct-feedthrough — every period and holds its outputs (zero-order hold). `visualize` adds
    the Meshcat visualiser (on `meshcat`, or a new one); without it nothing of Meshcat is built.
    The scenario must pass `validate` and `validate_motion` (InputError otherwise).
    """
    scenario.validate()
    scenario.validate_motion()
    geometry = scenario.geometry
    builder = DiagramBuilder()
    plant, controller, allocator = add_control_loop(builder, scenario)
    source = builder.AddSystem(make_trajectory_source(scenario.trajectory))
    for name in ("desired_position", "desired_velocity", "desired_acceleration"):
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    ee_state = plant.GetOutputPort("ee_state")

    ports = {"ee_state": ee_state,
             "desired_position": source.GetOutputPort("desired_position"),
             "desired_velocity": source.GetOutputPort("desired_velocity"),
             "desired_wrench": controller.GetOutputPort("desired_wrench"),
             "cable_tensions": allocator.GetOutputPort("cable_tensions"),
             "applied_tensions": plant.GetOutputPort("applied_tensions"),
             "allocation_status": allocator.GetOutputPort("allocation_status")}
    faults = (builder.GetMutableSubsystemByName("cable_faults") if scenario.faults else None)
    if faults is not None:
        ports["measured_tensions"] = faults.GetOutputPort("measured_tensions")
    loggers = {}
    for name, port in ports.items():
        loggers[name] = LogVectorOutput(port, builder, publish_period=scenario.log_period)
        loggers[name].set_name(f"log_{name}")
    visualizer = None
    if visualize:
        from c4drake.systems.visualizer import add_visualizer
        visualizer = add_visualizer(builder, plant, geometry, meshcat, scenario.trajectory,
                                    visualizer_config, duration=scenario.simulation_duration(),
                                    desired_position=source.GetOutputPort("desired_position"))
    diagram = builder.Build()
    diagram.set_name("c4_closed_loop")
    return ClosedLoop(diagram, plant, controller, allocator, source, loggers, visualizer, faults)


def set_rest_state(plant, allocator, plant_context, p, wrench) -> None:
    """The end-effector at rest at P = p, orientation zero, with the cables' state carrying the
    tensions the allocator gives for `wrench` (J T = w, eq. 3) where the cable model has state
    (an ideal cable's tension is the command itself)."""
    tensions = None
    if plant.cable.state_names:
        J = allocator.jacobian(np.concatenate([p, np.zeros(9)]))
        tensions = np.maximum(allocator.allocate(J, wrench).tensions, 0.0)
    plant.SetStaticEquilibrium(plant_context, p, tensions)


def set_start_state(loop: ClosedLoop, scenario: Scenario, context) -> None:
    """At rest at the start position, the cables holding the static wrench (eq. 3)."""
    config = scenario.plant
    set_rest_state(loop.plant, loop.allocator, loop.plant.GetMyMutableContextFromRoot(context),
                   scenario.start_position(), required_wrench(config.mass, config.cg_offset))
