"""Cables that must not touch, as `c4drake print` and `c4drake workspace` report it: the least
cable–cable and cable–frame distances (`c4drake.model.interference`, straight cables, the
end-effector level) along a path whose lower pulleys may move between poses and over a map's
grid, with the pair and the pose where each least distance falls."""

from __future__ import annotations

import numpy as np

from c4drake.errors import InputError
from c4drake.model.interference import Interference, interference

#: Units of the keys of `least_distances` (for the commands' summary.json).
UNITS = {"interference": "", "cables": "", "poses": "", "clearance_m": "m",
         "min_cable_cable_distance_m": "m", "cable_cable_pair": "",
         "cable_cable_ee_position_m": "m", "cable_cable_point_m": "m", "cable_cable_time_s": "s",
         "min_cable_frame_distance_m": "m", "cable_frame_pair": "",
         "cable_frame_ee_position_m": "m", "cable_frame_point_m": "m", "cable_frame_time_s": "s",
         "free_fraction": ""}
#: What the reported distances are between.
CABLES = "straight cables (centre lines), end-effector level; towers as their axes"


def path_interference(geometry, frame, positions, pulley_heights=None) -> Interference:
    """`Interference` of the straight cables at each of N end-effector positions (N, 3), level,
    the C4's four lower pulleys at `pulley_heights[n]` (m, (N,); None: the geometry's) at pose n
    (the poses sharing a height computed together)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    if pulley_heights is None:
        return interference(geometry, frame, p)
    h = np.asarray(pulley_heights, dtype=float).reshape(-1)
    if h.shape != (p.shape[0],):
        raise InputError(f"pulley_heights: must be one height per position ({p.shape[0]}); "
                         f"got {h.size}")
    parts, order = [], []
    for value in np.unique(h):
        rows = np.flatnonzero(h == value)
        parts.append(interference(geometry.with_lower_pulley_heights(value), frame, p[rows]))
        order.append(rows)
    back = np.argsort(np.concatenate(order))
    return Interference(*(np.concatenate([getattr(part, name) for part in parts])[back]
                          for name in ("cable_distance", "cable_points", "tower_distance",
                                       "tower_points", "on_tower")))


def least_distances(result: Interference, geometry, positions, times=None) -> dict:
    """The least cable–cable and cable–frame distance (m) of `result` over its poses
    (`positions` (…, 3), the same leading shape; `times` (…) s, if it is a path), each with its
    pair (cable names; a cable and "tower k", the towers numbered as
    `c4drake.model.frame.tower_positions` lists them, the C4's corners 1 … 4), the end-effector's
    position and the point on the (first) cable where it falls. None where no pair is measured
    (every pair shares an end)."""
    names = geometry.cable_names
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    t = None if times is None else np.asarray(times, dtype=float).reshape(-1)
    out = {"cables": CABLES, "poses": int(p.shape[0])}
    m = result.cable_distance.shape[-1]
    cable = result.cable_distance.reshape(-1, m, m)
    tower = result.tower_distance.reshape((-1,) + result.tower_distance.shape[-2:])
    for kind, table, points in (("cable_cable", cable, result.cable_points),
                                ("cable_frame", tower, result.tower_points)):
        k = int(np.argmin(table))
        pose, i, j = np.unravel_index(k, table.shape)
        least = float(table.reshape(-1)[k])
        finite = np.isfinite(least)
        if kind == "cable_cable":
            out["min_cable_cable_distance_m"] = least if finite else None
            pair = sorted((i, j))
            out["cable_cable_pair"] = [names[pair[0]], names[pair[1]]] if finite else None
            i, j = pair
        else:
            out["min_cable_frame_distance_m"] = least if finite else None
            out["cable_frame_pair"] = [names[i], f"tower {j + 1}"] if finite else None
        point = points.reshape((-1,) + points.shape[-3:])[pose, i, j]
        out[f"{kind}_ee_position_m"] = p[pose].tolist() if finite else None
        out[f"{kind}_point_m"] = point.tolist() if finite else None
        if t is not None:
            out[f"{kind}_time_s"] = float(t[pose]) if finite else None
    return out


def least_of(entries) -> dict:
    """Of several `least_distances` results, one with the least of each kind (its pair and
    pose with it); the `poses` summed."""
    entries = list(entries)
    out = {"cables": CABLES, "poses": sum(e["poses"] for e in entries)}
    for kind, key in (("cable_cable", "min_cable_cable_distance_m"),
                      ("cable_frame", "min_cable_frame_distance_m")):
        measured = [e for e in entries if e[key] is not None]
        best = min(measured, key=lambda e: e[key]) if measured else entries[0]
        for name, value in best.items():
            if name == key or name.startswith(kind + "_"):
                out[name] = value
    return out


def distance_text(entry: dict) -> str:
    """"least cable–cable distance 0.361 m (1a–2a), cable–frame 3.2 m (5–tower 2)"."""
    def one(kind, key, what):
        d, pair = entry[key], entry[f"{kind}_pair"]
        return f"{what} none" if d is None else f"{what} {d:.3f} m ({pair[0]}–{pair[1]})"
    return (one("cable_cable", "min_cable_cable_distance_m", "least cable–cable distance")
            + ", " + one("cable_frame", "min_cable_frame_distance_m", "cable–frame"))
