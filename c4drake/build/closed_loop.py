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
from pydrake.systems.primitives import Adder, LogVectorOutput, VectorLogSink, ZeroOrderHold

from c4drake.allocation import Allocator
from c4drake.cables import CABLE_MODELS, ElasticCatenary, LumpedMassCable, cable_damping
from c4drake.cascade import elastic_setpoints, joint_reference, sagging_setpoints
from c4drake.errors import InputError
from c4drake.lumped_mass import chain_equilibrium_lengths
from c4drake.scenario import Scenario
from c4drake.statics import required_wrench, sagging_equilibrium
from c4drake.systems.cable_faults import CableFaults
from c4drake.systems.cable_plant import CablePlant
from c4drake.systems.cascade_controller import CascadeController
from c4drake.systems.composite_controller import CompositeController
from c4drake.systems.computed_torque import ComputedTorqueController
from c4drake.systems.external_wrench import ExternalWrenchSource
from c4drake.systems.load_cells import LoadCells
from c4drake.systems.lumped_mass_plant import LumpedMassPlant
from c4drake.systems.pose_sensor import PoseSensor
from c4drake.systems.sagging_allocator import SaggingAllocator
from c4drake.systems.state_estimator import StateEstimator
from c4drake.systems.scheduled_lqr import ScheduledLqrController
from c4drake.systems.tension_allocator import TensionAllocator
from c4drake.systems.trajectory_source import (ORIENTATION_PORTS, make_orientation_source,
                                               make_trajectory_source)
from c4drake.systems.winch_encoders import WinchEncoders
from c4drake.tensions import limits_text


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
    estimator: object = None


def make_plant(scenario: Scenario, reference_position=None):
    """The scenario's `CablePlant`: its end-effector on the cables of `plant.model`
    (`c4drake.cables.CABLE_MODELS`; a `LumpedMassPlant` for lumped-mass cables), built for the
    end-effector at `reference_position` (default: the start position) where the cable model
    needs one."""
    geometry, config = scenario.geometry, scenario.plant
    p = scenario.start_position() if reference_position is None else reference_position
    cable = CABLE_MODELS[config.model].from_scenario(scenario, p)
    plant = LumpedMassPlant if isinstance(cable, LumpedMassCable) else CablePlant
    return plant(geometry, config.mass, config.inertia_moments(geometry.ee_side), cable,
                 config.cg_offset)


def make_controller(scenario: Scenario, gains=None, reference_position=None, schedule=None):
    """The scenario's controller (`controller.kind`) with the controller's model
    (`controller.model`; default the plant's, exact): computed torque (eq. 24) with `gains`
    (default the scenario's), or the scheduled LQR with `schedule` (its gains, designed before
    the build: `c4drake.design.design_controller`) on the cables of the
    controller's model built at `reference_position` (`Scenario.controller_view`; for sagging
    cables their straight elastic twin, on which the LQR is designed), or the composite
    controller (`make_composite_controller`); computed torque gets the orientation ports when
    the scenario has an orientation profile."""
    mass, inertia, cg = scenario.controller.model.resolve(scenario.plant,
                                                          scenario.geometry.ee_side)
    if scenario.controller.kind == "lqr_scheduled":
        if schedule is None:
            raise InputError("controller.kind = 'lqr_scheduled': the build needs its gain "
                             "schedule, designed before it (c4drake.design.design_controller)")
        p = scenario.start_position() if reference_position is None else reference_position
        allocation, view = scenario.allocator, scenario.controller_view()
        twin = "elastic" if view.plant.model == "catenary" else view.plant.model
        return ScheduledLqrController(
            scenario.geometry, schedule, CABLE_MODELS[twin].from_scenario(view, p),
            allocation.make_method(scenario.geometry.num_cables), allocation.saturation, mass,
            inertia, cg)
    if scenario.controller.kind == "composite":
        return make_composite_controller(scenario, gains)
    return ComputedTorqueController(mass, inertia, cg, scenario.controller.gains()
                                    if gains is None else gains,
                                    scenario.orientation is not None)


