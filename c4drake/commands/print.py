"""`c4drake print SCENARIO.yaml TOOLPATH.gcode --out DIR`: plan and simulate a print."""

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from c4drake.commands.harness import (RESULT_UNITS, add_no_plots, add_no_progress, add_out,
                                      add_set, deprecated, result_columns, summary_text)
from c4drake.errors import InputError
from c4drake.io import (OutputFolder, check_destination, held_interrupts, pending_interrupt,
                        write_text)
from c4drake.model.geometry import C4Geometry
from c4drake.printing.gcode import read_gcode
from c4drake.printing.planning import cable_lengths, joint_gcode, plan_print, sagging_cable_lengths
from c4drake.plots import printing as print_plots
from c4drake.run.print_simulation import (layer_errors, nozzle_error, print_clearances,
                                          replay_print, simulate_print)
from c4drake.run.results import write_result
from c4drake.scenario import load_scenario
from c4drake.studies import interference as cables

HELP = ("Print a G-code toolpath: plan the lower-pulley height of each layer (every cable clear "
        "of the part printed so far), time-scale it (feed rate with blended corners, travel "
        "time-optimal under the tension limits), simulate it in the closed loop with the "
        "nozzle's reaction and the hose's weight (the scenario's `printing` section), and write "
        "trajectory.csv, cable_lengths.csv, joint.gcode (12-axis joint space), the simulation's "
        "result files, report.json (per layer: pulley height, print time, clearance, peak "
        "tensions, nozzle error; printing and travel apart) and last summary.json (the report "
        "with its units). It warns when E decreases on moves of printing length (absolute E: "
        "retractions while moving). A layer that cannot be printed interference-free is "
        "reported in report.json, nothing is simulated, exit status 1.")

#: Units of report.json's and summary.json's keys (besides the shared ones).
UNITS = {**RESULT_UNITS, "path_length": "m", "print_length": "m", "extrusion_length": "m",
         "planned_extrusion": "m", "print_time": "s", "printing_time": "s", "travel_time": "s",
         "constant_speed_travel_time": "s", "travel_speedup": "", "min_clearance": "m",
         "simulated": "", "simulated_time": "s", "layers": "", "layer": "", "z": "m",
         "pulley_height": "m", "start_time": "s", "clearance": "m", "clearance_cable": "",
         "clearance_position": "m", "tension_margin": "N", "corner_deviation": "m",
         "peak_nozzle_error": "m", "rms_nozzle_error": "m", "peak_tension": "N",
         "min_tension": "N", "peak_tension_printing": "N", "peak_tension_travel": "N",
         "warnings": "", "e_decreases_lines": "", **cables.UNITS}
#: Units of trajectory.csv's and cable_lengths.csv's columns.
COLUMNS = {"t": "s", "x": "m", "y": "m", "z": "m", "vx": "m/s", "vy": "m/s", "vz": "m/s",
           "tip_x": "m", "tip_y": "m", "tip_z": "m", "E": "m", "E_rate": "m/s", "layer": "",
           "gcode_line": "", "pulley_height": "m"}

#: The files a print writes (summary.json last).
FILES = ("trajectory.csv", "cable_lengths.csv", "joint.gcode", "result.npz", "result.csv",
         "result_events.csv", "result_slack_events.csv", "report.json", "timing.json",
         "print_errors.png", "print_clearance.png", "summary.json")


def add_arguments(parser):
    parser.add_argument("scenario", type=Path, metavar="SCENARIO",
                        help="scenario YAML (robot, plant, controller, allocator, `printing`), "
                             "e.g. diagrams/house_print.yaml (rigid cables) or "
                             "diagrams/house_print_realistic.yaml (elastic cables, scheduled LQR)")
    parser.add_argument("toolpath", type=Path, nargs="?", default=None, metavar="TOOLPATH",
                        help="G-code file, e.g. diagrams/house.gcode")
    parser.add_argument("--scenario", dest="scenario_option", type=Path, default=None,
                        help=argparse.SUPPRESS)
    add_out(parser, "output folder (default: results/<toolpath name>)")
    add_set(parser, "YAML overrides merged into the scenario, e.g. '{printing: {travel_speed: "
                    "5.0}}'")
    parser.add_argument("--rate", type=float, default=10.0,
                        help="samples per second of trajectory.csv, cable_lengths.csv and "
                             "joint.gcode (default 10)")
    parser.add_argument("--layers", type=int, default=None,
                        help="simulate only the first N layers (default: all)")
    parser.add_argument("--no-simulate", action="store_true",
                        help="plan and write the joint-space files only")
    parser.add_argument("--html", type=Path, default=None, metavar="FILE.html",
                        help="write the simulated print as a self-contained Meshcat page: the "
                             "part growing as it is laid, the cables coloured by tension, their "
                             "shortest link to the part (the clearance), the lower pulleys "
                             "moving between layers")
    add_no_plots(parser, "skip the PNG figures")
    add_no_progress(parser)


