"""The closed loop of the paper's figure 8 as a Drake Diagram, and its simulation.

    trajectory_source ──q_d, q̇_d, q̈_d──▶ controller ──w──▶ allocator ──τ = r T──▶ plant
                                              ▲                ▲                   │
                                              └──── ee_state ──┴───────────────────┘

`build_closed_loop(scenario)` wires the systems with a `DiagramBuilder` and logs with
`VectorLogSink`s; `simulate(scenario)` runs it and returns a `SimulationResult`.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from c4drake.errors import InputError
from c4drake.geometry import C4_CABLE_NAMES
from c4drake.io import atomic_path
from c4drake.scenario import Scenario
from c4drake.statics import required_wrench
from c4drake.systems.cable_plant import C4CablePlant
from c4drake.systems.computed_torque import ComputedTorqueController
from c4drake.systems.elastic_cable_plant import ElasticCablePlant, cable_damping
from c4drake.systems.tension_allocator import STATUS_NAMES, TensionAllocator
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


def make_plant(scenario: Scenario, reference_position=None):
    """The scenario's plant: `C4CablePlant` (plant.model "rigid") or `ElasticCablePlant`
    ("elastic"), whose unstretched cable lengths at reel angle 0 are the straight-line lengths
    with the end-effector at `reference_position` (default: the start position)."""
    geometry, config = scenario.geometry, scenario.plant
    inertia = config.inertia_moments(geometry.ee_side)
    if config.model == "rigid":
        return C4CablePlant(geometry, config.mass, inertia, config.cg_offset, config.reel_radius,
                            actuation=config.actuation)
    p = scenario.start_position() if reference_position is None else reference_position
    lengths = geometry.cable_lengths(np.asarray(p, dtype=float))
    cable = config.cable
    EA = cable.axial_stiffness()
    return ElasticCablePlant(geometry, config.mass, inertia, lengths, config.cg_offset,
                             config.reel_radius, EA,
                             cable_damping(EA, lengths, config.mass, cable.damping_ratio),
                             cable.reel_inertia)


def make_controller(scenario: Scenario, gains=None):
    """Computed torque (eq. 24) with the controller's model (`controller.model`; default the
    plant's, exact) and `gains` (default the scenario's)."""
    mass, inertia, cg = scenario.controller.model.resolve(scenario.plant,
                                                          scenario.geometry.ee_side)
    return ComputedTorqueController(mass, inertia, cg, scenario.controller.gains()
                                    if gains is None else gains)


def make_allocator(scenario: Scenario, period=None):
    """The scenario's `TensionAllocator`, sampled every `period` s (default the controller's)."""
    allocation, plant_config = scenario.allocator, scenario.plant
    return TensionAllocator(
        scenario.geometry, allocation.method, allocation.t_min, allocation.t_max,
        plant_config.reel_radius, scenario.controller.period if period is None else period,
        t_ref=allocation.vector("t_ref", 12), weights=allocation.vector("weights", 12),
        null_vector=allocation.vector("null_vector", 12),
        lower_tensions=allocation.vector("lower_tensions", 4), saturation=allocation.saturation,
        mass=plant_config.mass, cg_offset=plant_config.cg_offset)


def add_control_loop(builder, scenario: Scenario, gains=None, period=None,
                     reference_position=None):
    """Add plant, controller and allocator to `builder`, wired as in the paper's figure 8:
    ee_state → controller → desired_wrench → allocator → τ = r T (or T) → plant. The controller's
    desired_* inputs are left for the caller. Returns (plant, controller, allocator)."""
    plant = builder.AddNamedSystem("plant", make_plant(scenario, reference_position))
    controller = builder.AddNamedSystem("controller", make_controller(scenario, gains))
    allocator = builder.AddNamedSystem("allocator", make_allocator(scenario, period))
    ee_state = plant.GetOutputPort("ee_state")
    builder.Connect(ee_state, controller.GetInputPort("ee_state"))
    builder.Connect(ee_state, allocator.GetInputPort("ee_state"))
    builder.Connect(controller.GetOutputPort("desired_wrench"),
                    allocator.GetInputPort("desired_wrench"))
    command = "cable_tensions" if scenario.plant.actuation == "tensions" else "actuator_torques"
    builder.Connect(allocator.GetOutputPort(command), plant.GetInputPort(command))
    return plant, controller, allocator


def build_closed_loop(scenario: Scenario, visualize: bool = False, meshcat=None,
                      visualizer_config=None) -> ClosedLoop:
    """The Diagram of `scenario`: trajectory → computed torque (eq. 24) → allocation → plant.

    The plant is rigid or elastic (`plant.model`); the controller's model of the end-effector is
    `controller.model` (default the plant's, the exact model). With
    `controller.period` > 0 the allocator samples its inputs — and so the controller, which is
    direct-feedthrough — every period and holds its outputs (zero-order hold). `visualize` adds
    the Meshcat visualiser (on `meshcat`, or a new one); without it nothing of Meshcat is built.
    """
    scenario.validate()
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
             "allocation_status": allocator.GetOutputPort("allocation_status")}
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
    return ClosedLoop(diagram, plant, controller, allocator, source, loggers, visualizer)


def set_start_state(loop: ClosedLoop, scenario: Scenario, context) -> None:
    """At rest at the start position; an elastic plant's reels wound to carry the allocator's
    tensions for the static wrench (eq. 3), so that the cables hold the end-effector still."""
    p = scenario.start_position()
    plant_context = loop.plant.GetMyMutableContextFromRoot(context)
    if scenario.plant.model == "rigid":
        loop.plant.SetState(plant_context, p)
        return
    config = scenario.plant
    J = loop.allocator.jacobian(np.concatenate([p, np.zeros(9)]))
    tensions = loop.allocator.allocate(J, required_wrench(config.mass, config.cg_offset)).tensions
    loop.plant.SetStaticEquilibrium(plant_context, p, np.maximum(tensions, 0.0))


@dataclasses.dataclass
class SlackEvent:
    """Cable `cable` became slack (commanded tension ≤ 0) or taut again at `time`."""

    time: float
    cable: str
    slack: bool


@dataclasses.dataclass
class SimulationResult:
    """Logged signals, one row per log sample; positions in m, tensions in N.

    `allocation_status` holds the allocator's integer codes (`STATUS_NAMES[code]`); the slack
    events come from the logged tensions, so their times have the resolution of `log_period`.
    """

    t: np.ndarray
    position: np.ndarray
    desired_position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    desired_velocity: np.ndarray
    angular_velocity: np.ndarray
    desired_wrench: np.ndarray
    tensions: np.ndarray
    allocation_status: np.ndarray
    slack_events: list[SlackEvent]
    scenario: Scenario
    wall_time: float = 0.0
    num_steps: int = 0

    cable_names = C4_CABLE_NAMES
    status_names = STATUS_NAMES

    def position_error(self) -> np.ndarray:
        """e = q_d − q_r (eq. 16), (N, 3)."""
        return self.desired_position - self.position

    def velocity_error(self) -> np.ndarray:
        """ė = q̇_d − q̇_r (eq. 17), (N, 3)."""
        return self.desired_velocity - self.velocity

    def status_counts(self, t_start=-np.inf, t_end=np.inf) -> dict[str, int]:
        """How many log samples in [t_start, t_end] have each allocation status."""
        inside = (self.t >= t_start) & (self.t <= t_end)
        codes = np.round(self.allocation_status[inside]).astype(int)
        return {name: int(np.sum(codes == k)) for k, name in enumerate(STATUS_NAMES)}

    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return float(self.t[-1] - self.t[0]) / self.wall_time if self.wall_time > 0 else np.inf

    def summary(self, settle_fraction: float = 0.5) -> dict:
        """Peak errors over the run, steady-state errors over its last `settle_fraction`."""
        e = self.position_error()
        late = self.t >= self.t[0] + (1.0 - settle_fraction) * (self.t[-1] - self.t[0])
        return {
            "duration": float(self.t[-1]),
            "peak_error": float(np.max(np.linalg.norm(e, axis=1))),
            "peak_error_xyz": np.max(np.abs(e), axis=0).tolist(),
            "steady_state_error": float(np.max(np.linalg.norm(e[late], axis=1))),
            "steady_state_error_xyz": np.max(np.abs(e[late]), axis=0).tolist(),
            "status_counts": self.status_counts(),
            "num_slack_events": len(self.slack_events),
            "min_tension": float(self.tensions.min()),
            "max_tension": float(self.tensions.max()),
            "wall_time": self.wall_time,
            "realtime_factor": self.realtime_factor(),
            "num_steps": self.num_steps,
        }


def slack_events(t, tensions, cable_names=C4_CABLE_NAMES) -> list[SlackEvent]:
    """Transitions of `tensions` (N, m) between slack (≤ 0, as the plant's `slack` output) and
    taut, each at the first sample that shows the new state."""
    slack = np.asarray(tensions) <= 0.0
    changes = np.argwhere(slack[1:] != slack[:-1])
    return [SlackEvent(float(t[i + 1]), cable_names[k], bool(slack[i + 1, k])) for i, k in changes]


class _ProgressBar:
    """Simulator monitor that draws a plain-text progress bar on a stream (stderr)."""

    def __init__(self, t_start, duration, stream=sys.stderr, width=40):
        self._t_start, self._duration = t_start, duration
        self._stream, self._width = stream, width
        self._shown = -1

    def __call__(self, root_context):
        fraction = (root_context.get_time() - self._t_start) / self._duration
        percent = min(100, int(100.0 * fraction))
        if percent != self._shown:
            self._shown = percent
            filled = self._width * percent // 100
            self._stream.write(f"\r[{'#' * filled}{'.' * (self._width - filled)}] {percent:3d}%  "
                               f"t = {fraction * self._duration:.2f} / {self._duration:g} s")
            self._stream.flush()
        return EventStatus.Succeeded()

    def finish(self):
        self._stream.write("\n")
        self._stream.flush()


def simulate(scenario: Scenario, progress: bool = False, meshcat=None, html=None,
             visualizer_config=None) -> SimulationResult:
    """Simulate `scenario` from rest at its start position; `progress` draws a bar on stderr.

    With a `meshcat` instance the run is drawn there live and recorded for playback; `html`
    (a path) also writes the recording as a self-contained page (and starts a Meshcat if needed).
    """
    loop = build_closed_loop(scenario, meshcat is not None or html is not None, meshcat,
                             visualizer_config)
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    config = scenario.simulator
    if config.use_error_control and simulator.get_integrator().get_fixed_step_mode():
        raise InputError(f"simulator.integration_scheme = {config.integration_scheme!r} has no "
                         "error estimate, so use_error_control = true would silently run "
                         "fixed-step; set use_error_control: false or pick e.g. runge_kutta3")
    context = simulator.get_mutable_context()
    set_start_state(loop, scenario, context)
    duration = scenario.simulation_duration()
    bar = _ProgressBar(config.start_time, duration) if progress else None
    if bar is not None:
        simulator.set_monitor(bar)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(config.start_time + duration)
    finally:
        if bar is not None:
            bar.finish()
    wall_time = time.perf_counter() - start
    if loop.visualizer is not None:
        loop.visualizer.PublishRecording()
        if html is not None:
            loop.visualizer.write_html(html)

    logs = {name: logger.FindLog(context) for name, logger in loop.loggers.items()}
    state = logs["ee_state"].data().T
    t = logs["ee_state"].sample_times().copy()
    tensions = logs["cable_tensions"].data().T.copy()
    return SimulationResult(
        t=t,
        position=state[:, 0:3].copy(),
        desired_position=logs["desired_position"].data().T.copy(),
        orientation=state[:, 3:6].copy(),
        velocity=state[:, 6:9].copy(),
        desired_velocity=logs["desired_velocity"].data().T.copy(),
        angular_velocity=state[:, 9:12].copy(),
        desired_wrench=logs["desired_wrench"].data().T.copy(),
        tensions=tensions,
        allocation_status=logs["allocation_status"].data()[0].copy(),
        slack_events=slack_events(t, tensions),
        scenario=scenario,
        wall_time=wall_time,
        num_steps=simulator.get_num_steps_taken(),
    )


_ARRAYS = ("t", "position", "desired_position", "orientation", "velocity", "desired_velocity",
           "angular_velocity", "desired_wrench", "tensions", "allocation_status")


def write_result(result: SimulationResult, directory, stem: str = "result") -> list[Path]:
    """Write `stem`.npz (every array, the slack events and the status names), `stem`.csv (one
    row per log sample) and `stem`_slack_events.csv into `directory`, each atomically."""
    directory = Path(directory)
    events = result.slack_events
    npz, csv, slack_csv = (directory / f"{stem}.npz", directory / f"{stem}.csv",
                           directory / f"{stem}_slack_events.csv")
    with atomic_path(npz) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(
            f, **{name: getattr(result, name) for name in _ARRAYS},
            slack_event_time=np.array([e.time for e in events], dtype=float),
            slack_event_cable=np.array([e.cable for e in events], dtype=str),
            slack_event_slack=np.array([e.slack for e in events], dtype=bool),
            cable_names=np.array(result.cable_names), status_names=np.array(STATUS_NAMES))
    columns = (["t", "x", "y", "z", "x_d", "y_d", "z_d", "roll", "pitch", "yaw"]
               + [f"T_{name}" for name in result.cable_names] + ["allocation_status"])
    table = np.column_stack([result.t, result.position, result.desired_position,
                             result.orientation, result.tensions, result.allocation_status])
    with atomic_path(csv) as tmp, open(tmp, "w") as f:
        np.savetxt(f, table, delimiter=",", header=",".join(columns), comments="",
                   fmt="%.10g")
    with atomic_path(slack_csv) as tmp, open(tmp, "w") as f:
        f.write("time,cable,event\n")
        for e in events:
            f.write(f"{e.time:.10g},{e.cable},{'slack' if e.slack else 'taut'}\n")
    return [npz, csv, slack_csv]