def make_composite_controller(scenario: Scenario, gains=None) -> CompositeController:
    """The scenario's `CompositeController`: computed torque with `gains` (default the
    scenario's), the fast term of `controller.composite`, on the controller's model of the
    end-effector, ropes and reels (`controller.model`; default the plant's)."""
    model = scenario.controller.model
    mass, inertia, cg = model.resolve(scenario.plant, scenario.geometry.ee_side)
    EA, reel_inertia = model.rope(scenario.plant)
    config = scenario.controller.composite
    return CompositeController(
        scenario.geometry, mass, inertia, cg,
        scenario.controller.gains() if gains is None else gains, scenario.plant.reel_radius,
        reel_inertia, EA, config.fast_damping, config.reel_feedforward)


#: The weight (N/m) of the estimator's rope for straight elastic cables (`plant.model:
#: elastic`): the elastic catenary's w → 0 limit is the straight cable of eq. 4 (Irvine 1981);
#: at this weight a 50 m span under 100 N sags by w ℓ² / 8H ≈ 3e-12 m.
STRAIGHT_ROPE_WEIGHT = 1.0e-9


def controller_rope(scenario: Scenario):
    """The controller's model of the cables as an `ElasticCatenary`: the rope weight and EA of
    `controller.model` (`Scenario.controller_view`); for straight elastic cables
    (`plant.model: elastic`) the weightless limit (`STRAIGHT_ROPE_WEIGHT`)."""
    cable = scenario.controller_view().plant.cable
    weight = cable.weight() if scenario.plant.model == "catenary" else STRAIGHT_ROPE_WEIGHT
    return ElasticCatenary(weight, cable.axial_stiffness())


def make_joint_reference(scenario: Scenario, hold=None, progress=None):
    """The cascade's set-points (`c4drake.cascade.joint_reference`) along the scenario's path,
    sampled every `controller.cascade.setpoint_spacing` s over the run, or held at the point
    `hold` (a regulator): with sag for the catenary plant, else straight elastic cables with
    the scenario's tension method; the controller's model of the end-effector, ropes and
    dashpots (`Scenario.controller_view`)."""
    mass, _, cg = scenario.controller.model.resolve(scenario.plant, scenario.geometry.ee_side)
    geometry, allocation = scenario.geometry, scenario.allocator
    cable = scenario.controller_view().plant.cable
    EA = cable.axial_stiffness()
    if scenario.plant.model == "catenary":
        solve = sagging_setpoints(geometry, controller_rope(scenario), *allocation.uniform_bounds(
            geometry.num_cables, "the cascade"), allocation.t_ref)
    else:
        solve = elastic_setpoints(geometry, Allocator(
            allocation.make_method(geometry.num_cables), allocation.saturation, mass, cg), EA)
    if hold is not None:
        return joint_reference(np.zeros(1), np.asarray(hold, dtype=float).reshape(1, 3),
                               np.zeros((1, 3)), mass, solve, cg, progress)
    duration = scenario.simulation_duration()
    spacing = scenario.controller.cascade.setpoint_spacing
    t = np.linspace(0.0, duration, max(2, int(np.ceil(duration / spacing)) + 1))
    p, v, a = scenario.trajectory.evaluate(t)
    # The dashpots of the plant's cables (`ElasticWinchCable.from_scenario`): on the straight
    # lengths at the start, the reels' zero.
    damping = cable_damping(EA, geometry.cable_lengths(scenario.start_position()), mass,
                            cable.damping_ratio)
    return joint_reference(t, p, a, mass, solve, cg, progress, geometry, damping, v)


