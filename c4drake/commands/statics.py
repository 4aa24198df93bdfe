"""`c4drake statics [SCENARIO]`: the paper's tension study (section 2.2), or one along a
scenario's trajectory, as a printed report, PNG figures, methods.csv and summary.json."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from c4drake.commands.harness import (Progress, add_no_plots, add_no_progress, add_out,
                                      add_scenario, add_set, deprecated, finite, locked,
                                      relative_files, write_summary)
from c4drake.errors import InputError
from c4drake.io import csv_text, save_figure, write_text
from c4drake.model.geometry import C4_CABLE_NAMES
from c4drake.model.tensions import limit_text
from c4drake.model.wrench import required_wrench
from c4drake.paper.statics_report import (circle_study, compare_methods, height_study, path_study,
                                          plot_circle_tensions, plot_height_study)
from c4drake.scenario import load_scenario

HELP = ("Evaluate every tension-distribution method along the paper's circle (centre (0,0,5), "
        "R = 15 m, h = 3 m) and the uniform null vector against height with h = 40 m; compare "
        "the methods (successes on the circle, on random poses and with a cable lost, peak "
        "tension, smoothness, time per solve); print the report, write the figures, "
        "methods.csv (the comparison, a row per method) and summary.json. With a SCENARIO: "
        "every method along its trajectory, for its robot, load and tension limits.")

#: Units of the keys of summary.json (besides the shared ones).
UNITS = {"study": "", "step_deg": "deg", "lower_tension": "N", "poses": "", "null_vector": "N",
         "methods": "", "method": "", "min_tension": "N", "max_tension": "N", "status": "",
         "max_residual": "N", "negative_cables": "", "slack_cables": "", "height_study": "",
         "lower_pulley_height": "m", "z": "m", "centre_c_min": "N", "centre_c_max": "N",
         "circle_c_min": "N", "circle_c_max": "N", "comparison": "", "random_poses": "",
         "loss_poses": "", "feasible_circle": "", "feasible_random": "", "feasible_loss": "",
         "cables": "", "cable_loss": ""}
#: The keys whose dicts map names (a cable, a status) to values.
NAMED = ("min_tension", "max_tension", "status", "feasible_loss", "cable_loss")
#: Units of methods.csv's columns.
COLUMNS = {"method": "", "circle_ok": "", "random_ok": "", "peak_N": "N",
           "rate_N_per_deg": "N/deg", "jump_N": "N", "continuous": "", "jump_angle_deg": "deg",
           "time_s": "s", "sag_imbalance_N": "N"}


def add_arguments(parser):
    add_scenario(parser, "instead of the paper's circle: every method along this scenario's "
                         "trajectory, for its robot (any robot, e.g. diagrams/robots/cogiro.yaml), "
                         "its load (CoM included) and its tension limits; --t-min and --t-max "
                         "are then the scenario's", optional=True, deprecated_option=True)
    add_out(parser, "folder for the figures, methods.csv and summary.json (default: "
                    "%(default)s)", default=Path("results/statics"))
    add_set(parser, "YAML overrides of SCENARIO, e.g. '{allocator: {t_max: 8000}}'")
    parser.add_argument("--step", default=1.0, type=float,
                        help="angle step along the circle in degrees (default: %(default)s)")
    parser.add_argument("--t-min", default=10.0, type=float,
                        help="lowest tension for the homogeneous solution and the QP, N "
                             "(default: %(default)s)")
    parser.add_argument("--t-max", default=10_000.0, type=float,
                        help="tension limit, N (default: %(default)s, the paper's 10 kN)")
    parser.add_argument("--lower-tension", default=100.0, type=float,
                        help="t5 … t8 for the specified-values method, N (default: %(default)s)")
    parser.add_argument("--random-poses", default=200, type=int,
                        help="random centre positions for the method comparison "
                             "(default: %(default)s)")
    add_no_plots(parser)
    add_no_progress(parser)


def _check(args):
    if not (np.isfinite(args.step) and 0 < args.step <= 90):
        raise InputError(f"--step = {args.step!r}: must be in (0, 90] degrees")
    if not (np.isfinite(args.t_min) and args.t_min >= 0):
        raise InputError(f"--t-min = {args.t_min!r}: must be ≥ 0 N (cables cannot push)")
    if not (args.t_max > args.t_min):
        raise InputError(f"--t-max = {args.t_max!r}: must be greater than --t-min = {args.t_min!r}")
    if not (np.isfinite(args.lower_tension) and args.lower_tension > 0):
        raise InputError(f"--lower-tension = {args.lower_tension!r}: must be a positive number (N)")
    if not np.isfinite(args.t_max):
        raise InputError(f"--t-max = {args.t_max!r}: must be finite (the closed forms pull "
                         "towards (t_min + t_max) / 2)")
    if not 0 <= args.random_poses <= 100_000:
        raise InputError(f"--random-poses = {args.random_poses!r}: must be 0 … 100 000")


def columns(rows, right=()) -> list[str]:
    """Rows of cells as lines: each column as wide as its widest cell, two spaces apart,
    indented by two; the columns numbered in `right` right-aligned."""
    widths = [max(len(row[k]) for row in rows) for k in range(len(rows[0]))]
    return ["  " + "  ".join(cell.rjust(w) if k in right else cell.ljust(w)
                             for k, (cell, w) in enumerate(zip(row, widths))).rstrip()
            for row in rows]


def cable_set(cables, names=C4_CABLE_NAMES) -> str:
    """Cable names as a short cell: "none", "all", "upper" (t1a … t4b), "lower" (t5 … t8) or a
    list."""
    cables = list(cables)
    for label, group in (("none", []), ("all", list(names)), ("upper", list(names[:8])),
                         ("lower", list(names[8:]))):
        if cables == group:
            return label
    return " ".join("t" + n for n in cables)


def format_circle_report(study, names=C4_CABLE_NAMES) -> str:
    lines = ["Tension study along the circle: centre (0, 0, 5) m, R = 15 m, lower pulleys at 3 m, "
             f"{len(study.theta)} poses.",
             f"  homogeneous: h = c·1 with c = {study.null_vector:.2f} N (the smallest uniform "
             f"vector with every tension ≥ {study.t_min:g} N);",
             f"  specified values: t5…t8 = {study.lower_tension:g} N; "
             f"QP: {study.t_min:g} ≤ T ≤ {study.t_max:g} N.",
             "  Tensions along the circle, N:"]
    rows = [["method", ""] + ["t" + n for n in names]]
    for method, T in study.tensions.items():
        rows.append([method, "min"] + [f"{v:.1f}" for v in T.min(axis=0)])
        rows.append(["", "max"] + [f"{v:.1f}" for v in T.max(axis=0)])
    lines += columns(rows, right=range(2, 2 + len(names)))
    lines.append("  Cables < 0 (negative) or ≤ 0 (slack) somewhere on the circle "
                 "(upper: t1a … t4b, lower: t5 … t8):")
    rows = [["method", "status (poses)", "max residual", "negative", "slack"]]
    for method, T in study.tensions.items():
        status = study.status[method]
        counts = ", ".join(f"{s} {int(np.sum(status == s))}" for s in np.unique(status))
        rows.append([method, counts, f"{study.residual[method].max():.1e}",
                     cable_set(study.negative_cables(method, names), names),
                     cable_set([n for n, k in zip(names, np.sum(T <= 0.0, axis=0)) if k], names)])
    lines += columns(rows, right={2})
    return "\n".join(lines)


def format_method_comparison(comparison) -> str:
    """`c4drake.paper.statics_report.compare_methods` as a table, with the reference counts."""
    c = comparison
    lost = list(c.feasible_loss)
    prose = [f"Tension methods compared, t_min = {c.t_min:g} N, t_max = {c.t_max:g} N: successes "
             f"(J T = w to 1e-6 N, tensions within the bounds) on the circle ({len(c.theta)} "
             f"poses, {c.step_deg:g}° apart), on {c.num_random} random centre positions and "
             f"along the circle ({c.loss_poses} poses) with one cable lost.",
             f"Tensions within the bounds exist (FeasibilityLP) at {c.feasible_circle} circle, "
             f"{c.feasible_random} random poses; with a cable lost at "
             + ", ".join(f"{n} (t{name})" for name, n in c.feasible_loss.items()) + ".",
             "peak: largest tension where it succeeds on the circle; ΔT/deg: largest change "
             "between neighbouring poses; jump: what is left of the largest change after "
             "refining to 2⁻³⁰ of the step (where the cables at a bound change, and the "
             "steepest steps); time: median per solve on the circle; sag ΔF: the largest force "
             "its tensions leave unbalanced on 8 mm steel catenaries (every 30° of the circle; "
             "- where a tension is negative)."]
    lines = [textwrap.fill(prose[0], 100)] + [textwrap.fill(p, 100, initial_indent="  ",
                                                            subsequent_indent="  ")
                                              for p in prose[1:]]
    rows = [["method", "circle", "random", *[f"lost t{name}" for name in lost], "peak N",
             "ΔT/deg N", "jump N", "continuous", "time µs", "sag ΔF N"]]
    for r in c.rows:
        rows.append([r.label, f"{r.circle_ok}/{len(c.theta)}", f"{r.random_ok}/{c.num_random}",
                     *[f"{r.cable_loss[name]}/{c.loss_poses}" for name in lost],
                     "-" if not np.isfinite(r.peak) else f"{r.peak:.1f}", f"{r.rate:.2f}",
                     f"{r.jump:.2g}",
                     "yes" if r.continuous else f"no (at {r.jump_angle:.2f}°)",
                     f"{1e6 * r.time:.1f}",
                     "-" if not np.isfinite(r.sag_imbalance) else f"{r.sag_imbalance:.0f}"])
    lines += columns(rows, right=set(range(1, len(rows[0]))) - {len(rows[0]) - 3})
    return "\n".join(lines)


def format_height_report(study) -> str:
    lines = [f"Uniform null-space vector c (h = c·1, eq. 6) with lower pulleys at "
             f"h = {study.lower_pulley_height:g} m, every tension in [{study.t_min:g}, "
             f"{study.t_max:g}] N:",
             "      z   centre c_min   centre c_max   circle c_min   circle c_max"]
    for row in zip(study.z, study.centre_c_min, study.centre_c_max, study.circle_c_min,
                   study.circle_c_max):
        lines.append("  {:5.1f}".format(row[0]) + "".join(
            f"{v:15.1f}" if np.isfinite(v) else f"{'none':>15}" for v in row[1:]))
    return "\n".join(lines)


def run(args) -> int:
    if args.scenario_option is not None:
        if args.scenario is not None:
            raise InputError(f"--scenario {args.scenario_option}: give the scenario once, as "
                             f"SCENARIO ({args.scenario})")
        deprecated("statics", "--scenario FILE", "c4drake statics FILE")
        args.scenario = args.scenario_option
    if args.overrides is not None and args.scenario is None:
        raise InputError("--set: needs a SCENARIO (the paper's circle has no scenario file)")
    return locked(args.out, lambda: _run(args))  # checked and locked before any work


def format_path_report(study, names, where: str) -> str:
    """The tension report of a `path_study` along a scenario's trajectory (per-cable limits as
    their ranges, and rows of the table)."""

    per_cable = bool(np.ptp(study.t_min) > 0 or np.ptp(study.t_max) > 0)
    lines = [f"Tension study along the trajectory of {where}: {len(study.theta)} level poses, "
             f"every tension method;",
             f"  homogeneous: h = c·1 with c = {study.null_vector:.2f} N (the smallest uniform "
             f"vector with every tension ≥ {limit_text(study.t_min)} N);",
             f"  specified values: the last cables at {study.lower_tension:g} N; bounded "
             f"methods: {limit_text(study.t_min)} ≤ T ≤ {limit_text(study.t_max)} N"
             + (" per cable (the rows t_min, t_max)" if per_cable else "") + ".",
             "  Tensions along the path, N:"]
    rows = [["method", ""] + ["t" + n for n in names]]
    if per_cable:
        m = len(names)
        rows += [[name, ""] + [f"{v:.1f}" for v in np.broadcast_to(limit, (m,))]
                 for name, limit in (("t_min", study.t_min), ("t_max", study.t_max))]
    for method, T in study.tensions.items():
        rows.append([method, "min"] + [f"{v:.1f}" for v in T.min(axis=0)])
        rows.append(["", "max"] + [f"{v:.1f}" for v in T.max(axis=0)])
    lines += columns(rows, right=range(2, 2 + len(names)))
    rows = [["method", "status (poses)", "max residual"]]
    for method in study.tensions:
        status = study.status[method]
        rows.append([method, ", ".join(f"{s} {int(np.sum(status == s))}"
                                       for s in np.unique(status)),
                     f"{study.residual[method].max():.1e}"])
    lines += columns(rows, right={2})
    return "\n".join(lines)


def tension_rows(study, names) -> list[dict]:
    """Per method: its smallest and largest tension per cable, its status counts (poses), its
    largest residual ‖J T − w‖ and the cables negative or slack somewhere."""
    rows = []
    for method, T in study.tensions.items():
        status = study.status[method]
        rows.append({"method": method,
                     "min_tension": dict(zip(names, T.min(axis=0).tolist())),
                     "max_tension": dict(zip(names, T.max(axis=0).tolist())),
                     "status": {str(k): int(np.sum(status == k)) for k in np.unique(status)},
                     "max_residual": float(study.residual[method].max()),
                     "negative_cables": [n for n, t in zip(names, T.min(axis=0)) if t < 0],
                     "slack_cables": [n for n, k in zip(names, np.sum(T <= 0.0, axis=0)) if k]})
    return rows


def _figures(args, figures, progress, done, total) -> list[Path]:
    """Write `figures` (name → a function making the figure) into --out, unless --no-plots."""
    written = []
    for name, make in figures.items() if not args.no_plots else ():
        written.append(save_figure(make(), args.out / name, dpi=120))
    progress(done, total)
    return written


def _finish(args, summary, written, csv=None) -> int:
    """Write methods.csv (`csv`) and summary.json, list the files on the console."""
    if csv is not None:
        written.append(write_text(args.out / "methods.csv", csv))
    summary["files"] = relative_files(written, args.out) + ["summary.json"]
    written.append(write_summary(args.out / "summary.json", summary, {**UNITS, **COLUMNS},
                                 {"methods.csv": COLUMNS} if csv is not None else None, NAMED))
    print()
    for path in written:
        print(f"wrote {path}")
    return 0


def _run_scenario(args) -> int:
    progress = Progress("steps (the tension study, the figures)", not args.no_progress)
    scenario = load_scenario(args.scenario, args.overrides)
    geometry, plant, allocator = scenario.geometry, scenario.plant, scenario.allocator
    duration = scenario.simulation_duration()
    t = np.linspace(0.0, duration, int(round(360.0 / args.step)), endpoint=False)
    positions = scenario.trajectory.evaluate(t)[0]
    m = geometry.num_cables
    progress(0, 2)
    t_min, t_max = allocator.bounds(m)
    study = path_study(geometry, positions, required_wrench(plant.mass, plant.cg_offset),
                       t_min, t_max, args.lower_tension,
                       num_upper=8 if m == 12 else max(6, m - 2),
                       theta=2.0 * np.pi * t / duration)
    progress(1, 2)
    names = geometry.cable_names
    print(format_path_report(study, names, args.scenario))
    axis = f"phase of the {duration:g} s run (deg)"
    written = _figures(args, {f"tensions_{method}.png": (
        lambda method=method: plot_circle_tensions(study, method, names, axis,
                                                    f"{args.scenario.name}'s trajectory"))
        for method in study.tensions}, progress, 2, 2)
    summary = {"study": "path", "scenario": str(args.scenario), "step_deg": args.step,
               "poses": len(study.theta), "cables": list(names),
               "t_min": np.broadcast_to(t_min, (m,)).tolist(),
               "t_max": [finite(v) for v in np.broadcast_to(t_max, (m,))],
               "lower_tension": args.lower_tension, "null_vector": finite(study.null_vector),
               "methods": tension_rows(study, names)}
    return _finish(args, summary, written)


def methods_csv(comparison) -> str:
    """methods.csv: a row per method of the comparison (columns `COLUMNS`)."""
    lines = [",".join(COLUMNS)]
    for r in comparison.rows:
        lines.append(",".join([csv_text(r.label), str(r.circle_ok), str(r.random_ok)]
                              + [f"{v:.10g}" for v in (r.peak, r.rate, r.jump)]
                              + [str(bool(r.continuous)).lower()]
                              + [f"{v:.10g}" for v in (r.jump_angle, r.time, r.sag_imbalance)]))
    return "\n".join(lines) + "\n"


def _comparison_summary(c) -> dict:
    return {"t_min": c.t_min, "t_max": c.t_max, "step_deg": c.step_deg,
            "poses": len(c.theta), "random_poses": c.num_random, "loss_poses": c.loss_poses,
            "feasible_circle": c.feasible_circle, "feasible_random": c.feasible_random,
            "feasible_loss": {f"t{k}": v for k, v in c.feasible_loss.items()},
            "methods": [{"method": r.label, "circle_ok": r.circle_ok, "random_ok": r.random_ok,
                         "cable_loss": {f"t{k}": v for k, v in r.cable_loss.items()},
                         "peak_N": finite(r.peak), "rate_N_per_deg": finite(r.rate),
                         "jump_N": finite(r.jump), "continuous": bool(r.continuous),
                         "jump_angle_deg": finite(r.jump_angle), "time_s": finite(r.time),
                         "sag_imbalance_N": finite(r.sag_imbalance)} for r in c.rows]}


def _run(args) -> int:
    _check(args)
    if args.scenario is not None:
        return _run_scenario(args)
    progress = Progress("steps (circle, null vector against height, method comparison, "
                        "figures)", not args.no_progress)
    progress(0, 4)
    circle = circle_study(step_deg=args.step, t_min=args.t_min, t_max=args.t_max,
                          lower_tension=args.lower_tension)
    progress(1, 4)
    print(format_circle_report(circle))
    heights = height_study(step_deg=max(args.step, 1.0), t_min=0.0, t_max=args.t_max)
    progress(2, 4)
    print()
    print(format_height_report(heights))
    print()
    comparison = compare_methods(step_deg=args.step, num_random=args.random_poses,
                                 t_min=args.t_min, t_max=args.t_max,
                                 lower_tension=args.lower_tension)
    progress(3, 4)
    print(format_method_comparison(comparison))
    figures = {f"tensions_{m}.png": (lambda m=m: plot_circle_tensions(circle, m, C4_CABLE_NAMES))
               for m in circle.tensions}
    figures["null_vector_vs_height.png"] = lambda: plot_height_study(heights)
    written = _figures(args, figures, progress, 4, 4)
    names = list(C4_CABLE_NAMES)
    summary = {"study": "paper circle", "step_deg": args.step, "poses": len(circle.theta),
               "cables": names, "t_min": args.t_min, "t_max": args.t_max,
               "lower_tension": args.lower_tension, "null_vector": finite(circle.null_vector),
               "methods": tension_rows(circle, names),
               "height_study": {"lower_pulley_height": heights.lower_pulley_height,
                                "t_min": heights.t_min, "t_max": finite(heights.t_max),
                                **{k: [finite(v) for v in getattr(heights, k)] for k in (
                                    "z", "centre_c_min", "centre_c_max", "circle_c_min",
                                    "circle_c_max")}},
               "comparison": _comparison_summary(comparison)}
    return _finish(args, summary, written, methods_csv(comparison))
