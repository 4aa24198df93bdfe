"""The closed loop of the paper's figure 8 as a Drake Diagram, built from a scenario.

    trajectory_source ──q_d, q̇_d, q̈_d──▶ controller ──w──▶ allocator ──τ = r T──▶ plant
                                              ▲                ▲                   │
                                              └──── ee_state ──┴───────────────────┘

`build_closed_loop(scenario)` resolves the scenario once (`c4drake.scenario.resolve`) and runs
a flat list of steps, each taking the builder, its section of the scenario and the resolved
record and finding the parts added before it by name (as Drake's examples/hardware_sim):
`add_plant`, `add_controller` (the step registered for `controller.kind`,
`c4drake.build.controllers`), `add_allocator`, `add_estimator`, `add_faults`, `add_drums`,
`add_trajectory`, `add_wind`, `add_sensors`, `add_external_sensors`, `add_logging`,
`add_visualizer`.

Outdoors (`wind`, `frame`): the wind's drag on the end-effector enters the plant's
`external_wrench` beside the print's loads (`add_wind`); a frame that bends moves the true
plant's pulleys (`Resolved.plant_geometry`), the controller's side keeps the nominal ones.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (Adder, Gain, LogVectorOutput, Multiplexer,
                                        VectorLogSink, ZeroOrderHold)

from c4drake.build.controllers import CONTROLLER_STEPS, controller_rope, resolved
from c4drake.model.cables import ElasticCatenary, LumpedMassCable
from c4drake.model.external_sensing import ImuSensor, Occluders, SphericalInstrument
from c4drake.model.ropes import rope as catalogue_rope
from c4drake.control.registry import CONTROLLERS
from c4drake.errors import InputError
from c4drake.model.lumped_mass import chain_equilibrium_lengths
from c4drake.scenario import Scenario
from c4drake.scenario.resolve import Resolved, resolve
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import required_wrench
from c4drake.systems.cable_faults import CableFaults
from c4drake.systems.cable_plant import CablePlant
from c4drake.systems.cascade_controller import CascadeController
from c4drake.systems.external_wrench import make_external_wrench_source
from c4drake.systems.imu import Imu
from c4drake.systems.laser_tracker import LaserTracker
from c4drake.systems.load_cells import LoadCells
from c4drake.systems.lumped_mass_plant import LumpedMassPlant
from c4drake.systems.pose_sensor import PoseSensor
from c4drake.systems.sagging_allocator import SaggingAllocator
from c4drake.systems.state_estimator import StateEstimator
from c4drake.systems.tension_allocator import TensionAllocator
from c4drake.systems.total_station import TotalStation
from c4drake.systems.trajectory_source import (ORIENTATION_PORTS, make_orientation_source,
                                               make_trajectory_source)
from c4drake.systems.winch_encoders import WinchEncoders
from c4drake.systems.wind_load import WindLoad
from c4drake.model.tensions import limits_text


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


def _part(builder, name):
    """The system `name` added to `builder` before, or None."""
    return builder.GetMutableSubsystemByName(name) if builder.HasSubsystemNamed(name) else None


def plant_geometry(r: Resolved):
    """The true plant's robot (its deviations included): its pulleys displaced by the frame
    (`Resolved.plant_geometry`), the true geometry itself for a rigid one."""
    return r.plant.geometry if r.plant_geometry is None else r.plant_geometry


def make_plant(loop, reference_position=None):
    """The true plant (`Resolved.plant`, its deviations included): its end-effector on the
    cables of `plant.model` (`c4drake.model.cables.CABLE_MODELS`; a `LumpedMassPlant` for
    lumped-mass cables), built for the end-effector at `reference_position` (default the
    record's, the start) where the cable model needs one, on the pulleys of `plant_geometry`.
    `loop`: a scenario or its resolved record."""
    r = resolved(loop)
    side = r.plant
    cable = side.cable(r.reference_position if reference_position is None
                       else reference_position)
    plant = LumpedMassPlant if isinstance(cable, LumpedMassCable) else CablePlant
    return plant(plant_geometry(r), side.mass, side.inertia, cable, side.cg_offset)


def add_plant(builder, config, r: Resolved):
    """The plant ("plant") of the `plant` section `config` (`make_plant`)."""
    return builder.AddNamedSystem("plant", make_plant(r))


def add_controller(builder, config, r: Resolved):
    """The controller ("controller") of the `controller` section `config`: the step registered
    for `config.kind` (`CONTROLLER_STEPS`) on the resolved record; a controller that reads the
    cables' state (the scheduled LQR) is fed the plant's."""
    plant = builder.GetMutableSubsystemByName("plant")
    controller = builder.AddNamedSystem("controller", CONTROLLER_STEPS[config.kind](r, plant))
    state_port = getattr(getattr(plant, "cable", None), "state_port", None)
    if state_port is not None and controller.HasInputPort(state_port):
        builder.Connect(plant.GetOutputPort(state_port), controller.GetInputPort(state_port))
    if CONTROLLERS[config.kind].drives_winches:
        builder.Connect(controller.GetOutputPort("actuator_torques"),
                        plant.GetInputPort("actuator_torques"))
    return controller


def make_allocator(loop, period=None):
    """The `TensionAllocator` (or `SaggingAllocator` for `allocator.cables: catenary`),
    sampled every `period` s (default the record's), on the controller's model of the
    end-effector and ropes (`Resolved.controller_model`)."""
    r = resolved(loop)
    allocation, model = r.scenario.allocator, r.controller_model
    period = r.period if period is None else period
    if allocation.cables == "catenary":
        return SaggingAllocator(r.geometry, ElasticCatenary(model.weight_per_length,
                                                             model.axial_stiffness),
                                *allocation.uniform_bounds(r.num_cables,
                                                           "the catenary allocator"),
                                model.reel_radius, period)
    return TensionAllocator(
        r.geometry, allocation.make_method(r.num_cables), allocation.t_min, allocation.t_max,
        model.reel_radius, period, saturation=allocation.saturation, mass=model.mass,
        cg_offset=model.cg_offset)


def add_allocator(builder, config, r: Resolved):
    """The allocator ("allocator") of the `allocator` section `config` on the controller's
    desired wrench (`make_allocator`); none for a controller that drives the winches itself."""
    if CONTROLLERS[r.scenario.controller.kind].drives_winches:
        return None
    controller = builder.GetMutableSubsystemByName("controller")
    allocator = builder.AddNamedSystem("allocator", make_allocator(r))
    builder.Connect(controller.GetOutputPort("desired_wrench"),
                    allocator.GetInputPort("desired_wrench"))
    return allocator


def make_encoders(loop, period=None, reference_position=None, home=None) -> WinchEncoders:
    """The `WinchEncoders` (`sensors.encoders`), zeroed at `home` (m; default the straight
    cable lengths of `reference_position`, default the record's), read every `period` s
    (default the record's `encoder_period`; 0 continuously, without noise). On a true robot
    with deviations (`plant.deviations`: anchors, attachment points, drums, encoder offsets)
    the count is zero at `home` on the true plant (default its straight lengths there), while
    the readings start from the model's lengths there (the nominal geometry's) with the drums'
    and the offsets' errors (`drum_readings`)."""
    r = resolved(loop)
    config, deviations = r.scenario.sensors.encoders, r.scenario.plant.deviations
    p = np.asarray(r.reference_position if reference_position is None else reference_position,
                   dtype=float)
    period = r.encoder_period if period is None else float(period)
    noise = config.noise if period > 0.0 else 0.0
    if deviations.geometry_is_nominal() and deviations.drums_are_nominal() \
            and deviations.encoder_offsets_are_nominal():
        if home is None:
            home = r.geometry.cable_lengths(p)
        return WinchEncoders(home, r.plant.reel_radius, config.counts_per_turn, period, noise,
                             config.seed)
    m = r.num_cables
    return WinchEncoders(r.geometry.cable_lengths(p), r.plant.reel_radius,
                         config.counts_per_turn, period, noise, config.seed,
                         deviations.drum_scales(m), deviations.encoder_offset_values(m),
                         r.plant.geometry.cable_lengths(p) if home is None else home)


def make_estimator(loop, sample_period=None, rope=None) -> StateEstimator:
    """The `StateEstimator` (`estimator`) with the controller's model, for encoders read every
    `sample_period` s (default the record's encoder period); with a `rope`, on the reels' free
    lengths, by the forward kinematics with sag."""
    r = resolved(loop)
    model, config = r.controller_model, r.scenario.estimator
    period = r.encoder_period if sample_period is None else sample_period
    return StateEstimator(r.geometry, model.mass, model.inertia, model.cg_offset,
                          config.bandwidth, config.damping, r.scenario.estimator_tolerance(),
                          period, rope)


def add_estimator(builder, config, r: Resolved):
    """The feedback of the `estimator` section `config`: the plant's `ee_state`, or with
    `source` "estimate" that of the `StateEstimator` on the encoders (`add_state_estimator`),
    fed to the controller and the allocator. Returns the feedback port."""
    plant = builder.GetMutableSubsystemByName("plant")
    controller = builder.GetMutableSubsystemByName("controller")
    kind = CONTROLLERS[r.scenario.controller.kind]
    feedback = plant.GetOutputPort("ee_state")
    if config.source == "estimate":
        feedback = add_state_estimator(builder, r, plant, controller)
        if kind.reads_encoders:
            builder.Connect(builder.GetMutableSubsystemByName("winch_encoders").GetOutputPort(
                "measured_lengths"), controller.GetInputPort("measured_lengths"))
    builder.Connect(feedback, controller.GetInputPort("ee_state"))
    allocator = _part(builder, "allocator")
    if allocator is not None:
        builder.Connect(feedback, allocator.GetInputPort("ee_state"))
    return feedback


def add_state_estimator(builder, loop, plant, controller):
    """Add "winch_encoders" on the plant's cable lengths and "state_estimator" on them and on the
    controller's desired wrench; returns the estimator's `ee_state` port. The encoders are read
    every `Resolved.encoder_period` (0, continuously, in the linearisation's continuous loop).
    On a plant whose cables are wound on winches (`CableModel.on_winches`) the encoders count
    the reels' free lengths and the estimator, reading them every `estimator.period`
    ("estimator_encoders": the same encoders read at that rate), solves the forward kinematics
    with the ropes' stretch and sag (`sagging_forward_kinematics` of `controller_rope`) for the
    wrench on its `balance_wrench` input: the cascade's set-points' static wrench, any other
    controller's desired wrench, sampled with the readings ("balance_wrench_hold": the wrench
    held at the reading's instant, as the controller computer solves once per reading; one that
    changed between readings would make the estimator solve again at every step); the
    observer's model then takes the desired wrench as the allocator does, held every control
    period ("desired_wrench_hold"; the cascade's is its own held output)."""
    r = resolved(loop)
    on_reels = r.plant.cable_model.on_winches
    encoders = builder.AddNamedSystem("winch_encoders", make_encoders(
        r, home=plant.cable.unstretched_lengths if on_reels else None))
    reading_period = r.scenario.estimator.period if on_reels else None
    reading = reading_period if reading_period is not None else r.encoder_period
    estimator = builder.AddNamedSystem("state_estimator", make_estimator(
        r, reading, controller_rope(r) if on_reels else None))
    lengths = plant.GetOutputPort("free_lengths" if on_reels else "cable_lengths")
    builder.Connect(lengths, encoders.GetInputPort("cable_lengths"))
    readings = encoders.GetOutputPort("measured_lengths")
    if reading_period is not None:
        sampled = builder.AddNamedSystem("estimator_encoders", make_encoders(
            r, reading_period, home=plant.cable.unstretched_lengths))
        builder.Connect(lengths, sampled.GetInputPort("cable_lengths"))
        readings = sampled.GetOutputPort("measured_lengths")
    builder.Connect(readings, estimator.GetInputPort("measured_lengths"))
    wrench = controller.GetOutputPort("desired_wrench")
    if on_reels:
        cascade = CONTROLLERS[r.scenario.controller.kind].reads_encoders
        balance = controller.GetOutputPort("static_wrench") if cascade else wrench
        builder.Connect(_held(builder, "balance_wrench_hold", balance, reading),
                        estimator.GetInputPort("balance_wrench"))
        if not cascade:
            wrench = _held(builder, "desired_wrench_hold", wrench, r.period)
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


def make_faults(loop) -> CableFaults:
    """The `faults` as a `CableFaults` system on the true plant's ropes and reels (a stuck
    winch's rope: `plant.cable`)."""
    r = resolved(loop)
    side, names = r.plant, r.geometry.cable_names
    return CableFaults(plant_geometry(r),
                       [(f.kind, names.index(str(f.cable)), f.time, f.offset, f.rate)
                        for f in r.scenario.faults],
                       side.reel_radius, side.axial_stiffness, side.damping_ratio, side.mass)


def add_faults(builder, config, r: Resolved):
    """The allocator's command to the plant: through "cable_faults" (`make_faults`) when the
    `faults` list `config` has any, with the composite controller's reel torques added
    (`add_composite_torques`), else directly. Returns the faults' system, or None."""
    plant = builder.GetMutableSubsystemByName("plant")
    allocator = _part(builder, "allocator")
    if allocator is None:
        return None
    command = ("cable_tensions" if r.scenario.plant.actuation == "tensions"
               else "actuator_torques")
    if config:
        faults = builder.AddNamedSystem("cable_faults", make_faults(r))
        builder.Connect(allocator.GetOutputPort("cable_tensions"),
                        faults.GetInputPort("commanded_tensions"))
        builder.Connect(plant.GetOutputPort("ee_state"), faults.GetInputPort("ee_state"))
        builder.Connect(faults.GetOutputPort("cable_available"),
                        allocator.GetInputPort("cable_available"))
        builder.Connect(faults.GetOutputPort(command), plant.GetInputPort(command))
        return faults
    if CONTROLLERS[r.scenario.controller.kind].reel_torques:
        add_composite_torques(builder, r, allocator,
                              builder.GetMutableSubsystemByName("controller"), plant)
    else:
        builder.Connect(allocator.GetOutputPort(command), plant.GetInputPort(command))
    return None


def add_composite_torques(builder, r: Resolved, allocator, controller, plant) -> None:
    """The composite law's reel torques (`CompositeController`) added to the allocator's
    τ = r T ("composite_torques", an `Adder`) before the plant; sampled every control period
    by a `ZeroOrderHold` ("reel_torque_hold") in step with the allocator."""
    torques = controller.GetOutputPort("reel_torques")
    if r.period > 0.0:
        hold = builder.AddNamedSystem("reel_torque_hold", ZeroOrderHold(r.period, r.num_cables))
        builder.Connect(torques, hold.get_input_port())
        torques = hold.get_output_port()
    adder = builder.AddNamedSystem("composite_torques", Adder(2, r.num_cables))
    builder.Connect(allocator.GetOutputPort("actuator_torques"), adder.get_input_port(0))
    builder.Connect(torques, adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), plant.GetInputPort("actuator_torques"))


def add_control_loop(builder, loop):
    """Add plant, controller and allocator to `builder`, wired as in the paper's figure 8:
    ee_state → controller → desired_wrench → allocator → τ = r T (or T) → plant, with faults,
    the estimator and the composite's reel torques as `build_closed_loop` adds them; the
    controller's desired_* inputs are left for the caller. `loop`: a scenario or its resolved
    record (overrides: `dataclasses.replace` on it, e.g. `period` 0 and `encoder_period` 0 for
    the continuous loop, `reference_position` and `hold` for a regulator). Returns (plant,
    controller, allocator) — the allocator is the controller for one that drives the winches."""
    r = resolved(loop)
    scenario = r.scenario
    plant = add_plant(builder, scenario.plant, r)
    controller = add_controller(builder, scenario.controller, r)
    allocator = add_allocator(builder, scenario.allocator, r)
    add_estimator(builder, scenario.estimator, r)
    add_faults(builder, scenario.faults, r)
    add_drums(builder, scenario.plant.deviations, r)
    return plant, controller, controller if allocator is None else allocator


def add_drums(builder, config, r: Resolved):
    """Drums of the true radii r_k = s_k r (`plant.deviations.drum_radius_scales` in `config`)
    on a plant driven by torques: "drums", a `Gain` of r / r_k between the motors' torques and
    the plant's `actuator_torques`, so that the plant's reels of radius r pull τ / r_k, as a
    drum of radius r_k does (and reel in r θ' = r_k θ, θ' = s θ). Off by s² and s: the reel's
    inertia as the cable feels it (J / r² on the plant's reel, J / r_k² on the true drum: 0.4 %
    for s = 1.002) and the angle in `reel_state` (θ', not θ: 0.2 %). None (and nothing added)
    for nominal drums, for tension commands and where nothing drives `actuator_torques`."""
    plant = builder.GetMutableSubsystemByName("plant")
    if config.drums_are_nominal() or not plant.HasInputPort("actuator_torques"):
        return None
    torques = plant.GetInputPort("actuator_torques")
    source = _source_of(builder, torques)
    if source is None:
        return None
    drums = builder.AddNamedSystem("drums", Gain(1.0 / config.drum_scales(r.num_cables)))
    builder.Disconnect(source, torques)
    builder.Connect(source, drums.get_input_port())
    builder.Connect(drums.get_output_port(), torques)
    return drums


def _source_of(builder, input_port):
    """The output port connected to `input_port` in `builder`, or None."""
    key = (input_port.get_system(), input_port.get_index())
    for (system, port), (source, output) in builder.connection_map().items():
        if (system, port) == key:
            return source.get_output_port(output)
    return None


def add_trajectory(builder, trajectory, r: Resolved):
    """The desired path `trajectory` ("trajectory_source") into the controller's desired_*
    inputs, the orientation profile's into its orientation ports, and a planned print's
    `external_wrench(t)` (the nozzle's reaction, the hose's weight, unknown to the controller)
    into the plant's `external_wrench`. Returns the trajectory source."""
    controller = builder.GetMutableSubsystemByName("controller")
    source = builder.AddNamedSystem("trajectory_source", make_trajectory_source(trajectory))
    for name in ("desired_position", "desired_velocity", "desired_acceleration"):
        builder.Connect(source.GetOutputPort(name), controller.GetInputPort(name))
    if r.scenario.orientation is not None:
        orientation = builder.AddSystem(make_orientation_source(r.scenario.orientation))
        for name in ORIENTATION_PORTS:
            builder.Connect(orientation.GetOutputPort(name), controller.GetInputPort(name))
    if hasattr(trajectory, "external_wrench"):
        loads = builder.AddNamedSystem("external_wrench",
                                       make_external_wrench_source(trajectory))
        connect_external_wrench(builder, loads.get_output_port())
    return source


def connect_external_wrench(builder, port) -> None:
    """`port` (6, [F ; M] about P in {B}) into the plant's `external_wrench`; where another
    wrench feeds it already, the two summed by an `Adder` ("external_wrenches")."""
    plant = builder.GetMutableSubsystemByName("plant")
    target = plant.GetInputPort("external_wrench")
    for (system, index), (source, output) in builder.connection_map().items():
        if system is plant and index == target.get_index():
            other = source.get_output_port(output)
            builder.Disconnect(other, target)
            adder = builder.AddNamedSystem("external_wrenches", Adder(2, 6))
            builder.Connect(other, adder.get_input_port(0))
            builder.Connect(port, adder.get_input_port(1))
            builder.Connect(adder.get_output_port(), target)
            return
    builder.Connect(port, target)


def make_wind(loop) -> WindLoad:
    """The `WindLoad` of the `wind` section for the run (its gusts over the duration, at the
    start's height)."""
    r = resolved(loop)
    return WindLoad(r.scenario.wind, r.duration, float(r.start_position[2]))


def add_wind(builder, config, r: Resolved):
    """The wind's drag on the end-effector ("wind_load", `make_wind`) of the `wind` section
    `config`, from the plant's `ee_state` into its `external_wrench` beside the print's loads
    (`connect_external_wrench`); the controllers do not read it. Nothing in still air
    (`WindConfig.calm`). Returns the system, or None."""
    if config.calm:
        return None
    plant = builder.GetMutableSubsystemByName("plant")
    wind = builder.AddNamedSystem("wind_load", make_wind(r))
    builder.Connect(plant.GetOutputPort("ee_state"), wind.GetInputPort("ee_state"))
    connect_external_wrench(builder, wind.GetOutputPort("wind_wrench"))
    return wind


def motor_ports(builder, plant) -> dict:
    """On a plant with winches, the output ports of the motors' torques ("motor_torques": the
    port that drives the plant's `actuator_torques`, or the "drums" of `add_drums`) and of its
    "reel_state"; else none."""
    if not (plant.HasOutputPort("reel_state") and plant.HasInputPort("actuator_torques")):
        return {}
    source = _source_of(builder, plant.GetInputPort("actuator_torques"))
    if source is None:
        return {}
    drums = _part(builder, "drums")
    if drums is not None and source.get_system() is drums:
        source = _source_of(builder, drums.get_input_port())
    return {"motor_torques": source, "reel_state": plant.GetOutputPort("reel_state")}


def add_sensors(builder, config, r: Resolved) -> dict:
    """The enabled `LoadCells` ("load_cells", reading the applied tensions, or the faults'
    measured ones with their drift) and `PoseSensor` ("pose_sensor") of the `sensors` section
    `config`; their output ports by log name."""
    ports = {}
    plant, faults = builder.GetMutableSubsystemByName("plant"), _part(builder, "cable_faults")
    if config.load_cells.enabled:
        cells = config.load_cells
        load_cells = builder.AddNamedSystem("load_cells", LoadCells(
            r.num_cables, cells.period, cells.noise, cells.bias, cells.seed))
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


def cable_radius(r: Resolved) -> float:
    """The true plant's rope radius (m: its catalogue rope's, or `plant.cable.diameter` / 2)."""
    cable = r.plant.scenario.plant.cable
    return 0.5 * (catalogue_rope(cable.rope).diameter if cable.rope is not None
                  else float(cable.diameter))


def make_external_sensors(loop, config, part=None) -> dict:
    """The enabled external sensors of the `sensors` section `config` on the true plant, by
    name: "total_station_<i>" and "laser_tracker_<i>" (`TotalStation`, `LaserTracker`, one per
    position, their lines of sight blocked by the true robot's cables — within the rope's
    radius plus the instrument's `margin` — and by the `part`'s boxes, a print plan's `Boxes`
    or None, within `margin`), and "imu" (`Imu`)."""
    r = resolved(loop)
    systems = {}
    for kind, cls, target, transverse in (("total_station", TotalStation, "prism_offset", False),
                                          ("laser_tracker", LaserTracker, "reflector_offset",
                                           True)):
        c = getattr(config, kind)
        if not c.enabled:
            continue
        occluders = Occluders.of(r.plant.geometry, cable_radius(r) + c.margin, part, c.margin)
        for i, station in enumerate(c.positions):
            instrument = SphericalInstrument(
                np.asarray(station, dtype=float), np.asarray(getattr(c, target), dtype=float),
                c.range_noise, c.range_ppm, c.angle_noise,
                c.transverse_noise if transverse else 0.0, np.asarray(c.bias, dtype=float),
                0.0 if transverse else c.prism_error, c.dropout_probability, occluders,
                c.seed + i)
            systems[f"{kind}_{i}"] = cls(instrument, c.period, c.latency)
    imu = config.imu
    if imu.enabled:
        biases = (np.asarray(imu.accelerometer_bias, dtype=float),
                  np.asarray(imu.gyro_bias, dtype=float))
        systems["imu"] = Imu(ImuSensor(
            imu.period, imu.accelerometer_density, imu.gyro_density, *biases,
            imu.accelerometer_stability, imu.gyro_stability, imu.bias_time,
            imu.dropout_probability, imu.seed), imu.latency)
    return systems


def add_external_sensors(builder, config, r: Resolved, part=None) -> dict:
    """The external sensors of the `sensors` section `config` (`make_external_sensors`) on the
    plant's `ee_state`; none unless enabled. Returns the ports to log by name: "total_station",
    "laser_tracker" and "imu", each instrument's [measurement, valid, time stamp] side by side
    (`Multiplexer`)."""
    plant = builder.GetMutableSubsystemByName("plant")
    groups = {}
    for name, system in make_external_sensors(r, config, part).items():
        builder.AddNamedSystem(name, system)
        builder.Connect(plant.GetOutputPort("ee_state"), system.GetInputPort("ee_state"))
        groups.setdefault(name.rpartition("_")[0] if name != "imu" else name, []).append(system)
    ports = {}
    for kind, systems in groups.items():
        outputs = [s.GetOutputPort(n) for s in systems
                   for n in ("measurement", "valid", "time_stamp")]
        mux = builder.AddNamedSystem(f"{kind}_log", Multiplexer([p.size() for p in outputs]))
        for k, port in enumerate(outputs):
            builder.Connect(port, mux.get_input_port(k))
        ports[kind] = mux.get_output_port()
    return ports


def add_logging(builder, log_period, r: Resolved, sensor_ports=None) -> dict:
    """A `VectorLogSink` ("log_<name>", every `log_period` s) on each signal of the loop: the
    plant's state and tensions, the path, the wrench, the allocator's command and status, the
    faults' measured tensions, the estimate and the encoders, the sensors' `sensor_ports` and
    the motors'. Returns the loggers by name."""
    plant = builder.GetMutableSubsystemByName("plant")
    controller = builder.GetMutableSubsystemByName("controller")
    allocator = _part(builder, "allocator") or controller
    source = builder.GetMutableSubsystemByName("trajectory_source")
    ports = {"ee_state": plant.GetOutputPort("ee_state"),
             "desired_position": source.GetOutputPort("desired_position"),
             "desired_velocity": source.GetOutputPort("desired_velocity"),
             "desired_wrench": controller.GetOutputPort("desired_wrench"),
             "cable_tensions": allocator.GetOutputPort("cable_tensions"),
             "applied_tensions": plant.GetOutputPort("applied_tensions"),
             "allocation_status": allocator.GetOutputPort("allocation_status")}
    faults = _part(builder, "cable_faults")
    if faults is not None:
        ports["measured_tensions"] = faults.GetOutputPort("measured_tensions")
    estimator = _part(builder, "state_estimator")
    if estimator is not None:
        ports["estimated_state"] = estimator.GetOutputPort("ee_state")
        ports["measured_lengths"] = builder.GetMutableSubsystemByName(
            "winch_encoders").GetOutputPort("measured_lengths")
    ports.update(sensor_ports or {})
    ports.update(motor_ports(builder, plant))
    loggers = {}
    for name, port in ports.items():
        loggers[name] = LogVectorOutput(port, builder, publish_period=log_period)
        loggers[name].set_name(f"log_{name}")
    return loggers


def add_visualizer(builder, config, r: Resolved, meshcat=None):
    """The Meshcat visualiser (`c4drake.systems.visualizer`, its `config`) on the plant, with
    the path and its desired position."""
    from c4drake.systems.visualizer import add_visualizer as add
    return add(builder, builder.GetMutableSubsystemByName("plant"), r.geometry, meshcat,
               r.scenario.trajectory, config, duration=r.duration,
               desired_position=builder.GetMutableSubsystemByName(
                   "trajectory_source").GetOutputPort("desired_position"))


def build_closed_loop(scenario: Scenario, visualize: bool = False, meshcat=None,
                      visualizer_config=None, schedule=None) -> ClosedLoop:
    """The Diagram of `scenario`: trajectory → controller → allocation → plant, the flat list
    of steps of the module docstring on the scenario resolved once (`resolve`).

    The plant is `plant.model`'s, on the pulleys a bending `frame` displaces, under the `wind`;
    the controller's side is built from the controller's model (`controller.model`; default the
    plant's, the exact model) and the nominal pulleys, and knows no wind. With
    `controller.period` > 0 the allocator samples its inputs — and so the controller, which is
    direct-feedthrough — every period and holds its outputs (zero-order hold). `visualize` adds
    the Meshcat visualiser (on `meshcat`, or a new one); without it nothing of Meshcat is built.
    `schedule`: the scheduled LQR's gains (`c4drake.design.design_controller`). The scenario
    must pass `validate` and `validate_motion` (InputError otherwise).
    """
    scenario.validate()
    scenario.validate_motion()
    r = resolve(scenario, schedule)
    builder = DiagramBuilder()
    plant, controller, allocator = add_control_loop(builder, r)
    source = add_trajectory(builder, scenario.trajectory, r)
    add_wind(builder, scenario.wind, r)
    sensors = add_sensors(builder, scenario.sensors, r)
    sensors.update(add_external_sensors(builder, scenario.sensors, r))
    loggers = add_logging(builder, scenario.log_period, r, sensors)
    visualizer = (add_visualizer(builder, visualizer_config, r, meshcat) if visualize
                  else None)
    faults = _part(builder, "cable_faults")
    diagram = builder.Build()
    diagram.set_name("c4_closed_loop")
    estimator = (diagram.GetSubsystemByName("state_estimator")
                 if diagram.HasSubsystemNamed("state_estimator") else None)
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
    """At rest at the start position, the cables holding the static wrench (eq. 3) of the true
    end-effector (`plant.deviations`' mass and CG); the estimator, if any, starts from that
    state (the robot homed there)."""
    config = scenario.plant.deviations.plant(scenario.plant, scenario.geometry.ee_side)
    plant_context = loop.plant.GetMyMutableContextFromRoot(context)
    set_rest_state(loop.plant, loop.allocator, plant_context, scenario.start_position(),
                   required_wrench(config.mass, config.cg_offset))
    if loop.estimator is not None:
        loop.estimator.SetEstimate(loop.estimator.GetMyMutableContextFromRoot(context),
                                   loop.plant.GetOutputPort("ee_state").Eval(plant_context))
