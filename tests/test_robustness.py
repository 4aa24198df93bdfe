"""Robustness: every bad scenario field gives one InputError line; runtime events, partial
results on failure or Ctrl-C, bit-identical reruns; random invalid files (hypothesis)."""

import dataclasses
import json
import re
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydrake.systems.analysis import SimulatorConfig

from c4drake import cli
from c4drake.errors import InputError
from c4drake.run.results import write_result
from c4drake.scenario import (AllocatorConfig, ControllerConfig, TensionLimitWarning,
                              load_scenario)
from c4drake.run.simulation import simulate

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
RAMP = DIAGRAMS / "paper_circle_ramp_in.yaml"

#: (YAML overrides on the ramp-in scenario, the field the one-line message must name)
BAD = [
    ("{extra_key: 1}", "unknown key 'extra_key'"),
    ("{plant: {mass: heavy}}", r"plant.mass = 'heavy': must be a number"),
    ("{plant: {mass: -1.0}}", r"plant.mass = -1.0: must be a positive number"),
    ("{plant: {mass: 0}}", r"plant.mass = 0"),
    ("{geometry: {ee_side: 0}}", r"geometry.ee_side = 0"),
    ("{geometry: {frame_side: -50}}", r"geometry.frame_side = -50"),
    ("{allocator: {t_min: 20000.0}}", r"allocator.t_min = 20000.0, allocator.t_max = 10000.0: must have t_min < t_max"),
    ("{allocator: {t_min: -5.0}}", r"allocator.t_min = -5.0: must be a finite number ≥ 0"),
    ("{geometry: {lower_pulley_heights: [0, 0, 0, 60]}}", r"lower_pulley_heights\[3\] = 60.0"),
    ("{geometry: {lower_pulley_heights: [0, 0, -1, 0]}}", r"lower_pulley_heights\[2\] = -1.0"),
    ("{initial_position: [30.0, 0.0, 3.0]}", r"initial_position = \[30.0, 0.0, 3.0\]: must lie"),
    ("{trajectory: !CircleTrajectory {center: [0, 0, 3], radius: 30.0}}",
     r"trajectory.center/radius: the path at t = 0 s, point \[30.0, 0.0, 3.0\]"),
    ("{geometry: {lower_pulley_heights: [5, 5, 5, 5]}}",
     r"trajectory.center/radius: the path at t = 0 s.*5 m \(highest lower pulley\) < z"),
    ("{controller: {zeta: 0.0}}", r"controller.zeta = 0.0: must be a finite number > 0"),
    ("{controller: {zeta: -1.0}}", r"controller.zeta = -1.0"),
    ("{controller: {omega_n: 0.0}}", r"controller.omega_n = 0.0: must be a finite number > 0"),
    ("{trajectory: !CircleTrajectory {period: 0.0}}",
     r"trajectory.period = 0.0: must be a positive number"),
    ("{trajectory: !CircleTrajectory {period: -60.0}}", r"trajectory.period = -60.0"),
    ("{controller: {period: 100.0}}", r"controller.period = 100.0: must not exceed the duration"),
    ("{controller: {period: -0.01}}", r"controller.period = -0.01"),
    ("{duration: -1.0}", r"duration = -1.0: must be a finite number > 0"),
    ("{faults: [{kind: snap, cable: 5, time: 1.0}]}", r"faults\[0\].kind = 'snap': must be one of"),
    ("{faults: [{kind: cable_break, cable: 13, time: 1.0}]}", r"faults\[0\].cable = 13"),
    ("{faults: [{kind: cable_break, cable: 5, time: 100.0}]}", r"faults\[0\].time = 100.0"),
    ("{faults: [{kind: cable_break, cable: 5, tim: 1.0}]}", r"unknown key 'faults\[0\].tim'"),
    ("{faults: [{kind: cable_break, cable: 5, time: 1.0, rate: 2.0}]}", r"faults\[0\].offset/rate"),
    ("{faults: [{cable: 5, time: 1.0}], plant: {model: elastic}}", r"plant.model = 'elastic'"),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m for _, m in BAD])
def test_each_bad_field_is_one_line_naming_it(text, message):
    with pytest.raises(InputError, match=message) as error:
        load_scenario(RAMP, text, for_simulation=True)
    assert "\n" not in str(error.value) and str(error.value).startswith(
        ("--set: ", f"{RAMP} with --set: "))


