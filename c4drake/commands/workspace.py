"""`c4drake workspace SCENARIO.yaml`: feasible-workspace maps, height limits, pulley heights."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from c4drake.commands.harness import (Progress, add_no_plots, add_no_progress, add_out,
                                      add_scenario, add_set, flag_names, frame_statement,
                                      in_frame, locked, summary_text, typed)
from c4drake.errors import InputError
from c4drake.io import write_text
from c4drake.model.frame import FrameConfig
from c4drake.model.interference import interference
from c4drake.model.robots import GenericRobot
from c4drake.model.wrench import required_wrench
from c4drake.scenario import load_scenario
from c4drake.studies import interference as cables, robot_workspace as rw, workspace as ws

HELP = ("Wrench-feasible workspace of a scenario's robot and load: horizontal and vertical maps "
        "for several lower-pulley heights, feasible height limits, the paper's uniform null vector "
        "against height and the lower-pulley heights that keep the trajectory's layer feasible; "
        "for a generic robot, maps over its box, height limits, the total-orientation workspace "
        "and the largest feasible tilt. Writes the figures, workspace.json and summary.json (the "
        "same with its units map).")
#: The C4's defaults of the options a generic robot takes from its box instead.
C4_DEFAULTS = {"z": [5.0, 25.0, 46.0], "azimuth": [0.0, 45.0], "heights": [3.0, 20.0, 40.0],
               "xy": ["0,0", "15,0", "10.607,10.607"]}


def add_arguments(parser):
    add_scenario(parser)
    add_out(parser, "folder for the figures, workspace.json and summary.json (default: "
                    "%(default)s)", default=Path("results/workspace"))
    add_set(parser, "YAML overrides of the scenario, e.g. '{allocator: {t_max: 8000}}'")
    parser.add_argument("--n", default=50, type=int,
                        help="grid points per side of each map (default: %(default)s)")
    parser.add_argument("--z", default=None, type=float, nargs="+",
                        help="heights of the horizontal slices, m (default: "
                             f"{C4_DEFAULTS['z']} for the C4; a generic robot's trajectory "
                             "height and the middle of its box)")
    parser.add_argument("--azimuth", default=None, type=float, nargs="+",
                        help="azimuths of the vertical sections through the frame axis, degrees "
                             f"(default: {C4_DEFAULTS['azimuth']}; a generic robot: the x–z "
                             "section through its box's centre)")
    parser.add_argument("--heights", default=None, type=float, nargs="+",
                        help="uniform lower-pulley heights to map, m (C4 only; default: "
                             f"{C4_DEFAULTS['heights']})")
    parser.add_argument("--xy", default=None, nargs="+",
                        help="points x,y (m) for the height limits (default: "
                             f"{C4_DEFAULTS['xy']}; a generic robot: its box's centre)")
    parser.add_argument("--tilt", default=10.0, type=float,
                        help="generic robot: the total-orientation workspace over |roll|, "
                             "|pitch|, |yaw| ≤ TILT degrees (default: %(default)s)")
    parser.add_argument("--max-tilt", default=30.0, type=float,
                        help="generic robot: largest tilt searched for the tilt map, degrees "
                             "(default: %(default)s)")
    parser.add_argument("--margin", default=100.0, type=float,
                        help="margin required along the layer outline, N (default: %(default)s)")
    parser.add_argument("--margin-kind", default="tension", choices=("tension", "capacity"),
                        help="tension margin s* or force capacity margin (default: %(default)s)")
    parser.add_argument("--outline-samples", default=121, type=int,
                        help="points sampled along the trajectory for the layer outline "
                             "(default: %(default)s)")
    parser.add_argument("--capacity", action="store_true",
                        help="also map the force capacity margin (about 10× slower)")
    parser.add_argument("--cable-clearance", default=0.05, type=float, metavar="M",
                        help="C4: the least distance between cables, and from a cable to a "
                             "tower, that counts as interference-free, m (default: "
                             "%(default)s)")
    add_no_plots(parser, "skip the PNG figures (the numbers are still computed and written)")
    add_no_progress(parser)


#: Units of workspace.json's and summary.json's keys (besides the shared ones).
UNITS = {"wrench": "N, N m", "pulley_heights": "m", "maps": "", "feasible_fraction": "",
         "height_limits": "", "xy": "m", "intervals": "m", "null_vector": "", "z": "m",
         "paths": "", "c_min": "N", "c_max": "N", "exists": "", "pulley_height_range": "",
         "margin": "N", "kind": "", "robot": "", "box": "m", "tilt_deg": "deg",
         "level_fraction": "", "total_orientation_fraction": "", "largest_tilt": "",
         "max_tilt_deg": "deg", "median_deg": "deg", "wind": "", "mean_speed": "m/s",
         "direction": "deg", "profile": "", "reference_height": "m", **cables.UNITS}


def _report(out: Path, summary: dict, written: list) -> dict:
    """Write workspace.json and summary.json (the same, with its `units` map) into `out`, the
    files listed relative to `out`; returns the summary."""
    summary["files"] = [p.relative_to(out).as_posix() for p in written] + ["workspace.json",
                                                                           "summary.json"]
    text = summary_text(summary, UNITS)
    write_text(out / "workspace.json", text)
    write_text(out / "summary.json", text)
    return summary


def _figure(plots: bool, make, *args):
    """`make(*args)`'s figure file as a Path, or None with `plots` off."""
    return Path(make(*args)) if plots else None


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


