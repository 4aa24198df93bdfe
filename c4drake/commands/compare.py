"""`c4drake compare`: every controller on every plant with winches, on the shipped realistic
paths, with the estimated state (`c4drake.studies.comparison`)."""

from __future__ import annotations

import math
import time
from pathlib import Path

from c4drake.commands.harness import (Progress, add_executor, add_no_plots, add_no_progress,
                                      add_out, add_set, at_least, csv_columns, in_output_folder,
                                      write_summary)
from c4drake.errors import InputError
from c4drake.plots.comparison import plot_comparison
from c4drake.studies import executors
from c4drake.studies.comparison import CONTROLLERS, PLANTS, compare

HELP = ("Compare the controllers (computed torque, scheduled LQR, composite, cascade) on the "
        "elastic and the sagging plant, on the paper's circle at its three layers and the "
        "contour-crafting wall, sampled, with the estimated state: peak and RMS error, tensions, "
        "motor torque and power (comparison.csv, summary.json, comparison.png).")

FILES = ("comparison.csv", "comparison.png")


def add_arguments(parser):
    parser.add_argument("paths", type=Path, nargs="*", metavar="SCENARIO",
                        help="scenario files, each the path of its cases (default: the shipped "
                             "realistic_*.yaml); each case sets its own controller and plant")
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS),
                        help=f"of {list(CONTROLLERS)} (default: all)")
    parser.add_argument("--plants", nargs="+", default=list(PLANTS),
                        help=f"of {list(PLANTS)} (default: all)")
    parser.add_argument("--duration", type=float, default=None,
                        help="each run's duration, s (default: the file's)")
    parser.add_argument("--max-error", type=float, default=0.1,
                        help="stop a run whose position error exceeds this, m "
                             "(default: %(default)s)")
    add_out(parser, "output folder (default: %(default)s)", default=Path("results") / "compare")
    add_set(parser, "YAML overrides merged into every case's scenario after the case's own, "
                    "e.g. '{trajectory: {period: 120}}'")
    add_executor(parser)
    add_no_plots(parser, "skip the figure")
    add_no_progress(parser)


#: Units of summary.json's keys and comparison.csv's columns (besides the shared ones).
UNITS = {"cases": "", "max_error_m": "m", "failed_cases": "", "rows": "", "path": "",
         "status": "", "t_end": "s", "peak_error_tracking": "m", "rms_error_tracking": "m",
         "peak_error": "m", "min_applied_tension": "N", "max_applied_tension": "N",
         "peak_motor_torque": "N m", "peak_motor_power": "W", "peak_braking_power": "W",
         "peak_total_power": "W"}


def run(args) -> int:
    return in_output_folder(args.out, FILES + ("summary.json",), lambda folder: _run(args, folder))


def _run(args, folder) -> int:
    at_least(args.workers, "--workers")
    if not (args.max_error > 0.0 and math.isfinite(args.max_error)):
        raise InputError(f"--max-error {args.max_error!r}: must be a positive number (m)")
    start = time.perf_counter()
    with executors.chosen_executor(args.dask, args.workers) as executor:
        study = compare(args.controllers, args.plants, args.paths or None, args.duration,
                        args.max_error, executor, Progress("cases", not args.no_progress),
                        args.overrides)
    wall = time.perf_counter() - start
    files = [study.write_csv(folder.place(args.out / "comparison.csv"))]
    if not args.no_plots:

        files.append(plot_comparison(study, folder.staging / "comparison.png",
                                     args.max_error))
    causes = study.failure_counts()
    summary = {"cases": len(study.rows), "wall_time_s": round(wall, 1),
               "max_error_m": args.max_error,
               "failed_cases": sum(causes.values()), "failure_causes": causes,
               "rows": [{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                         for k, v in row.items()} for row in study.rows],
               "files": [Path(f).name for f in files] + ["summary.json"]}
    write_summary(folder.staging / "summary.json", summary, UNITS,
                  csv_columns(folder.staging, summary["files"], {**UNITS, "controller": "",
                                                                 "plant": ""}))
    for row in study.rows:
        e, whole = row["peak_error_tracking"], row["peak_error"]
        figure = (f"peak_error_tracking {e:.4g} m (after the ramp-in)" if math.isfinite(e) else
                  f"peak_error {whole:.4g} m (over the run; it ends inside the ramp-in)"
                  if row["status"] in ("ok", "slack") else
                  f"peak_error {whole:.4g} m (over the run, to t_end = {row['t_end']:.3g} s)"
                  if math.isfinite(whole) else "")
        print(f"{row['controller']:>16} {row['plant']:>8} {row['path']:>26}: {row['status']:>8}"
              f"  {figure}" + (f"  {row['message']}" if row["status"] == "failed" else ""))
    failed = (f"; {summary['failed_cases']} failed ("
              + ", ".join(f"{kind} {n}" for kind, n in causes.items()) + ")" if causes else "")
    print(f"  {len(study.rows)} cases in {wall:.1f} s{failed}; wrote {args.out}/ "
          f"({', '.join(summary['files'])})")
    return 0