def make_cascade(scenario: Scenario, cable, hold=None) -> CascadeController:
    """The scenario's `CascadeController` for the plant's winch `cable` model (its reels'
    zero), regulating to `hold` if given, else following the path (`make_joint_reference`)."""
    mass, _, cg = scenario.controller.model.resolve(scenario.plant, scenario.geometry.ee_side)
    _, reel_inertia = scenario.controller.model.rope(scenario.plant)
    allocation = scenario.allocator
    return CascadeController(
        scenario.geometry, make_joint_reference(scenario, hold), scenario.controller.cascade.gains(),
        cable.unstretched_lengths, cable.reel_radius, reel_inertia, scenario.controller.period,
        mass, cg, scenario.estimator.source == "estimate",
        allocation.uniform_bounds(scenario.geometry.num_cables, "the cascade"),
        controller_rope(scenario) if scenario.plant.model == "catenary" else None,
        allocation.t_ref)


def add_cascade_loop(builder, scenario: Scenario, plant, hold=None):
    """The cascade's loop: the controller drives the plant's winches; its inner loops read the
    plant's `reel_state`, or with `estimator.source` "estimate" the encoders on the reels'
    free lengths, and its outer loop the plant's `ee_state` or the `StateEstimator`'s (forward
    kinematics with sag). Returns the controller."""
    controller = builder.AddNamedSystem("controller", make_cascade(scenario, plant.cable, hold))
    builder.Connect(controller.GetOutputPort("actuator_torques"),
                    plant.GetInputPort("actuator_torques"))
    if scenario.estimator.source == "estimate":
        feedback = add_state_estimator(builder, scenario, plant, controller)
        encoders = builder.GetMutableSubsystemByName("winch_encoders")
        builder.Connect(encoders.GetOutputPort("measured_lengths"),
                        controller.GetInputPort("measured_lengths"))
        estimator = builder.GetMutableSubsystemByName("state_estimator")
        if estimator.HasInputPort("balance_wrench"):
            builder.Connect(controller.GetOutputPort("static_wrench"),
                            estimator.GetInputPort("balance_wrench"))
    else:
        feedback = plant.GetOutputPort("ee_state")
        builder.Connect(plant.GetOutputPort("reel_state"), controller.GetInputPort("reel_state"))
    builder.Connect(feedback, controller.GetInputPort("ee_state"))
    return controller


def make_allocator(scenario: Scenario, period=None):
    """The scenario's `TensionAllocator` (or `SaggingAllocator` for `allocator.cables:
    catenary`), sampled every `period` s (default the controller's), on the controller's model
    of the end-effector and ropes (`Scenario.controller_view`)."""
    allocation, model = scenario.allocator, scenario.controller_view().plant
    if allocation.cables == "catenary":
        return SaggingAllocator(scenario.geometry, model.cable.catenary(),
                                *allocation.uniform_bounds(scenario.geometry.num_cables,
                                                           "the catenary allocator"),
                                model.reel_radius,
                                scenario.controller.period if period is None else period)
    return TensionAllocator(
        scenario.geometry, allocation.make_method(scenario.geometry.num_cables),
        allocation.t_min, allocation.t_max, model.reel_radius,
        scenario.controller.period if period is None else period,
        saturation=allocation.saturation, mass=model.mass, cg_offset=model.cg_offset)


