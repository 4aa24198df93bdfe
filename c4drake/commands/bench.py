"""`c4drake bench [--quick] [--out DIR]`: c4drake against peers, measured in the same run."""

from pathlib import Path

from c4drake import bench
from c4drake.commands.harness import (Progress, add_no_progress, add_out, locked, out_path,
                                      write_summary)
from c4drake.errors import InputError

HELP = ("Benchmark allocation (W1, against quadprog, a MathematicalProgram per call and OSQP), "
        "simulation (W2, against scipy solve_ivp), linearisation (W3), workspace feasibility "
        "(W4, against HiGHS), memory (W5), every tension method along the circle (W6, against "
        "quadprog), sagging cables (W7, against scipy fsolve), forward kinematics (W8, against "
        "scipy least_squares) and printing a house (W9); print the table and the machine, "
        "write the report as summary.json.")

#: Units of summary.json's keys (besides the shared ones).
UNITS = {"quick": "", "machine": "", "workloads": "", "key": "", "title": "", "rows": "",
         "targets": "", "notes": "", "checks": "", "skipped": "", "text": "", "met": "",
         "detail": "", "variant": "", "item": "", "count": "", "median": "s", "p95": "s",
         "total": "s", "peak_memory_mb": "MB", "baseline": "", "ratios": "",
         "per_second": "1/s"}
#: The keys whose dicts map names (a package, a check, a peer) to values.
NAMED = ("machine", "checks", "ratios")


def add_arguments(parser):
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run on small sets (well under a minute); its times say "
                             "nothing about speed")
    add_out(parser, "output folder for summary.json, the report (default: results/bench)")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE",
                        help="also write the report as JSON to FILE (atomically)")
    parser.add_argument("--only", default=None, metavar="W1,W2,…",
                        help="run only these workloads (default: all)")
    add_no_progress(parser)


def run(args) -> int:
    workloads = bench.WORKLOADS
    if args.only:
        workloads = tuple(w.strip().upper() for w in args.only.split(",") if w.strip())
        unknown = [w for w in workloads if w not in bench.WORKLOADS]
        if unknown or not workloads:
            raise InputError(f"--only {args.only!r}: must be a comma-separated list of "
                             f"{', '.join(bench.WORKLOADS)}")
    out = out_path(args, "bench")
    return locked(out, lambda: _run(args, workloads, out))


def _run(args, workloads, out) -> int:
    shown = Progress("workloads", not args.no_progress, interval=0.0)
    done = []

    def progress(text):
        if text.endswith(" …"):
            if not done:
                shown(0, len(workloads))
            return
        done.append(text)
        shown.what = f"workloads ({text})"
        shown(len(done), len(workloads))

    report = bench.run(args.quick, workloads, progress=progress)
    print(bench.format_report(report))
    out.mkdir(parents=True, exist_ok=True)
    summary = {**report, "files": ["summary.json"]}
    print(f"wrote {write_summary(out / 'summary.json', summary, UNITS, named=NAMED)}")
    if args.json is not None:
        print(f"wrote {bench.write_json(report, args.json)}")
    return 0
