"""`c4drake gains SCENARIO.yaml --grid …`: gain sweep over workspace points (CSV and plots)."""

from __future__ import annotations

import os


import numpy as np

from c4drake.commands.harness import (Progress, add_executor, add_no_plots, add_no_progress,
                                      add_out, add_scenario, add_set, at_least, counted,
                                      counts_text, csv_columns, flag_names, locked, out_path,
                                      relative_files, typed, write_summary)
from c4drake.errors import InputError
from c4drake.plots import analysis as plots
from c4drake.scenario import load_scenario
from c4drake.studies import executors, gain_sweep as gs, linearization as an

#: ω_n (rad/s) up to which the largest stable ω_n is searched (`largest_stable_omega_n`).
LIMIT_SEARCH_MAX = 1.0e5
#: The failed points whose cause is printed (all are in sweep.csv and summary.json).
SHOWN_FAILURES = 5

HELP = ("Sweep ω_n and ζ over a grid of workspace points: closed-loop poles, damping ratios, "
        "stability margin and the largest stable ω_n (sweep.csv, summary.json, pole map and "
        "stability-limit plots, the disturbance frequency response). Runs on a process pool, or "
        "on a Dask cluster with --dask.")


def add_arguments(parser):
    add_scenario(parser)
    add_out(parser, "output folder (default: results/gains_<scenario name>)")
    add_set(parser, "YAML overrides, e.g. '{plant: {model: elastic}}'")
    parser.add_argument("--grid", nargs=2, type=int, default=[3, 4],
                        metavar=("RADII", "ANGLES"),
                        help="points on RADII circles (radius 0 … the trajectory's; without a "
                             "circle 15 m, or a quarter of a generic robot's box across) × "
                             "ANGLES azimuths around the trajectory's centre (default: "
                             "%(default)s)")
    parser.add_argument("--z", nargs="+", type=float, default=None,
                        help="layer heights, m (default: the trajectory's)")
    parser.add_argument("--omega-n", nargs="+", type=float, default=[10.0, 50.0, 250.0],
                        help="natural frequencies, rad/s (default: %(default)s)")
    parser.add_argument("--zeta", nargs="+", type=float, default=[1.0],
                        help="damping ratios (default: %(default)s)")
    parser.add_argument("--period", type=float, default=None,
                        help="sample period, s (default: the scenario's controller.period)")
    add_executor(parser)
    add_no_plots(parser, "skip the PNG plots")
    add_no_progress(parser)


#: Units of summary.json's keys and sweep.csv's columns (besides the shared ones).
UNITS = {"omega_n": "rad/s", "zeta": "", "positions": "m", "stable_fraction": "",
         "largest_stable_omega_n": "rad/s", "omega_n_search_max": "rad/s",
         "stable_up_to_search_limit": "", "failures": "", "position": "m", "cause": "",
         "point_counts": "", "stable_points": "", "unstable_points": "",
         "saturated_points": "", "x": "m", "y": "m", "z": "m", "stable": "", "margin": "",
         "spectral_radius": "", "max_real_part": "1/s", "min_damping": "",
         "min_damping_ratio": "", "saturated": ""}


def _layer(scenario):
    """The grid's centre and radius: the circle's, else the start and 15 m (the C4) or a quarter
    of a generic robot's box across."""
    trajectory = scenario.trajectory
    centre = getattr(trajectory, "center", None)
    if centre is None:
        centre = scenario.start_position()
    default = 15.0
    box = getattr(scenario.geometry, "workspace_box", None)
    if box is not None:
        low, high = box()
        default = 0.25 * float(np.min(high[:2] - low[:2]))
    return np.asarray(centre, dtype=float), float(getattr(trajectory, "radius", default))


def point_counts(sweep, held, i, j) -> dict:
    """The points of ω_n number `i`, ζ number `j` in certify's vocabulary: `points`,
    `stable_points`, `unstable_points` (linearised), `saturated_points` (not linearised: no
    equilibrium within the tension limits), `failed_points` (the linearisation raised)."""
    stable = int(sweep.stable[held, i, j].sum())
    saturated = sum(1 for cause in sweep.failures if cause.startswith("SaturatedPoint"))
    return {"points": len(held), "stable_points": stable,
            "unstable_points": int(held.sum()) - stable, "saturated_points": saturated,
            "failed_points": int(sweep.failed.sum()) - saturated}


def run(args) -> int:
    out = out_path(args, f"gains_{args.scenario.stem}")
    return locked(out, lambda: _run(args, out))  # checked and locked before any work