def add_control_loop(builder, scenario: Scenario, gains=None, period=None,
                     reference_position=None, plant=None, allocator=None, schedule=None):
    """Add plant, controller and allocator to `builder`, wired as in the paper's figure 8:
    ee_state → controller → desired_wrench → allocator → τ = r T (or T) → plant, with the
    scenario's `faults` (if any) applied by a `CableFaults` system "cable_faults" between the
    allocator and the plant, and with `estimator.source` "estimate" the controller and the
    allocator fed by the `StateEstimator` on the encoders (`add_state_estimator`) instead of
    the plant's state; the plant's cable state feeds a controller that reads it (the
    scheduled LQR, with `schedule`). The controller's desired_* inputs are left for the
    caller. `plant`, `allocator`: systems to use in place of the scenario's (e.g. other
    cables, the `SaggingAllocator`). The composite controller's reel torques join the
    allocator's before the plant (`add_composite_torques`). Returns (plant, controller,
    allocator)."""
    plant = builder.AddNamedSystem("plant", make_plant(scenario, reference_position)
                                   if plant is None else plant)
    if scenario.controller.kind == "cascade":
        controller = add_cascade_loop(builder, scenario, plant, reference_position)
        return plant, controller, controller
    controller = builder.AddNamedSystem("controller", make_controller(
        scenario, gains, reference_position, schedule))
    allocator = builder.AddNamedSystem("allocator", make_allocator(scenario, period)
                                       if allocator is None else allocator)
    ee_state = plant.GetOutputPort("ee_state")
    feedback = ee_state
    if scenario.estimator.source == "estimate":
        feedback = add_state_estimator(builder, scenario, plant, controller, period,
                                       reference_position)
    builder.Connect(feedback, controller.GetInputPort("ee_state"))
    state_port = getattr(getattr(plant, "cable", None), "state_port", None)
    if state_port is not None and controller.HasInputPort(state_port):
        builder.Connect(plant.GetOutputPort(state_port), controller.GetInputPort(state_port))
    builder.Connect(feedback, allocator.GetInputPort("ee_state"))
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
    elif scenario.controller.kind == "composite":
        add_composite_torques(builder, scenario, allocator, controller, plant, period)
    else:
        builder.Connect(allocator.GetOutputPort(command), plant.GetInputPort(command))
    return plant, controller, allocator


def add_composite_torques(builder, scenario: Scenario, allocator, controller, plant,
                          period=None) -> None:
    """The composite law's reel torques (`CompositeController`) added to the allocator's
    τ = r T ("composite_torques", an `Adder`) before the plant; sampled every `period` s
    (default the controller's) by a `ZeroOrderHold` ("reel_torque_hold") in step with the
    allocator."""
    period = scenario.controller.period if period is None else float(period)
    torques = controller.GetOutputPort("reel_torques")
    if period > 0.0:
        hold = builder.AddNamedSystem("reel_torque_hold", ZeroOrderHold(
            period, scenario.geometry.num_cables))
        builder.Connect(torques, hold.get_input_port())
        torques = hold.get_output_port()
    adder = builder.AddNamedSystem("composite_torques",
                                   Adder(2, scenario.geometry.num_cables))
    builder.Connect(allocator.GetOutputPort("actuator_torques"), adder.get_input_port(0))
    builder.Connect(torques, adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), plant.GetInputPort("actuator_torques"))


def make_encoders(scenario: Scenario, period=None, reference_position=None,
                  home=None) -> WinchEncoders:
    """The scenario's `WinchEncoders` (`sensors.encoders`), zeroed at `home` (m; default the
    straight cable lengths of `reference_position`, default the start), read every `period` s
    (default the scenario's encoder period; 0 continuously, without noise)."""
    config = scenario.sensors.encoders
    p = scenario.start_position() if reference_position is None else reference_position
    period = config.period if period is None else float(period)
    if home is None:
        home = scenario.geometry.cable_lengths(np.asarray(p, dtype=float))
    return WinchEncoders(home,
                         scenario.plant.reel_radius, config.counts_per_turn, period,
                         config.noise if period > 0.0 else 0.0, config.seed)


def make_estimator(scenario: Scenario, sample_period=None, rope=None) -> StateEstimator:
    """The scenario's `StateEstimator` (`estimator`) with the controller's model, for encoders
    read every `sample_period` s (default the scenario's encoder period); with a `rope`, on the
    reels' free lengths, by the forward kinematics with sag."""
    mass, inertia, cg = scenario.controller.model.resolve(scenario.plant,
                                                          scenario.geometry.ee_side)
    config = scenario.estimator
    period = scenario.sensors.encoders.period if sample_period is None else sample_period
    return StateEstimator(scenario.geometry, mass, inertia, cg, config.bandwidth,
                          config.damping, scenario.estimator_tolerance(), period, rope)