def _csv(header, table) -> str:
    import io

    import numpy as np

    out = io.StringIO()
    np.savetxt(out, table, delimiter=",", fmt="%.10g", header=",".join(header), comments="")
    return out.getvalue()


def printing_time(plan, layer) -> float:
    """The time a layer's segment spends on pieces that print (s); the rest is travel."""
    pieces = plan.trajectory.pieces[layer.first_piece:layer.last_piece]
    return float(sum(p.duration for p in pieces if p.prints))


def tension_split(result, plan) -> list[dict]:
    """Per layer: the peak commanded tension while printing and while travelling (N; None
    where the simulation has no such sample)."""
    import numpy as np

    printing = plan.trajectory.printing(result.t)
    rows = []
    for layer in plan.layers:
        inside = (result.t >= layer.start_time) & (
            result.t <= layer.start_time + layer.print_time)
        row = {}
        for name, mask in (("peak_tension_printing", inside & printing),
                           ("peak_tension_travel", inside & ~printing)):
            row[name] = float(np.max(result.tensions[mask])) if mask.any() else None
        rows.append(row)
    return rows


def report(plan, toolpath, errors=None, result=None) -> dict:
    """The report: per layer as planned (and simulated, with `errors`), printing and travel
    apart, with totals; the toolpath's warnings (`Toolpath.e_warning`)."""
    layers = []
    split = tension_split(result, plan) if result is not None and len(result.t) else []
    for k, layer in enumerate(plan.layers):
        row = dataclasses.asdict(layer)
        for name in ("first_piece", "last_piece"):
            row.pop(name)
        row["layer"] = layer.layer + 1
        row["printing_time"] = printing_time(plan, layer)
        row["travel_speedup"] = (layer.constant_speed_travel_time / layer.travel_time
                                 if layer.travel_time > 0 else None)
        if errors is not None and k < len(errors):
            row.update(errors[k])
        if k < len(split):
            row.update(split[k])
        layers.append(row)
    travel = sum(lp.travel_time for lp in plan.layers)
    constant = sum(lp.constant_speed_travel_time for lp in plan.layers)
    out = {"toolpath": toolpath.source, "failure": plan.failure,
           "path_length": toolpath.path_length(), "print_length": toolpath.print_length(),
           "extrusion_length": toolpath.extrusion_length(),
           "print_time": plan.trajectory.duration() if plan.trajectory else 0.0,
           "printing_time": sum(row["printing_time"] for row in layers),
           "travel_time": travel, "constant_speed_travel_time": constant,
           "travel_speedup": constant / travel if travel > 0 else None,
           "min_clearance": min((lp.clearance for lp in plan.layers), default=None),
           "simulated": result is not None, "layers": layers,
           "warnings": [w for w in (toolpath.e_warning(),) if w],
           "e_decreases_lines": [m.line for m in toolpath.e_decreases()]}
    if plan.trajectory is not None:
        out["planned_extrusion"] = float(plan.trajectory.extrusion(
            plan.trajectory.duration())[0])
    if result is not None:
        out["partial"] = result.partial
        out["message"] = result.message
        out["simulated_time"] = float(result.t[-1]) if len(result.t) else 0.0
        out["event_counts"] = result.event_counts()
    return out


def _headers(folder) -> dict:
    """The columns of the plan's CSV files in `folder`: file name → header."""
    out = {}
    for name in ("trajectory.csv", "cable_lengths.csv"):
        if (folder / name).exists():
            with open(folder / name) as f:
                out[name] = f.readline().strip().split(",")
    return out


def sample_times(trajectory, rate):
    """The times of the plan's files: every 1 / `rate` s and the end (s)."""
    import numpy as np

    t = np.arange(0.0, trajectory.duration(), 1.0 / rate)
    return np.append(t, trajectory.duration()) if t[-1] < trajectory.duration() else t