def wind_text(wind) -> str:
    """The wind in a figure's conditions: "" in still air."""
    if wind is None or wind.calm:
        return ""
    return (f"wind {wind.mean_speed:g} m/s at {wind.reference_height:g} m towards "
            f"{wind.direction:g}° ({wind.profile} profile)")


def _wind_entry(wind) -> dict:
    calm = wind is None or wind.calm
    return {"mean_speed": 0.0 if calm else wind.mean_speed,
            "direction": None if calm else wind.direction,
            "reference_height": None if calm else wind.reference_height,
            "profile": None if calm else wind.profile}


def write_report(geometry, wrench, t_min, t_max, out, outline=None, n=50, z_slices=(5.0,),
                 azimuths=(0.0,), pulley_heights=(3.0, 40.0), xy_points=((0.0, 0.0),),
                 margin=100.0, margin_kind="tension", capacity=False, plots=True,
                 progress=None, wind=None, frame=None, cable_clearance=0.05) -> dict:
    """Compute everything, write the figures (with `plots`), `workspace.json` and
    `summary.json` into `out`; return the summary (its `files` relative to `out`).

    `outline` (N, 3): the layer the pulley-height range is computed for (None: skipped).
    `progress(done, total)`: called after each map, the height limits, the null vector and the
    pulley-height range. `wind` (`WindConfig`): its steady drag on the end-effector added to
    the load of the maps, height limits and pulley-height range (not the null vector's, one
    wrench for a path). `frame` (`FrameConfig`, default the rigid frame's towers): the towers
    for the cable–frame distances over each map (`c4drake.studies.interference`, straight
    cables), its interference-free region at least `cable_clearance` (m).
    """
    from c4drake.plots import workspace as figures

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress = progress or (lambda done, total: None)
    frame = FrameConfig(modulus=np.inf) if frame is None else frame
    heights = [float(h) for h in pulley_heights]
    summary = {"t_min": t_min, "t_max": _number(t_max), "wrench": list(map(float, wrench)),
               "pulley_heights": heights, "wind": _wind_entry(wind), "maps": [],
               "height_limits": []}
    written = []
    steps = len(z_slices) + len(azimuths) + 2 + (outline is not None)
    with flag_names({"geometry.lower_pulley_heights": typed("--heights", heights)}):
        geometries = [geometry.with_lower_pulley_heights(h) for h in heights]
    grids = []
    for z in z_slices:
        with flag_names({"grid": typed("--z", float(z))}):
            grids.append(ws.horizontal_grid(geometry, z, n))
    for a in azimuths:
        with flag_names({"grid": typed("--azimuth", float(a))}):
            grids.append(ws.vertical_grid(geometry, n, azimuth_deg=a))
    names = [f"slice_z{z:g}" for z in z_slices] + [f"section_az{a:g}" for a in azimuths]
    windy = wind_text(wind)
    found = []
    for k, (name, grid) in enumerate(zip(names, grids)):
        wmap = ws.feasible_map(geometry, grid, heights, wrench, t_min, t_max, capacity=capacity,
                               wind=wind)
        written.append(_figure(plots, figures.plot_map, wmap, out / f"{name}.png"))
        if capacity:
            written.append(_figure(plots, figures.plot_map, wmap, out / f"{name}_capacity.png",
                                   "capacity_margin"))
        entries, least = [], []
        for g in geometries:
            result = interference(g, frame, grid.positions)
            entry = cables.least_distances(result, g, grid.positions)
            entry["free_fraction"] = float(result.clear(cable_clearance).mean())
            entries.append(entry)
            least.append(np.minimum(result.least_cable_distance, result.least_tower_distance))
        found += entries
        written.append(_figure(plots, figures.plot_interference, grid, heights, least,
                               cable_clearance, out / f"{name}_interference.png",
                               cables.CABLES))
        summary["maps"].append({"name": name, "title": grid.title,
                                "feasible_fraction": wmap.feasible_fraction().tolist(),
                                "interference": entries})
        progress(k + 1, steps)
    summary["interference"] = {"clearance_m": cable_clearance, **cables.least_of(found)}

    limits = {}
    for x, y in xy_points:
        for limit in (t_max, np.inf) if np.isfinite(t_max) else (t_max,):
            rows = [ws.height_limit(g, (x, y), wrench, t_min, limit, wind=wind)
                    for g in geometries]
            label = f"({x:g}, {y:g}), t_max = {limit:g} N" if np.isfinite(limit) else \
                f"({x:g}, {y:g}), t_max = ∞"
            limits[label] = rows
            summary["height_limits"].append(
                {"xy": [x, y], "t_max": _number(limit),
                 "intervals": [[list(iv) for iv in r.intervals] for r in rows]})
    conditions = (f"{t_min:g} N ≤ T ≤ " + (f"{t_max:g} N" if np.isfinite(t_max) else "∞")
                  + f", load {np.linalg.norm(wrench[:3]):.4g} N" + (f", {windy}" if windy else ""))
    written.append(_figure(plots, figures.plot_height_limits, heights, limits,
                           out / "height_limits.png", conditions))
    progress(len(grids) + 1, steps)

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
        written.append(_figure(plots, figures.plot_null_vector_study, study, labels,
                               out / "null_vector.png",
                               "lower pulleys at h = " + ", ".join(
                                   f"{h:g}" for h in dict.fromkeys(geometry.lower_pulley_heights))
                               + f" m, {conditions}"))
    progress(len(grids) + 2, steps)

    if outline is not None:
        outline = np.asarray(outline, dtype=float)
        result = ws.pulley_height_range(geometry, outline, None, margin, margin_kind, wrench,
                                        t_min, t_max, wind=wind)
        summary["pulley_height_range"] = {"margin": margin, "kind": margin_kind,
                                          "intervals": [list(iv) for iv in result.intervals]}
        written.append(_figure(
            plots, figures.plot_pulley_height_range, result, out / "pulley_range.png",
            f"layer outline ({len(outline)} points), {margin_kind} margin ≥ {margin:g} N"
            + (f", {windy}" if windy else "")))
        progress(steps, steps)
    return _report(out, summary, [p for p in written if p is not None])


