"""`c4drake certify SCENARIO.yaml`: the scenario's controller and plant certified over the
workspace (`c4drake.studies.certify`): spectral radius, gain and delay margins, with maps."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from c4drake.commands.harness import (Progress, add_executor, add_no_plots, add_no_progress,
                                      add_out, add_scenario, add_set, at_least, counts_text,
                                      csv_columns, frame_statement, in_output_folder, out_path,
                                      write_summary)
from c4drake.errors import InputError
from c4drake.io import atomic_path, csv_text
from c4drake.plots.certify import plot_certification_maps
from c4drake.scenario import load_scenario
from c4drake.studies import certify as cert, executors
from c4drake.studies.certify import PAPER_LAYERS
from c4drake.studies.monte_carlo import COLUMNS

HELP = ("Certify the scenario's controller on its plant over the workspace: linearise the "
        "sampled closed loop at ≥ N wrench-feasible points of each layer (lower-pulley height, "
        "layer height) and report the worst spectral radius, gain margin and delay margin "
        "(certification.csv, summary.json, maps). Runs on a process pool, or on a Dask "
        "cluster with --dask.")

#: The files the command writes (besides summary.json).
FILES = ("certification.csv", "spectral_radius.png", "gain_margin.png", "delay_margin.png",
         "nonlinear.csv", "model_error.csv")
#: The failed points or cases whose cause is printed (all are in the CSV files).
SHOWN_FAILURES = 5


def add_arguments(parser):
    add_scenario(parser)
    add_out(parser, "output folder (default: results/certify_<scenario name>)")
    add_set(parser, "YAML overrides, e.g. '{controller: {kind: lqr_scheduled}}'")
    parser.add_argument("--layers", nargs="+", default=None, metavar="H,Z",
                        help="layers as lower-pulley height,layer height in m (e.g. 0,3 15,18), "
                             "or 'paper' for the paper's (0,3) (15,18) (30,33) (default: the "
                             "scenario's own)")
    parser.add_argument("--points", type=int, default=50,
                        help="wrench-feasible points per layer, at least (default: %(default)s)")
    parser.add_argument("--min-margin", type=float, default=0.0,
                        help="only points with at least this tension margin s*, N: the "
                             "wrench-feasible set less a reserve (default: %(default)s)")
    parser.add_argument("--extent", type=float, default=None,
                        help="half-side of the square grid, m (default: a/2 − s, 24 m on the C4, "
                             "so that every point lies inside the frame, |x|, |y| < a/2 − s/2)")
    add_executor(parser)
    parser.add_argument("--nonlinear", type=int, default=0, metavar="N",
                        help="also simulate the nonlinear loop at the N least stable points "
                             "and compare with the linear verdict (nonlinear.csv)")
    parser.add_argument("--model-error", type=int, default=0, metavar="N",
                        help="also certify the N least stable points at the 16 corners of the "
                             "model-error box: the plant's mass ±10 %%, EA ±20 %%, reel inertia "
                             "±20 %%, CG ±5 cm, the controller nominal (model_error.csv)")
    add_no_plots(parser, "skip the PNG maps")
    add_no_progress(parser)


#: Units of summary.json's keys (besides the shared ones).
UNITS = {"min_tension_margin": "N", "gain_search_max": "", "layers": "", "overall": "",
         "certified_points": "", "stable_points": "", "unstable_points": "",
         "saturated_points": "", "all_stable": "", "worst_spectral_radius": "",
         "worst_gain_margin": "", "worst_gain_margin_lower": "",
         "worst_delay_margin_samples": "samples", "worst_delay_margin_s": "s",
         "nonlinear": "", "all_agree": "", "verdicts": "", "model_error": "", "cases": "",
         "certified": "", "no_equilibrium": "", "failed": "", "stable": "",
         "worst_delay_margin": "s"}
#: Units of the CSV files' columns.
COLUMN_UNITS = {"h": "m", "z_layer": "m", "x": "m", "y": "m", "z": "m", "saturated": "",
                "spectral_radius": "", "gain_margin": "", "gain_margin_lower": "",
                "delay_margin_samples": "samples", "delay_margin_s": "s", "failure": "",
                "linear": "", "nonlinear": "", "duration_s": "s", "initial_error_m": "m",
                "final_peak_error_m": "m", "message": "", "tension_margin": "N",
                "mass": "kg", "ea": "N", "reel_inertia": "kg m²", "cg_x": "m", "cg_y": "m",
                "cg_z": "m", "stable": "", "delay_checked": ""}
#: The keys whose dicts map names (a layer "h0_z3") to rows.
NAMED = ("layers",)


def parse_layers(values):
    """[(h, z), …] from `--layers` (None: the scenario's own)."""

    if values is None:
        return None
    if values == ["paper"]:
        return list(PAPER_LAYERS)
    layers = []
    for text in values:
        try:
            h, z = (float(v) for v in text.split(","))
        except ValueError:
            raise InputError(f"--layers {text!r}: must be two numbers H,Z in m (e.g. 15,18), "
                             "or 'paper'") from None
        layers.append((h, z))
    return layers



def counts(row) -> dict:
    """One vocabulary for a set of points: `points` of which `stable_points`, `unstable_points`
    (linearised), `saturated_points` (not linearised: no equilibrium within the tension
    limits) and `failed_points` (the linearisation raised)."""
    certified, stable = row["certified_points"], row.get("stable_points", 0)
    return {**row, "stable_points": stable, "unstable_points": certified - stable,
            "saturated_points": row["points"] - certified - row["failed_points"]}


def run(args) -> int:
    out = out_path(args, f"certify_{args.scenario.stem}")
    return in_output_folder(out, FILES + ("summary.json",), lambda folder: _run(args, out, folder))


def _run(args, out, folder) -> int:
    at_least(args.points, "--points")
    at_least(args.nonlinear, "--nonlinear", 0)
    at_least(args.model_error, "--model-error", 0)
    at_least(args.workers, "--workers")
    if not args.min_margin >= 0.0 or args.min_margin == float("inf"):
        raise InputError(f"--min-margin {args.min_margin!r}: must be a finite number ≥ 0 (N)")
    if args.extent is not None and not 0.0 < args.extent < float("inf"):
        raise InputError(f"--extent {args.extent!r}: must be a positive number (m)")
    layers = parse_layers(args.layers)
    scenario = load_scenario(args.scenario, args.overrides, check_motion=False)
    if not scenario.controller.period > 0.0:
        raise InputError(f"{args.scenario}: controller.period = {scenario.controller.period:g} "
                         "(continuous control): certification linearises the sampled loop; "
                         "make it discrete with e.g. --set '{controller: {period: 0.001}}'")
    geometry = scenario.geometry
    if args.extent is not None and hasattr(geometry, "frame_side") and not (
            args.extent < 0.5 * (geometry.frame_side - geometry.ee_side)):
        raise InputError(f"--extent {args.extent:g}: {frame_statement(geometry)}")
    points = Progress("points", not args.no_progress)
    with executors.chosen_executor(args.dask, args.workers) as executor:
        start = time.perf_counter()
        result = cert.certify(scenario, layers, args.points, executor, points, args.extent,
                              args.min_margin)
        agreement = (cert.nonlinear_agreement(result, args.nonlinear, executor=executor)
                     if args.nonlinear else None)
        robust = (cert.certify_model_error(
            result, args.model_error, executor=executor,
            progress=Progress("model-error cases", not args.no_progress))
            if args.model_error else None)
    wall = time.perf_counter() - start
    files = [result.write_csv(folder.place(out / "certification.csv"))]
    if not args.no_plots:

        files += plot_certification_maps(result, folder.staging,
                                         agreement[0] if agreement else None)
    summary = result.summary()
    summary["layers"] = {name: counts(row) for name, row in summary["layers"].items()}
    summary["overall"] = counts(summary["overall"])
    if agreement is not None:
        rows, agree = agreement
        files.append(_write_nonlinear(folder.place(out / "nonlinear.csv"), result, rows))
        summary["nonlinear"] = {"points": len(rows), "all_agree": agree,
                                "verdicts": [[verdict, check.verdict] for _, verdict, check
                                             in rows]}
    if robust is not None:
        rows, corners = robust
        files.append(_write_model_error(folder.place(out / "model_error.csv"), result, rows,
                                        corners))
        summary["model_error"] = cert.model_error_summary(rows, result.period)
    summary.update(scenario=str(args.scenario), wall_time_s=round(wall, 1),
                   files=[Path(f).name for f in files] + ["summary.json"])
    write_summary(folder.staging / "summary.json", summary, UNITS,
                  csv_columns(folder.staging, summary["files"], COLUMN_UNITS), NAMED)
    print(f"{args.scenario}: {result.controller} on the {result.plant} plant, sampled every "
          f"{result.period:g} s, {len(result.positions)} points in {len(result.layers)} "
          f"layers with tension margin ≥ {result.min_margin:g} N ({wall:.1f} s)")
    for name, row in list(summary["layers"].items()) + [("overall", summary["overall"])]:
        if not row["certified_points"]:
            print(f"  {name}: {counts_text(row)}; no point could be linearised")
            continue
        gain, delay = row["worst_gain_margin"], row["worst_delay_margin_samples"]
        print(f"  {name}: {counts_text(row)}; over the linearised: worst spectral radius "
              f"{row['worst_spectral_radius']:.6g}, gain margin "
              + (f"≥ {cert.GAIN_SEARCH_MAX:g}" if gain is None else f"{gain:.3g}")
              + ", delay margin "
              + ("unbounded" if delay is None else
                 f"{delay} samples ({row['worst_delay_margin_s']:.3g} s)"))
    _print_failures("point", [(result.positions[k], cause)
                              for k, cause in enumerate(result.failures) if cause])
    if agreement is not None:
        rows, agree = agreement
        for k, verdict, check in rows:
            print(f"  nonlinear at {np.round(result.positions[k], 2).tolist()} m: linear "
                  f"{verdict}, {check.duration:g} s run from {check.initial_error:.3g} m off: "
                  f"{check.verdict} (peak error over its last fifth {check.final_peak_error:.3g}"
                  f" m){' ' + check.message if check.message else ''}")
        print(f"  nonlinear runs {'agree' if agree else 'DISAGREE'} with the linear verdicts")
    if robust is not None:
        row = summary["model_error"]
        if row["certified"]:
            gain, delay = row["worst_gain_margin"], row["worst_delay_margin_samples"]
            print(f"  under model error ({row['points']} points × 16 corners): {row['stable']} of "
                  f"{row['certified']} stable, worst spectral radius "
                  f"{row['worst_spectral_radius']:.6g}, gain margin "
                  + (f"≥ {cert.GAIN_SEARCH_MAX:g}" if gain is None else f"{gain:.3g}")
                  + ", delay margin " + ("unbounded" if delay is None else f"{delay} samples")
                  + (f", {row['failed']} failed" if row["failed"] else ""))
        else:
            print(f"  under model error: no case could be linearised ({row['cases']} cases, "
                  f"{row['failed']} failed)")
        rows, corners = robust
        _print_failures("model-error case", [
            (result.positions[k], f"corner {j}: {r['failure']}") for k, j, r in rows
            if r.get("failure")])
    print(f"  wrote {out}/ ({', '.join(summary['files'])})")
    if agreement is not None and not agreement[1]:
        failed = sum(check.verdict == "failed" for _, _, check in agreement[0])
        disagree = len(agreement[0]) - failed - sum(
            (verdict == "stable") == (check.verdict == "settles")
            and (verdict == "unstable") == (check.verdict == "diverges")
            for _, verdict, check in agreement[0])
        print(f"c4drake certify: of {len(agreement[0])} nonlinear runs, {disagree} disagree with "
              f"the linear verdict and {failed} could not be run (nonlinear.csv); exit status 1",
              file=sys.stderr)
        return 1
    return 0


def _print_failures(what, failures):
    """One line per failed `what` (position, cause), at most `SHOWN_FAILURES`."""
    for p, cause in failures[:SHOWN_FAILURES]:
        print(f"  {what} at {np.round(p, 2).tolist()} m failed: {cause}")
    if len(failures) > SHOWN_FAILURES:
        print(f"  … and {len(failures) - SHOWN_FAILURES} more (column failure of the CSV)")


def _write_model_error(path, result, rows, corners):
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write(",".join(("h", "z_layer", "x", "y", "z") + COLUMNS[:6]
                         + ("saturated", "spectral_radius", "gain_margin",
                            "delay_margin_samples", "failure")) + "\n")
        for k, j, r in rows:
            h, z = result.layers[result.layer[k]]
            values = (h, z, *result.positions[k], *corners[j][:6], float(r["saturated"]),
                      r.get("spectral_radius", np.nan), r.get("gain_margin", np.nan),
                      r.get("delay_margin_samples", np.nan))
            f.write(",".join([f"{v:.10g}" for v in values]
                             + [csv_text(r.get("failure", ""))]) + "\n")
    return path


def _write_nonlinear(path, result, rows):
    with atomic_path(path) as tmp, open(tmp, "w") as f:
        f.write("h,z_layer,x,y,z,spectral_radius,linear,nonlinear,duration_s,initial_error_m,"
                "final_peak_error_m,message\n")
        for k, verdict, check in rows:
            h, z = result.layers[result.layer[k]]
            f.write(",".join([f"{h:g}", f"{z:g}", *(f"{v:.10g}" for v in result.positions[k]),
                              f"{result.spectral_radius[k]:.10g}", verdict, check.verdict,
                              f"{check.duration:g}", f"{check.initial_error:.6g}",
                              f"{check.final_peak_error:.6g}",
                              csv_text(check.message)]) + "\n")
    return path
