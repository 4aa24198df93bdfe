"""The wrench-feasible workspace of a robot (`c4drake.model.feasibility` at many poses): maps over
grids of positions (`feasible_map`), height limits by bisection (`height_limit`), the paper's
uniform null-space vector (eq. 6, `uniform_null_vector_study`) and the lower-pulley heights that
keep a layer outline feasible (`pulley_height_range`).

Every `t_min`, `t_max` here is one value for every cable or one per cable of the geometry
(`c4drake.model.feasibility.check_tension_limits`). A `wind` (`c4drake.model.wind.WindConfig`)
adds its steady drag on the end-effector at rest at each position to the load (`wind_wrenches`:
the mean speed at its height, no gusts); the cables are straight, so their own drag is not in
these maps (it bends them, `c4drake.model.catenary.ElasticCatenary(load_per_length=…)`).
"""

from __future__ import annotations

import dataclasses
from typing import List, Optional, Sequence, Tuple

import numpy as np

from c4drake.errors import InputError
from c4drake.model.feasibility import (DEFAULT_MARGIN_CAP, capacity_margin, check_positions,
                                       check_tension_limits, check_wrench, shared_lp)
from c4drake.model.tensions import min_uniform_null_vector
from c4drake.model.wind import platform_wind_force


def wind_wrenches(wrench, positions, wind=None):
    """The wrench the cables must supply at each of N positions (N, 3), (N, 6): `wrench` w with
    the mean wind's drag F on the end-effector at rest there taken up, w − [F ; 0]
    (`platform_wind_force`: ½ ρ C_d A U(z)² along the wind); None without wind (`wind` None or
    calm: w everywhere)."""
    if wind is None or wind.calm:
        return None
    drag = platform_wind_force(wind, np.asarray(positions, dtype=float).reshape(-1, 3))
    return np.asarray(wrench, dtype=float) - np.hstack([drag, np.zeros_like(drag)])


def tension_margins(geometry, positions, wrench=None, t_min=0.0, t_max=10_000.0,
                    margin_cap=DEFAULT_MARGIN_CAP, wind=None) -> np.ndarray:
    """s* of `FeasibilityLP` at each of N positions (N, 3): feasible where ≥ 0 (N); with
    `wind`, its drag at each position added to the load (`wind_wrenches`)."""
    t_min, t_max = check_tension_limits(t_min, t_max, geometry.num_cables)
    w = check_wrench(wrench)
    p = check_positions(geometry, positions, "positions")
    lp = shared_lp(geometry.num_cables, t_min, t_max, margin_cap)
    return _margins(lp, geometry.jacobians(p), w, wind_wrenches(w, p, wind))


def _margins(lp, Js, w, windy=None) -> np.ndarray:
    """s* at each J of `Js` for w, or for the rows of `windy` (one per J)."""
    if windy is None:
        return np.array([lp.solve(J, w).margin for J in Js])
    return np.array([lp.solve(J, wk).margin for J, wk in zip(Js, windy)])


@dataclasses.dataclass
class Grid:
    """Positions (n_v, n_u, 3) on a plane, with the plot axes u (n_u,) and v (n_v,)."""

    positions: np.ndarray
    u: np.ndarray
    v: np.ndarray
    u_label: str
    v_label: str
    title: str


def _default_extent(geometry):
    return 0.5 * geometry.frame_side - geometry.ee_side


def horizontal_grid(geometry, z, n=50, extent=None) -> Grid:
    """n × n centre positions at height z over the square |x|, |y| ≤ extent (default a/2 − s)."""
    n = _check_count(n)
    extent = _default_extent(geometry) if extent is None else float(extent)
    x = np.linspace(-extent, extent, n)
    X, Y = np.meshgrid(x, x)
    P = np.stack([X, Y, np.full_like(X, float(z))], axis=-1)
    check_positions(geometry, P, "grid")
    return Grid(P, x, x.copy(), "x (m)", "y (m)", f"z = {float(z):g} m")