def run(args) -> int:
    return locked(args.out, lambda: _run(args))  # checked and locked before any work


def _limits(values):
    """A robot's per-cable tension limits for workspace.json: one number when all are equal
    (null for ∞), else the list."""
    values = [_number(v) for v in values]
    return values[0] if len(set(values)) == 1 else values


def write_robot_report(robot, box, out, n=40, z_slices=(1.0,), y_sections=(0.0,),
                       xy_points=((0.0, 0.0),), tilt_deg=10.0, max_tilt_deg=30.0, plots=True,
                       progress=None) -> dict:
    """A generic robot's workspace (`c4drake.studies.robot_workspace`): at each height of
    `z_slices` the level map and the total-orientation map (every |roll|, |pitch|, |yaw| ≤
    `tilt_deg`, 3 samples per angle), the largest feasible tilt over the first slice, the
    vertical x–z sections at `y_sections` and the height limits above `xy_points`; figures
    (with `plots`), `workspace.json` and `summary.json` into `out`; returns the summary (its
    `files` relative to `out`); `progress(done, total)` after each step."""
    from c4drake.plots import workspace as figures

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress = progress or (lambda done, total: None)
    steps = len(z_slices) + len(y_sections) + 2
    t_min, t_max = robot.t_min, robot.t_max
    tilt = np.deg2rad(tilt_deg)
    rotations = rw.orientation_box(tilt, tilt, tilt)
    summary = {"robot": robot.name, "t_min": _limits(t_min), "t_max": _limits(t_max),
               "wrench": robot.gravity_wrench().tolist(), "box": np.asarray(box).tolist(),
               "tilt_deg": tilt_deg, "maps": [], "height_limits": []}
    written = []
    for k, z in enumerate(z_slices):
        result = rw.total_orientation_workspace(robot, rw.box_grid(box, n, z=z), rotations)
        summary["maps"].append({"name": f"slice_z{z:g}", "title": result.grid.title,
                                "level_fraction": float((result.level_margin >= 0).mean()),
                                "total_orientation_fraction": result.feasible_fraction()})
        written.append(_figure(
            plots, figures.plot_margin_panels, result.grid,
            [("level", result.level_margin),
             (f"every |roll|, |pitch|, |yaw| ≤ {tilt_deg:g}°", result.worst_margin)],
            t_min, t_max, out / f"slice_z{z:g}.png"))
        progress(k + 1, steps)
    for k, y in enumerate(y_sections):
        grid = rw.box_grid(box, n, y=y)
        margin = rw.tension_margins(robot, grid.positions.reshape(-1, 3)).reshape(
            grid.positions.shape[:-1])
        summary["maps"].append({"name": f"section_y{y:g}", "title": grid.title,
                                "level_fraction": float((margin >= 0).mean())})
        written.append(_figure(plots, figures.plot_margin_panels, grid, [("level", margin)],
                               t_min, t_max, out / f"section_y{y:g}.png"))
        progress(len(z_slices) + k + 1, steps)
    grid = rw.box_grid(box, max(2, min(n, 15)), z=z_slices[0])
    tilts = np.rad2deg(rw.largest_tilt_map(robot, grid, np.deg2rad(max_tilt_deg)))
    summary["largest_tilt"] = {"z": z_slices[0], "max_tilt_deg": max_tilt_deg,
                               "median_deg": float(np.median(tilts[tilts >= 0]))
                               if np.any(tilts >= 0) else None}
    written.append(_figure(plots, figures.plot_tilt_map, grid, tilts, max_tilt_deg,
                           out / "largest_tilt.png"))
    progress(steps - 1, steps)
    for x, y in xy_points:
        intervals = rw.height_limits(robot, (x, y), box)
        summary["height_limits"].append({"xy": [x, y], "intervals": [list(iv) for iv in
                                                                     intervals]})
    progress(steps, steps)
    return _report(out, summary, [p for p in written if p is not None])


