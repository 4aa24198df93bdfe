"""`c4drake bench [--quick] [--json FILE]`: c4drake against peers, measured in the same run."""

import sys
from pathlib import Path

from c4drake import bench
from c4drake.errors import InputError

HELP = ("Benchmark allocation (W1, against quadprog, a MathematicalProgram per call and OSQP), "
        "simulation (W2, against scipy solve_ivp), linearisation (W3), workspace feasibility "
        "(W4, against HiGHS), memory (W5), every tension method along the circle (W6, against "
        "quadprog), sagging cables (W7, against scipy fsolve), forward kinematics (W8, against "
        "scipy least_squares) and printing a house (W9); print the table and the machine.")


def add_arguments(parser):
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run on small sets (well under a minute); its times say "
                             "nothing about speed")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE",
                        help="also write the report as JSON (atomically)")
    parser.add_argument("--only", default=None, metavar="W1,W2,…",
                        help="run only these workloads (default: all)")


def run(args) -> int:
    workloads = bench.WORKLOADS
    if args.only:
        workloads = tuple(w.strip().upper() for w in args.only.split(",") if w.strip())
        unknown = [w for w in workloads if w not in bench.WORKLOADS]
        if unknown or not workloads:
            raise InputError(f"--only {args.only!r}: must be a comma-separated list of "
                             f"{', '.join(bench.WORKLOADS)}")
    report = bench.run(args.quick, workloads,
                       progress=lambda text: print(text, file=sys.stderr, flush=True))
    print(bench.format_report(report))
    if args.json is not None:
        print(f"wrote {bench.write_json(report, args.json)}")
    return 0
