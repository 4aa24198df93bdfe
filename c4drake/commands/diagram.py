"""`c4drake diagram SCENARIO.yaml -o FILE.svg`: render a scenario's Drake Diagram with Graphviz."""

import shutil
import subprocess
from pathlib import Path

from c4drake.build import build_closed_loop
from c4drake.commands.harness import at_least
from c4drake.design import design_controller
from c4drake.errors import InputError
from c4drake.io import atomic_path, output_lock
from c4drake.plots.diagram import without_loggers
from c4drake.scenario import load_scenario

HELP = ("Render the closed-loop Diagram of a scenario (GetGraphvizString) to SVG, PNG or PDF "
        "with Graphviz's dot, or write the .dot text itself.")

FORMATS = ("svg", "png", "pdf", "dot", "gv")


def add_arguments(parser):
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="output file; its suffix picks the format "
                             f"({', '.join(FORMATS)}; default: the scenario's name with .svg)")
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


def run(args) -> int:
    output = args.output if args.output is not None else args.scenario.with_suffix(".svg")
    fmt = output.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise InputError(f"-o {str(output)!r}: the suffix must be one of "
                         f"{', '.join('.' + f for f in FORMATS)}")
    at_least(args.max_depth, "--max-depth", 0)
    with output_lock(output, "-o", folder=False):
        scenario = load_scenario(args.scenario)
        loop = build_closed_loop(scenario, schedule=design_controller(scenario))
        text = sorted_edges(without_loggers(loop.diagram.GetGraphvizString(
            max_depth=args.max_depth)))
        data = text.encode() if fmt in ("dot", "gv") else render(text, fmt)
        with atomic_path(output) as tmp:
            tmp.write_bytes(data)
    print(f"wrote {output}")
    return 0
