"""The `c4drake` command line: one sub-command per module in `c4drake.commands`.

Each module provides `HELP`, `add_arguments(parser)` and `run(args) -> int`. A user's mistake
(`InputError`) is printed as one line and exits with status 2, without a traceback. SIGTERM
(e.g. from `timeout` or a job scheduler) is handled as Ctrl-C: exit status 130.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading

from c4drake.errors import InputError
from c4drake.io import raise_interrupted

COMMANDS = ("simulate", "diagram", "statics", "workspace", "linearize", "gains", "bench", "print",
            "certify", "montecarlo", "compare")


def _verbatim_help(text: str) -> str:
    """`text` as argparse shows it unchanged in a list of sub-commands: argparse %-formats every
    help string (for "%(default)s"), so a literal "%" (e.g. "±10 %") must be written "%%"."""
    return text.replace("%", "%%")


def _verbatim_description(text: str) -> str:
    """`text` as argparse shows it unchanged as a parser's description: argparse %-formats a
    description only when it holds "%(prog)", so only then is "%" written "%%"."""
    return _verbatim_help(text) if "%(prog)" in text else text


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="c4drake", description="The C4 cable robot on Drake: statics, simulation, analysis. "
        "Every command: c4drake COMMAND [INPUT …] [options], the scenario its first input.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        module = importlib.import_module(f"c4drake.commands.{name}")
        p = sub.add_parser(name, help=_verbatim_help(module.HELP),
                           description=_verbatim_description(module.HELP))
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def sub_parsers(parser: argparse.ArgumentParser) -> dict:
    """The commands' parsers: name → parser."""
    return next(a.choices for a in parser._actions if isinstance(a, argparse._SubParsersAction))


def parse(argv=None) -> argparse.Namespace:
    """The arguments; an unknown flag is refused by its command's parser, with that command's
    usage (argparse's default names the top-level usage only)."""
    parser = _parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        sub_parsers(parser)[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    return args


def main(argv=None) -> int:
    args = parse(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, raise_interrupted) if main_thread else None
    try:
        return int(args._run(args) or 0)
    except InputError as e:
        print(f"c4drake {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(f"c4drake {args.command}: interrupted ({getattr(e, 'source', 'Ctrl-C')})",
              file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`c4drake statics | head`): the rest of the output has nowhere to
        # go. Point stdout at /dev/null so that the interpreter's final flush is silent too.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a shell reports a process ended by a broken pipe
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
