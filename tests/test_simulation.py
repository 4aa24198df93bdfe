"""Closed-loop simulation: the linear error dynamics, the QP at the paper's start, the wall."""

import argparse
import dataclasses
import io
import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RollPitchYaw
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.framework import EventStatus
from pydrake.systems.primitives import Integrator

from c4drake.commands import diagram as diagram_command
from c4drake.commands import simulate as simulate_command
from c4drake.errors import InputError
from c4drake.model.geometry import C4_CABLE_NAMES, C4Geometry
from c4drake.model.tensions import STATUS_NAMES
from c4drake.model.trajectories import CircleTrajectory
from c4drake.plots.simulation import save_plots
from c4drake.run.results import slack_events, write_result
from c4drake.scenario import ControllerConfig, Scenario, load_scenario
from c4drake.run.simulation import _Monitor, _ProgressBar, simulate

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
HEIGHTS = [(0.0, 3.0), (15.0, 18.0), (30.0, 33.0)]   # the paper's (h, z)
E0 = np.array([-0.01, 0.006, -0.004])                # initial error e = q_d − q_r (eq. 16), m


def analytic_error(t, e0, de0, omega_n, zeta):
    """Solution of ë + 2ζω_n ė + ω_n² e = 0 (eq. 24–27) for ζ = 1 or ζ < 1."""
    t = t[:, None]
    if zeta == 1.0:
        return (e0 + (de0 + omega_n * e0) * t) * np.exp(-omega_n * t)
    sigma, omega_d = zeta * omega_n, omega_n * np.sqrt(1.0 - zeta**2)
    return np.exp(-sigma * t) * (e0 * np.cos(omega_d * t)
                                 + (de0 + sigma * e0) / omega_d * np.sin(omega_d * t))


def small_offset_scenario(h, z, zeta=1.0, period=0.0, duration=0.5, log_period=0.005):
    """The paper's circle from rest (a 2 s ramp) with a start error small enough that every
    command stays within [t_min, t_max]: the exact-model, unsaturated case."""
    start = np.array([15.0, 0.0, z])
    return Scenario(
        geometry=C4Geometry(lower_pulley_heights=[h] * 4),
        trajectory=CircleTrajectory(center=[0.0, 0.0, z], radius=15.0, period=60.0,
                                    ramp_time=2.0),
        controller=ControllerConfig(omega_n=50.0, zeta=zeta, period=period),
        simulator=SimulatorConfig(accuracy=1e-6), duration=duration,
        initial_position=list(start - E0), log_period=log_period)


def independent_jacobians(geometry, position, orientation):
    """J (eq. 4) at each logged pose, from Drake's RollPitchYaw and numpy's cross."""
    out = []
    for p, rpy in zip(position, orientation):
        R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
        r = geometry.body_points() @ R.T
        L = geometry.anchor_points() - (p + r)
        L /= np.linalg.norm(L, axis=1)[:, None]
        out.append(np.vstack([L.T, np.cross(r, L).T]))
    return np.array(out)


@pytest.fixture(scope="module")
def height_results():
    return {hz: simulate(small_offset_scenario(*hz)) for hz in HEIGHTS}


@pytest.mark.parametrize("hz", HEIGHTS)
def test_error_obeys_the_linear_error_dynamics(height_results, hz):
    """Exact model, continuous control, within the limits: e(t) is the analytic solution."""
    r = height_results[hz]
    assert np.all(r.allocation_status == 0)
    np.testing.assert_allclose(r.position_error(), analytic_error(r.t, E0, 0.0, 50.0, 1.0),
                               rtol=0, atol=1e-6)
    assert np.abs(r.orientation).max() < 1e-9              # translation only


def test_results_at_the_three_heights_agree(height_results):
    errors = [height_results[hz].position_error() for hz in HEIGHTS]
    for e in errors[1:]:
        np.testing.assert_allclose(e, errors[0], rtol=0, atol=1e-6)


def test_underdamped_error_dynamics():
    r = simulate(small_offset_scenario(15.0, 18.0, zeta=0.5, duration=0.3))
    assert np.all(r.allocation_status == 0)
    np.testing.assert_allclose(r.position_error(), analytic_error(r.t, E0, 0.0, 50.0, 0.5),
                               rtol=0, atol=1e-6)


