"""The closed loop of the paper's figure 8 as a Drake Diagram, and its simulation.

    trajectory_source ──q_d, q̇_d, q̈_d──▶ controller ──w──▶ allocator ──τ = r T──▶ plant
                                              ▲                ▲                   │
                                              └──── ee_state ──┴───────────────────┘

`build_closed_loop(scenario)` wires the systems with a `DiagramBuilder` and logs with
`VectorLogSink`s; `simulate(scenario)` runs it and returns a `SimulationResult`.
"""

from __future__ import annotations

import dataclasses
import io
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink

from c4drake.errors import InputError
from c4drake.geometry import C4_CABLE_NAMES
from c4drake.io import (Interrupted, atomic_path, held_interrupts, pending_interrupt,
                        take_interrupt, write_npz)
from c4drake.scenario import Scenario
from c4drake.statics import required_wrench
from c4drake.systems.cable_faults import CableFaults
from c4drake.cables import cable_damping
from c4drake.systems.cable_plant import C4CablePlant, ElasticCablePlant
from c4drake.systems.computed_torque import ComputedTorqueController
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
    faults: object = None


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
    ee_state → controller → desired_wrench → allocator → τ = r T (or T) → plant, with the
    scenario's `faults` (if any) applied by a `CableFaults` system "cable_faults" between the
    allocator and the plant. The controller's desired_* inputs are left for the caller.
    Returns (plant, controller, allocator)."""
    plant = builder.AddNamedSystem("plant", make_plant(scenario, reference_position))
    controller = builder.AddNamedSystem("controller", make_controller(scenario, gains))
    allocator = builder.AddNamedSystem("allocator", make_allocator(scenario, period))
    ee_state = plant.GetOutputPort("ee_state")
    builder.Connect(ee_state, controller.GetInputPort("ee_state"))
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
                       [(f.kind, f.index, f.time, f.offset, f.rate) for f in scenario.faults],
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
    """Cable `cable` became slack (applied tension ≤ 0) or taut again at `time`."""

    time: float
    cable: str
    slack: bool


#: `Event.kind` values, with the time resolution of each.
EVENT_KINDS = {
    "fault": "exact (the fault's scheduled time)",
    "infeasible_command": "log_period (the first log sample of a run of 'infeasible' status)",
    "slack": "log_period (the first log sample with the applied tension ≤ 0)",
    "taut": "log_period (the first log sample with the applied tension > 0 again)",
    "at_t_max": "log_period (the first log sample of a run with the command at t_max)",
    "integrator_failure": "the integrator's time when it stopped",
    "interrupted": "the integrator's time when it stopped",
}


@dataclasses.dataclass
class Event:
    """Something that happened during a run: `kind` (one of `EVENT_KINDS`) at `time` (s), on
    `cable` ("" when it concerns no one cable), with a human-readable `detail`."""

    time: float
    kind: str
    cable: str = ""
    detail: str = ""


@dataclasses.dataclass
class SimulationResult:
    """Logged signals, one row per log sample; positions in m, tensions in N.

    `tensions` are the allocator's commanded tensions, `applied_tensions` what the cables pull
    with (after any fault; ≥ 0), `measured_tensions` what the load cells read (the applied ones
    unless a sensor drifts). `allocation_status` holds the allocator's integer codes
    (`STATUS_NAMES[code]`). `events` lists what happened (`Event`, kinds and time resolution
    in `EVENT_KINDS`). `partial` is True when the run stopped before its end (integrator
    failure or interruption), `message` says why; the arrays then hold the samples up to there.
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
    applied_tensions: np.ndarray = None
    measured_tensions: np.ndarray = None
    events: list[Event] = dataclasses.field(default_factory=list)
    partial: bool = False
    message: str = ""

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

    def event_counts(self) -> dict[str, int]:
        """How many events of each kind (kinds with none left out)."""
        counts = {}
        for event in self.events:
            counts[event.kind] = counts.get(event.kind, 0) + 1
        return counts

    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        if len(self.t) < 2 or self.wall_time <= 0:
            return np.inf
        return float(self.t[-1] - self.t[0]) / self.wall_time

    def timing(self) -> dict:
        """How long the run took: wall time (s) and real-time factor (None if undefined). Apart
        from `summary`, which holds only what a rerun reproduces bit for bit."""
        factor = self.realtime_factor()
        return {"wall_time": self.wall_time,
                "realtime_factor": factor if np.isfinite(factor) else None}

    def summary(self, settle_fraction: float = 0.5) -> dict:
        """Peak errors over the run, steady-state errors over its last `settle_fraction` (the run
        timing is in `timing()`)."""
        info = {"partial": self.partial, "message": self.message,
                "event_counts": self.event_counts(), "num_slack_events": len(self.slack_events),
                "num_steps": self.num_steps}
        if len(self.t) == 0:
            return {"duration": 0.0, **info}
        e = self.position_error()
        late = self.t >= self.t[0] + (1.0 - settle_fraction) * (self.t[-1] - self.t[0])
        return {
            "duration": float(self.t[-1]),
            "peak_error": float(np.max(np.linalg.norm(e, axis=1))),
            "peak_error_xyz": np.max(np.abs(e), axis=0).tolist(),
            "steady_state_error": float(np.max(np.linalg.norm(e[late], axis=1))),
            "steady_state_error_xyz": np.max(np.abs(e[late]), axis=0).tolist(),
            "status_counts": self.status_counts(),
            "min_tension": float(self.tensions.min()),
            "max_tension": float(self.tensions.max()),
            **info,
        }


