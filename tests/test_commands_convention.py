"""Issue 29, item 1: every command speaks one convention, read from the parsers themselves —
`c4drake COMMAND [INPUT …] [options]` with the scenario the first positional, `--out DIR`,
`--set` wherever a scenario is read, `--workers`/`--dask` wherever work is parallel,
`--no-progress` on every command that can take more than a few seconds, `--no-plots` wherever
plots are written; an unknown flag shows the command's usage; the old forms still work with a
one-line note; errors name the flag the user typed."""

import argparse
import json
import re
from pathlib import Path

import pytest

from c4drake import cli

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
#: The commands whose work runs on a process pool (or Dask).
PARALLEL = {"gains", "certify", "compare", "montecarlo"}
#: The commands that write PNG figures.
PLOTS = {"simulate", "statics", "workspace", "gains", "certify", "compare", "montecarlo", "print"}
#: The commands that are quick whatever their sizes (no progress display to switch off).
QUICK = {"diagram", "linearize"}
#: The commands that read no scenario.
NO_SCENARIO = {"bench"}


def _parsers() -> dict:
    return cli.sub_parsers(cli._parser())


def _options(parser) -> dict:
    return {s: a for a in parser._actions for s in a.option_strings}


def _positionals(parser) -> list:
    return [a for a in parser._actions if not a.option_strings]


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_parser_has_the_shared_flags(name):
    parser = _parsers()[name]
    options = _options(parser)
    assert options["--out"].metavar == "DIR", name
    positionals = _positionals(parser)
    if name in NO_SCENARIO:
        assert not positionals
    else:
        first = positionals[0]
        assert first.metavar == "SCENARIO", name            # the first input, everywhere
        assert "--set" in options, name
    assert ("--workers" in options) == ("--dask" in options) == (name in PARALLEL), name
    assert ("--no-plots" in options) == (name in PLOTS), name
    assert ("--no-progress" in options) == (name not in QUICK), name
    for flag in ("--out", "--set", "--workers", "--dask", "--no-plots", "--no-progress"):
        if flag in options:
            assert options[flag].help and options[flag].help != argparse.SUPPRESS, (name, flag)
    # Every option is spelled with dashes (no "--t_min").
    assert all("_" not in s for s in options), name


