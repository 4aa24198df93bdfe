"""`c4drake diagram SCENARIO.yaml --out DIR`: render a scenario's Drake Diagram with Graphviz."""

import argparse
import shutil
import subprocess
from pathlib import Path

from c4drake.build import build_closed_loop
from c4drake.commands.harness import (add_out, add_scenario, add_set, at_least, deprecated,
                                      in_output_folder, out_path, write_summary)
from c4drake.design import design_controller
from c4drake.errors import InputError
from c4drake.io import atomic_path, output_lock
from c4drake.plots.diagram import without_loggers
from c4drake.scenario import load_scenario

HELP = ("Render the closed-loop Diagram of a scenario (GetGraphvizString) to SVG, PNG or PDF "
        "with Graphviz's dot, or write the .dot text itself: diagram.<format> and summary.json "
        "in --out.")

FORMATS = ("svg", "png", "pdf", "dot", "gv")
#: Units of summary.json's keys (besides the shared ones).
UNITS = {"format": "", "max_depth": "", "file": ""}


def add_arguments(parser):
    add_scenario(parser)
    add_out(parser, "output folder (default: results/diagram_<scenario name>)")
    add_set(parser)
    parser.add_argument("--format", default="svg", choices=FORMATS,
                        help="the picture's format (default: %(default)s)")
    parser.add_argument("-o", "--output", type=Path, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--max-depth", type=int, default=1,
                        help="how many levels of nested diagrams to expand (default: "
                             "%(default)s)")


def sorted_edges(dot_text: str) -> str:
    """`dot_text` with each run of edge lines sorted, so that a render does not depend on the
    order in which Drake enumerates its connections (commit-stable pictures)."""
    lines, run, out = dot_text.splitlines(), [], []
    for line in lines + [""]:
        if "->" in line:
            run.append(line)
            continue
        out += sorted(run) + [line]
        run = []
    return "\n".join(out[:-1]) + "\n"


def render(dot_text: str, fmt: str) -> bytes:
    """`dot_text` rendered by Graphviz's `dot -T<fmt>`."""
    dot = shutil.which("dot")
    if dot is None:
        raise InputError("Graphviz's 'dot' was not found on PATH: install Graphviz (Debian: "
                         "apt-get install graphviz) or write the .dot text with -o FILE.dot")
    process = subprocess.run([dot, f"-T{fmt}"], input=dot_text.encode(), capture_output=True,
                             check=False)
    if process.returncode != 0:
        raise InputError(f"dot -T{fmt} failed: {process.stderr.decode().strip()}")
    return process.stdout


def _picture(args) -> bytes:
    scenario = load_scenario(args.scenario, args.overrides)
    loop = build_closed_loop(scenario, schedule=design_controller(scenario))
    text = sorted_edges(without_loggers(loop.diagram.GetGraphvizString(
        max_depth=args.max_depth)))
    return text.encode() if args.format in ("dot", "gv") else render(text, args.format)


def run(args) -> int:
    at_least(args.max_depth, "--max-depth", 0)
    if args.output is not None:
        return _run_output(args)
    out = out_path(args, f"diagram_{args.scenario.stem}")
    name = f"diagram.{args.format}"

    def work(folder):
        with atomic_path(folder.place(out / name)) as tmp:
            tmp.write_bytes(_picture(args))
        summary = {"scenario": str(args.scenario), "format": args.format,
                   "max_depth": args.max_depth, "file": name, "files": [name, "summary.json"]}
        write_summary(folder.staging / "summary.json", summary, UNITS)
        return 0

    code = in_output_folder(out, (name, "summary.json"), work)
    print(f"wrote {out / name}")
    print(f"wrote {out / 'summary.json'}")
    return code


def _run_output(args) -> int:
    """The old form, `-o FILE` (its suffix the format): the file alone, as before."""
    if args.out is not None:
        raise InputError(f"-o {args.output}: give --out DIR or -o FILE, not both")
    deprecated("diagram", "-o FILE", "--out DIR (and --format)")
    output = args.output
    fmt = output.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise InputError(f"-o {str(output)!r}: the suffix must be one of "
                         f"{', '.join('.' + f for f in FORMATS)}")
    args.format = fmt
    with output_lock(output, "-o", folder=False):
        data = _picture(args)
        with atomic_path(output) as tmp:
            tmp.write_bytes(data)
    print(f"wrote {output}")
    return 0
