"""A scenario's simulation: `simulate(scenario)` builds its closed loop (`c4drake.build`),
runs it with Drake's `Simulator` under a progress monitor, and returns a `SimulationResult`
(`c4drake.run.results`)."""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from c4drake.build import ClosedLoop, build_closed_loop, set_start_state
from c4drake.design import design_controller
from c4drake.errors import InputError
from c4drake.io import Interrupted, held_interrupts, pending_interrupt, take_interrupt
from c4drake.run.results import SENSING_SIGNALS, Event, SimulationResult, log_events, slack_events
from c4drake.model.rigid_body import ANGULAR_VELOCITY, ORIENTATION, POSITION, VELOCITY
from c4drake.scenario import Scenario
from c4drake.model.tensions import STATUS_NAMES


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


#: The monitor's answer for a step that may go on (one object, returned by value every step).
_SUCCEEDED = EventStatus.Succeeded()


class _Monitor:
    """The simulator's per-step monitor: stops the run (ReachedTermination) at the first
    non-finite state, draws the progress bar, calls an extra callback (`simulate`'s `monitor`,
    which may raise KeyboardInterrupt to interrupt the run) and raises `Interrupted` for a
    Ctrl-C or SIGTERM recorded since the last step (`c4drake.io.held_interrupts`) before the
    end time `t_end` (one at the end is left for the caller: the run is complete)."""

    def __init__(self, diagram, bar=None, extra=None, t_end=np.inf, stop=None):
        self._diagram, self._bar, self._extra, self._t_end = diagram, bar, extra, t_end
        self._stop = stop
        self.failure, self.kind = "", "integrator_failure"

    def __call__(self, root_context):
        x = root_context.get_continuous_state().CopyToVector()
        # A sum is finite only if every entry is; one that is not (also an overflow of finite
        # entries) is settled entry by entry.
        if not math.isfinite(sum(x.tolist())) and not np.isfinite(x).all():
            self.failure = (f"the state is not finite at t = {root_context.get_time():.6g} s "
                            f"(entries {np.flatnonzero(~np.isfinite(x)).tolist()})")
            return EventStatus.ReachedTermination(self._diagram, self.failure)
        if self._stop is not None:
            message = self._stop(root_context)
            if message:
                self.failure, self.kind = message, "diverged"
                return EventStatus.ReachedTermination(self._diagram, self.failure)
        if self._bar is not None:
            self._bar(root_context)
        if self._extra is not None:
            self._extra(root_context)
        if pending_interrupt() is not None and root_context.get_time() < self._t_end:
            raise Interrupted(take_interrupt())
        return _SUCCEEDED


def simulate(scenario: Scenario, progress: bool = False, meshcat=None, html=None,
             visualizer_config=None, monitor=None, max_error=None) -> SimulationResult:
    """Simulate `scenario` from rest at its start position; `progress` draws a bar on stderr.

    With a `meshcat` instance the run is drawn there live and recorded for playback; `html`
    (a path) also writes the recording as a self-contained page (and starts a Meshcat if needed).
    `monitor(root_context)`, if given, is called after every integrator step.

    The run stops early, keeping the samples logged so far (`result.partial`, `result.message`
    and an "integrator_failure" or "interrupted" event), when the integrator fails (Drake's
    RuntimeError, e.g. a step size below the minimum), a state or an input becomes non-finite,
    the position error ‖p_d − p‖ exceeds `max_error` (m, if given: a "diverged" event; a loop
    that is unstable need not be integrated to its end), or Ctrl-C or SIGTERM arrives: during
    the call these are held (`c4drake.io.held_interrupts`)
    and stop the integration at its next step; one that arrives after the integration is
    delivered again when the call returns (unless a caller holds them too).
    """
    with held_interrupts():
        return _simulate(scenario, progress, meshcat, html, visualizer_config, monitor,
                         max_error)


def _divergence(loop: ClosedLoop, max_error):
    """The monitor's stop test for `max_error` (m): a message once ‖p_d − p‖ exceeds it."""
    limit = float(max_error)
    if not limit > 0.0:
        raise InputError(f"max_error = {max_error!r}: must be a positive number (m)")
    state = loop.plant.GetOutputPort("ee_state")
    desired = loop.trajectory_source.GetOutputPort("desired_position")

    def stop(root_context):
        p = state.Eval(loop.plant.GetMyContextFromRoot(root_context))[POSITION]
        p_d = desired.Eval(loop.trajectory_source.GetMyContextFromRoot(root_context))
        error = float(np.linalg.norm(p_d - p))
        if error > limit:
            return (f"the position error {error:.4g} m exceeds max_error = {limit:g} m at "
                    f"t = {root_context.get_time():.6g} s")
        return ""
    return stop


def _simulate(scenario, progress, meshcat, html, visualizer_config, monitor, max_error=None):
    scenario.validate_log_size()
    scenario.validate()
    scenario.validate_motion()
    loop = build_closed_loop(scenario, meshcat is not None or html is not None, meshcat,
                             visualizer_config, schedule=design_controller(scenario))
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
    watch = _Monitor(loop.diagram, bar, monitor, config.start_time + duration,
                     None if max_error is None else _divergence(loop, max_error))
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
        stop = (watch.kind, watch.failure)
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
        shortfall[i] = loop.allocator.wrench_shortfall(state[i], commanded[i],
                                                       data["desired_wrench"][i])
    applied = data["applied_tensions"]
    return SimulationResult(
        t=t,
        position=state[:, POSITION].copy(),
        desired_position=data["desired_position"],
        orientation=state[:, ORIENTATION].copy(),
        velocity=state[:, VELOCITY].copy(),
        desired_velocity=data["desired_velocity"],
        angular_velocity=state[:, ANGULAR_VELOCITY].copy(),
        desired_wrench=data["desired_wrench"],
        tensions=commanded,
        allocation_status=status.copy(),
        slack_events=slack_events(t, applied, scenario.geometry.cable_names),
        scenario=scenario,
        wall_time=wall_time,
        num_steps=num_steps,
        applied_tensions=applied,
        measured_tensions=data.get("measured_tensions", applied),
        signals={name: data[name] for name in SENSING_SIGNALS if name in data},
        motor_torques=data.get("motor_torques"),
        reel_rates=(data["reel_state"][:, data["reel_state"].shape[1] // 2:].copy()
                    if "reel_state" in data else None),
        events=log_events(t, commanded, applied, status, shortfall, scenario.allocator.t_max,
                          scenario.geometry.cable_names, scenario.faults),
    )