def test_tension_qp_in_the_loop(height_results):
    """J T equals the commanded wrench to 1e-6 N along the whole run; bounds hold."""
    r = height_results[(0.0, 3.0)]
    J = independent_jacobians(r.scenario.geometry, r.position, r.orientation)
    residual = np.einsum("nij,nj->ni", J, r.tensions) - r.desired_wrench
    assert np.abs(residual).max() < 1e-6
    assert r.tensions.min() >= 0.0 and r.tensions.max() <= 10_000.0


@pytest.mark.parametrize("saturation", ["scale", "closest"])
def test_paper_start_transient(saturation):
    """The paper's start (1.67 m off the circle) asks for more than t_max: the status says so,
    the tensions stay within bounds, the run carries on, and J T = w once feasible again."""
    s = load_scenario(DIAGRAMS / "paper_circle.yaml")
    s = dataclasses.replace(s, duration=1.5,
                            allocator=dataclasses.replace(s.allocator, saturation=saturation))
    r = simulate(s)
    assert r.t[-1] == pytest.approx(1.5)
    infeasible = r.allocation_status == 3
    assert infeasible[0] and infeasible.sum() >= 20          # ≥ 0.2 s of saturated commands
    assert not infeasible[r.t > 1.2].any()
    assert r.tensions.min() >= 0.0 and r.tensions.max() <= 10_000.0 + 1e-9
    assert np.isclose(r.tensions[infeasible].max(), 10_000.0)
    ok = r.allocation_status == 0
    J = independent_jacobians(s.geometry, r.position[ok], r.orientation[ok])
    residual = np.einsum("nij,nj->ni", J, r.tensions[ok]) - r.desired_wrench[ok]
    assert np.abs(residual).max() < 1e-6
    assert np.linalg.norm(r.position_error()[-1]) < 1e-3     # back on the circle
    e = r.position_error()
    assert np.abs(e[0, 0]) == pytest.approx(50.0 / 3.0 - 15.0)


def test_sampled_control_converges_to_continuous_at_first_order():
    """period > 0: tensions held between samples; the error tends to the continuous one as
    O(period) (the zero-order hold delays the command by period / 2 on average)."""
    continuous = simulate(small_offset_scenario(0.0, 3.0, duration=0.3, log_period=0.0005))
    gaps = []
    for period in (0.001, 0.002):
        r = simulate(small_offset_scenario(0.0, 3.0, period=period, duration=0.3,
                                           log_period=0.0005))
        interval = np.ceil(r.t / period - 1e-6)           # a sample at kP shows the old hold
        same = interval[1:] == interval[:-1]
        assert np.abs(np.diff(r.tensions, axis=0))[same].max() == 0.0
        gaps.append(np.abs(r.position_error() - continuous.position_error()).max())
    assert gaps[0] < 2e-4
    assert gaps[1] / gaps[0] == pytest.approx(2.0, rel=0.1)


def test_contour_crafting_wall_tracks_within_a_tenth_of_a_millimetre():
    """The shipped wall (sampled at 100 Hz, CG offset, 100 N pretension), its first 25 s:
    the start ramp and the first corner. Tolerance: |e| < 0.1 mm; every tension ≥ 100 N."""
    s = load_scenario(DIAGRAMS / "contour_crafting_wall.yaml")
    r = simulate(dataclasses.replace(s, duration=25.0))
    assert np.all(r.allocation_status == 0)
    assert np.linalg.norm(r.position_error(), axis=1).max() < 1e-4
    assert r.tensions.min() >= 100.0 - 1e-9 and r.tensions.max() <= 10_000.0
    assert not r.slack_events
    path = np.linalg.norm(np.diff(r.desired_position, axis=0), axis=1).sum()
    assert path > 3.0                                          # it did print along the path


