"""Wrench-feasible workspace: where the cables can hold the load within t_min ≤ T ≤ t_max.

A translation-only pose P is wrench-feasible for the wrench w the cables must supply (eq. 3,
J T = w, `c4drake.statics.required_wrench`) when tensions in the box [t_min, t_max] balance it.
The verdict comes from one Drake `MathematicalProgram` LP (`FeasibilityLP`), built once and updated
per pose; its optimum is a tension margin, its dual a Farkas certificate. The capacity margin, the
largest disturbance that can still be resisted, comes from the facets of the available-wrench
zonotope J [t_min, t_max] (hyperplane shifting). On top of these: maps over grids of positions
(`feasible_map`), height limits by bisection (`height_limit`), the paper's uniform null-space
vector (eq. 6, `uniform_null_vector_study`) and the lower-pulley heights that keep a layer outline
feasible (`pulley_height_range`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import logging
from typing import List, Optional, Sequence, Tuple

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram

from c4drake.errors import InputError
from c4drake.statics import PAPER_MASS, required_wrench
from c4drake.validation import finite_number, positive_number, vector

#: The tension margin s* is reported up to this value (N); it bounds the LP when t_max = ∞.
DEFAULT_MARGIN_CAP = 10_000.0
#: Below this |nᵀJ_k| a cable counts as parallel to a facet (J has unit columns, n unit).
_PARALLEL_TOL = 1e-9
_ROWS_WITHOUT = np.array([[r for r in range(6) if r != i] for i in range(6)])
_COFACTOR_SIGNS = np.array([(-1.0) ** i for i in range(6)])


def _check_limits(t_min, t_max):
    t_min = finite_number(t_min, "t_min", "N; cables cannot push", 0.0)
    t_max = float(t_max)
    if np.isnan(t_max) or t_max <= t_min:
        raise InputError(f"t_max = {t_max!r}: must be greater than t_min = {t_min!r} N "
                         "(inf for no upper limit)")
    return t_min, t_max


def _check_wrench(wrench, name="wrench"):
    if wrench is None:
        return required_wrench(PAPER_MASS)
    return vector(wrench, name, 6, "[force (N); moment about P (N·m)], the wrench the cables "
                  "supply (J T = w)", broadcast=False)


def _check_positions(geometry, positions, name="position"):
    """(N, 3) finite centre positions, inside the frame when the geometry has one."""
    p = np.asarray(positions, dtype=float)
    if p.shape[-1:] != (3,) or not np.all(np.isfinite(p)):
        raise InputError(f"{name}: must be finite (x, y, z) positions in m; got shape {p.shape}")
    flat = p.reshape(-1, 3)
    side = getattr(geometry, "frame_side", None)
    if side is not None:
        half, s = 0.5 * side, geometry.ee_side
        z_lo, z_hi = 0.5 * s, geometry.frame_height - 0.5 * s
        bad = ((np.abs(flat[:, :2]) >= half).any(axis=1) | (flat[:, 2] < z_lo)
               | (flat[:, 2] > z_hi))
        if np.any(bad):
            raise InputError(
                f"{name} = {flat[np.argmax(bad)].tolist()}: the end-effector centre must lie in "
                f"|x|, |y| < {half:g} m and {z_lo:g} ≤ z ≤ {z_hi:g} m (inside the frame)")
    return flat


def box_support(c, t_min, t_max):
    """Support function of the tension box, h(c) = Σ_k max(c_k t_min, c_k t_max) (inf allowed).

    For y ∈ R⁶, yᵀ J T ≤ h(Jᵀy) for every T in the box, so yᵀw > h(Jᵀy) certifies that no tensions
    in the box balance w (Farkas). `c` may have leading dimensions; sums run over the last axis.
    """
    c = np.asarray(c, dtype=float)
    positive = np.clip(c, 0.0, None).sum(axis=-1)
    negative = np.clip(c, None, 0.0).sum(axis=-1)
    if np.isfinite(t_max):
        upper = positive * t_max
    else:
        upper = np.where(positive > 0.0, np.inf, 0.0)
    return upper + negative * t_min


@dataclasses.dataclass
class LPSolution:
    """The optimum of `FeasibilityLP`: tension margin s*, tensions and the normalised dual y."""

    margin: float
    tensions: Optional[np.ndarray]
    dual: np.ndarray


class FeasibilityLP:
    """Phase-I LP for {J T = w, t_min ≤ T ≤ t_max} (eq. 3), a Drake MathematicalProgram built once.

        maximise s  subject to  J T = w,  t_min + s ≤ T_k ≤ t_max − s,  s ≤ margin_cap.

    For J of full row rank it always has a solution, and the pose is wrench-feasible exactly when
    the optimal s* ≥ 0; s* is the tension margin, the distance of the most loaded or most slack
    cable from its limit. LP duality makes the multiplier y of J T = w, normalised to ‖Jᵀy‖₁ = 1,
    satisfy yᵀw − h(Jᵀy) = −s* (h: `box_support`), so for s* < 0 it is a Farkas certificate.
    Each `solve` only updates the equality's coefficients (`UpdateCoefficients`); Clp (simplex)
    solves it, which gives tensions on a vertex to round-off and the dual values.
    """

    def __init__(self, num_cables=12, t_min=0.0, t_max=10_000.0,
                 margin_cap=DEFAULT_MARGIN_CAP):
        m = int(num_cables)
        self.t_min, self.t_max = _check_limits(t_min, t_max)
        self.margin_cap = positive_number(margin_cap, "margin_cap", "N")
        prog = self._prog = MathematicalProgram()
        self._T = prog.NewContinuousVariables(m, "T")
        self._s = prog.NewContinuousVariables(1, "s")
        self._eq = prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), self._T)
        eye, ones = np.eye(m), np.ones((m, 1))
        inf = np.full(m, np.inf)
        prog.AddLinearConstraint(np.block([[eye, -ones], [eye, ones]]),
                                 np.concatenate([np.full(m, self.t_min), -inf]),
                                 np.concatenate([inf, np.full(m, self.t_max)]),
                                 np.concatenate([self._T, self._s]))
        prog.AddBoundingBoxConstraint(-np.inf, self.margin_cap, self._s)
        prog.AddLinearCost([-1.0], 0.0, self._s)
        self._solver = ClpSolver()
        logging.getLogger("drake").setLevel(logging.WARNING)

    @property
    def num_cables(self) -> int:
        return len(self._T)

    def solve(self, J, w) -> LPSolution:
        """s*, the optimal tensions (None if J T = w has no solution at all) and y (eq. 3)."""
        self._eq.evaluator().UpdateCoefficients(J, w)
        result = self._solver.Solve(self._prog)
        if not result.is_success():
            # J T = w inconsistent (J rank-deficient): the residual direction has Jᵀy = 0, yᵀw > 0.
            y = w - J @ np.linalg.lstsq(J, w, rcond=None)[0]
            return LPSolution(-np.inf, None, y / max(np.linalg.norm(y), 1e-300))
        y = result.GetDualSolution(self._eq)
        scale = np.abs(J.T @ y).sum()
        return LPSolution(float(result.GetSolution(self._s)[0]), result.GetSolution(self._T),
                          y / scale if scale > 0 else y)


@functools.lru_cache(maxsize=16)
def _lp(num_cables, t_min, t_max, margin_cap) -> FeasibilityLP:
    return FeasibilityLP(num_cables, t_min, t_max, margin_cap)


def tension_margins(geometry, positions, wrench=None, t_min=0.0, t_max=10_000.0,
                    margin_cap=DEFAULT_MARGIN_CAP) -> np.ndarray:
    """s* of `FeasibilityLP` at each of N positions (N, 3): feasible where ≥ 0 (N)."""
    t_min, t_max = _check_limits(t_min, t_max)
    w = _check_wrench(wrench)
    p = _check_positions(geometry, positions, "positions")
    lp = _lp(geometry.num_cables, t_min, t_max, float(margin_cap))
    return np.array([lp.solve(J, w).margin for J in geometry.jacobians(p)])


def facet_normals(J):
    """Candidate facet normals of the available-wrench zonotope J [t_min, t_max].

    Hyperplane shifting: every facet is parallel to 5 linearly independent columns of J, so its
    unit normal is the generalised cross product (the signed 5 × 5 minors) of those columns. J may
    be (6, m) or (N, 6, m); returns unit normals (…, K, 6) for all 5-column subsets, with a mask
    (…, K) of the independent ones. Both n and −n bound the set.
    """
    J = np.asarray(J, dtype=float)
    subsets = np.array(list(itertools.combinations(range(J.shape[-1]), 5)))
    A = np.swapaxes(J[..., subsets], -2, -3)       # (…, K, 6, 5)
    minors = A[..., _ROWS_WITHOUT, :]               # (…, K, 6, 5, 5)
    n = _COFACTOR_SIGNS * np.linalg.det(minors)
    norm = np.linalg.norm(n, axis=-1)
    valid = norm > 1e-9
    return n / np.where(valid, norm, 1.0)[..., None], valid


def capacity_margin(J, w, t_min=0.0, t_max=10_000.0, disturbances=None) -> float:
    """The largest disturbance the cables can still resist at this pose (hyperplane shifting).

    Method: the wrenches the cables can supply form the zonotope Z = J [t_min, t_max]; each facet
    is {x : nᵀx ≤ h(n)} with n from `facet_normals` and h = `box_support`. With a disturbance W_R acting
    on the end-effector the cables must supply w − W_R (eq. 3).
    - `disturbances` None: ρ = min over facets of (h(n) − nᵀw)/‖n_F‖ (n_F the force part of n), the
      radius of the largest ball of disturbance forces (any direction, applied at P) with w − F
      inside Z. This is exact, not a sampled set of directions.
    - `disturbances` a list of wrenches W_R (6 each): the largest λ such that every λ W_R, hence
      their convex hull scaled by λ, can be resisted.
    Negative when w itself is infeasible: then −ρ is a lower bound on the disturbance force (or
    scale) needed to make the pose feasible; −inf when no force can (a pure-moment facet is
    violated). +inf when no facet limits the disturbance (t_max = ∞ and a positive null vector).
    """
    t_min, t_max = _check_limits(t_min, t_max)
    w = _check_wrench(w, "w")
    J = np.asarray(J, dtype=float)
    normals, valid = facet_normals(J)
    normals = np.concatenate([normals[valid], -normals[valid]])
    c = normals @ J
    c[np.abs(c) < _PARALLEL_TOL] = 0.0
    gap = box_support(c, t_min, t_max) - normals @ w     # ≥ 0 on every facet iff feasible
    if disturbances is None:
        reach = np.linalg.norm(normals[:, :3], axis=1)
        moment_only = reach < _PARALLEL_TOL
        if np.any(moment_only & (gap < 0)):
            return -np.inf
        with np.errstate(divide="ignore"):
            return float(np.min(gap[~moment_only] / reach[~moment_only], initial=np.inf))
    D = np.atleast_2d(np.asarray(disturbances, dtype=float))
    if D.shape[1:] != (6,) or not np.all(np.isfinite(D)) or np.any(~D.any(axis=1)):
        raise InputError(f"disturbances: must be a list of nonzero wrenches [F_R; M_R] (6 numbers "
                         f"each); got shape {D.shape}")
    push = -(normals @ D.T)                          # nᵀ(w − λ W_R) ≤ h
    if np.any((gap[:, None] < 0) & (push <= 0)):
        return -np.inf
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(push > 0, gap[:, None] / push, np.inf)
    return float(ratio.min(initial=np.inf))


@dataclasses.dataclass
class Feasibility:
    """Verdict of `wrench_feasible` with the numbers that back it.

    feasible: tensions in [t_min, t_max] balance w (eq. 3).
    tension_margin: s* of `FeasibilityLP` (N), capped at margin_cap; < 0 when infeasible.
    tensions: (m,) with J T = w and t_min + s* ≤ T ≤ t_max − s* (feasible poses), else None.
    certificate: y (6,) with ‖Jᵀy‖₁ = 1 and yᵀw − h(Jᵀy) = −s* > 0 (infeasible poses), else None.
    capacity_margin: see `capacity_margin` (N for forces, or a scale for a wrench set).
    residual: ‖J T − w‖ of the returned tensions (nan without tensions).
    """

    feasible: bool
    tension_margin: float
    tensions: Optional[np.ndarray]
    certificate: Optional[np.ndarray]
    capacity_margin: float
    residual: float


def wrench_feasible(geometry, position, wrench=None, t_min=0.0, t_max=10_000.0,
                    disturbances=None, margin_cap=DEFAULT_MARGIN_CAP) -> Feasibility:
    """Whether tensions in [t_min, t_max] balance `wrench` (default: the paper's 1000 N load) at P.

    Translation-only pose (R = I); `wrench` is w of J T = w (eq. 3, `required_wrench`). The verdict
    is the LP of `FeasibilityLP` (a program kept per tension box and reused), the capacity margin
    that of `capacity_margin` for `disturbances` (None: forces in any direction).
    """
    t_min, t_max = _check_limits(t_min, t_max)
    w = _check_wrench(wrench)
    p = _check_positions(geometry, position)
    if len(p) != 1:
        raise InputError(f"position: must be one (x, y, z) point; got {len(p)} (use feasible_map)")
    J = geometry.jacobian(p[0])
    sol = _lp(geometry.num_cables, t_min, t_max, float(margin_cap)).solve(J, w)
    feasible = sol.margin >= 0.0
    tensions = sol.tensions if feasible else None
    residual = float(np.linalg.norm(J @ tensions - w)) if feasible else float("nan")
    return Feasibility(bool(feasible), sol.margin, tensions, None if feasible else sol.dual,
                       capacity_margin(J, w, t_min, t_max, disturbances), residual)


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
    _check_positions(geometry, P, "grid")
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
    _check_positions(geometry, P, "grid")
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
    """

    grid: Grid
    pulley_heights: np.ndarray
    tension_margin: np.ndarray
    capacity_margin: Optional[np.ndarray]
    t_min: float
    t_max: float

    @property
    def feasible(self) -> np.ndarray:
        return self.tension_margin >= 0.0

    def feasible_fraction(self) -> np.ndarray:
        """Share of the grid that is wrench-feasible, per pulley setting."""
        return self.feasible.reshape(len(self.pulley_heights), -1).mean(axis=1)


def feasible_map(geometry, grid: Grid, pulley_heights=None, wrench=None, t_min=0.0,
                 t_max=10_000.0, capacity=False, margin_cap=DEFAULT_MARGIN_CAP) -> WorkspaceMap:
    """Wrench-feasibility over `grid` for each lower-pulley setting (default: the geometry's).

    J is built for the whole grid at once; the LP is reused for every point. `capacity` adds the
    force capacity margin (about 10× the cost of the LP).
    """
    if not isinstance(grid, Grid):
        raise InputError("grid: must be a workspace.Grid (horizontal_grid or vertical_grid)")
    t_min, t_max = _check_limits(t_min, t_max)
    w = _check_wrench(wrench)
    heights = _pulley_height_list(geometry, pulley_heights)
    P = _check_positions(geometry, grid.positions, "grid")
    lp = _lp(geometry.num_cables, t_min, t_max, float(margin_cap))
    shape = (len(heights),) + grid.positions.shape[:-1]
    margin = np.empty(shape)
    rho = np.empty(shape) if capacity else None
    for i, h in enumerate(heights):
        Js = geometry.with_lower_pulley_heights(h).jacobians(P)
        margin[i] = np.array([lp.solve(J, w).margin for J in Js]).reshape(shape[1:])
        if capacity:
            rho[i] = np.array([capacity_margin(J, w, t_min, t_max) for J in Js]).reshape(shape[1:])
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
                 z_range=None) -> HeightLimits:
    """The highest (and lowest) wrench-feasible centre height above `xy`, to `tol` (m).

    Scans z over `z_range` (default s/2 … H − s/2) every `step` m with the LP of `FeasibilityLP`,
    then bisects each feasible/infeasible transition to `tol`; an interval reaching an end of
    z_range ends there.
    """
    t_min, t_max = _check_limits(t_min, t_max)
    w = _check_wrench(wrench)
    xy = np.asarray(xy, dtype=float).reshape(-1)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise InputError(f"xy = {xy.tolist()}: must be two finite numbers (m)")
    if not (tol > 0 and step > tol):
        raise InputError(f"tol = {tol!r}, step = {step!r}: need 0 < tol < step (m)")
    if z_range is None:
        z_range = (0.5 * geometry.ee_side, geometry.frame_height - 0.5 * geometry.ee_side)
    lo, hi = float(z_range[0]), float(z_range[1])
    _check_positions(geometry, [[xy[0], xy[1], lo], [xy[0], xy[1], hi]], "z_range")
    lp = _lp(geometry.num_cables, t_min, t_max, DEFAULT_MARGIN_CAP)

    def feasible_at(z):
        return lp.solve(geometry.jacobian(np.array([xy[0], xy[1], z])), w).margin >= 0.0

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
    `c4drake.tensions.min_uniform_null_vector`; t_max None means no upper limit.
    """
    from c4drake.tensions import min_uniform_null_vector

    z = np.asarray(z_values, dtype=float).reshape(-1)
    w = _check_wrench(wrench)
    shape = (len(paths), len(z))
    c_min, c_max, exists = np.full(shape, np.nan), np.full(shape, np.nan), np.zeros(shape, bool)
    for i, path in enumerate(paths):
        xy = np.atleast_2d(np.asarray(path, dtype=float))
        for j, zj in enumerate(z):
            poses = _check_positions(geometry, np.column_stack([xy, np.full(len(xy), zj)]), "paths")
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
                        h_range=None) -> PulleyHeightRange:
    """The setting a C4 operator chooses during a build: the lower-pulley heights for a layer.

    `outline` is (N, 2) points (x, y) of the layer at height `z`, or (N, 3) positions with z None.
    All four lower pulleys are at one height h (default range 0 … H). A height is accepted when at
    every outline point the tension margin s* (`kind="tension"`, N) or the force capacity margin ρ
    (`kind="capacity"`, N) is at least `margin`.
    """
    if kind not in ("tension", "capacity"):
        raise InputError(f"kind = {kind!r}: must be 'tension' or 'capacity'")
    t_min, t_max = _check_limits(t_min, t_max)
    w = _check_wrench(wrench)
    pts = np.atleast_2d(np.asarray(outline, dtype=float))
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or (pts.shape[1] == 2) == (z is None):
        raise InputError(f"outline: must be (N, 2) points with z given, or (N, 3) positions with "
                         f"z None; got shape {pts.shape} and z = {z!r}")
    if z is not None:
        pts = np.column_stack([pts, np.full(len(pts), float(z))])
    pts = _check_positions(geometry, pts, "outline")
    margin = float(margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise InputError(f"margin = {margin!r}: must be a finite number ≥ 0 (N)")
    if not (tol > 0 and step > tol):
        raise InputError(f"tol = {tol!r}, step = {step!r}: need 0 < tol < step (m)")
    lo, hi = (0.0, geometry.frame_height) if h_range is None else map(float, h_range)
    _pulley_height_list(geometry, [lo, hi])
    lp = _lp(geometry.num_cables, t_min, t_max, max(DEFAULT_MARGIN_CAP, 2 * margin))

    def worst(h):
        Js = geometry.with_lower_pulley_heights(h).jacobians(pts)
        if kind == "tension":
            return min(lp.solve(J, w).margin for J in Js)
        return min(capacity_margin(J, w, t_min, t_max) for J in Js)

    heights = _scan(lo, hi, step)
    scan = np.array([worst(h) for h in heights])
    intervals = _feasible_intervals(lambda h: worst(h) >= margin, heights, scan >= margin, tol)
    return PulleyHeightRange(intervals, heights, scan, margin, kind)
