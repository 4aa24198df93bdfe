"""`c4drake certify SCENARIO.yaml`: the scenario's controller and plant certified over the
workspace (`c4drake.studies.certify`): spectral radius, gain and delay margins, with maps."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from c4drake.commands.harness import (add_executor, add_no_plots, add_out, add_set, at_least,
                                      count_progress, in_output_folder, out_path)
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
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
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
                        help="half-side of the square grid, m (default: a/2 − s, the frame)")
    add_executor(parser)
    parser.add_argument("--nonlinear", type=int, default=0, metavar="N",
                        help="also simulate the nonlinear loop at the N least stable points "
                             "and compare with the linear verdict (nonlinear.csv)")
    parser.add_argument("--model-error", type=int, default=0, metavar="N",
                        help="also certify the N least stable points at the 16 corners of the "
                             "model-error box: the plant's mass ±10 %%, EA ±20 %%, reel inertia "
                             "±20 %%, CG ±5 cm, the controller nominal (model_error.csv)")
    add_no_plots(parser, "skip the PNG maps")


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



_progress = count_progress("points")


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
    with executors.chosen_executor(args.dask, args.workers) as executor:
        start = time.perf_counter()
        result = cert.certify(scenario, layers, args.points, executor, _progress, args.extent,
                              args.min_margin)
        agreement = (cert.nonlinear_agreement(result, args.nonlinear, executor=executor)
                     if args.nonlinear else None)
        robust = (cert.certify_model_error(result, args.model_error, executor=executor,
                                           progress=_progress) if args.model_error else None)
    wall = time.perf_counter() - start
    files = [result.write_csv(folder.place(out / "certification.csv"))]
    if not args.no_plots:

        files += plot_certification_maps(result, folder.staging,
                                         agreement[0] if agreement else None)
    summary = result.summary()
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
    (folder.staging / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"{args.scenario}: {result.controller} on the {result.plant} plant, sampled every "
          f"{result.period:g} s, {len(result.positions)} points in {len(result.layers)} "
          f"layers with tension margin ≥ {result.min_margin:g} N ({wall:.1f} s)")
    for name, row in list(summary["layers"].items()) + [("overall", summary["overall"])]:
        saturated = row["points"] - row["certified_points"] - row["failed_points"]
        left = (f", {saturated} saturated" if saturated else "") + (
            f", {row['failed_points']} failed" if row["failed_points"] else "")
        if not row["certified_points"]:
            print(f"  {name}: no point could be linearised ({row['points']} points{left})")
            continue
        gain, delay = row["worst_gain_margin"], row["worst_delay_margin_samples"]
        print(f"  {name}: {row['stable_points']} of {row['certified_points']} stable, worst "
              f"spectral radius {row['worst_spectral_radius']:.6g}, gain margin "
              + (f"≥ {cert.GAIN_SEARCH_MAX:g}" if gain is None else f"{gain:.3g}")
              + ", delay margin "
              + ("unbounded" if delay is None else
                 f"{delay} samples ({row['worst_delay_margin_s']:.3g} s)") + left)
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
