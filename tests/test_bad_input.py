"""Bad scenario input (issue 13, items 4, 5 and 8): YAML syntax errors name FILE:LINE:COLUMN,
type tags never build anything, and every mistake is one line naming the field or the option,
the value and what is allowed; on the command line, exit status 2 and no traceback."""

import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import yaml

from c4drake import cli
from c4drake.errors import InputError
from c4drake.scenario import MAX_DURATION, load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
PAPER = DIAGRAMS / "paper_circle.yaml"          # 60 s; its start saturates (a warning)
RAMP = DIAGRAMS / "paper_circle_ramp_in.yaml"


def _one_line_error(path, text=None, **kwargs) -> str:
    with pytest.raises(InputError) as error:
        load_scenario(path, text, **kwargs)
    message = str(error.value)
    assert "\n" not in message
    return message


# --- item 4: YAML syntax errors ------------------------------------------------------------------

#: (file text, the message after "FILE:" — line and column of the problem, 1-based)
SYNTAX = [
    ("plant: {mass: [1, 2\n",
     r"2:1: expected ',' or ']', but got the end of the text "
     r"\(while parsing a flow sequence from 1:15\)$"),
    ("plant:\n  mass: 3\n   reel_radius: 0.1\n",
     r"3:15: mapping values are not allowed here; check the indentation"),
    ("plant:\n  mass: 3\n reel_radius: 0.1\n",
     r"3:2: expected <block end>, but found '<block mapping start>' \(while parsing a block "
     r"mapping from 1:1\); check the indentation"),
    ('plant: {actuation: "torques}\n',
     r"2:1: found unexpected end of the text \(while scanning a quoted scalar from 1:20\)$"),
    ("plant:\n\tmass: 3\n", r"2:1: found character '\\t' that cannot start any token"),
    ("plant: {mass: 3}\n---\nduration: 1\n",
     r"2:1: expected a single document in the stream, but found another document$"),
    ("duration: *length\n", r"1:11: found undefined alias 'length'$"),
    ("plant: {mass: \x07}\n", r"1:15: character U\+0007: not allowed in YAML"),
]


@pytest.mark.parametrize("text, message", SYNTAX, ids=[
    "unclosed list", "indented too deep", "indented too little", "unclosed quote", "tab",
    "two documents", "undefined alias", "control character"])