def add_state_estimator(builder, scenario: Scenario, plant, controller, period=None,
                        reference_position=None):
    """Add "winch_encoders" on the plant's cable lengths and "state_estimator" on them and on the
    controller's desired wrench; returns the estimator's `ee_state` port. With the loop's
    `period` 0 (the linearisation's continuous loop) the encoders are read continuously, else
    every `sensors.encoders.period`. On a plant whose cables are wound on winches (elastic
    cables, straight or sagging) the encoders count the reels' free lengths and the estimator,
    reading them every `estimator.period` ("estimator_encoders": the same encoders read at that
    rate), solves the forward kinematics with the ropes' stretch and sag
    (`sagging_forward_kinematics` of `controller_rope`) for the wrench on its `balance_wrench`
    input: the cascade connects its set-points' static wrench, any other controller its
    desired wrench here, sampled with the readings ("balance_wrench_hold"; a wrench that
    changed between readings would make the estimator solve again at every step); the
    observer's model then takes the desired wrench as the allocator does, held every control
    period ("desired_wrench_hold")."""
    sample_period = 0.0 if period == 0.0 else None
    on_reels = CABLE_MODELS[scenario.plant.model].on_winches
    encoders = builder.AddNamedSystem("winch_encoders", make_encoders(
        scenario, sample_period, reference_position,
        plant.cable.unstretched_lengths if on_reels else None))
    reading_period = scenario.estimator.period if on_reels else None
    estimator = builder.AddNamedSystem("state_estimator", make_estimator(
        scenario, reading_period if reading_period is not None else sample_period,
        controller_rope(scenario) if on_reels else None))
    lengths = plant.GetOutputPort("free_lengths" if on_reels else "cable_lengths")
    builder.Connect(lengths, encoders.GetInputPort("cable_lengths"))
    readings = encoders.GetOutputPort("measured_lengths")
    if reading_period is not None:
        sampled = builder.AddNamedSystem("estimator_encoders", make_encoders(
            scenario, reading_period, reference_position, plant.cable.unstretched_lengths))
        builder.Connect(lengths, sampled.GetInputPort("cable_lengths"))
        readings = sampled.GetOutputPort("measured_lengths")
    builder.Connect(readings, estimator.GetInputPort("measured_lengths"))
    wrench = controller.GetOutputPort("desired_wrench")
    if on_reels and scenario.controller.kind != "cascade":
        reading = reading_period if reading_period is not None else sample_period
        builder.Connect(_held(builder, "balance_wrench_hold", wrench,
                              scenario.sensors.encoders.period if reading is None else reading),
                        estimator.GetInputPort("balance_wrench"))
        wrench = _held(builder, "desired_wrench_hold", wrench, scenario.controller.period
                       if period is None else period)
    builder.Connect(wrench, estimator.GetInputPort("desired_wrench"))
    return estimator.GetOutputPort("ee_state")


def _held(builder, name, port, period):
    """`port` through a `ZeroOrderHold` `name` sampling every `period` s (`port` itself for
    `period` 0)."""
    if not period > 0.0:
        return port
    hold = builder.AddNamedSystem(name, ZeroOrderHold(period, port.size()))
    builder.Connect(port, hold.get_input_port())
    return hold.get_output_port()


def motor_ports(builder, plant) -> dict:
    """On a plant with winches, the output ports of the motors' torques ("motor_torques": the
    port that drives the plant's `actuator_torques`) and of its "reel_state"; else none."""
    if not (plant.HasOutputPort("reel_state") and plant.HasInputPort("actuator_torques")):
        return {}
    index = plant.GetInputPort("actuator_torques").get_index()
    for (system, port), (source, output) in builder.connection_map().items():
        if system is plant and port == index:
            return {"motor_torques": source.get_output_port(output),
                    "reel_state": plant.GetOutputPort("reel_state")}
    return {}


