"""`c4drake workspace SCENARIO.yaml`: feasible-workspace maps, height limits, pulley heights."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from c4drake.errors import InputError

HELP = ("Wrench-feasible workspace of a scenario's robot and load: horizontal and vertical maps "
        "for several lower-pulley heights, feasible height limits, the paper's uniform null vector "
        "against height and the lower-pulley heights that keep the trajectory's layer feasible.")


def add_arguments(parser):
    parser.add_argument("scenario", type=Path, help="scenario YAML file (c4drake.scenario)")
    parser.add_argument("--out", default=Path("results/workspace"), type=Path,
                        help="folder for the figures and workspace.json (default: %(default)s)")
    parser.add_argument("--n", default=50, type=int,
                        help="grid points per side of each map (default: %(default)s)")
    parser.add_argument("--z", default=[5.0, 25.0, 46.0], type=float, nargs="+",
                        help="heights of the horizontal slices, m (default: %(default)s)")
    parser.add_argument("--azimuth", default=[0.0, 45.0], type=float, nargs="+",
                        help="azimuths of the vertical sections through the frame axis, degrees "
                             "(default: %(default)s)")
    parser.add_argument("--heights", default=[3.0, 20.0, 40.0], type=float, nargs="+",
                        help="uniform lower-pulley heights to map, m (default: %(default)s)")
    parser.add_argument("--xy", default=["0,0", "15,0", "10.607,10.607"], nargs="+",
                        help="points x,y (m) for the height limits (default: %(default)s)")
    parser.add_argument("--margin", default=100.0, type=float,
                        help="margin required along the layer outline, N (default: %(default)s)")
    parser.add_argument("--margin-kind", default="tension", choices=("tension", "capacity"),
                        help="tension margin s* or force capacity margin (default: %(default)s)")
    parser.add_argument("--outline-samples", default=121, type=int,
                        help="points sampled along the trajectory for the layer outline "
                             "(default: %(default)s)")
    parser.add_argument("--capacity", action="store_true",
                        help="also map the force capacity margin (about 10× slower)")


def _parse_xy(values):
    points = []
    for text in values:
        try:
            x, y = (float(v) for v in text.split(","))
        except ValueError:
            raise InputError(f"--xy {text!r}: must be two numbers x,y in m, e.g. 15,0") from None
        points.append((x, y))
    return points


def _number(v):
    v = float(v)
    return v if np.isfinite(v) else None


def write_report(geometry, wrench, t_min, t_max, out, outline=None, n=50, z_slices=(5.0,),
                 azimuths=(0.0,), pulley_heights=(3.0, 40.0), xy_points=((0.0, 0.0),),
                 margin=100.0, margin_kind="tension", capacity=False) -> dict:
    """Compute everything, write the figures and `workspace.json` into `out`; return the summary.

    `outline` (N, 3): the layer the pulley-height range is computed for (None: skipped).
    """
    from c4drake.studies import workspace as ws
    from c4drake.plots import workspace as plots
    from c4drake.io import write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    heights = [float(h) for h in pulley_heights]
    summary = {"t_min": t_min, "t_max": _number(t_max), "wrench": list(map(float, wrench)),
               "pulley_heights": heights, "maps": [], "height_limits": [], "files": []}

    grids = ([ws.horizontal_grid(geometry, z, n) for z in z_slices]
             + [ws.vertical_grid(geometry, n, azimuth_deg=a) for a in azimuths])
    names = [f"slice_z{z:g}" for z in z_slices] + [f"section_az{a:g}" for a in azimuths]
    for name, grid in zip(names, grids):
        wmap = ws.feasible_map(geometry, grid, heights, wrench, t_min, t_max, capacity=capacity)
        summary["files"].append(str(plots.plot_map(wmap, out / f"{name}.png")))
        if capacity:
            summary["files"].append(str(plots.plot_map(wmap, out / f"{name}_capacity.png",
                                                       "capacity_margin")))
        summary["maps"].append({"name": name, "title": grid.title,
                                "feasible_fraction": wmap.feasible_fraction().tolist()})

    limits = {}
    for x, y in xy_points:
        for limit in (t_max, np.inf) if np.isfinite(t_max) else (t_max,):
            rows = [ws.height_limit(geometry.with_lower_pulley_heights(h), (x, y), wrench, t_min,
                                    limit) for h in heights]
            label = f"({x:g}, {y:g}), t_max = {limit:g} N" if np.isfinite(limit) else \
                f"({x:g}, {y:g}), t_max = ∞"
            limits[label] = rows
            summary["height_limits"].append(
                {"xy": [x, y], "t_max": _number(limit),
                 "intervals": [[list(iv) for iv in r.intervals] for r in rows]})
    summary["files"].append(str(plots.plot_height_limits(heights, limits,
                                                         out / "height_limits.png")))

    z_lo = max(geometry.lower_pulley_heights) + 1.0
    z_hi = geometry.frame_height - 0.5 * geometry.ee_side
    if z_lo < z_hi:
        z = np.append(np.arange(z_lo, z_hi, 0.5), z_hi)
        paths = [[(0.0, 0.0)]] + ([] if outline is None else [np.asarray(outline)[:, :2]])
        labels = ["centre"] + ([] if outline is None else ["outline"])
        study = ws.uniform_null_vector_study(geometry, z, paths, wrench, t_min,
                                             t_max if np.isfinite(t_max) else None)
        summary["null_vector"] = {"z": z.tolist(), "paths": labels,
                                  "c_min": [[_number(v) for v in r] for r in study.c_min],
                                  "c_max": [[_number(v) for v in r] for r in study.c_max],
                                  "exists": study.exists.tolist()}
        summary["files"].append(str(plots.plot_null_vector_study(study, labels,
                                                                 out / "null_vector.png")))

    if outline is not None:
        outline = np.asarray(outline, dtype=float)
        result = ws.pulley_height_range(geometry, outline, None, margin, margin_kind, wrench,
                                        t_min, t_max)
        summary["pulley_height_range"] = {"margin": margin, "kind": margin_kind,
                                          "intervals": [list(iv) for iv in result.intervals]}
        summary["files"].append(str(plots.plot_pulley_height_range(
            result, out / "pulley_range.png",
            f"layer outline ({len(outline)} points), {margin_kind} margin ≥ {margin:g} N")))

    path = out / "workspace.json"
    summary["files"].append(str(path))
    write_text(path, json.dumps(summary, indent=1) + "\n")
    return summary


def run(args) -> int:
    from c4drake.io import output_lock

    with output_lock(args.out, "--out"):  # checked and locked before any work
        return _run(args)


def _run(args) -> int:
    from c4drake.scenario import load_scenario
    from c4drake.statics import required_wrench

    if args.n < 2:
        raise InputError(f"--n = {args.n!r}: must be at least 2 grid points")
    if args.outline_samples < 2:
        raise InputError(f"--outline-samples = {args.outline_samples!r}: must be at least 2")
    if not (np.isfinite(args.margin) and args.margin >= 0):
        raise InputError(f"--margin = {args.margin!r}: must be a number ≥ 0 (N)")
    xy = _parse_xy(args.xy)
    scenario = load_scenario(args.scenario, check_motion=False)
    wrench = required_wrench(scenario.plant.mass, scenario.plant.cg_offset)
    times = np.linspace(0.0, scenario.simulation_duration(), args.outline_samples)
    outline = np.array([scenario.trajectory.evaluate(t)[0] for t in times])
    summary = write_report(scenario.geometry, wrench, scenario.allocator.t_min,
                           scenario.allocator.t_max, args.out, outline, args.n, args.z,
                           args.azimuth, args.heights, xy, args.margin, args.margin_kind,
                           args.capacity)
    for entry in summary["maps"]:
        fractions = ", ".join(f"h={h:g}: {f:.1%}" for h, f in
                              zip(summary["pulley_heights"], entry["feasible_fraction"]))
        print(f"{entry['title']:<32} feasible {fractions}")
    for entry in summary["height_limits"]:
        t_max = "∞" if entry["t_max"] is None else f"{entry['t_max']:g} N"
        highest = ", ".join(f"h={h:g}: " + (f"{iv[-1][1]:.3f} m" if iv else "none")
                            for h, iv in zip(summary["pulley_heights"], entry["intervals"]))
        print(f"highest feasible z at {tuple(entry['xy'])}, t_max {t_max}: {highest}")
    if "pulley_height_range" in summary:
        r = summary["pulley_height_range"]
        print(f"lower-pulley heights keeping the layer's {r['kind']} margin ≥ {r['margin']:g} N: "
              + (", ".join(f"[{a:.3f}, {b:.3f}] m" for a, b in r["intervals"]) or "none"))
    print(f"wrote {len(summary['files'])} files to {args.out}")
    return 0
