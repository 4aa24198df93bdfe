"""`c4drake montecarlo SCENARIO.yaml`: nonlinear runs of the scenario under drawn model error
(`c4drake.studies.monte_carlo`), with the distribution of the peak tracking error."""

from __future__ import annotations

import time
from pathlib import Path

from c4drake.commands.harness import (Progress, add_executor, add_no_plots, add_no_progress,
                                      add_out, add_scenario, add_set, at_least, csv_columns,
                                      in_output_folder, out_path, write_summary)
from c4drake.errors import InputError
from c4drake.plots.monte_carlo import plot_peak_error_histogram
from c4drake.scenario import load_scenario
from c4drake.studies import executors
from c4drake.studies.monte_carlo import ModelErrorSpread, check_outlasts_ramp_in, monte_carlo

HELP = ("Monte-Carlo of the closed loop under model error: the plant's end-effector mass (±10 %), "
        "rope EA (±20 %), reel inertia (±20 %) and CG (±5 cm) drawn about the controller's "
        "model, encoder noise; the distribution of the peak tracking error after the ramp-in "
        "(runs.csv, summary.json, histogram.png). Runs on a process pool, or on Dask.")

FILES = ("runs.csv", "histogram.png")
#: The failed runs whose cause is printed (all are in runs.csv).
SHOWN_FAILURES = 5


def add_arguments(parser):
    add_scenario(parser)
    add_out(parser, "output folder (default: results/montecarlo_<scenario name>)")
    add_set(parser)
    parser.add_argument("--duration", type=float, default=None,
                        help="each run's duration, s (default: the scenario's)")
    parser.add_argument("--runs", type=int, default=200, help="runs (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="the draws' seed (default: 0)")
    parser.add_argument("--encoder-noise", type=float, default=1.0e-6,
                        help="encoder length noise, m (default: %(default)s)")
    add_executor(parser)
    add_no_plots(parser, "skip the histogram")
    add_no_progress(parser)


#: Units of summary.json's keys and runs.csv's columns (besides the shared ones).
UNITS = {"runs": "", "seed": "", "failed_runs": "", "peak_error_tracking": "m", "p50": "m",
         "p90": "m", "p95": "m", "p99": "m", "max": "m", "max_tension": "N",
         "min_tension": "N", "duration_s": "s", "run": "", "mass_factor": "",
         "axial_stiffness_factor": "", "reel_inertia_factor": "", "cg_x": "m", "cg_y": "m",
         "cg_z": "m", "encoder_noise": "m", "peak_error": "m"}


def run(args) -> int:
    out = out_path(args, f"montecarlo_{args.scenario.stem}")
    return in_output_folder(out, FILES + ("summary.json",), lambda folder: _run(args, out, folder))


def _run(args, out, folder) -> int:
    at_least(args.runs, "--runs")
    at_least(args.workers, "--workers")
    if not 0.0 <= args.encoder_noise < float("inf"):
        raise InputError(f"--encoder-noise {args.encoder_noise!r}: must be a finite number ≥ 0 "
                         "(m)")
    scenario = load_scenario(args.scenario, args.overrides, for_simulation=True,
                             duration=args.duration)
    if args.encoder_noise > 0.0 and not scenario.sensors.encoders.period > 0.0:
        raise InputError("--encoder-noise: needs sampled encoders (sensors.encoders.period > 0)")
    check_outlasts_ramp_in(scenario, "--duration" if args.duration is not None else "duration",
                           f"{args.scenario}" + (" with --set" if args.overrides else ""))
    start = time.perf_counter()
    with executors.chosen_executor(args.dask, args.workers) as executor:
        study = monte_carlo(scenario, args.runs, args.seed,
                            ModelErrorSpread(encoder_noise=args.encoder_noise), executor,
                            Progress("runs", not args.no_progress))
    wall = time.perf_counter() - start
    files = [study.write_csv(folder.place(out / "runs.csv"))]
    if not args.no_plots:
        spread = ModelErrorSpread(encoder_noise=args.encoder_noise)
        conditions = (f"{Path(args.scenario).name}, {scenario.simulation_duration():g} s each; "
                      f"mass ±{spread.mass:.0%}, EA ±{spread.axial_stiffness:.0%}, reel inertia "
                      f"±{spread.reel_inertia:.0%}, CG ±{spread.cg_offset * 100:g} cm, encoder "
                      f"noise {spread.encoder_noise * 1e6:g} µm")
        files.append(plot_peak_error_histogram(study, folder.staging / "histogram.png",
                                               conditions))
    summary = study.summary()
    summary.update(scenario=str(args.scenario), duration_s=scenario.simulation_duration(),
                   wall_time_s=round(wall, 1),
                   files=[Path(f).name for f in files] + ["summary.json"])
    write_summary(folder.staging / "summary.json", summary, UNITS,
                  csv_columns(folder.staging, summary["files"], UNITS))
    e, failed = summary["peak_error_tracking"], summary["failed_runs"]
    ended = summary["runs"] - failed
    figures = (f"peak tracking error over the {ended} that ended: median {e['p50']:.3g} m, "
               f"95th percentile {e['p95']:.3g} m, max {e['max']:.3g} m" if ended
               else "no run ended")
    causes = ", ".join(f"{kind} {n}" for kind, n in summary["failure_causes"].items())
    print(f"{args.scenario}: {summary['runs']} runs of {summary['duration_s']:g} s in "
          f"{wall:.1f} s; {figures}; {failed} failed" + (f" ({causes})" if failed else ""))
    failures = [(k, r["failure"]) for k, r in enumerate(study.results) if r["failure"]]
    for k, cause in failures[:SHOWN_FAILURES]:
        print(f"  run {k} failed: {cause}")
    if len(failures) > SHOWN_FAILURES:
        print(f"  … and {len(failures) - SHOWN_FAILURES} more (runs.csv, column failure)")
    print(f"  wrote {out}/ ({', '.join(summary['files'])})")
    return 0
