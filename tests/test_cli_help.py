"""`c4drake --help` and every `c4drake COMMAND --help` (issue 26, item 1): exit 0, no traceback,
the usage and the command's summary printed verbatim (a literal "%" such as "±10 %" included)."""

import argparse
import importlib
import subprocess
import sys

import pytest

from c4drake import cli


def _commands() -> dict:
    """The sub-commands as the parser has them (not a hand list): name → sub-parser."""
    actions = [a for a in cli._parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(actions) == 1
    return dict(actions[0].choices)


def _words(text: str) -> str:
    """`text` without its white space: argparse re-wraps lines (and breaks after hyphens)."""
    return "".join(text.split())


def _summary(name: str) -> str:
    return importlib.import_module(f"c4drake.commands.{name}").HELP


def test_the_parser_has_every_command():
    assert sorted(_commands()) == sorted(cli.COMMANDS)


def test_top_level_help_exits_0_and_lists_every_command_verbatim():
    # The installed entry point as a user runs it, in a fresh interpreter.
    run = subprocess.run([sys.executable, "-m", "c4drake.cli", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr and run.stderr == ""
    assert run.stdout.startswith("usage: c4drake")
    shown = _words(run.stdout)
    for name in _commands():
        assert name in run.stdout
        assert _words(_summary(name)) in shown, name


@pytest.mark.parametrize("name", sorted(_commands()))
def test_every_command_help_exits_0_with_usage_and_summary(name, capsys):
    with pytest.raises(SystemExit) as done:
        cli.main([name, "--help"])
    assert done.value.code == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert out.startswith(f"usage: c4drake {name}")
    assert _words(_summary(name)) in _words(out)


def test_a_percent_sign_in_a_summary_is_shown_as_written():
    assert "±10 %" in _summary("montecarlo")
    assert cli._verbatim_help("±10 %") % {} == "±10 %"
    assert cli._verbatim_description("a 10 % step") == "a 10 % step"
    # argparse formats a description holding "%(prog)": it still shows as written.
    assert cli._verbatim_description("%(prog)s at ±10 %") % {"prog": "c4drake x"} \
        == "%(prog)s at ±10 %"