def add_sensors(builder, scenario: Scenario, plant, faults=None) -> dict:
    """The enabled `LoadCells` ("load_cells", reading the applied tensions, or `faults`'
    measured ones with their drift) and `PoseSensor` ("pose_sensor"); their output ports by
    log name."""
    ports = {}
    config = scenario.sensors
    if config.load_cells.enabled:
        cells = config.load_cells
        load_cells = builder.AddNamedSystem("load_cells", LoadCells(
            scenario.geometry.num_cables, cells.period, cells.noise, cells.bias, cells.seed))
        sensed = (faults.GetOutputPort("measured_tensions") if faults is not None
                  else plant.GetOutputPort("applied_tensions"))
        builder.Connect(sensed, load_cells.GetInputPort("tensions"))
        ports["load_cell_tensions"] = load_cells.GetOutputPort("measured_tensions")
    if config.pose_sensor.enabled:
        tracker = config.pose_sensor
        sensor = builder.AddNamedSystem("pose_sensor", PoseSensor(
            tracker.period, tracker.position_noise, tracker.orientation_noise, tracker.seed))
        builder.Connect(plant.GetOutputPort("ee_state"), sensor.GetInputPort("ee_state"))
        ports["external_pose"] = sensor.GetOutputPort("measured_pose")
    return ports


def make_faults(scenario: Scenario) -> CableFaults:
    """The scenario's `faults` as a `CableFaults` system (a stuck winch's rope: `plant.cable`)."""
    cable = scenario.plant.cable
    return CableFaults(scenario.geometry,
                       [(f.kind, scenario.geometry.cable_names.index(str(f.cable)), f.time,
                         f.offset, f.rate) for f in scenario.faults],
                       scenario.plant.reel_radius, cable.axial_stiffness(), cable.damping_ratio,
                       scenario.plant.mass)


def build_closed_loop(scenario: Scenario, visualize: bool = False, meshcat=None,
                      visualizer_config=None, plant=None, allocator=None,
                      schedule=None) -> ClosedLoop:
    """The Diagram of `scenario`: trajectory → computed torque (eq. 24) → allocation → plant.

    The plant is rigid or elastic (`plant.model`); the controller's model of the end-effector is
    `controller.model` (default the plant's, the exact model). With
    `controller.period` > 0 the allocator samples its inputs — and so the controller, which is
    direct-feedthrough — every period and holds its outputs (zero-order hold). `visualize` adds
    the Meshcat visualiser (on `meshcat`, or a new one); without it nothing of Meshcat is built.
    `plant`, `allocator`: systems in place of the scenario's (`add_control_loop`); `schedule`:
    the scheduled LQR's gains (`c4drake.design.design_controller`). The scenario
    must pass `validate` and `validate_motion` (InputError otherwise). A trajectory with
    `external_wrench(t)` (a planned print) also drives the plant's `external_wrench` input (the
    nozzle's reaction, the hose's weight), unknown to the controller.
    """
    scenario.validate()
    scenario.validate_motion()
    geometry = scenario.geometry
    builder = DiagramBuilder()
    plant, controller, allocator = add_control_loop(builder, scenario, plant=plant,
                                                    allocator=allocator, schedule=schedule)
    source = builder.AddSystem(make_trajectory_source(scenario.trajectory))
    for name in ("desired_position", "desired_velocity", "desired_acceleration"):
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    if scenario.orientation is not None:
        orientation = builder.AddSystem(make_orientation_source(scenario.orientation))
        for name in ORIENTATION_PORTS:
            builder.Connect(orientation.GetOutputPort(name), controller.GetInputPort(name))
    if hasattr(scenario.trajectory, "external_wrench"):
        loads = builder.AddNamedSystem("external_wrench", ExternalWrenchSource(
            scenario.trajectory))
        builder.Connect(loads.get_output_port(), plant.GetInputPort("external_wrench"))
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
    if scenario.estimator.source == "estimate":
        estimator = builder.GetMutableSubsystemByName("state_estimator")
        ports["estimated_state"] = estimator.GetOutputPort("ee_state")
        ports["measured_lengths"] = builder.GetMutableSubsystemByName(
            "winch_encoders").GetOutputPort("measured_lengths")
    ports.update(add_sensors(builder, scenario, plant, faults))
    ports.update(motor_ports(builder, plant))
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
    estimator = (diagram.GetSubsystemByName("state_estimator")
                 if scenario.estimator.source == "estimate" else None)
    return ClosedLoop(diagram, plant, controller, allocator, source, loggers, visualizer, faults,
                      estimator)