def _run(args, out) -> int:
    if args.grid[0] < 1 or args.grid[1] < 1:
        raise InputError(f"--grid {args.grid[0]} {args.grid[1]}: both counts must be ≥ 1")
    at_least(args.workers, "--workers")
    scenario = load_scenario(args.scenario, args.overrides)
    centre, radius = _layer(scenario)
    with flag_names({"z": typed("--z", args.z or [])}):
        positions = gs.workspace_grid(centre, radius, args.grid[0], args.grid[1], args.z)
    names = {"omega_n_values": typed("--omega-n", args.omega_n),
             "zeta_values": typed("--zeta", args.zeta), "period": typed("--period", args.period),
             "positions": typed("--z", args.z or [])}
    with executors.chosen_executor(args.dask, args.workers) as chosen, \
            counted(chosen, Progress("points", not args.no_progress),
                    args.workers or min(len(positions), os.cpu_count() or 1)) as executor, \
            flag_names(names):
        sweep = gs.gain_sweep(scenario, positions, args.omega_n, args.zeta, executor,
                              period=args.period, omega_max=LIMIT_SEARCH_MAX)
    held = ~sweep.failed
    if not held.any():
        raise InputError(f"--grid/--z: no point of the grid can be linearised ({len(positions)} "
                         f"of {len(positions)} failed), e.g. at "
                         f"{np.round(positions[0], 3).tolist()} m: {sweep.failures[0]}")
    files = [sweep.write_csv(out / "sweep.csv")]
    summary = {"scenario": str(args.scenario), "plant": scenario.plant.model,
               "period": sweep.period, "omega_n": sweep.omega_n.tolist(),
               "zeta": sweep.zeta.tolist(), "positions": sweep.positions.tolist(),
               "stable_fraction": sweep.stable[held].mean(axis=0).tolist(),
               "largest_stable_omega_n": [[float(v) if np.isfinite(v) else None for v in row]
                                          for row in sweep.largest_stable_omega_n],
               "omega_n_search_max": LIMIT_SEARCH_MAX,
               "stable_up_to_search_limit": [[bool(held[k] and np.isinf(v)) for v in row]
                                             for k, row in
                                             enumerate(sweep.largest_stable_omega_n)],
               "point_counts": [[point_counts(sweep, held, i, j) for j in
                                 range(len(sweep.zeta))] for i in range(len(sweep.omega_n))],
               "failed_points": int(sweep.failed.sum()),
               "failure_causes": sweep.failure_counts(),
               "failures": [{"position": p.tolist(), "cause": cause}
                            for p, cause in zip(positions, sweep.failures) if cause]}
    notes = []
    if not args.no_plots:

        for i, omega in enumerate(sweep.omega_n):
            files.append(plots.plot_pole_map(sweep, out / f"poles_wn{omega:g}.png", i))
        if np.all(np.isinf(sweep.largest_stable_omega_n[held])):
            notes.append("largest_stable_omega_n.png not written: every point is stable up to "
                         f"the search limit ω_n = {LIMIT_SEARCH_MAX:g} rad/s for every ζ (no "
                         "limit to plot)")
        else:
            files.append(plots.plot_largest_stable(sweep, out / "largest_stable_omega_n.png",
                                                      LIMIT_SEARCH_MAX))
        omega = np.logspace(-1, np.log10(np.pi / sweep.period) if sweep.discrete else 4, 200)
        responses, point = {}, positions[held][0]
        for zeta in sweep.zeta:
            for value in sweep.omega_n:
                system = an.linearize_closed_loop(scenario, point,
                                                  an.gains_for(scenario, value, zeta),
                                                  sweep.period)
                responses[f"ω_n = {value:g}, ζ = {zeta:g}"] = an.frequency_response(system,
                                                                                     omega)
        files.append(plots.plot_frequency_response(
            omega, responses, out / "disturbance_response.png",
            f"at {np.round(point, 3).tolist()} m, {scenario.plant.model} plant, "
            + (f"sampled every {sweep.period:g} s" if sweep.discrete else "continuous control")))
    summary["files"] = relative_files(files, out) + ["summary.json"]
    files.append(write_summary(out / "summary.json", summary, UNITS,
                               csv_columns(out, ["sweep.csv"], UNITS)))
    sampling = f"Δt = {sweep.period:g} s" if sweep.discrete else "continuous control"
    failed = summary["failed_points"]
    print(f"{args.scenario}: {scenario.plant.model} plant, {sampling}, "
          f"{len(positions)} points × {len(sweep.omega_n)} ω_n × {len(sweep.zeta)} ζ"
          + (f"; {failed} points failed (" + ", ".join(
              f"{kind} {n}" for kind, n in summary["failure_causes"].items()) + ")"
             if failed else ""))
    for failure in summary["failures"][:SHOWN_FAILURES]:
        print(f"  point {np.round(failure['position'], 3).tolist()} m failed: "
              f"{failure['cause']}")
    if failed > SHOWN_FAILURES:
        print(f"  … and {failed - SHOWN_FAILURES} more (sweep.csv, column failure)")
    worst = ("worst spectral radius max |z| (stable < 1)" if sweep.discrete
             else "worst largest real part max Re s (stable < 0)")
    for j, zeta in enumerate(sweep.zeta):
        for i, omega in enumerate(sweep.omega_n):
            print(f"  ζ = {zeta:g}, ω_n = {omega:g} rad/s: "
                  f"{counts_text(summary['point_counts'][i][j])}; {worst} "
                  f"{sweep.margin[held, i, j].max():.4g}")
        largest = sweep.largest_stable_omega_n[held, j]
        if np.all(np.isinf(largest)):
            print(f"  ζ = {zeta:g}: stable up to the search limit ω_n = {LIMIT_SEARCH_MAX:g} "
                  "rad/s at every point")
        else:
            print(f"  ζ = {zeta:g}: largest stable ω_n over the grid "
                  f"{largest.min():.4g} … {largest.max():.4g} rad/s")
    for note in notes:
        print(f"  {note}")
    for path in files:
        print(f"  wrote {path}")
    return 0