def test_the_parsers_walked_are_every_command():
    assert sorted(_parsers()) == sorted(cli.COMMANDS)


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_an_unknown_flag_shows_the_commands_usage(name, capsys):
    args = [name] + ([] if name in NO_SCENARIO else [str(DIAGRAMS / "paper_circle.yaml")])
    args += ["--at", "0", "0", "5"] if name == "linearize" else []
    with pytest.raises(SystemExit) as done:
        cli.main(args + ["--no-such-flag"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: c4drake {name}")
    assert "unrecognized arguments: --no-such-flag" in err


def test_statics_takes_the_scenario_as_positional_and_the_old_form(tmp_path, capsys):
    scenario = str(DIAGRAMS / "robots" / "cogiro.yaml")
    assert cli.main(["statics", scenario, "--step", "60", "--no-plots", "--no-progress",
                     "--out", str(tmp_path / "new")]) == 0
    new = capsys.readouterr()
    assert "deprecated" not in new.err
    assert cli.main(["statics", "--scenario", scenario, "--step", "60", "--no-plots",
                     "--no-progress", "--out", str(tmp_path / "old")]) == 0
    old = capsys.readouterr()
    notes = [line for line in old.err.splitlines() if "deprecated" in line]
    assert notes == ["c4drake statics: note: --scenario FILE is deprecated; write c4drake "
                     "statics FILE"]
    assert old.out.replace("old", "new") == new.out      # the same report either way


def test_print_takes_scenario_then_toolpath_and_the_old_form(tmp_path, capsys):
    toolpath = tmp_path / "small.gcode"
    toolpath.write_text("G21\nG90\nM83\nG0 X-400 Y-250 Z50\nG1 X500 E1350 F15000\n")
    scenario = str(DIAGRAMS / "house_print.yaml")
    assert cli.main(["print", scenario, str(toolpath), "--no-simulate",
                     "--out", str(tmp_path / "new")]) == 0
    assert "deprecated" not in capsys.readouterr().err
    assert cli.main(["print", str(toolpath), "--scenario", scenario, "--no-simulate",
                     "--out", str(tmp_path / "old")]) == 0
    assert "note: TOOLPATH --scenario SCENARIO is deprecated" in capsys.readouterr().err
    assert (tmp_path / "new" / "trajectory.csv").read_text() == \
        (tmp_path / "old" / "trajectory.csv").read_text()
    # The inputs swapped: one line saying the order.
    assert cli.main(["print", str(toolpath), scenario, "--out", str(tmp_path / "x")]) == 2
    assert "the scenario comes first" in capsys.readouterr().err


def test_diagram_writes_into_out_and_keeps_dash_o(tmp_path, capsys):
    scenario = str(DIAGRAMS / "paper_circle.yaml")
    assert cli.main(["diagram", scenario, "--format", "dot", "--out", str(tmp_path / "d")]) == 0
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert summary["files"] == ["diagram.dot", "summary.json"]
    assert (tmp_path / "d" / "diagram.dot").read_text().startswith("digraph")
    capsys.readouterr()
    assert cli.main(["diagram", scenario, "-o", str(tmp_path / "x.dot")]) == 0
    assert "note: -o FILE is deprecated" in capsys.readouterr().err
    def drawn(path):       # the systems' ids differ between two builds
        return re.sub(r"\d+", "#", path.read_text())
    assert drawn(tmp_path / "x.dot") == drawn(tmp_path / "d" / "diagram.dot")


@pytest.mark.parametrize("args, typed", [
    (["gains", "paper_circle.yaml", "--omega-n", "-5"], "--omega-n -5"),
    (["gains", "paper_circle.yaml", "--zeta", "-1"], "--zeta -1"),
    (["workspace", "paper_circle.yaml", "--heights", "-1", "--n", "2"], "--heights -1"),
    (["workspace", "paper_circle.yaml", "--z", "80", "--n", "2"], "--z 80"),
    (["workspace", "paper_circle.yaml", "--xy", "24.8,0", "--n", "2"], "--xy 24.8,0"),
    (["linearize", "paper_circle.yaml", "--at", "24.8", "0", "5"], "--at 24.8 0 5"),
    (["certify", "paper_circle_ramp_in.yaml", "--set", "{controller: {period: 0.01}}",
      "--extent", "24.8"], "--extent 24.8"),
])
def test_errors_name_the_flag_the_user_typed(args, typed, tmp_path, capsys):
    args = [args[0], str(DIAGRAMS / args[1])] + args[2:] + ["--out", str(tmp_path / "x")]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"c4drake {args[0]}: error: {typed}: "), err
    assert len(err.splitlines()) == 1
    for internal in ("omega_n_values", "zeta_values", "grid", "geometry.lower_pulley_heights"):
        assert internal not in err


def test_one_frame_limit_statement(tmp_path, capsys):
    """linearize, workspace and certify state the frame limit in the same words and numbers."""
    statements = []
    for args in (["linearize", "paper_circle.yaml", "--at", "24.8", "0", "5"],
                 ["workspace", "paper_circle.yaml", "--xy", "24.8,0"],
                 ["certify", "paper_circle_ramp_in.yaml", "--set",
                  "{controller: {period: 0.01}}", "--extent", "24.8"]):
        args = [args[0], str(DIAGRAMS / args[1])] + args[2:] + ["--out", str(tmp_path / "x")]
        assert cli.main(args) == 2
        statements.append(capsys.readouterr().err.split(": ", 3)[-1].strip())
    assert len(set(statements)) == 1, statements
    assert "|x|, |y| < 24.5 m" in statements[0]


def test_linearize_refuses_another_controller_before_its_header(tmp_path, capsys):
    assert cli.main(["linearize", str(DIAGRAMS / "lqr_circle_elastic.yaml"), "--at", "5", "3",
                     "3", "--out", str(tmp_path / "x")]) == 2
    out, err = capsys.readouterr()
    assert out == ""                                            # no header printed first
    assert "computed torque" in err and "certify" in err


def test_certify_says_how_to_make_a_continuous_controller_discrete(tmp_path, capsys):
    assert cli.main(["certify", str(DIAGRAMS / "paper_circle.yaml"),
                     "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--set '{controller: {period: 0.001}}'" in err