def vertical_grid(geometry, n=50, azimuth_deg=0.0, extent=None, z_range=None) -> Grid:
    """n × n positions on the vertical plane through the frame axis at `azimuth_deg` from +x.

    u runs over [−extent, extent] along (cos, sin) of the azimuth, v over z_range (default the
    whole height the end-effector can reach, s/2 … H − s/2).
    """
    n = _check_count(n)
    extent = _default_extent(geometry) if extent is None else float(extent)
    if z_range is None:
        z_range = (0.5 * geometry.ee_side, geometry.frame_height - 0.5 * geometry.ee_side)
    a = np.deg2rad(float(azimuth_deg))
    u = np.linspace(-extent, extent, n)
    z = np.linspace(float(z_range[0]), float(z_range[1]), n)
    U, Z = np.meshgrid(u, z)
    P = np.stack([U * np.cos(a), U * np.sin(a), Z], axis=-1)
    check_positions(geometry, P, "grid")
    return Grid(P, u, z, f"distance along azimuth {float(azimuth_deg):g}° (m)", "z (m)",
                f"vertical section at azimuth {float(azimuth_deg):g}°")


def _check_count(n):
    if int(n) != n or n < 2:
        raise InputError(f"n = {n!r}: grid size must be an integer ≥ 2")
    return int(n)


def _pulley_height_list(geometry, pulley_heights):
    """(n, 4) lower-pulley settings: each entry one height (all four pulleys) or h_5 … h_8."""
    if pulley_heights is None:
        return np.array([geometry.lower_pulley_heights], dtype=float)
    if isinstance(pulley_heights, (int, float, np.floating, np.integer)):
        pulley_heights = [pulley_heights]
    rows = []
    for entry in pulley_heights:
        h = np.asarray(entry, dtype=float).reshape(-1)
        if h.shape not in ((1,), (4,)):
            raise InputError(f"pulley_heights = {pulley_heights!r}: each entry must be a height "
                             "(m, all four pulleys) or 4 heights (h_5 … h_8)")
        rows.append(geometry.with_lower_pulley_heights(h).lower_pulley_heights)   # validates
    return np.array(rows, dtype=float)


@dataclasses.dataclass
class WorkspaceMap:
    """Tension (and capacity) margins over a grid, one layer per lower-pulley setting.

    tension_margin, capacity_margin: (n_heights, n_v, n_u); feasible where tension_margin ≥ 0.
    t_min, t_max: one value each (N), or (m,) per-cable limits.
    """

    grid: Grid
    pulley_heights: np.ndarray
    tension_margin: np.ndarray
    capacity_margin: Optional[np.ndarray]
    t_min: float | np.ndarray
    t_max: float | np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return self.tension_margin >= 0.0

    def feasible_fraction(self) -> np.ndarray:
        """Share of the grid that is wrench-feasible, per pulley setting."""
        return self.feasible.reshape(len(self.pulley_heights), -1).mean(axis=1)


def feasible_map(geometry, grid: Grid, pulley_heights=None, wrench=None, t_min=0.0,
                 t_max=10_000.0, capacity=False, margin_cap=DEFAULT_MARGIN_CAP,
                 wind=None) -> WorkspaceMap:
    """Wrench-feasibility over `grid` for each lower-pulley setting (default: the geometry's).

    J is built for the whole grid at once; the LP is reused for every point. `capacity` adds the
    force capacity margin (about 10× the cost of the LP). `wind`: its drag at each point added
    to the load (`wind_wrenches`).
    """
    if not isinstance(grid, Grid):
        raise InputError("grid: must be a workspace.Grid (horizontal_grid or vertical_grid)")
    t_min, t_max = check_tension_limits(t_min, t_max, geometry.num_cables)
    w = check_wrench(wrench)
    heights = _pulley_height_list(geometry, pulley_heights)
    P = check_positions(geometry, grid.positions, "grid")
    lp = shared_lp(geometry.num_cables, t_min, t_max, margin_cap)
    shape = (len(heights),) + grid.positions.shape[:-1]
    margin = np.empty(shape)
    rho = np.empty(shape) if capacity else None
    windy = wind_wrenches(w, P, wind)
    loads = [w] * int(np.prod(shape[1:])) if windy is None else windy
    for i, h in enumerate(heights):
        Js = geometry.with_lower_pulley_heights(h).jacobians(P)
        margin[i] = _margins(lp, Js, w, windy).reshape(shape[1:])
        if capacity:
            rho[i] = np.array([capacity_margin(J, wk, t_min, t_max)
                               for J, wk in zip(Js, loads)]).reshape(shape[1:])
    return WorkspaceMap(grid, heights, margin, rho, t_min, t_max)


