"""Wrench feasibility of one pose: whether tensions within t_min ≤ T ≤ t_max balance a wrench.

A pose is wrench-feasible for the wrench w the cables must supply (eq. 3, J T = w,
`c4drake.model.wrench.required_wrench`) when tensions in the box [t_min, t_max] balance it. The
verdict comes from one Drake `MathematicalProgram` LP (`FeasibilityLP`), built once and updated
per pose; its optimum is a tension margin, its dual a Farkas certificate. The capacity margin, the
largest disturbance that can still be resisted, comes from the facets of the available-wrench
zonotope J [t_min, t_max] (hyperplane shifting). The maps, height limits and pulley-height
studies built on these are `c4drake.studies.workspace`.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import logging
from typing import Optional

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram

from c4drake.errors import InputError
from c4drake.model.tensions import check_bounds
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.validation import positive_number, vector

#: The tension margin s* is reported up to this value (N); it bounds the LP when t_max = ∞.
DEFAULT_MARGIN_CAP = 10_000.0
#: Below this |nᵀJ_k| a cable counts as parallel to a facet (J has unit columns, n unit).
_PARALLEL_TOL = 1e-9
_ROWS_WITHOUT = np.array([[r for r in range(6) if r != i] for i in range(6)])
_COFACTOR_SIGNS = np.array([(-1.0) ** i for i in range(6)])


def check_tension_limits(t_min, t_max, num_cables=1):
    """(t_min, t_max) from 1 or `num_cables` values each (`c4drake.model.tensions.check_bounds`, the
    package's one rule for tension limits): two floats when every cable has the same limits,
    else two read-only (m,) arrays (per-cable limits, e.g. a `CableRobot`'s t_min, t_max)."""
    lower, upper = check_bounds(t_min, t_max, num_cables)
    if np.all(lower == lower[0]) and np.all(upper == upper[0]):
        return float(lower[0]), float(upper[0])
    lower.flags.writeable = upper.flags.writeable = False
    return lower, upper


def check_wrench(wrench, name="wrench"):
    if wrench is None:
        return required_wrench(PAPER_MASS)
    return vector(wrench, name, 6, "[force (N); moment about P (N·m)], the wrench the cables "
                  "supply (J T = w)", broadcast=False)


def check_positions(geometry, positions, name="position"):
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
    `t_min`, `t_max`: one value each, or one per cable (as `check_tension_limits` gives them).
    """
    c = np.asarray(c, dtype=float)
    if np.ndim(t_min) or np.ndim(t_max):    # per-cable limits (m,)
        positive = np.clip(c, 0.0, None)
        with np.errstate(invalid="ignore"):
            upper = np.where(positive > 0.0, positive * np.asarray(t_max, dtype=float), 0.0)
        return upper.sum(axis=-1) + (np.clip(c, None, 0.0) * np.asarray(t_min, dtype=float)
                                     ).sum(axis=-1)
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
    solves it, which gives tensions on a vertex to round-off and the dual values. `t_min`,
    `t_max`: one bound for every cable, or a sequence of m (per-cable limits, e.g. a CASPR
    model's force_min, force_max; `c4drake.model.tensions.check_bounds`).
    """

    def __init__(self, num_cables=12, t_min=0.0, t_max=10_000.0,
                 margin_cap=DEFAULT_MARGIN_CAP):
        m = int(num_cables)
        self.t_min, self.t_max = check_tension_limits(t_min, t_max, m)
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


def shared_lp(num_cables, t_min, t_max, margin_cap) -> FeasibilityLP:
    """The `FeasibilityLP` for this tension box, built once and kept (16 boxes at most);
    `t_min`, `t_max` one value or one per cable."""
    t_min, t_max = check_tension_limits(t_min, t_max, num_cables)
    key = (lambda v: v if isinstance(v, float) else tuple(v.tolist()))
    return _shared_lp(int(num_cables), key(t_min), key(t_max),
                      positive_number(margin_cap, "margin_cap", "N"))


@functools.lru_cache(maxsize=16)
def _shared_lp(num_cables, t_min, t_max, margin_cap) -> FeasibilityLP:
    return FeasibilityLP(num_cables, t_min, t_max, margin_cap)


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
    `t_min`, `t_max`: one value each, or one per cable (a column of J).
    """
    J = np.asarray(J, dtype=float)
    t_min, t_max = check_tension_limits(t_min, t_max, J.shape[-1] if J.ndim == 2 else 1)
    w = check_wrench(w, "w")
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
    that of `capacity_margin` for `disturbances` (None: forces in any direction). `t_min`,
    `t_max`: one value each, or one per cable of `geometry` (e.g. `robot.t_min`, `robot.t_max`).
    """
    t_min, t_max = check_tension_limits(t_min, t_max, geometry.num_cables)
    w = check_wrench(wrench)
    p = check_positions(geometry, position)
    if len(p) != 1:
        raise InputError(f"position: must be one (x, y, z) point; got {len(p)} (use feasible_map)")
    J = geometry.jacobian(p[0])
    sol = shared_lp(geometry.num_cables, t_min, t_max, margin_cap).solve(J, w)
    feasible = sol.margin >= 0.0
    tensions = sol.tensions if feasible else None
    residual = float(np.linalg.norm(J @ tensions - w)) if feasible else float("nan")
    return Feasibility(bool(feasible), sol.margin, tensions, None if feasible else sol.dual,
                       capacity_margin(J, w, t_min, t_max, disturbances), residual)