def _run_robot(args, scenario) -> int:
    for name in ("tilt", "max_tilt"):
        value = getattr(args, name)
        if not (np.isfinite(value) and 0.0 <= value < 90.0):
            raise InputError(f"--{name.replace('_', '-')} = {value!r}: must be in [0, 90) "
                             "degrees")
    if args.heights is not None:
        raise InputError("--heights: a generic robot has no lower pulleys to move")
    if not scenario.wind.calm:
        raise InputError(f"wind.mean_speed = {scenario.wind.mean_speed!r}: a generic robot's "
                         "workspace takes no wind (the C4's does); leave wind out")
    robot, box = scenario.geometry.robot(), scenario.geometry.workspace_box()
    centre = 0.5 * (box[0] + box[1])
    z = args.z or [float(scenario.start_position()[2]), float(centre[2])]
    xy = _parse_xy(args.xy) if args.xy else [(float(centre[0]), float(centre[1]))]
    if args.azimuth is not None:
        raise InputError("--azimuth: a generic robot's vertical section is the x–z plane "
                         "through its box's centre")
    for value in z:
        if not box[0, 2] <= value <= box[1, 2]:
            raise InputError(f"--z {value:g}: must lie in the robot's box, {box[0, 2]:g} … "
                             f"{box[1, 2]:g} m")
    summary = write_robot_report(robot, box, args.out, args.n, z, [float(centre[1])], xy,
                                 args.tilt, args.max_tilt, not args.no_plots,
                                 Progress("steps", not args.no_progress))
    for entry in summary["maps"]:
        total = entry.get("total_orientation_fraction")
        print(f"{entry['title']:<32} feasible level {entry['level_fraction']:.1%}"
              + ("" if total is None else f", every orientation within ±{args.tilt:g}°: "
                 f"{total:.1%}"))
    tilt = summary["largest_tilt"]
    print(f"largest feasible tilt at z = {tilt['z']:g} m: median "
          + ("none" if tilt["median_deg"] is None else f"{tilt['median_deg']:.3g}°")
          + f" (searched up to {tilt['max_tilt_deg']:g}°)")
    for entry in summary["height_limits"]:
        print(f"feasible z above {tuple(entry['xy'])}: "
              + (", ".join(f"[{a:.3f}, {b:.3f}] m" for a, b in entry["intervals"]) or "none"))
    print(f"wrote {len(summary['files'])} files to {args.out}")
    return 0