def set_rest_state(plant, allocator, plant_context, p, wrench) -> None:
    """The end-effector at rest at P = p, orientation zero, with the cables' state carrying the
    tensions the allocator gives for `wrench` (J T = w, eq. 3) where the cable model has state
    (an ideal cable's tension is the command itself; under the cascade, its set-points' first
    tensions); cables that sag hold `wrench` as `sagging_equilibrium` does
    (`set_sagging_rest_state`)."""
    weight = getattr(plant.cable, "weight_per_length", None)
    if weight is not None:
        set_sagging_rest_state(plant, plant_context, p, wrench, *allocator.tension_limits,
                               t_ref=getattr(allocator, "tension_reference", None))
        return
    tensions = None
    if isinstance(allocator, CascadeController):
        tensions = allocator.reference.at(0.0)[3]
    elif plant.cable.state_names:
        J = allocator.jacobian(np.concatenate([p, np.zeros(9)]))
        tensions = np.maximum(allocator.allocate(J, wrench).tensions, 0.0)
    plant.SetStaticEquilibrium(plant_context, p, tensions)


def set_sagging_rest_state(plant, plant_context, p, wrench, t_min=0.0, t_max=10_000.0,
                           t_ref=None):
    """A plant whose cables sag (catenary or lumped-mass) at rest at P = p, orientation zero:
    the reels paying out the unstretched lengths of `sagging_equilibrium` for `wrench` (the
    cables' rope, tension bounds [t_min, t_max] (one value each or one per cable), nearest
    `t_ref`), so that the cables hold the end-effector
    (lumped-mass chains: the nearest lengths whose chains hold it, `chain_equilibrium_lengths`,
    O(1/N²) away; their winches' torques are then O(1/N²) off balance). Returns the `SaggingEquilibrium`; InputError where it
    has none."""
    cable = plant.cable
    rope = ElasticCatenary(cable.weight_per_length, cable.axial_stiffness)
    equilibrium = sagging_equilibrium(plant.geometry, p, rope, wrench, t_min, t_max, t_ref=t_ref)
    if not equilibrium.ok:
        raise InputError(f"position = {np.asarray(p).tolist()}: the sagging cables have no "
                         f"static equilibrium there within {limits_text(t_min, t_max)} "
                         f"({equilibrium.status})")
    if isinstance(plant, LumpedMassPlant):
        attachments = plant.geometry.attachment_points(p)
        lengths = chain_equilibrium_lengths(
            attachments, plant.geometry.anchor_points(), equilibrium.unstretched_lengths,
            cable.num_segments, cable.weight_per_length, cable.axial_stiffness,
            attachments - np.asarray(p, dtype=float), wrench)
        plant.SetStaticEquilibrium(plant_context, p, unstretched_lengths=lengths)
    else:
        plant.SetState(plant_context, p,
                       cable_state=cable.state_for_lengths(equilibrium.unstretched_lengths))
    return equilibrium


def set_start_state(loop: ClosedLoop, scenario: Scenario, context) -> None:
    """At rest at the start position, the cables holding the static wrench (eq. 3); the
    estimator, if any, starts from that state (the robot homed there)."""
    config = scenario.plant
    plant_context = loop.plant.GetMyMutableContextFromRoot(context)
    set_rest_state(loop.plant, loop.allocator, plant_context, scenario.start_position(),
                   required_wrench(config.mass, config.cg_offset))
    if loop.estimator is not None:
        loop.estimator.SetEstimate(loop.estimator.GetMyMutableContextFromRoot(context),
                                   loop.plant.GetOutputPort("ee_state").Eval(plant_context))