def _scan(lo, hi, step):
    return np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / step)) + 1))


def _feasible_intervals(feasible_at, x, ok, tol):
    """Intervals where the predicate holds, from a scan `ok` at the points `x`, each end bisected.

    Reported ends are feasible points; a feature narrower than the scan step can be missed.
    """
    n = len(x)

    def edge(good, bad):
        while abs(bad - good) > tol:
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if feasible_at(mid) else (good, mid)
        return good

    intervals = []
    k = 0
    while k < n:
        if not ok[k]:
            k += 1
            continue
        start = k
        while k + 1 < n and ok[k + 1]:
            k += 1
        a = x[0] if start == 0 else edge(x[start], x[start - 1])
        b = x[-1] if k == n - 1 else edge(x[k], x[k + 1])
        intervals.append((float(a), float(b)))
        k += 1
    return intervals


@dataclasses.dataclass
class HeightLimits:
    """Feasible centre heights above one (x, y): intervals [z_low, z_high] found by bisection."""

    xy: np.ndarray
    intervals: List[Tuple[float, float]]
    z_range: Tuple[float, float]

    @property
    def lowest(self) -> float:
        return self.intervals[0][0] if self.intervals else float("nan")

    @property
    def highest(self) -> float:
        return self.intervals[-1][1] if self.intervals else float("nan")


def height_limit(geometry, xy, wrench=None, t_min=0.0, t_max=10_000.0, tol=1e-3, step=0.25,
                 z_range=None, wind=None) -> HeightLimits:
    """The highest (and lowest) wrench-feasible centre height above `xy`, to `tol` (m).

    Scans z over `z_range` (default s/2 … H − s/2) every `step` m with the LP of `FeasibilityLP`,
    then bisects each feasible/infeasible transition to `tol`; an interval reaching an end of
    z_range ends there. `wind`: its drag at each height added to the load (`wind_wrenches`).
    """
    t_min, t_max = check_tension_limits(t_min, t_max, geometry.num_cables)
    w = check_wrench(wrench)
    xy = np.asarray(xy, dtype=float).reshape(-1)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise InputError(f"xy = {xy.tolist()}: must be two finite numbers (m)")
    if not (tol > 0 and step > tol):
        raise InputError(f"tol = {tol!r}, step = {step!r}: need 0 < tol < step (m)")
    if z_range is None:
        z_range = (0.5 * geometry.ee_side, geometry.frame_height - 0.5 * geometry.ee_side)
    lo, hi = float(z_range[0]), float(z_range[1])
    check_positions(geometry, [[xy[0], xy[1], lo], [xy[0], xy[1], hi]], "z_range")
    lp = shared_lp(geometry.num_cables, t_min, t_max, DEFAULT_MARGIN_CAP)

    def feasible_at(z):
        p = np.array([xy[0], xy[1], z])
        windy = wind_wrenches(w, p, wind)
        return lp.solve(geometry.jacobian(p), w if windy is None else windy[0]).margin >= 0.0

    z = _scan(lo, hi, step)
    ok = np.array([feasible_at(v) for v in z])
    return HeightLimits(xy, _feasible_intervals(feasible_at, z, ok, tol), (lo, hi))


@dataclasses.dataclass
class NullVectorStudy:
    """The paper's uniform null-space vector {w} = c·1 of eq. 6 against z, one row per path.

    c_min, c_max: (n_paths, n_z), the interval of c that keeps t_min ≤ T ≤ t_max at every point of
    the path (nan where a cable cannot be moved by c); exists: c_min ≤ c_max.
    """

    z: np.ndarray
    c_min: np.ndarray
    c_max: np.ndarray
    exists: np.ndarray