def _run(args) -> int:
    if args.n < 2:
        raise InputError(f"--n = {args.n!r}: must be at least 2 grid points")
    if args.outline_samples < 2:
        raise InputError(f"--outline-samples = {args.outline_samples!r}: must be at least 2")
    if not (np.isfinite(args.margin) and args.margin >= 0):
        raise InputError(f"--margin = {args.margin!r}: must be a number ≥ 0 (N)")
    if not (np.isfinite(args.cable_clearance) and args.cable_clearance >= 0):
        raise InputError(f"--cable-clearance = {args.cable_clearance!r}: must be a number ≥ 0 "
                         "(m)")
    scenario = load_scenario(args.scenario, args.overrides, check_motion=False)
    if isinstance(scenario.geometry, GenericRobot):
        return _run_robot(args, scenario)
    for name, value in C4_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    xy = _parse_xy(args.xy)
    geometry = scenario.geometry
    for x, y in xy:
        if not in_frame(geometry, x, y):
            raise InputError(f"--xy {x:g},{y:g}: {frame_statement(geometry)}")
    for z in args.z:
        if not in_frame(geometry, 0.0, 0.0, z):
            raise InputError(f"--z {z:g}: {frame_statement(geometry)}")
    wrench = required_wrench(scenario.plant.mass, scenario.plant.cg_offset)
    times = np.linspace(0.0, scenario.simulation_duration(), args.outline_samples)
    outline = np.array([scenario.trajectory.evaluate(t)[0] for t in times])
    t_min, t_max = scenario.allocator.uniform_bounds(scenario.geometry.num_cables,
                                                     "the C4's workspace study")
    summary = write_report(scenario.geometry, wrench, t_min, t_max, args.out, outline, args.n,
                           args.z, args.azimuth, args.heights, xy, args.margin,
                           args.margin_kind, args.capacity, not args.no_plots,
                           Progress("steps", not args.no_progress), scenario.wind,
                           scenario.frame_or_rigid(), args.cable_clearance)
    for entry in summary["maps"]:
        fractions = ", ".join(f"h={h:g}: {f:.1%}" for h, f in
                              zip(summary["pulley_heights"], entry["feasible_fraction"]))
        print(f"{entry['title']:<32} feasible {fractions}")
    wind = wind_text(scenario.wind)
    if wind:
        print(f"under {wind}: its steady drag on the end-effector added to the load")
    for entry in summary["maps"]:
        free = ", ".join(f"h={h:g}: {e['free_fraction']:.1%}" for h, e in
                         zip(summary["pulley_heights"], entry["interference"]))
        print(f"{entry['title']:<32} cables ≥ {args.cable_clearance:g} m apart {free}; "
              + cables.distance_text(cables.least_of(entry["interference"])))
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