@pytest.mark.parametrize("path", sorted(DIAGRAMS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_scenario_simulates(path):
    s = load_scenario(path)
    faults = [dataclasses.replace(f, time=0.05) for f in s.faults]  # within the shortened run
    r = simulate(dataclasses.replace(s, duration=0.1, faults=faults))
    n = len(r.t)
    assert r.t[-1] == pytest.approx(0.1) and n >= 2
    for name, shape in (("position", (n, 3)), ("desired_position", (n, 3)),
                        ("orientation", (n, 3)), ("tensions", (n, 12)),
                        ("allocation_status", (n,))):
        value = getattr(r, name)
        assert value.shape == shape and np.all(np.isfinite(value))
    lo, hi = s.allocator.t_min, s.allocator.t_max
    assert r.tensions.min() >= lo - 1e-9 and r.tensions.max() <= hi + 1e-9


def test_slack_events():
    t = np.array([0.0, 0.1, 0.2, 0.3])
    tensions = np.ones((4, 12))
    tensions[1:3, 9] = 0.0
    events = slack_events(t, tensions, C4_CABLE_NAMES)
    assert [(e.time, e.cable, e.slack) for e in events] == [(0.1, "6", True), (0.3, "6", False)]


def test_error_control_that_would_silently_run_fixed_step_is_refused():
    s = dataclasses.replace(small_offset_scenario(0.0, 3.0, duration=0.01),
                            simulator=SimulatorConfig(integration_scheme="runge_kutta2",
                                                      use_error_control=True))
    with pytest.raises(InputError, match="runge_kutta2"):
        simulate(s)


def test_results_and_plots_are_written(tmp_path):
    r = simulate(small_offset_scenario(0.0, 3.0, duration=0.1, log_period=0.01))
    paths = write_result(r, tmp_path) + save_plots(r, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)
    data = np.load(tmp_path / "result.npz")
    for name in ("t", "position", "desired_position", "orientation", "tensions",
                 "allocation_status"):
        np.testing.assert_array_equal(data[name], getattr(r, name))
    table = np.loadtxt(tmp_path / "result.csv", delimiter=",", skiprows=1, usecols=range(22))
    assert table.shape == (len(r.t), 22)
    np.testing.assert_allclose(table[:, 1:4], r.position, rtol=1e-9)
    lines = (tmp_path / "result.csv").read_text().splitlines()
    assert lines[0].split(",")[-1] == "allocation_status" and len(lines) == len(r.t) + 1
    assert [line.split(",")[-1] for line in lines[1:]] == [STATUS_NAMES[int(c)]
                                                           for c in r.allocation_status]
    for name in ("path.png", "errors.png", "tensions.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _args(module, argv):
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser.parse_args(argv)


def test_simulate_command(tmp_path, capsys):
    out = tmp_path / "out"
    args = _args(simulate_command, [str(DIAGRAMS / "paper_circle.yaml"), "--out", str(out),
                                    "--duration", "0.05", "--no-progress"])
    assert simulate_command.run(args) == 0
    assert {"result.npz", "result.csv", "summary.json", "path.png", "errors.png",
            "tensions.png"} <= {p.name for p in out.iterdir()}
    assert "peak position error" in capsys.readouterr().out


def _svg_labels(path):
    """The text labels of a rendered diagram (systems, ports, names), sorted."""
    return sorted(re.findall(r">([^<>]+)</text>", Path(path).read_text()))


def test_diagram_command(tmp_path, monkeypatch):
    scenario = str(DIAGRAMS / "paper_circle.yaml")
    dot_file = tmp_path / "loop.dot"
    assert diagram_command.run(_args(diagram_command, [scenario, "-o", str(dot_file)])) == 0
    text = dot_file.read_text()
    assert text.startswith("digraph")
    edges = [line for line in text.splitlines() if "->" in line]
    assert len(edges) >= 7 and edges == sorted(edges)                      # stable edge order
    assert "logged (VectorLogSink): ee_state" in text                      # loggers folded
    for name in ("plant", "controller", "allocator", "trajectory_source", "desired_wrench",
                 "actuator_torques", "ee_state"):
        assert name in text
    if diagram_command.shutil.which("dot"):
        svg = tmp_path / "loop.svg"
        diagram_command.run(_args(diagram_command, [scenario, "-o", str(svg)]))
        assert "<svg" in svg.read_text()
        assert _svg_labels(svg) == _svg_labels(DIAGRAMS / "closed_loop.svg")  # the README's
    monkeypatch.setattr(diagram_command.shutil, "which", lambda name: None)
    with pytest.raises(InputError, match="Graphviz"):
        diagram_command.run(_args(diagram_command, [scenario, "-o", str(tmp_path / "x.svg")]))


def test_statuses_in_result_csv_are_names(tmp_path):
    """The paper's start saturates: result.csv names the statuses it holds."""
    s = dataclasses.replace(load_scenario(DIAGRAMS / "paper_circle.yaml"), duration=0.05)
    r = simulate(s)
    write_result(r, tmp_path)
    column = [line.rsplit(",", 1)[1] for line in
              (tmp_path / "result.csv").read_text().splitlines()[1:]]
    assert "infeasible" in column and set(column) <= set(STATUS_NAMES)


class _Context:
    def __init__(self, t):
        self.t = t

    def get_time(self):
        return self.t


class _Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


def _draw(bar, times):
    for t in times:
        bar(_Context(t))
    bar.finish()


def test_progress_into_a_log_is_one_line_per_tenth_without_carriage_returns():
    stream, clock = _Stream(tty=False), iter(np.arange(0.0, 100.0, 0.01))
    _draw(_ProgressBar(0.0, 2.0, stream, clock=lambda: next(clock)), np.linspace(0, 2, 201))
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and len(lines) == 11
    assert lines[0].endswith("0.0%  t = 0 / 2 s") and lines[-1].endswith("100.0%  t = 2 / 2 s")


def test_progress_moves_for_a_huge_duration():
    """1e12 s simulated, 1 s of wall time per step: in a log one line at least every 30 s of
    wall time, on a terminal a redraw at every step, each showing a later time."""
    for tty, expected in ((False, 4), (True, 100)):
        stream, clock = _Stream(tty), iter(np.arange(0.0, 1000.0))
        _draw(_ProgressBar(0.0, 1e12, stream, clock=lambda: next(clock)),
              np.arange(100) * 1e6)
        shown = [part for part in stream.getvalue().replace("\r", "\n").splitlines() if part]
        assert len(shown) == expected and len(set(shown)) == expected, shown
        assert shown[-1].endswith("t = 9.9e+07 / 1e+12 s") == tty


@pytest.mark.parametrize("x, entries", [
    ([1e308, 1e308, -1.0], None),                # the sum overflows; every entry is finite
    ([0.0, np.nan, 0.0], [1]), ([np.inf, -np.inf, 2.0], [0, 1]), ([1.0, 2.0, -np.inf], [2])])
def test_the_monitor_stops_at_the_first_non_finite_state_only(x, entries):
    """The monitor's finite test (a sum, then the entries where the sum is not finite) stops
    the run exactly where an entry is NaN or ±∞, naming those entries."""
    system = Integrator(3)
    context = system.CreateDefaultContext()
    context.SetContinuousState(x)
    monitor = _Monitor(system)
    status = monitor(context)
    stopped = status.severity() == EventStatus.Severity.kReachedTermination
    assert stopped == (entries is not None)
    assert monitor.failure == ("" if entries is None else
                               f"the state is not finite at t = 0 s (entries {entries})")


def test_meshcat_stays_open_after_the_run_until_sigterm(tmp_path):
    """stdin not a terminal: the page is held after the results are written, until SIGTERM
    (exit 0, the result complete)."""
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "c4drake.cli", "simulate",
         str(DIAGRAMS / "paper_circle_ramp_in.yaml"), "--duration", "0.2", "--no-plots", "--no-progress", "--meshcat", "--out", str(out)],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    held = next((line for line in process.stdout if line.startswith("Meshcat holds")), "")
    alive = process.poll() is None
    process.send_signal(signal.SIGTERM)
    assert process.wait(60) == 0 and alive, process.stderr.read()
    assert "Ctrl-C or SIGTERM to quit" in held
    assert not json.loads((out / "summary.json").read_text())["partial"]