def uniform_null_vector_study(geometry, z_values, paths: Sequence, wrench=None, t_min=0.0,
                              t_max=None) -> NullVectorStudy:
    """For each path (list of (x, y) points) and height z: the uniform vectors c·1 of eq. 6.

    One c must serve the whole path, as in the paper's trajectories. Uses
    `c4drake.model.tensions.min_uniform_null_vector`; t_max None means no upper limit.
    """

    z = np.asarray(z_values, dtype=float).reshape(-1)
    w = check_wrench(wrench)
    shape = (len(paths), len(z))
    c_min, c_max, exists = np.full(shape, np.nan), np.full(shape, np.nan), np.zeros(shape, bool)
    for i, path in enumerate(paths):
        xy = np.atleast_2d(np.asarray(path, dtype=float))
        for j, zj in enumerate(z):
            poses = check_positions(geometry, np.column_stack([xy, np.full(len(xy), zj)]), "paths")
            r = min_uniform_null_vector(geometry, poses, w, t_min, t_max)
            c_min[i, j], c_max[i, j], exists[i, j] = r.c_min, r.c_max, r.exists
    return NullVectorStudy(z, c_min, c_max, exists)


@dataclasses.dataclass
class PulleyHeightRange:
    """Uniform lower-pulley heights h that keep a layer outline feasible with a margin.

    intervals: [(h_low, h_high)] (m), ends bisected to tol; heights, worst_margin: the scan, the
    smallest margin over the outline at each sampled h (for plots).
    """

    intervals: List[Tuple[float, float]]
    heights: np.ndarray
    worst_margin: np.ndarray
    margin: float
    kind: str


def pulley_height_range(geometry, outline, z=None, margin=0.0, kind="tension", wrench=None,
                        t_min=0.0, t_max=10_000.0, tol=1e-3, step=0.5,
                        h_range=None, wind=None) -> PulleyHeightRange:
    """The setting a C4 operator chooses during a build: the lower-pulley heights for a layer.

    `outline` is (N, 2) points (x, y) of the layer at height `z`, or (N, 3) positions with z None.
    All four lower pulleys are at one height h (default range 0 … H). A height is accepted when at
    every outline point the tension margin s* (`kind="tension"`, N) or the force capacity margin ρ
    (`kind="capacity"`, N) is at least `margin`; `wind`: its drag at each point added to the
    load (`wind_wrenches`).
    """
    if kind not in ("tension", "capacity"):
        raise InputError(f"kind = {kind!r}: must be 'tension' or 'capacity'")
    t_min, t_max = check_tension_limits(t_min, t_max, geometry.num_cables)
    w = check_wrench(wrench)
    pts = np.atleast_2d(np.asarray(outline, dtype=float))
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or (pts.shape[1] == 2) == (z is None):
        raise InputError(f"outline: must be (N, 2) points with z given, or (N, 3) positions with "
                         f"z None; got shape {pts.shape} and z = {z!r}")
    if z is not None:
        pts = np.column_stack([pts, np.full(len(pts), float(z))])
    pts = check_positions(geometry, pts, "outline")
    margin = float(margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise InputError(f"margin = {margin!r}: must be a finite number ≥ 0 (N)")
    if not (tol > 0 and step > tol):
        raise InputError(f"tol = {tol!r}, step = {step!r}: need 0 < tol < step (m)")
    lo, hi = (0.0, geometry.frame_height) if h_range is None else map(float, h_range)
    _pulley_height_list(geometry, [lo, hi])
    lp = shared_lp(geometry.num_cables, t_min, t_max, max(DEFAULT_MARGIN_CAP, 2 * margin))
    windy = wind_wrenches(w, pts, wind)
    loads = [w] * len(pts) if windy is None else windy

    def worst(h):
        Js = geometry.with_lower_pulley_heights(h).jacobians(pts)
        if kind == "tension":
            return min(_margins(lp, Js, w, windy))
        return min(capacity_margin(J, wk, t_min, t_max) for J, wk in zip(Js, loads))

    heights = _scan(lo, hi, step)
    scan = np.array([worst(h) for h in heights])
    intervals = _feasible_intervals(lambda h: worst(h) >= margin, heights, scan >= margin, tol)
    return PulleyHeightRange(intervals, heights, scan, margin, kind)