def test_cli_bad_input_is_one_line_and_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(RAMP.read_text() + "mystery: 3\n")
    assert cli.main(["simulate", str(bad), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown key 'mystery'" in err and "Traceback" not in err


def test_cli_bad_input_in_a_subprocess_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(RAMP.read_text().replace("zeta: 1.0", "zeta: -2.0"))
    run = subprocess.run([sys.executable, "-m", "c4drake.cli", "simulate", str(bad)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.strip().splitlines() == [
        f"c4drake simulate: error: {bad}: controller.zeta = -2.0: must be a finite number > 0 (1)"]


def test_tension_limit_warning_for_the_paper_start_not_for_the_ramp_in():
    with pytest.warns(TensionLimitWarning, match=r"t = 0 s \(force 425.1 kN\) exceeds the "
                      r"tension limits \[0, 10000\] N by 9.569e\+04 N"):
        load_scenario(DIAGRAMS / "paper_circle.yaml", for_simulation=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", TensionLimitWarning)
        load_scenario(RAMP, for_simulation=True)
        # A faster lap asks for more along the whole path: warned with the first time.
        with pytest.raises(TensionLimitWarning, match=r"trajectory: from t = .* the path's "
                           "feedforward exceeds"):
            load_scenario(RAMP, "{trajectory: !CircleTrajectory {center: [0, 0, 3], "
                                "period: 1.0, ramp_time: 0.0}, duration: 2.0}",
                          for_simulation=True)


# --- runtime events and partial results --------------------------------------------------------

def _paper_start(duration=0.4):
    return dataclasses.replace(load_scenario(DIAGRAMS / "paper_circle.yaml"), duration=duration)


def test_infeasible_command_and_t_max_events_from_the_paper_start(tmp_path):
    r = simulate(_paper_start())
    kinds = r.event_counts()
    assert kinds["infeasible_command"] >= 1 and kinds["at_t_max"] >= 1
    first = next(e for e in r.events if e.kind == "infeasible_command")
    assert first.time == 0.0
    # Independent shortfall: ‖J T − w‖ at the first sample, J from the geometry.
    J = r.scenario.geometry.jacobian(r.position[0])
    shortfall = np.linalg.norm(J @ r.tensions[0] - r.desired_wrench[0])
    assert shortfall > 1e5                                     # N: 425 kN asked, ≤ 10 kN cables
    assert float(first.detail.split("=")[-1].split()[0]) >= shortfall * (1 - 1e-6)
    paths = write_result(r, tmp_path)
    lines = (tmp_path / "result_events.csv").read_text().splitlines()
    assert lines[0] == "time,kind,cable,detail" and len(lines) == len(r.events) + 1
    assert tmp_path / "result_events.csv" in paths and not r.partial


def _blow_up(duration=2.0):
    """An unbounded allocation (the paper's particular solution) with an explicit fixed step
    far beyond stability (ω_n h = 20): the state diverges within a few steps."""
    s = load_scenario(RAMP)
    return dataclasses.replace(
        s, duration=duration, controller=ControllerConfig(omega_n=2000.0),
        allocator=AllocatorConfig(method="particular"),
        simulator=SimulatorConfig(integration_scheme="runge_kutta2", max_step_size=0.01,
                                  use_error_control=False))


def test_integrator_failure_stops_and_keeps_the_results(tmp_path):
    r = simulate(_blow_up())
    assert r.partial and r.message.startswith("integrator failure at t = ")
    assert r.events[-1].kind == "integrator_failure" and 0 < r.events[-1].time < 1.0
    assert 1 <= len(r.t) < 100 and np.all(np.isfinite(r.position))
    write_result(r, tmp_path)
    data = np.load(tmp_path / "result.npz")
    assert bool(data["partial"]) and str(data["message"]) == r.message
    np.testing.assert_array_equal(data["t"], r.t)


def test_cli_exit_status_1_on_failure_with_files(tmp_path, capsys):
    path = tmp_path / "blow_up.yaml"
    path.write_text(RAMP.read_text() + "")
    args = ["simulate", str(path), "--out", str(tmp_path / "o"), "--no-progress", "--no-plots",
            "--set", "{controller: {omega_n: 2000.0}, allocator: {method: particular}, "
            "simulator: {integration_scheme: runge_kutta2, max_step_size: 0.01, "
            "use_error_control: false}, duration: 2.0}"]
    assert cli.main(args) == 1
    err = capsys.readouterr().err
    assert "integrator failure at t = " in err and "Traceback" not in err
    assert bool(np.load(tmp_path / "o" / "result.npz")["partial"])


def test_ctrl_c_keeps_what_was_computed(tmp_path, monkeypatch, capsys):
    steps = []

    def interrupt_after_40_steps(context):
        steps.append(context.get_time())
        if len(steps) == 40:
            raise KeyboardInterrupt

    s = dataclasses.replace(load_scenario(RAMP), duration=5.0)
    r = simulate(s, monitor=interrupt_after_40_steps)
    assert r.partial and r.events[-1].kind == "interrupted"
    assert r.events[-1].time == pytest.approx(steps[-1]) and r.t[-1] <= steps[-1] + 1e-12
    assert len(r.t) > 10 and np.all(np.isfinite(r.tensions))
    # Through the command line: exit 130, files written, marked partial.
    from c4drake.run import simulation
    real = simulation.simulate
    steps.clear()
    monkeypatch.setattr(simulation, "simulate", lambda *a, **k: real(
        *a, **k, monitor=interrupt_after_40_steps))
    out = tmp_path / "o"
    assert cli.main(["simulate", str(RAMP), "--out", str(out), "--no-progress",
                     "--no-plots"]) == 130
    err = capsys.readouterr().err
    assert "interrupted at t = " in err and err.count("interrupted") == 1, err
    assert bool(np.load(out / "result.npz")["partial"])
    summary = json.loads((out / "summary.json").read_text())
    assert re.fullmatch(r"interrupted at t = [0-9.]+ s \(Ctrl-C\)", summary["message"])


def test_reruns_are_bit_identical(tmp_path, monkeypatch):
    """Two runs of the command line, an hour apart as the files' time stamps go: every file but
    timing.json (the wall time) is bit-identical, result.npz included (a zip archive)."""
    args = ["simulate", str(DIAGRAMS / "paper_circle.yaml"), "--duration", "0.3", "--no-progress",
            "--set", "{faults: [{kind: cable_break, cable: 1a, time: 0.1}]}", "--out"]
    assert cli.main(args + [str(tmp_path / "0")]) == 0
    real = time.time
    monkeypatch.setattr(time, "time", lambda: real() + 3600.0)
    assert cli.main(args + [str(tmp_path / "1")]) == 0
    monkeypatch.undo()
    a, b = (sorted((tmp_path / k).iterdir()) for k in "01")
    assert [p.name for p in a] == [p.name for p in b] and len(a) == 9
    for x, y in zip(a, b):
        if x.name != "timing.json":
            assert x.read_bytes() == y.read_bytes(), x.name
    assert json.loads((tmp_path / "0" / "timing.json").read_text())["wall_time"] > 0


# --- random invalid scenario files (hypothesis) -------------------------------------------------

FIELDS = {  # field path → (YAML of a bad value, the kind of mistake)
    "plant.mass": ["-1.0", "0", "abc", "[1, 2]", ".nan"],
    "plant.reel_radius": ["-0.1", "0", "x"],
    "geometry.frame_side": ["-50", "0", "big"],
    "geometry.ee_side": ["0", "-1", "60"],
    "controller.omega_n": ["0", "-10", "fast"],
    "controller.zeta": ["0", "-1", ".inf"],
    "controller.period": ["-1", "1000", "q"],
    "allocator.t_min": ["-1", "20000", "low"],
    "allocator.t_max": ["-1", "0", "high"],
    "allocator.method": ["magic", "42"],
    "log_period": ["-0.1", "often"],
    "duration": ["0", "-3", "long"],
}


def _nest(path, value):
    head, *rest = path.split(".")
    return f"{{{head}: {_nest('.'.join(rest), value) if rest else value}}}"


@st.composite
def bad_overrides(draw):
    kind = draw(st.sampled_from(["unknown", "value"]))
    if kind == "unknown":
        section = draw(st.sampled_from(["", "plant.", "controller.", "allocator.", "geometry."]))
        key = draw(st.from_regex(r"zz[a-z_]{1,8}", fullmatch=True))
        return _nest(f"{section}{key}", "1"), f"{section}{key}"
    field = draw(st.sampled_from(sorted(FIELDS)))
    return _nest(field, draw(st.sampled_from(FIELDS[field]))), field.split(".")[-1]


@settings(max_examples=300, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(bad_overrides())
def test_random_invalid_files_give_the_one_line_error(case):
    text, field = case
    with pytest.raises(InputError) as error:
        load_scenario(RAMP, text, for_simulation=True)
    message = str(error.value)
    assert "\n" not in message and field in message, (text, message)


def test_a_path_below_the_lower_pulleys_loads_for_a_study_but_does_not_simulate():
    below = "{geometry: {lower_pulley_heights: [40, 40, 40, 40]}}"
    with pytest.raises(InputError, match=r"trajectory.center/radius: the path at t = 0 s"):
        load_scenario(RAMP, below)
    s = load_scenario(RAMP, below, check_motion=False)
    assert s.geometry.lower_pulley_heights == [40.0] * 4       # e.g. for `c4drake workspace`
    with pytest.raises(InputError, match=r"trajectory.center/radius: the path at t = 0 s"):
        simulate(dataclasses.replace(s, duration=0.1))
