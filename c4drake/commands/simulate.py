"""`c4drake simulate SCENARIO.yaml --out DIR`: simulate a scenario, write its result and plots."""

import copy
import dataclasses
import json
import sys
import warnings
from pathlib import Path

from c4drake.run import simulation  # `simulation.simulate`, so that a test can replace it
from c4drake.commands.harness import (RESULT_UNITS, add_no_plots, add_no_progress, add_out,
                                      add_scenario, add_set, result_columns, summary_text)
from c4drake.errors import InputError
from c4drake.io import (OutputFolder, check_destination, held_interrupts, pending_interrupt,
                        save_figure, take_interrupt, write_text)
from c4drake.model.geometry import C4Geometry
from c4drake.run.results import write_result
from c4drake.scenario import TensionLimitWarning, load_scenario

HELP = ("Simulate a closed-loop scenario (computed-torque control, tension allocation, cable "
        "plant, injected faults): writes result.npz, result.csv, result_events.csv, the slack "
        "events, timing.json, the plots path.png (paper figures 9, 11, 13), errors.png "
        "(figures 10, 12) and tensions.png, and last summary.json, which lists the files. The "
        "folder is written as one set (a hidden staging folder renamed into place) and replaces "
        "a previous one. A run that fails or is interrupted (Ctrl-C or SIGTERM) writes what it "
        "computed, marked partial; an interruption while writing skips the remaining plots and "
        "marks the set partial. Exit status 1 (failure) or 130 (interrupted).")

#: The files a run writes (summary.json last); an existing --out holding others is refused.
FILES = ("result.npz", "result.csv", "result_events.csv", "result_slack_events.csv",
         "timing.json", "path.png", "errors.png", "tensions.png", "summary.json")


def add_arguments(parser):
    add_scenario(parser)
    add_out(parser, "output folder (default: results/<scenario name>)")
    parser.add_argument("--duration", type=float, default=None,
                        help="override the scenario's duration, s")
    add_set(parser, "YAML overrides merged into the scenario, e.g. '{controller: {omega_n: 250}}'")
    add_no_plots(parser, "skip the PNG plots")
    parser.add_argument("--html", type=Path, default=None, metavar="FILE.html",
                        help="write the recorded 3-D animation as a self-contained Meshcat page")
    parser.add_argument("--meshcat", action="store_true",
                        help="watch live in Meshcat on localhost (the URL is printed), at real "
                             "time; after the run the page stays open for playback until Enter "
                             "(on a terminal), Ctrl-C or SIGTERM")
    add_no_progress(parser)


def _write_set(result, folder, plots: bool):
    """Write the result files into `folder.staging`, summary.json last with the list of files.
    The data files are always written; a Ctrl-C or SIGTERM (held meanwhile) or an error while
    writing a plot stops before the next plot, and the set is then marked partial.
    Returns (summary, why the set is incomplete or "")."""
    from c4drake.plots.simulation import FIGURES

    staging = folder.staging
    write_result(result, staging)
    write_text(staging / "timing.json", json.dumps(result.timing(), indent=2) + "\n")
    stopped = ""
    for name, make in FIGURES.items() if plots else ():
        if pending_interrupt() is not None:
            stopped = f"interrupted ({pending_interrupt()}) while writing the results"
            break
        try:
            save_figure(make(result), staging / f"{name}.png", dpi=120)
        except Exception as e:  # a plot that fails must not lose the data written
            stopped = f"writing {name}.png failed: {type(e).__name__}: {e}"
            break
    summary = result.summary()
    files = folder.written() + ["summary.json"]
    summary["files"] = files
    if stopped:
        missing = [f for f in FILES if f not in files]
        stopped += f"; not written: {', '.join(missing)}"
        summary["partial"] = True
        summary["message"] = "; ".join(m for m in (result.message, stopped) if m)
    write_text(staging / "summary.json", summary_text(summary, RESULT_UNITS,
                                                      result_columns(staging)))
    return summary, stopped


