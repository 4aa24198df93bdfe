"""`c4drake simulate SCENARIO.yaml --out DIR`: simulate a scenario, write its result and plots."""

import copy
import dataclasses
import json
import sys
import warnings
from pathlib import Path


HELP = ("Simulate a closed-loop scenario (computed-torque control, tension allocation, cable "
        "plant, injected faults): writes result.npz, result.csv, result_events.csv, the slack "
        "events, summary.json and the plots path.png (paper figures 9, 11, 13), errors.png "
        "(figures 10, 12) and tensions.png. A run that fails or is interrupted (Ctrl-C) keeps "
        "and writes what it computed, marked partial; exit status 1 (failure) or 130 (Ctrl-C).")


def add_arguments(parser):
    parser.add_argument("scenario", type=Path, help="scenario YAML file, e.g. "
                        "diagrams/paper_circle.yaml")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: results/<scenario name>)")
    parser.add_argument("--duration", type=float, default=None,
                        help="override the scenario's duration, s")
    parser.add_argument("--set", dest="overrides", default=None, metavar="YAML",
                        help="YAML overrides merged into the scenario, e.g. "
                             "'{controller: {omega_n: 250}}'")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--html", type=Path, default=None, metavar="FILE.html",
                        help="write the recorded 3-D animation as a self-contained Meshcat page")
    parser.add_argument("--meshcat", action="store_true",
                        help="watch live in Meshcat on localhost (the URL is printed), at real "
                             "time")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run(args) -> int:
    from c4drake.io import write_text
    from c4drake.plots.simulation import save_plots
    from c4drake.scenario import TensionLimitWarning, load_scenario
    from c4drake.simulation import simulate, write_result

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TensionLimitWarning)
        scenario = load_scenario(args.scenario, args.overrides, for_simulation=True,
                                 duration=args.duration)
    for warning in caught:
        print(f"c4drake simulate: warning: {warning.message}", file=sys.stderr)
    out = args.out if args.out is not None else Path("results") / args.scenario.stem
    meshcat = None
    if args.meshcat:
        from pydrake.geometry import StartMeshcat
        meshcat = StartMeshcat()
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
        realtime = copy.copy(scenario.simulator)
        realtime.target_realtime_rate = 1.0
        scenario = dataclasses.replace(scenario, simulator=realtime)
    result = simulate(scenario, progress=not args.no_progress, meshcat=meshcat, html=args.html)
    summary = result.summary()
    paths = write_result(result, out)
    paths.append(write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n"))
    if not args.no_plots and len(result.t) >= 2:
        paths += save_plots(result, out)
    print(f"{args.scenario}: {summary['duration']:g} s simulated"
          f"{' (partial)' if result.partial else ''} in {summary['wall_time']:.1f} s "
          f"(real-time factor {summary['realtime_factor']:.2f}, {summary['num_steps']} steps)")
    if len(result.t):
        counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items() if v)
        print(f"  peak position error {summary['peak_error']:.4g} m, steady-state (last half) "
              f"{summary['steady_state_error']:.3g} m")
        print(f"  allocation status (log samples): {counts}; slack events: "
              f"{summary['num_slack_events']}; tensions in [{summary['min_tension']:.4g}, "
              f"{summary['max_tension']:.5g}] N")
    counts = ", ".join(f"{k} {v}" for k, v in summary["event_counts"].items())
    print(f"  events: {counts or 'none'} (in {paths[2]})")
    for event in [e for e in result.events if e.kind in ("fault", "integrator_failure",
                                                          "interrupted")]:
        print(f"    t = {event.time:.6g} s  {event.kind} {event.cable}  {event.detail}")
    if args.html is not None:
        paths.append(args.html)
    for path in paths:
        print(f"  wrote {path}")
    sys.stdout.flush()
    if result.partial:
        print(f"c4drake simulate: {result.message}; the results up to there are written "
              f"(partial) in {out}", file=sys.stderr)
        return 130 if result.events[-1].kind == "interrupted" else 1
    if args.meshcat and sys.stdin.isatty():
        input("Meshcat holds the recording (Animations ▸ play); press Enter to quit ")
    return 0
