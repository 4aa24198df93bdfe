"""The result of a simulation: logged signals, events, summaries, and the files they go to."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np

from c4drake.io import atomic_path, write_npz
from c4drake.model.tensions import STATUS_NAMES
from c4drake.scenario import Scenario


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
    "diverged": "the integrator's step where the error first exceeded `simulate`'s max_error",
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


#: Signals of the sensors and the estimator (`SimulationResult.signals`, not written to the
#: result files): the estimator's state x̂ (12) and the encoders' lengths (m) with
#: `estimator.source` "estimate"; the load cells' readings (m) and the external pose (6) when
#: enabled; the external sensors' readings when enabled, each instrument's [measurement,
#: valid, time stamp] side by side (`c4drake.build.add_external_sensors`): "total_station"
#: and "laser_tracker" 5 columns per instrument ([d, Hz, V], m and rad), "imu" 8 ([f, ω]).
SENSING_SIGNALS = ("estimated_state", "measured_lengths", "load_cell_tensions", "external_pose",
                   "total_station", "laser_tracker", "imu")


def ramp_in_time(trajectory) -> float:
    """The trajectory's ramp-in (s): its `ramp_time`, 0 for one without. The tracking error
    (`SimulationResult.peak_error_tracking`) is measured after it."""
    return float(getattr(trajectory, "ramp_time", 0.0) or 0.0)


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
    #: The sensing signals logged (`SENSING_SIGNALS`, those the scenario has), by name.
    signals: dict = dataclasses.field(default_factory=dict)
    #: On a plant with winches: the motors' torques τ_k at the reels (N·m, the plant's
    #: `actuator_torques` input) and the reels' rates θ̇_k (rad/s; θ > 0 winds cable in);
    #: None on the rigid plant, which has no motors.
    motor_torques: np.ndarray = None
    reel_rates: np.ndarray = None
    #: The scenario's name (e.g. its file's stem, as `c4drake simulate` sets it), shown in the
    #: plots' titles; "" when unnamed.
    name: str = ""

    status_names = STATUS_NAMES

    @property
    def cable_names(self) -> tuple[str, ...]:
        return self.scenario.geometry.cable_names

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

    def ramp_in_time(self) -> float:
        """How long the trajectory's ramp-in lasts (`ramp_in_time` of its trajectory, s)."""
        return ramp_in_time(self.scenario.trajectory)

    def after_ramp_in(self) -> np.ndarray:
        """Which log samples lie after the trajectory's ramp-in (`ramp_in_time`), (N,)."""
        return self.t >= self.ramp_in_time()

    def _tracking_errors(self):
        """‖p_d − p‖ (m) at the log samples after the trajectory's ramp-in (`after_ramp_in`;
        none: the whole run), None if the run ended before it."""
        after = self.after_ramp_in()
        if not after.any():
            return None
        return np.linalg.norm(self.position_error()[after], axis=1)

    def peak_error_tracking(self):
        """The peak ‖p_d − p‖ (m) after the ramp-in, None if the run ended before it."""
        e = self._tracking_errors()
        return None if e is None else float(np.max(e))

    def rms_error_tracking(self):
        """The RMS of ‖p_d − p‖ (m) after the ramp-in, None if the run ended before it."""
        e = self._tracking_errors()
        return None if e is None else float(np.sqrt(np.mean(e ** 2)))

    def steady_state_samples(self, settle_fraction: float = 0.5) -> np.ndarray:
        """Which log samples lie in the run's last `settle_fraction` (the steady state of
        `summary`), (N,)."""
        if len(self.t) == 0:
            return np.zeros(0, dtype=bool)
        return self.t >= self.t[0] + (1.0 - settle_fraction) * (self.t[-1] - self.t[0])

    def motor_power(self) -> np.ndarray:
        """P_k = τ_k θ̇_k (W, N × m): the mechanical power each motor delivers at its reel
        (eq. 5's reel, J_r θ̈ = τ − r T; negative: the motor brakes the reel, paying cable out
        under tension); None without winches."""
        if self.motor_torques is None:
            return None
        return self.motor_torques * self.reel_rates

    def motor_summary(self) -> dict:
        """Peaks of the motors' torque |τ_k| (N·m) and power (W: the largest P_k delivered, the
        largest braking −P_k, and the largest total Σ_k P_k); empty without winches."""
        if self.motor_torques is None or len(self.t) == 0:
            return {}
        P = self.motor_power()
        return {"peak_motor_torque": float(np.max(np.abs(self.motor_torques))),
                "peak_motor_power": float(np.max(P)),
                "peak_braking_power": float(np.max(-P)),
                "peak_total_power": float(np.max(np.sum(P, axis=1)))}

    def summary(self, settle_fraction: float = 0.5) -> dict:
        """Peak errors over the run, steady-state errors over its last `settle_fraction` (the run
        timing is in `timing()`)."""
        info = {"partial": self.partial, "message": self.message,
                "event_counts": self.event_counts(), "num_slack_events": len(self.slack_events),
                "num_steps": self.num_steps}
        if len(self.t) == 0:
            return {"duration": 0.0, **info}
        e = self.position_error()
        late = self.steady_state_samples(settle_fraction)
        return {
            "duration": float(self.t[-1]),
            "peak_error": float(np.max(np.linalg.norm(e, axis=1))),
            "peak_error_xyz": np.max(np.abs(e), axis=0).tolist(),
            "peak_error_tracking": self.peak_error_tracking(),
            "steady_state_error": float(np.max(np.linalg.norm(e[late], axis=1))),
            "steady_state_error_xyz": np.max(np.abs(e[late]), axis=0).tolist(),
            "status_counts": self.status_counts(),
            "min_tension": float(self.tensions.min()),
            "max_tension": float(self.tensions.max()),
            "rms_error_tracking": self.rms_error_tracking(),
            "min_applied_tension": float(self.applied_tensions.min()),
            "max_applied_tension": float(self.applied_tensions.max()),
            **self.motor_summary(),
            **info,
        }


def slack_events(t, tensions, cable_names) -> list[SlackEvent]:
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


def log_events(t, tensions, applied, status, shortfall, t_max, cable_names, faults=()) -> list[Event]:
    """The events seen in the logs (resolution: the log period), with the scheduled faults.

    `shortfall[i]` is ‖J T − w‖ at sample i (N; used where status is "infeasible"); a command
    counts as at t_max (one value, or one per cable) within 1e-6 t_max.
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
    limit = np.broadcast_to(np.asarray(t_max, dtype=float), (len(cable_names),))
    at_max = np.asarray(tensions) >= limit * (1.0 - 1e-6)
    for k, name in enumerate(cable_names):
        for i, j in _runs(at_max[:, k]):
            events.append(Event(float(t[i]), "at_t_max", name,
                                f"commanded tension at t_max = {limit[k]:g} N until t = "
                                f"{t[j]:.6g} s"))
    return sorted(events, key=lambda e: (e.time, e.kind, e.cable))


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