def slack_events(t, tensions, cable_names=C4_CABLE_NAMES) -> list[SlackEvent]:
    """Transitions of `tensions` (N, m) between slack (≤ 0, as the plant's `slack` output) and
    taut, each at the first sample that shows the new state."""
    slack = np.asarray(tensions) <= 0.0
    changes = np.argwhere(slack[1:] != slack[:-1])
    return [SlackEvent(float(t[i + 1]), cable_names[k], bool(slack[i + 1, k])) for i, k in changes]


def _runs(mask):
    """(start, end) sample indices of each run of True in the boolean vector `mask`."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(padded[1:] != padded[:-1])
    return list(zip(edges[::2], edges[1::2] - 1))


def log_events(t, tensions, applied, status, shortfall, t_max, faults=(),
               cable_names=C4_CABLE_NAMES) -> list[Event]:
    """The events seen in the logs (resolution: the log period), with the scheduled faults.

    `shortfall[i]` is ‖J T − w‖ at sample i (N; used where status is "infeasible"); a command
    counts as at t_max within 1e-6 t_max.
    """
    events = [Event(f.time, "fault", str(f.cable),
                    f"{f.kind}" + (f" (offset {f.offset:g} N, rate {f.rate:g} N/s)"
                                   if f.kind == "sensor_drift" else ""))
              for f in faults if len(t) and f.time <= t[-1]]
    for e in slack_events(t, applied, cable_names):
        events.append(Event(e.time, "slack" if e.slack else "taut", e.cable,
                            "applied tension ≤ 0" if e.slack else "applied tension > 0"))
    infeasible = np.round(status).astype(int) == STATUS_NAMES.index("infeasible")
    for i, j in _runs(infeasible):
        events.append(Event(float(t[i]), "infeasible_command", "",
                            f"until t = {t[j]:.6g} s; largest shortfall ‖J T − w‖ = "
                            f"{np.max(shortfall[i:j + 1]):.6g} N"))
    at_max = np.asarray(tensions) >= t_max * (1.0 - 1e-6)
    for k, name in enumerate(cable_names):
        for i, j in _runs(at_max[:, k]):
            events.append(Event(float(t[i]), "at_t_max", name,
                                f"commanded tension at t_max = {t_max:g} N until t = {t[j]:.6g} s"))
    return sorted(events, key=lambda e: (e.time, e.kind, e.cable))


class _ProgressBar:
    """Simulator monitor that reports progress on a stream (stderr). On a terminal: a bar redrawn
    in place at most every `redraw` s of wall time; elsewhere (a log, a pipe): one line at every
    tenth of the run and at least every `every` s of wall time, never a carriage return. The
    simulated time is shown to four digits, so that the report moves even for huge durations."""

    def __init__(self, t_start, duration, stream=sys.stderr, width=40, clock=time.monotonic,
                 redraw=0.1, every=30.0):
        self._t_start, self._duration = t_start, duration
        self._stream, self._width, self._clock = stream, width, clock
        self._redraw, self._every = redraw, every
        isatty = getattr(stream, "isatty", None)
        self._tty = bool(isatty and isatty())
        self._last, self._tenth, self._drawn = -np.inf, -1, False

    def _text(self, fraction):
        filled = int(self._width * min(fraction, 1.0))
        return (f"[{'#' * filled}{'.' * (self._width - filled)}] {100.0 * fraction:5.1f}%  "
                f"t = {fraction * self._duration:.4g} / {self._duration:.4g} s")

    def __call__(self, root_context):
        fraction = min(1.0, (root_context.get_time() - self._t_start) / self._duration)
        now, tenth = self._clock(), int(10.0 * fraction)
        if self._tty:
            due = now - self._last >= self._redraw or (fraction >= 1.0 and tenth > self._tenth)
            line = f"\r{self._text(fraction)}"
        else:
            due = tenth > self._tenth or now - self._last >= self._every
            line = f"{self._text(fraction)}\n"
        if due:
            self._last, self._tenth, self._drawn = now, tenth, True
            self._stream.write(line)
            self._stream.flush()
        return EventStatus.Succeeded()

    def finish(self):
        if self._tty and self._drawn:
            self._stream.write("\n")
            self._stream.flush()


class _Monitor:
    """The simulator's per-step monitor: stops the run (ReachedTermination) at the first
    non-finite state, draws the progress bar, calls an extra callback (`simulate`'s `monitor`,
    which may raise KeyboardInterrupt to interrupt the run) and raises `Interrupted` for a
    Ctrl-C or SIGTERM recorded since the last step (`c4drake.io.held_interrupts`) before the
    end time `t_end` (one at the end is left for the caller: the run is complete)."""

    def __init__(self, diagram, bar=None, extra=None, t_end=np.inf):
        self._diagram, self._bar, self._extra, self._t_end = diagram, bar, extra, t_end
        self.failure = ""

    def __call__(self, root_context):
        x = root_context.get_continuous_state_vector().CopyToVector()
        if not np.all(np.isfinite(x)):
            self.failure = (f"the state is not finite at t = {root_context.get_time():.6g} s "
                            f"(entries {np.flatnonzero(~np.isfinite(x)).tolist()})")
            return EventStatus.ReachedTermination(self._diagram, self.failure)
        if self._bar is not None:
            self._bar(root_context)
        if self._extra is not None:
            self._extra(root_context)
        if root_context.get_time() < self._t_end and pending_interrupt() is not None:
            raise Interrupted(take_interrupt())
        return EventStatus.Succeeded()


def simulate(scenario: Scenario, progress: bool = False, meshcat=None, html=None,
             visualizer_config=None, monitor=None) -> SimulationResult:
    """Simulate `scenario` from rest at its start position; `progress` draws a bar on stderr.

    With a `meshcat` instance the run is drawn there live and recorded for playback; `html`
    (a path) also writes the recording as a self-contained page (and starts a Meshcat if needed).
    `monitor(root_context)`, if given, is called after every integrator step.

    The run stops early, keeping the samples logged so far (`result.partial`, `result.message`
    and an "integrator_failure" or "interrupted" event), when the integrator fails (Drake's
    RuntimeError, e.g. a step size below the minimum), a state or an input becomes non-finite,
    or Ctrl-C or SIGTERM arrives: during the call these are held (`c4drake.io.held_interrupts`)
    and stop the integration at its next step; one that arrives after the integration is
    delivered again when the call returns (unless a caller holds them too).
    """
    with held_interrupts():
        return _simulate(scenario, progress, meshcat, html, visualizer_config, monitor)


def _simulate(scenario, progress, meshcat, html, visualizer_config, monitor):
    scenario.validate_log_size()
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
    watch = _Monitor(loop.diagram, bar, monitor, config.start_time + duration)
    simulator.set_monitor(watch)
    stop = None
    start = time.perf_counter()
    try:
        simulator.Initialize()
        simulator.AdvanceTo(config.start_time + duration)
    except KeyboardInterrupt as e:
        stop = ("interrupted", getattr(e, "source", "Ctrl-C"))
    except (RuntimeError, ValueError) as e:  # Drake's integrator; a system's non-finite check
        stop = ("integrator_failure", str(e).strip().splitlines()[0] if str(e).strip()
                else type(e).__name__)
    finally:
        if bar is not None:
            bar.finish()
    wall_time = time.perf_counter() - start
    if stop is None and watch.failure:
        stop = ("integrator_failure", watch.failure)
    if loop.visualizer is not None:
        loop.visualizer.PublishRecording()
        if html is not None:
            loop.visualizer.write_html(html)
    result = _collect(loop, scenario, context, wall_time, simulator.get_num_steps_taken())
    if stop is not None:
        kind, message = stop
        t_stop = context.get_time()
        result.partial = True
        result.message = (f"interrupted at t = {t_stop:.6g} s ({message})" if kind == "interrupted"
                          else f"{kind.replace('_', ' ')} at t = {t_stop:.6g} s: {message}")
        result.events.append(Event(t_stop, kind, "", message))
    return result


def _collect(loop: ClosedLoop, scenario: Scenario, context, wall_time, num_steps):
    """The SimulationResult of the logs: every array cut to the samples that all loggers hold
    and that are finite (a run that failed may have logged a non-finite last sample)."""
    logs = {name: logger.FindLog(context) for name, logger in loop.loggers.items()}
    data = {name: log.data().T.copy() for name, log in logs.items()}
    n = min(len(d) for d in data.values())
    finite = np.all(np.isfinite(np.column_stack([d[:n] for d in data.values()])), axis=1)
    if not finite.all():
        n = int(np.argmin(finite))
    data = {name: d[:n] for name, d in data.items()}
    t = logs["ee_state"].sample_times()[:n].copy()
    state = data["ee_state"]
    status = data["allocation_status"][:, 0]
    commanded = data["cable_tensions"]
    infeasible = np.flatnonzero(np.round(status) == STATUS_NAMES.index("infeasible"))
    shortfall = np.zeros(n)
    for i in infeasible:
        shortfall[i] = np.linalg.norm(loop.allocator.jacobian(state[i]) @ commanded[i]
                                      - data["desired_wrench"][i])
    applied = data["applied_tensions"]
    return SimulationResult(
        t=t,
        position=state[:, 0:3].copy(),
        desired_position=data["desired_position"],
        orientation=state[:, 3:6].copy(),
        velocity=state[:, 6:9].copy(),
        desired_velocity=data["desired_velocity"],
        angular_velocity=state[:, 9:12].copy(),
        desired_wrench=data["desired_wrench"],
        tensions=commanded,
        allocation_status=status.copy(),
        slack_events=slack_events(t, applied),
        scenario=scenario,
        wall_time=wall_time,
        num_steps=num_steps,
        applied_tensions=applied,
        measured_tensions=data.get("measured_tensions", applied),
        events=log_events(t, commanded, applied, status, shortfall, scenario.allocator.t_max,
                          scenario.faults),
    )


_ARRAYS = ("t", "position", "desired_position", "orientation", "velocity", "desired_velocity",
           "angular_velocity", "desired_wrench", "tensions", "applied_tensions",
           "measured_tensions", "allocation_status")


def write_result(result: SimulationResult, directory, stem: str = "result") -> list[Path]:
    """Write `stem`.npz (every array, the events, the status names and whether the run is
    partial), `stem`.csv (one row per log sample, the allocation status by name),
    `stem`_events.csv and `stem`_slack_events.csv into `directory`, each atomically (a
    temporary file, then a rename) and bit-identical for identical results."""
    directory = Path(directory)
    slack, events = result.slack_events, result.events
    npz, csv, events_csv, slack_csv = (directory / f"{stem}.npz", directory / f"{stem}.csv",
                                       directory / f"{stem}_events.csv",
                                       directory / f"{stem}_slack_events.csv")
    write_npz(npz, {
        **{name: getattr(result, name) for name in _ARRAYS},
        "slack_event_time": np.array([e.time for e in slack], dtype=float),
        "slack_event_cable": np.array([e.cable for e in slack], dtype=str),
        "slack_event_slack": np.array([e.slack for e in slack], dtype=bool),
        "event_time": np.array([e.time for e in events], dtype=float),
        "event_kind": np.array([e.kind for e in events], dtype=str),
        "event_cable": np.array([e.cable for e in events], dtype=str),
        "event_detail": np.array([e.detail for e in events], dtype=str),
        "partial": np.array(result.partial), "message": np.array(result.message),
        "cable_names": np.array(result.cable_names), "status_names": np.array(STATUS_NAMES)})
    columns = (["t", "x", "y", "z", "x_d", "y_d", "z_d", "roll", "pitch", "yaw"]
               + [f"T_{name}" for name in result.cable_names] + ["allocation_status"])
    table = np.column_stack([result.t, result.position, result.desired_position,
                             result.orientation, result.tensions])
    numbers = io.StringIO()
    np.savetxt(numbers, table, delimiter=",", fmt="%.10g")
    status = np.array(STATUS_NAMES)[np.round(result.allocation_status).astype(int)]
    with atomic_path(csv) as tmp, open(tmp, "w") as f:
        f.write(",".join(columns) + "\n")
        f.writelines(f"{row},{name}\n" for row, name in
                     zip(numbers.getvalue().splitlines(), status))
    with atomic_path(events_csv) as tmp, open(tmp, "w") as f:
        f.write("time,kind,cable,detail\n")
        for e in events:
            detail = e.detail.replace('"', "'")
            f.write(f'{e.time:.10g},{e.kind},{e.cable},"{detail}"\n')
    with atomic_path(slack_csv) as tmp, open(tmp, "w") as f:
        f.write("time,cable,event\n")
        for e in slack:
            f.write(f"{e.time:.10g},{e.cable},{'slack' if e.slack else 'taut'}\n")
    return [npz, csv, events_csv, slack_csv]