def test_a_syntax_error_names_file_line_and_column(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    assert re.match(re.escape(f"{path}:") + message, _one_line_error(path))


def test_a_syntax_error_in_set_names_set_line_and_column():
    message = _one_line_error(RAMP, "{plant: {mass: [1, 2")
    assert message == ("--set:1:21: expected ',' or ']', but got the end of the text "
                       "(while parsing a flow sequence from 1:16)")


# --- item 5: type tags ---------------------------------------------------------------------------

#: Files with a tag that would run code under an unsafe loader (it would create the folder
#: MARKER), and what the message says ({path}: the file or --set): the tag as written, the place.
PAYLOAD = "!!python/object/apply:os.mkdir"
TAGGED = [
    (f'plant: {{mass: 3}}\nfoo: {PAYLOAD} ["MARKER"]\n',
     f"{{path}}:2:6: type tag {PAYLOAD} on a sequence: not allowed"),
    (f'plant: {{cg_offset: {PAYLOAD} ["MARKER"]}}\n',
     f"{{path}}:1:20: type tag {PAYLOAD} on a sequence: not allowed"),
    (f'faults:\n  - {PAYLOAD} ["MARKER"]\n',
     f"{{path}}:2:5: type tag {PAYLOAD} on a sequence: not allowed"),
    (f'duration: {PAYLOAD} "MARKER"\n',
     f"{{path}}:1:11: type tag {PAYLOAD} on a scalar: not allowed"),
    (f'{PAYLOAD} {{args: ["MARKER"]}}\n',
     f"{{path}}:1:1: type tag {PAYLOAD} on the root: not allowed"),
    (f'plant: {PAYLOAD} {{args: ["MARKER"]}}\n',
     f"{{path}}: plant: type tag {PAYLOAD}: not allowed here (only the trajectory"),
    (f'trajectory: {PAYLOAD} {{args: ["MARKER"]}}\n',
     f"{{path}}: trajectory: unknown type tag {PAYLOAD}; allowed: !CircleTrajectory, "),
    ('trajectory: !<tag:yaml.org,2002:python/object/apply:os.mkdir> {args: ["MARKER"]}\n',
     f"{{path}}: trajectory: unknown type tag {PAYLOAD}; allowed: !CircleTrajectory, "),
]
TAGGED_IDS = ["sequence", "sequence in a field", "list item", "scalar", "root", "plant",
              "trajectory", "verbatim"]


@pytest.mark.parametrize("text, message", TAGGED, ids=TAGGED_IDS)
def test_a_type_tag_never_runs_and_is_named_as_written(tmp_path, text, message):
    marker = tmp_path / "PWNED"
    text = text.replace("MARKER", str(marker))
    path = tmp_path / "tagged.yaml"
    path.write_text(text)
    assert _one_line_error(path).startswith(message.format(path=path))
    assert _one_line_error(RAMP, text).startswith(message.format(path="--set"))
    assert not marker.exists()


@pytest.mark.parametrize("text", [t for t, m in TAGGED if "on a scalar" not in m],
                         ids=[i for i in TAGGED_IDS if i != "scalar"])
def test_the_tagged_files_do_run_code_under_an_unsafe_loader(tmp_path, text):
    """The payloads are live: a loader that builds Python objects would make the test above
    fail (the marker folder appears). (On a scalar, os.mkdir cannot be applied even so.)"""
    marker = tmp_path / "PWNED"
    yaml.unsafe_load(text.replace("MARKER", str(marker)))
    assert marker.is_dir()


# --- item 8: confusing messages ------------------------------------------------------------------

KEYS = "geometry, plant, trajectory, controller, allocator, simulator, duration"


@pytest.mark.parametrize("content, message", [
    (b"", r"{path}: empty: must be a YAML mapping of the scenario's keys \(" + KEYS),
    (b"# nothing here\n", r"{path}: empty: must be a YAML mapping"),
    (b"- 1\n- 2\n", r"{path}: the document is \[1, 2\]: must be a YAML mapping"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", r"scenario file '{path}': not a text file \(byte 0x89 "
     r"at offset 0 is not UTF-8\); must be YAML text$"),
], ids=["empty", "comment only", "a list", "binary"])
def test_a_file_that_is_no_mapping_says_what_it_is(tmp_path, content, message):
    path = tmp_path / "s.yaml"
    path.write_bytes(content)
    assert re.match(message.replace("{path}", re.escape(str(path))), _one_line_error(path))


def test_a_directory_is_not_called_missing(tmp_path):
    assert _one_line_error(tmp_path) == (f"scenario file {str(tmp_path)!r}: is a directory, "
                                         "must be a YAML file")


@pytest.mark.parametrize("text, message", [
    ("{plant: {mass: true}}", "--set: plant.mass = true: must be a number"),
    ("{plant: {cg_offset: [true, 0, 0]}}",
     "--set: plant.cg_offset = [true, 0, 0]: must be a list of numbers"),
    ("{controller: {kp: 400}}", "--set: controller.kp = 400: must be a list of numbers, e.g. "
                                "[400]"),
    ("{simulator: {use_error_control: 1}}",
     "--set: simulator.use_error_control = 1: must be true or false"),
    ("{plant: {actuation: 5}}", "--set: plant.actuation = 5: must be a string"),
    ("{plant: null}", "--set: plant = null: must be a mapping of the keys mass, inertia, "
                      "cg_offset, reel_radius, actuation, model, cable"),
    ("{faults: {kind: cable_break}}", "--set: faults = {kind: 'cable_break'}: must be a list "
                                      "of mappings of the keys kind, cable, time, offset, rate"),
    ("{faults: [{cable: 1.5}]}", "--set: faults[0].cable = 1.5: must be an integer or a string"),
    ("{trajectory: !WaypointTrajectory {positions: [[1, 2, x]]}}",
     "--set: trajectory.positions[0] = [1, 2, 'x']: must be a list of numbers"),
    ("{plant: {cg_offset: &x [*x]}}", "--set: plant.cg_offset = [[[[…]]]]: must be a list of "
                                      "numbers"),
    ("{plant: {cg_offset: " + "[" * 3000 + "}}", "--set: nested too deeply"),
    ("42", "--set = '42': must be a YAML mapping of the scenario's keys (" + KEYS),
    ("[1, 2]", "--set = '[1, 2]': must be a YAML mapping"),
    ("  ", "--set = '  ': must be a YAML mapping"),
])
def test_a_wrong_type_in_set_names_set_the_field_and_the_value(text, message):
    found = _one_line_error(RAMP, text)
    assert found.startswith(message) and str(RAMP) not in found, found


def test_duration_applies_before_the_period_check():
    scenario = load_scenario(PAPER, "{controller: {period: 100}}", duration=200.0)
    assert scenario.simulation_duration() == 200.0 and scenario.controller.period == 100.0
    assert _one_line_error(PAPER, "{controller: {period: 100}}", duration=50.0) == (
        f"{PAPER} with --set and --duration: controller.period = 100.0: must not exceed the "
        "duration, 50 s")


def test_duration_is_checked_before_the_tension_limit_warning():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        message = _one_line_error(PAPER, for_simulation=True, duration=-1.0)
    assert message == "--duration = -1.0: must be a finite number > 0 (s)" and caught == []


@pytest.mark.parametrize("duration, text, message", [
    (1e12, None, "--duration = 1000000000000.0: must be at most 1e+06 s"),
    (None, "{duration: 1.0e12}", f"{RAMP} with --set: duration = 1000000000000.0: must be at "
                                 "most 1e+06 s"),
    (MAX_DURATION, None, f"{RAMP} with --duration: log_period = 0.01: a 1e+06 s run would log "
                         "1e+08 samples, must be at most 1e+07"),
])
def test_an_absurd_duration_is_refused(duration, text, message):
    assert _one_line_error(RAMP, text, for_simulation=True, duration=duration).startswith(message)


def test_the_longest_run_loads_with_a_coarse_log():
    s = load_scenario(RAMP, "{log_period: 0.1}", for_simulation=True, duration=MAX_DURATION)
    assert s.simulation_duration() == MAX_DURATION


class _Stop(Exception):
    """Raised by a stand-in for `simulate`: the command got as far as running the scenario."""


@pytest.fixture
def simulated(monkeypatch):
    """The scenarios `c4drake simulate` would run (the run itself replaced by `_Stop`)."""
    seen = []

    def fake_simulate(scenario, **kwargs):
        seen.append(scenario)
        raise _Stop

    monkeypatch.setattr("c4drake.run.simulation.simulate", fake_simulate)
    return seen


def test_simulate_duration_reaches_the_period_check(simulated, tmp_path):
    """`simulate --duration 200 --set '{controller: {period: 100}}'` on a 60 s file runs."""
    with pytest.raises(_Stop):
        cli.main(["simulate", str(PAPER), "--duration", "200", "--set",
                  "{controller: {period: 100}}", "--out", str(tmp_path / "o"), "--no-progress"])
    assert simulated[0].simulation_duration() == 200.0 and simulated[0].controller.period == 100.0


@pytest.mark.parametrize("duration, message", [
    ("1e12", "--duration = 1000000000000.0: must be at most 1e+06 s (11.6 days"),
    ("-1", "--duration = -1.0: must be a finite number > 0 (s)\n"),
])
def test_simulate_refuses_a_bad_duration_before_anything_else(simulated, tmp_path, capsys,
                                                              duration, message):
    assert cli.main(["simulate", str(PAPER), "--duration", duration, "--out",
                     str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.startswith(f"c4drake simulate: error: {message}")
    assert simulated == []


@pytest.mark.parametrize("command, arguments", [("gains", []),
                                                ("linearize", ["--at", "0", "0", "3"])])
def test_other_commands_name_set_too(command, arguments, capsys):
    assert cli.main([command, str(RAMP), "--set", "42", *arguments]) == 2
    assert capsys.readouterr().err.startswith(f"c4drake {command}: error: --set = '42': must be "
                                              "a YAML mapping")


@pytest.mark.parametrize("content, arguments, message", [
    ("plant: {mass: [1, 2\n", [], "{path}:2:1: expected ',' or ']'"),
    (f'foo: {PAYLOAD} ["MARKER"]\n', [], f"{{path}}:1:6: type tag {PAYLOAD} on a sequence"),
    (None, ["--duration", "-1"], "--duration = -1.0: must be a finite number > 0 (s)"),
    (None, ["--set", "{plant: {mass: true}}"], "--set: plant.mass = true: must be a number"),
    ("", [], "{path}: empty: must be a YAML mapping"),
], ids=["syntax", "tag", "duration", "set", "empty"])
def test_the_command_line_prints_one_line_and_exits_2(tmp_path, content, arguments, message):
    marker = tmp_path / "PWNED"
    path = PAPER
    if content is not None:
        path = tmp_path / "s.yaml"
        path.write_text(content.replace("MARKER", str(marker)))
    run = subprocess.run([sys.executable, "-m", "c4drake.cli", "simulate", str(path), "--out",
                          str(tmp_path / "out"), *arguments], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2 and run.stdout == "" and "Traceback" not in run.stderr
    lines = run.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "c4drake simulate: error: " + message.format(path=path)), run.stderr
    assert not marker.exists() and not (tmp_path / "out").exists()


def test_simulate_from_python_refuses_a_log_too_large_before_building():
    """`c4drake.simulate` itself checks the log size (not only the command line)."""
    import dataclasses

    from c4drake.run.simulation import simulate

    s = dataclasses.replace(load_scenario(RAMP), duration=MAX_DURATION, log_period=1e-3)
    with pytest.raises(InputError, match="log_period"):
        simulate(s)