def _hold_meshcat():
    """Keep the process (and so the Meshcat server) alive until Enter on a terminal, or Ctrl-C
    or SIGTERM (the command line turns SIGTERM into an interruption)."""
    import threading

    try:
        print("Meshcat holds the recording (Animations ▸ play); "
              + ("press Enter to quit" if sys.stdin.isatty() else "Ctrl-C or SIGTERM to quit"),
              flush=True)
        if sys.stdin.isatty():
            input()
        else:
            threading.Event().wait()
    except (KeyboardInterrupt, EOFError):
        pass


def run(args) -> int:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TensionLimitWarning)
        scenario = load_scenario(args.scenario, args.overrides, for_simulation=True,
                                 duration=args.duration)
    for warning in caught:
        print(f"c4drake simulate: warning: {warning.message}", file=sys.stderr)
    out = args.out if args.out is not None else Path("results") / args.scenario.stem
    if (args.html is not None or args.meshcat) and not isinstance(scenario.geometry, C4Geometry):
        raise InputError(f"{'--html' if args.html is not None else '--meshcat'}: the Meshcat "
                         f"visualiser draws the C4 only; {args.scenario} has a "
                         f"{type(scenario.geometry).__name__}")
    if args.html is not None:
        check_destination(args.html, "--html", folder=False)
    with held_interrupts(), OutputFolder(out, "--out", FILES) as folder:
        meshcat = None
        if args.meshcat:
            from pydrake.geometry import StartMeshcat
            meshcat = StartMeshcat()
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
            realtime = copy.copy(scenario.simulator)
            realtime.target_realtime_rate = 1.0
            scenario = dataclasses.replace(scenario, simulator=realtime)
        html = None if args.html is None else folder.place(args.html)
        result = simulation.simulate(scenario, progress=not args.no_progress, meshcat=meshcat,
                                     html=html)
        result.name = args.scenario.stem          # the plots' titles name the scenario
        summary, stopped = _write_set(result, folder, not args.no_plots and len(result.t) >= 2)
        folder.commit()
        late = take_interrupt()
    timing = result.timing()
    print(f"{args.scenario}: {summary['duration']:g} s simulated"
          f"{' (partial)' if result.partial else ''} in {timing['wall_time']:.1f} s "
          f"(real-time factor {result.realtime_factor():.2f}, {summary['num_steps']} steps)")
    if len(result.t):
        counts = ", ".join(f"{k} {v}" for k, v in summary["status_counts"].items() if v)
        print(f"  peak position error {summary['peak_error']:.4g} m, steady-state (last half) "
              f"{summary['steady_state_error']:.3g} m")
        print(f"  allocation status (log samples): {counts}; slack events: "
              f"{summary['num_slack_events']}; tensions in [{summary['min_tension']:.4g}, "
              f"{summary['max_tension']:.5g}] N")
    counts = ", ".join(f"{k} {v}" for k, v in summary["event_counts"].items())
    print(f"  events: {counts or 'none'} (in {out / 'result_events.csv'})")
    for event in [e for e in result.events if e.kind in ("fault", "integrator_failure",
                                                          "interrupted")]:
        print(f"    t = {event.time:.6g} s  {event.kind} {event.cable}  {event.detail}")
    paths = [out / name for name in summary["files"]]
    if args.html is not None and html == args.html:
        paths.append(args.html)
    for path in paths:
        print(f"  wrote {path}")
    sys.stdout.flush()
    written = ", ".join(summary["files"])
    if result.partial or stopped:
        print(f"c4drake simulate: {'; '.join(m for m in (result.message, stopped) if m)}; "
              f"written (partial) in {out}: {written}", file=sys.stderr)
        interrupted = stopped.startswith("interrupted") or bool(
            result.events and result.events[-1].kind == "interrupted")
        return 130 if interrupted else 1
    if late is not None:
        print(f"c4drake simulate: interrupted ({late}) after the results were written, complete, "
              f"in {out}: {written}", file=sys.stderr)
        return 130
    if args.meshcat:
        _hold_meshcat()
    return 0