def plan_interference(plan, scenario, rate) -> dict:
    """The least cable–cable and cable–frame distances along the planned path at the files'
    samples (`sample_times`), each layer's lower-pulley height, straight cables, the
    end-effector level (`c4drake.studies.interference`), with the pair, time and pose of each."""
    t = sample_times(plan.trajectory, rate)
    p = plan.trajectory.evaluate(t)[0]
    result = cables.path_interference(scenario.geometry, scenario.frame_or_rigid(), p,
                                      plan.pulley_heights(t))
    return cables.least_distances(result, scenario.geometry, p, t)


def _write_plan(plan, scenario, folder, rate, rope=None):
    import numpy as np

    trajectory = plan.trajectory
    t = sample_times(trajectory, rate)
    p, v, _ = trajectory.evaluate(t)
    e, e_rate = trajectory.extrusion(t)
    tip = p + np.asarray(scenario.printing.nozzle_offset, float)
    h = plan.pulley_heights(t)
    layer = np.searchsorted([lp.start_time for lp in plan.layers], t, side="right")
    write_text(folder.staging / "trajectory.csv", _csv(
        ["t", "x", "y", "z", "vx", "vy", "vz", "tip_x", "tip_y", "tip_z", "E", "E_rate",
         "layer", "gcode_line", "pulley_height"],
        np.column_stack([t, p, v, tip, e, e_rate, layer, trajectory.gcode_line(t), h])))
    names = scenario.geometry.cable_names
    if rope is None:
        lengths, kind = cable_lengths(plan, scenario.geometry, t), "rigid cables"
    else:
        model = scenario.controller_view().plant
        lengths = sagging_cable_lengths(plan, scenario.geometry, t, rope, model.mass,
                                        model.cg_offset, scenario.allocator.t_min,
                                        scenario.allocator.t_max)
        kind = "sagging cables, unstretched"
    write_text(folder.staging / "cable_lengths.csv", _csv(
        ["t"] + [f"L_{n}" for n in names] + ["pulley_height"], np.column_stack([t, lengths, h])))
    write_text(folder.staging / "joint.gcode", joint_gcode(
        t, lengths, names, f"c4drake print {trajectory.toolpath}: cable lengths ({kind}, mm) at "
        f"{rate:g} samples/s; lower pulleys per layer in cable_lengths.csv"))


def _inputs(args) -> None:
    """The scenario and the toolpath from `print SCENARIO TOOLPATH` or the old form
    `print TOOLPATH --scenario SCENARIO` (a one-line deprecation note)."""
    if args.scenario_option is not None:
        if args.toolpath is not None:
            raise InputError(f"--scenario {args.scenario_option}: give the scenario once: "
                             "c4drake print SCENARIO TOOLPATH")
        deprecated("print", "TOOLPATH --scenario SCENARIO", "c4drake print SCENARIO TOOLPATH")
        args.scenario, args.toolpath = args.scenario_option, args.scenario
    elif args.toolpath is None:
        raise InputError(f"{args.scenario}: needs the G-code file too: c4drake print SCENARIO "
                         "TOOLPATH")
    elif args.scenario.suffix.lower() not in (".yaml", ".yml") and \
            args.toolpath.suffix.lower() in (".yaml", ".yml"):
        raise InputError(f"{args.scenario} {args.toolpath}: the scenario comes first: "
                         f"c4drake print {args.toolpath} {args.scenario}")


def run(args) -> int:
    _inputs(args)
    if not (args.rate > 0 and args.rate < 1e4):
        raise InputError(f"--rate = {args.rate!r}: must be a number in (0, 10000) samples/s")
    if args.layers is not None and args.layers < 1:
        raise InputError(f"--layers = {args.layers!r}: must be at least 1")
    scenario = load_scenario(args.scenario, args.overrides, check_motion=False)

    if not isinstance(scenario.geometry, C4Geometry):
        raise InputError(f"geometry = {type(scenario.geometry).__name__}: printing needs the C4 "
                         "(its lower pulleys move up the posts between layers)")
    limits = scenario.allocator.uniform_bounds(scenario.geometry.num_cables, "printing")
    scenario = dataclasses.replace(scenario, allocator=dataclasses.replace(
        scenario.allocator, t_min=limits[0], t_max=limits[1]))
    toolpath = read_gcode(args.toolpath)
    warning = toolpath.e_warning()
    if warning:
        print(f"c4drake print: warning: {warning}", file=sys.stderr)
    out = args.out if args.out is not None else Path("results") / args.toolpath.stem
    if args.html is not None:
        check_destination(args.html, "--html", folder=False)
    with held_interrupts(), OutputFolder(out, "--out", FILES) as folder:
        model = scenario.controller_view().plant        # planned on the controller's model
        rope = model.cable.catenary() if scenario.printing.sag else None
        plan = plan_print(toolpath, scenario.geometry, model.mass,
                          model.cg_offset, scenario.allocator.t_min,
                          scenario.allocator.t_max, scenario.printing, str(args.toolpath), rope)
        result = errors = None
        if plan.failure is None:
            _write_plan(plan, scenario, folder, args.rate, rope)
            if not args.no_simulate:
                result = simulate_print(scenario, plan, progress=not args.no_progress,
                                        layers=args.layers)
                write_result(result, folder.staging)
                write_text(folder.staging / "timing.json",
                           json.dumps(result.timing(), indent=2) + "\n")
                errors = layer_errors(result, plan, scenario.printing.nozzle_offset)
                if not getattr(args, "no_plots", False) and len(result.t) >= 2:
                    samples = print_plots.clearance_samples(len(result.t))
                    print_plots.plot_print(
                        result, plan, nozzle_error(result, scenario.printing.nozzle_offset),
                        samples, print_clearances(result, plan, samples)[0], folder.staging)
                if args.html is not None and len(result.t) >= 2:
                    replay_print(result, plan, scenario.printing.nozzle_offset,
                                 scenario.printing.bead_width).write_html(
                                     folder.place(args.html))
        summary = report(plan, toolpath, errors, result)
        if plan.failure is None:
            summary["interference"] = plan_interference(plan, scenario, args.rate)
        write_text(folder.staging / "report.json", summary_text(summary, UNITS))
        files = folder.written() + ["summary.json"]
        columns = {**result_columns(folder.staging), **{
            name: {c: COLUMNS.get(c, "m" if c.startswith("L_") else None) for c in header}
            for name, header in _headers(folder.staging).items()}}
        write_text(folder.staging / "summary.json", summary_text(
            {**summary, "files": files,
             "partial": bool(result is not None and result.partial)}, UNITS, columns))
        folder.commit()
        late = pending_interrupt()
    if plan.failure is not None:
        print(f"c4drake print: {plan.failure}; nothing printed (report in {out / 'report.json'})",
              file=sys.stderr)
        return 1
    speedup = summary["travel_speedup"]
    travel = (f"travel {summary['travel_time']:.1f} s, {speedup:.3g}× faster than the "
              "constant-speed plan" if speedup is not None else "no travel")
    print(f"{args.toolpath}: {len(plan.layers)} layers, print time {summary['print_time']:.1f} s"
          f" (printing {summary['printing_time']:.1f} s, {travel}), smallest cable clearance "
          f"{summary['min_clearance']:.3f} m")
    print(f"  along the path ({summary['interference']['poses']} poses, straight cables): "
          + cables.distance_text(summary["interference"]))
    for row in summary["layers"]:
        line = (f"  layer {row['layer']}: Z = {row['z']:.3f} m, pulleys at "
                f"{row['pulley_height']:.2f} m, {row['print_time']:.1f} s (printing "
                f"{row['printing_time']:.1f} s, travel {row['travel_time']:.1f} s), clearance "
                f"{row['clearance']:.3f} m ({row['clearance_cable']})")
        if row.get("peak_nozzle_error") is not None:
            line += (f", nozzle error peak {row['peak_nozzle_error']:.3g} m, RMS "
                     f"{row['rms_nozzle_error']:.3g} m")
        if "peak_tension_printing" in row:
            line += ", peak tension printing " + ", travel ".join(
                "none" if row[k] is None else f"{row[k]:.0f} N"
                for k in ("peak_tension_printing", "peak_tension_travel"))
        print(line)
    if result is not None:
        print(f"  simulated {summary['simulated_time']:.1f} s in {result.wall_time:.1f} s "
              f"(real-time factor {result.realtime_factor():.2f})")
    for name in files:
        print(f"  wrote {out / name}")
    if result is not None and result.partial:
        print(f"c4drake print: {result.message}; written (partial) in {out}", file=sys.stderr)
        return 130 if result.events and result.events[-1].kind == "interrupted" else 1
    if late is not None:
        return 130
    return 0
