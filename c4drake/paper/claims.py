"""The paper's numbered claims of sections 2.2 and 3.2, measured with c4drake.

One source of truth for the "paper versus c4drake" tables of notebooks 01 and 02 (the README sums
up their verdicts): `statics_study` (section 2.2: the circle of figure 4 and the h = 40 m height
limit) and `controller_study` (section 3.2: figures 9–13) run the library on the paper's cases and keep the
numbers; `statics_claims` and `controller_claims` turn them into `Claim` rows, each verdict
decided from the measured numbers; `markdown_table` prints the rows.

Nothing here is a new model: it calls `c4drake.model.tensions`, `c4drake.paper.statics_report`,
`c4drake.studies.workspace` and `c4drake.run.simulation`. `short_mode()` reads the environment variable
`C4DRAKE_NOTEBOOK_SHORT` (CI sets it: fewer points, shorter runs); `figure_dir()` says where the
figures go (`C4DRAKE_FIGURE_DIR`, else never over the committed full-mode figures in short mode).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import SimulatorConfig

from c4drake.control.control_law import ControllerGains
from c4drake.model.feasibility import FeasibilityLP
from c4drake.model.geometry import C4_CABLE_NAMES, CableRobotGeometry, C4Geometry
from c4drake.model.tensions import (min_uniform_null_vector, particular_solution,
                                    specified_values_solution)
from c4drake.model.trajectories import CircleTrajectory
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.paper.statics_report import circle_study, height_study
from c4drake.scenario import AllocatorConfig, ControllerConfig, PlantConfig, Scenario
from c4drake.run.simulation import simulate
from c4drake.studies.workspace import height_limit

#: The environment variable that switches the notebooks to their short (CI) mode.
SHORT_MODE_VARIABLE = "C4DRAKE_NOTEBOOK_SHORT"
#: The environment variable naming the folder the notebooks write their figures to.
FIGURE_DIR_VARIABLE = "C4DRAKE_FIGURE_DIR"
#: Short mode's figure folder, relative to the notebook's folder (git ignores results/).
SHORT_FIGURE_DIR = "results/short_mode_figures"
#: The paper's (lower-pulley height h, circle height z) pairs of section 3.2, m.
PAPER_HEIGHTS = ((0.0, 3.0), (15.0, 18.0), (30.0, 33.0))
#: The natural frequencies of section 3.2, rad/s.
PAPER_OMEGAS = (10.0, 50.0, 250.0)
#: Section 3.2's start (50/3, 0): 1.67 m outside the 15 m circle.
PAPER_START_X = 50.0 / 3.0
#: "Settled": the error norm stays below this (m), the paper's "centimetre level".
SETTLED = 0.01


def short_mode() -> bool:
    """True when `C4DRAKE_NOTEBOOK_SHORT` is set to anything but "", "0", "false" or "no"."""
    return os.environ.get(SHORT_MODE_VARIABLE, "").strip().lower() not in ("", "0", "false", "no")


def figure_dir(default="figures") -> Path:
    """Where the notebooks write their PNGs: `C4DRAKE_FIGURE_DIR` if set; else, in short mode,
    `SHORT_FIGURE_DIR`, so that a short run never overwrites the full-mode figures; else `default`
    (relative to the notebook's folder: notebooks/figures, the README's figures)."""
    chosen = os.environ.get(FIGURE_DIR_VARIABLE)
    if chosen:
        return Path(chosen)
    return Path(SHORT_FIGURE_DIR if short_mode() else default)


@dataclasses.dataclass
class Claim:
    """One numbered claim of the paper against c4drake's measurement."""

    key: str
    where: str
    claim: str
    paper: str
    ours: str
    verdict: str       # "reproduced" or "differs"
    why: str


def markdown_table(claims) -> str:
    """The claims as a markdown table (one row per claim)."""
    rows = ["| # | where | claim | paper | c4drake | verdict | why |",
            "|---|---|---|---|---|---|---|"]
    for c in claims:
        cells = [c.key, c.where, c.claim, c.paper, c.ours, f"**{c.verdict}**", c.why]
        rows.append("| " + " | ".join(s.replace("|", "\\|").replace("\n", " ") for s in cells)
                    + " |")
    return "\n".join(rows)


def _verdict(ok: bool) -> str:
    return "reproduced" if ok else "differs"


def _n(x, digits=1) -> str:
    """x to `digits` decimals, without a "-0.0" for round-off below zero."""
    return f"{round(float(x), digits) + 0.0:.{digits}f}"


# ---------------------------------------------------------------------------------------------
# Section 2.2: tension distribution on the circle of figure 4, and the height limit
# ---------------------------------------------------------------------------------------------

def uncrossed_geometry(geometry: C4Geometry) -> CableRobotGeometry:
    """The C4 robot with the crossing undone: upper cables to the top vertices of the cube,
    lower cables to the midpoints of its bottom edges (the same pulleys).

    The paper blames the crossed cables for the failure of eq. 8 (section 2.2.3); this variant
    tests that explanation.
    """
    b = geometry.body_points().copy()
    b[:, 2] *= -1.0
    return CableRobotGeometry(geometry.anchor_points(), b, geometry.cable_names)


def mirror_permutation(geometry, direction_xy) -> np.ndarray:
    """σ with cable σ[k] the mirror image of cable k in the vertical plane through the frame axis
    along `direction_xy` (anchors and attachment points both map), or a ValueError."""
    d = np.asarray(direction_xy, dtype=float)
    d = d / np.linalg.norm(d)
    M = np.eye(3)
    M[:2, :2] = 2.0 * np.outer(d, d) - np.eye(2)
    a, b = geometry.anchor_points(), geometry.body_points()
    sigma = []
    for k in range(geometry.num_cables):
        match = np.flatnonzero((np.abs(a - M @ a[k]).max(axis=1) < 1e-9)
                               & (np.abs(b - M @ b[k]).max(axis=1) < 1e-9))
        if len(match) != 1:
            raise ValueError(f"cable {geometry.cable_names[k]} has no mirror image along {d}")
        sigma.append(match[0])
    return np.array(sigma), M


def mirror_residual(geometry, positions, direction_xy, wrench) -> float:
    """max |T_k(P) − T_σ(k)(M P)| of the particular solution (eq. 6–7) over the positions:
    zero when the tensions are mirror images in that plane (section 2.2.1, figure 5)."""
    sigma, M = mirror_permutation(geometry, direction_xy)
    T = np.array([particular_solution(J, wrench).tensions for J in geometry.jacobians(positions)])
    Tm = np.array([particular_solution(J, wrench).tensions
                   for J in geometry.jacobians(positions @ M.T)])
    return float(np.abs(T - Tm[:, sigma]).max())


@dataclasses.dataclass
class StaticsStudy:
    """Section 2.2 measured: the circle study, the specified-values sweep and the height study."""

    circle: object                      # statics_report.CircleStudy (t_min = 0, t_max = 10 kN)
    rank: set
    particular_min: dict                # cable name -> smallest tension on the circle (N)
    axis_mirror_residual: float         # y → −y: t5(θ) = t8(−θ), ...
    diagonal_mirror_residual: float     # pair i's diagonal: t_ia(θ) = t_ib(2φ_i − θ)
    pair_direction_difference: float
    pair_tension_difference: float      # max |t_ia − t_ib| on the circle (N)
    upper_mean_tension: float
    null_vector: float                  # smallest uniform c (t_min = 0)
    homogeneous_range: tuple
    nnls_min: float
    nnls_residual: float
    nnls_slack_range: tuple             # fewest and most exactly-zero cables at a pose
    nnls_switches: int                  # steps at which the set of loaded cables changes
    nnls_max_step: float                # largest tension change between neighbouring poses (N)
    qp_max_step: float
    qp_range: tuple
    specified_values: np.ndarray        # the uniform t5 … t8 tried (N)
    specified_upper_min: np.ndarray     # smallest upper tension on the circle for each (N)
    specified_negative_fraction: np.ndarray
    specified_lp_margin: np.ndarray     # worst pose's best margin of T14 ≥ 0, t5 … t8 fixed (N)
    specified_lp_fraction: np.ndarray   # share of poses where some T14 ≥ 0 exists (LP)
    uncrossed_upper_min: np.ndarray     # eq. 8 on the uncrossed variant (N)
    height: object                      # statics_report.HeightStudy at h = 40 m
    z_at_500: float                     # centre height where the smallest c reaches 500 N
    height_limit_centre: tuple          # LP: feasible centre heights at h = 40 m (m)
    step_deg: float


def statics_study(step_deg=1.0, specified=(0.0, 10.0, 50.0, 100.0, 200.0, 500.0, 1000.0,
                                         2000.0, 5000.0), z_step=0.5) -> StaticsStudy:
    """Every section 2.2 number on the circle of figure 4 (centre (0, 0, 5), R = 15 m, h = 3 m)
    and at h = 40 m (section 2.2.1), with the paper's 1000 N end-effector and 10 kN limit."""
    g = C4Geometry()
    w = required_wrench(PAPER_MASS)
    study = circle_study(g, step_deg=step_deg, t_min=0.0, t_max=10_000.0)
    P = study.positions
    Js = g.jacobians(P)
    names = list(C4_CABLE_NAMES)
    Tp = study.tensions["particular"]
    pairs = [(names.index(f"{i}a"), names.index(f"{i}b")) for i in range(1, 5)]
    diagonals = [(1.0, 1.0), (-1.0, 1.0)]      # the other two diagonals are the same planes
    nnls, qp = study.tensions["nnls"], study.tensions["qp"]
    loaded = nnls > 0.0
    slack = (~loaded).sum(axis=1)

    specified = np.asarray(specified, dtype=float)
    lp8 = FeasibilityLP(8, 0.0, 10_000.0)
    crossed, fraction, lp_margin, lp_fraction, uncrossed = [], [], [], [], []
    Ju = uncrossed_geometry(g).jacobians(P)
    for c in specified:
        T14 = np.array([specified_values_solution(J, w, c).tensions[:8] for J in Js])
        crossed.append(T14.min())
        fraction.append(np.mean(T14.min(axis=1) < 0.0))
        margins = np.array([lp8.solve(J[:, :8], w - J[:, 8:] @ np.full(4, c)).margin
                            for J in Js])
        lp_margin.append(margins.min())
        lp_fraction.append(np.mean(margins >= 0.0))
        uncrossed.append(min(specified_values_solution(J, w, c).tensions[:8].min() for J in Ju))

    z = np.arange(41.0, 49.5 + 1e-9, z_step)
    height = height_study(z=z, step_deg=max(step_deg, 2.0), t_min=0.0, t_max=10_000.0)
    g40 = g.with_lower_pulley_heights(40.0)
    z_fine = np.linspace(45.0, 46.5, 61)
    c_fine = [min_uniform_null_vector(g40, [[0.0, 0.0, zi]], w).c_min for zi in z_fine]
    limits = height_limit(g40, (0.0, 0.0))
    return StaticsStudy(
        circle=study,
        rank={int(r) for r in np.linalg.matrix_rank(Js)},
        particular_min=dict(zip(names, Tp.min(axis=0).tolist())),
        axis_mirror_residual=mirror_residual(g, P, (1.0, 0.0), w),
        diagonal_mirror_residual=max(mirror_residual(g, P, d, w) for d in diagonals),
        pair_direction_difference=float(max(np.abs(Js[:, :3, a] - Js[:, :3, b]).max()
                                            for a, b in pairs)),
        pair_tension_difference=float(max(np.abs(Tp[:, a] - Tp[:, b]).max() for a, b in pairs)),
        upper_mean_tension=float(Tp[:, :8].mean()),
        null_vector=float(study.null_vector),
        homogeneous_range=(float(study.tensions["homogeneous"].min()),
                           float(study.tensions["homogeneous"].max())),
        nnls_min=float(nnls.min()),
        nnls_residual=float(study.residual["nnls"].max()),
        nnls_slack_range=(int(slack.min()), int(slack.max())),
        nnls_switches=int((loaded[1:] != loaded[:-1]).any(axis=1).sum()),
        nnls_max_step=float(np.abs(np.diff(nnls, axis=0)).max()),
        qp_max_step=float(np.abs(np.diff(qp, axis=0)).max()),
        qp_range=(float(qp.min()), float(qp.max())),
        specified_values=specified,
        specified_upper_min=np.array(crossed),
        specified_negative_fraction=np.array(fraction),
        specified_lp_margin=np.array(lp_margin),
        specified_lp_fraction=np.array(lp_fraction),
        uncrossed_upper_min=np.array(uncrossed),
        height=height,
        z_at_500=float(np.interp(500.0, c_fine, z_fine)),
        height_limit_centre=(limits.lowest, limits.highest),
        step_deg=float(step_deg),
    )


def statics_claims(s: StaticsStudy) -> list[Claim]:
    """The numbered claims of section 2.2, one row each."""
    pm = s.particular_min
    lower_min = min(pm[k] for k in ("5", "6", "7", "8"))
    upper_min = min(v for k, v in pm.items() if k[-1] in "ab")
    negative_lower = [k for k in ("5", "6", "7", "8") if pm[k] < 0]
    h = s.height
    i46 = int(np.argmin(np.abs(h.z - 46.0)))
    exists = np.isfinite(h.centre_c_min) & (h.centre_c_min <= h.centre_c_max)
    exists_circle = np.isfinite(h.circle_c_min) & (h.circle_c_min <= h.circle_c_max)
    top = h.z[-1]
    sv = s.specified_values
    feasible_fixed = sv[s.specified_lp_margin >= 0]
    n = len(s.circle.theta)
    return [
        Claim("S1", "2.2.1, eq. 3, 6", "6 equations, 12 unknown tensions: infinitely many "
              "solutions", "J is 6 × 12", f"rank J = {sorted(s.rank)} at all {n} poses: a "
              f"{12 - max(s.rank)}-dimensional null space", _verdict(s.rank == {6}),
              "J (eq. 4) has full row rank on the whole circle."),
        Claim("S2", "2.2.1, fig. 5", "The particular solution J⁺w has negative tensions",
              "some negative", f"min {min(pm.values()):.1f} N", _verdict(min(pm.values()) < 0),
              "Minimum-norm tensions ignore the sign constraint."),
        Claim("S3", "2.2.1, fig. 5", "Only the lower cables go negative; the upper ones never "
              "do (gravity loads them)", "lower only",
              f"lower min {lower_min:.1f} N (cables {', '.join(negative_lower)}); upper min "
              f"{upper_min:.1f} N", _verdict(lower_min < 0 <= upper_min),
              "The upper cables carry the weight; the lower ones only balance moments."),
        Claim("S4", "2.2.1, fig. 5", "t5 and t8, t6 and t7, t2a and t2b are mirror images "
              "(\"symmetrical about the vertical axis\")", "symmetric",
              f"t5(θ) = t8(−θ), t6(θ) = t7(−θ) to {s.axis_mirror_residual:.1e} N; "
              f"t2a(θ) = t2b(270° − θ) to {s.diagonal_mirror_residual:.1e} N",
              _verdict(max(s.axis_mirror_residual, s.diagonal_mirror_residual) < 1e-6),
              "Mirror symmetry of the frame in the x–z plane and in each diagonal plane. Every "
              "pair is a mirror pair, not only pair 2: t_ia(θ) = t_ib(2φ_i − θ)."),
        Claim("S5", "2.2.1, fig. 5", "t1a = t1b, t3a = t3b, t4a = t4b (\"identical\")",
              "identical", f"differ by up to {s.pair_tension_difference:.2f} N "
              f"({100 * s.pair_tension_difference / s.upper_mean_tension:.1f} % of the mean "
              "upper tension)", _verdict(s.pair_tension_difference < 1e-6),
              f"Both cables of a pair have the same direction (to "
              f"{s.pair_direction_difference:.0e}) but different moment arms, so a pair splits "
              "the moment: nearly, not exactly, equal — as the paper itself says in 2.1."),
        Claim("S6", "2.2.1, fig. 6", "A null-space vector {w} (eq. 6) makes every tension "
              "positive", "found by trial and error",
              f"smallest uniform {{w}} = c·1: c = {s.null_vector:.1f} N; tensions "
              f"{_n(s.homogeneous_range[0])} … {_n(s.homogeneous_range[1])} N",
              _verdict(s.homogeneous_range[0] >= -1e-9 and s.homogeneous_range[1] <= 10_000),
              "c from `min_uniform_null_vector`: the exact bound, no trial and error."),
        Claim("S7", "2.2.1", "At h = 40 m and z = 46 m the low limit of {w} is 500 N", "500 N",
              f"{h.centre_c_min[i46]:.0f} N at the frame centre ({h.circle_c_min[i46]:.0f} N on "
              f"the R = 15 m circle); 500 N at z = {s.z_at_500:.2f} m",
              _verdict(abs(h.centre_c_min[i46] - 500.0) <= 0.05 * 500.0),
              f"c_min rises steeply with z ({h.centre_c_min[i46 - 2]:.0f} N at "
              f"z = {h.z[i46 - 2]:g} m): the {100 * (h.centre_c_min[i46] / 500 - 1):.0f} % gap "
              f"is {46.0 - s.z_at_500:.2f} m of height, less than the cube's half-side. The "
              "spec measures z at the cube's centre; the paper does not say which point."),
        Claim("S8", "2.2.1", "Above that height no {w} keeps every tension positive", "none",
              f"a uniform {{w}} exists up to z = {h.z[exists].max():g} m (c_min "
              f"{h.centre_c_min[-1]:.0f} N ≤ c_max {h.centre_c_max[-1]:.0f} N at z = {top:g} m; "
              f"circle up to {h.z[exists_circle].max():g} m); the LP finds the centre feasible "
              f"for {s.height_limit_centre[0]:g} ≤ z ≤ {s.height_limit_centre[1]:g} m",
              _verdict(not exists[-1]),
              f"z = {top:g} m is the top of the reachable range (H − s/2). The limit is steep, "
              "not hard: c_min grows ×"
              f"{h.centre_c_min[-1] / h.centre_c_min[i46]:.0f} from 46 m to the top."),
        Claim("S9", "2.2.2, fig. 7", "lsqnonneg gives many negative tensions", "many negative",
              f"min {_n(s.nnls_min)} N; {s.nnls_slack_range[0]}–{s.nnls_slack_range[1]} "
              f"cables exactly 0 at each pose; residual ≤ {s.nnls_residual:.0e}",
              _verdict(s.nnls_min < 0),
              "lsqnonneg's constraint is T ≥ 0: it cannot return a negative tension. Its "
              "answer is a vertex with slack cables, which is its real defect."),
        Claim("S10", "2.2.2, fig. 7", "lsqnonneg's tensions are not smooth", "not smooth",
              f"the loaded set changes at {s.nnls_switches} of {n} steps; jumps up to "
              f"{s.nnls_max_step:.0f} N per {s.step_deg:g}° (QP: {s.qp_max_step:.1f} N)",
              _verdict(s.nnls_max_step > 10 * s.qp_max_step),
              "Lawson–Hanson returns a vertex; the vertex switches along the path."),
        Claim("S11", "2.2.3, eq. 8", "Specified t5 … t8: some upper tensions are still "
              "negative", "some portions",
              f"uniform t5 … t8 of {sv[0]:g} … {sv[-1]:g} N: the smallest upper tension is "
              f"{s.specified_upper_min.max():.1f} N at best; negative at "
              + (f"{100 * s.specified_negative_fraction.min():.0f} % of the poses for every value"
                 if np.ptp(s.specified_negative_fraction) == 0 else
                 f"{100 * s.specified_negative_fraction.min():.0f}–"
                 f"{100 * s.specified_negative_fraction.max():.0f} % of the poses"),
              _verdict(bool(np.all(s.specified_upper_min < 0))),
              "Reproduced, and stronger: negative at every pose for every value tried."),
        Claim("S12", "2.2.3", "Eq. 8 fails because of the crossed cables", "crossed cables",
              f"the uncrossed variant fails too (smallest upper tension "
              f"{s.uncrossed_upper_min.max():.1f} N at best); with t5 … t8 fixed at "
              f"{', '.join(f'{v:g}' for v in feasible_fixed) or 'no value'} N a T14 ≥ 0 exists "
              "at every pose (LP), yet eq. 8 returns a negative one",
              _verdict(bool(np.all(s.uncrossed_upper_min >= 0))),
              "J14 has a 2-D null space and eq. 8's pseudo-inverse takes the minimum-norm T14 "
              "whatever its sign; from "
              f"{sv[s.specified_lp_margin < 0].min():g} N some poses, from "
              f"{sv[s.specified_lp_fraction == 0].min():g} N every pose, have no T14 ≥ 0 at "
              "all: uniform lower tensions pull the end-effector down too hard."),
        Claim("S13", "2.2.3", "The particular & homogeneous approach is the one to use",
              "favoured", f"works (S6); the bounded QP gives {s.qp_range[0]:.1f} … "
              f"{s.qp_range[1]:.1f} N, smooth ({s.qp_max_step:.1f} N per step), no trial and "
              "error", _verdict(s.homogeneous_range[0] >= -1e-9),
              "The QP (`TensionQP`) enforces 0 ≤ T ≤ 10 kN at every pose directly."),
    ]


# ---------------------------------------------------------------------------------------------
# Section 3.2: computed-torque control on the circle (figures 9–13)
# ---------------------------------------------------------------------------------------------

def circle_scenario(h, z, omega_n, start="paper", ramp_time=0.0, duration=60.0,
                    t_max=10_000.0, accuracy=1e-4, period=0.0, log_period=0.01) -> Scenario:
    """Section 3.2's case: circle R = 15 m at height z about the frame axis, lower pulleys at h,
    ζ = 1, 1000 N end-effector, QP allocation with `saturation: scale`, one lap = 60 s.

    `start` "paper": at rest at (50/3, 0, z), 1.67 m outside the circle; "path": at rest on the
    circle (its start point). `ramp_time` > 0 blends the circle's speed in from rest.
    `t_max`: one value or one per cable (checked with the scenario).
    """
    if start not in ("paper", "path"):
        raise ValueError(f"start = {start!r}: must be 'paper' or 'path'")
    return Scenario(
        geometry=C4Geometry(lower_pulley_heights=[float(h)] * 4),
        plant=PlantConfig(mass=PAPER_MASS),
        trajectory=CircleTrajectory(center=[0.0, 0.0, float(z)], radius=15.0, period=60.0,
                                    ramp_time=float(ramp_time)),
        controller=ControllerConfig(omega_n=float(omega_n), zeta=1.0, period=float(period)),
        allocator=AllocatorConfig(t_min=0.0, t_max=float(t_max) if np.ndim(t_max) == 0 else
                                  [float(v) for v in t_max], saturation="scale"),
        simulator=SimulatorConfig(integration_scheme="runge_kutta3", accuracy=float(accuracy),
                                  max_step_size=0.1, use_error_control=True),
        duration=float(duration),
        initial_position=[PAPER_START_X, 0.0, float(z)] if start == "paper" else None,
        log_period=float(log_period))


def settling_time(result, threshold=SETTLED) -> float:
    """The first time after which the error norm stays below `threshold` (nan if never)."""
    e = np.linalg.norm(result.position_error(), axis=1)
    above = np.flatnonzero(e >= threshold)
    if len(above) == 0:
        return float(result.t[0])
    return float(result.t[above[-1] + 1]) if above[-1] + 1 < len(result.t) else float("nan")


def saturated_until(result) -> float:
    """The last logged time at which the allocation was infeasible (saturated), or 0."""
    infeasible = result.allocation_status == result.status_names.index("infeasible")
    return float(result.t[infeasible].max()) if np.any(infeasible) else 0.0


def sign_changes(x, floor) -> int:
    """How often x changes sign, ignoring |x| < floor (round-off around zero)."""
    s = np.sign(x[np.abs(x) >= floor])
    return int(np.sum(s[1:] != s[:-1]))


def linear_error(t, e0, de0, omega_n):
    """e(t) of ë + 2ω_n ė + ω_n² e = 0 (eq. 24–27 with ζ = 1): (e0 + (ė0 + ω_n e0) t) e^{−ω_n t}."""
    t = np.asarray(t, dtype=float)[:, None]
    return (e0 + (de0 + omega_n * e0) * t) * np.exp(-omega_n * t)


@dataclasses.dataclass
class ControllerStudy:
    """Section 3.2's simulations (`runs`, SimulationResults by name) and the numbers from them."""

    runs: dict
    duration: float
    high_gain_duration: float
    gains: dict                 # ω_n -> (k_p, k_v)
    start_velocity: float       # ė_y(0) = R 2π / period (m/s)
    start_force: dict           # run name -> |commanded force| at t = 0 (N)
    capacity_limit: float       # 12 × t_max (N), an upper bound on the cables' total pull

    def peak(self, name, axis=1) -> float:
        return float(np.abs(self.runs[name].position_error()[:, axis]).max())

    def steady(self, name) -> float:
        """Largest error norm over the last half of the run (m)."""
        r = self.runs[name]
        late = r.t >= r.t[0] + 0.5 * (r.t[-1] - r.t[0])
        return float(np.linalg.norm(r.position_error()[late], axis=1).max())

    def theory_peak_y(self, omega_n) -> float:
        """Peak of e_y(t) = ė₀ t e^{−ω_n t}: ė₀ / (e ω_n), at t = 1/ω_n."""
        return self.start_velocity / (np.e * omega_n)

    def height_spread(self, omega_n, t_from=0.0, kind="paper") -> float:
        """Largest difference of the error time series between the three heights (m)."""
        names = [run_name(kind, omega_n, h) for h, _ in PAPER_HEIGHTS]
        rs = [self.runs[n] for n in names if n in self.runs]
        if len(rs) < len(PAPER_HEIGHTS):
            return float("nan")
        k = min(len(r.t) for r in rs)
        keep = rs[0].t[:k] >= t_from
        e = [r.position_error()[:k][keep] for r in rs]
        return float(max(np.abs(x - e[0]).max() for x in e[1:]))


def run_name(kind, omega_n, h=0.0) -> str:
    return f"{kind}_w{omega_n:g}_h{h:g}"


def controller_study(duration=60.0, high_gain_duration=None, height_omegas=(50.0, 250.0),
                     ramp_time=5.0, loose_t_max=1e8, log_period=0.01) -> ControllerStudy:
    """Section 3.2's simulations with c4drake's closed loop (`c4drake.run.simulation.simulate`).

    - "paper": the paper's start at rest 1.67 m off the circle, ω_n = 10, 50, 250 at h = 0, and
      at the three heights for each ω_n in `height_omegas`; ω_n = 250 (saturated for long, a
      stiff run) lasts `high_gain_duration` (default `duration`);
    - "loose": the paper's start with t_max = `loose_t_max`: the unsaturated response (1 s at
      most, logged every 0.5 ms);
    - "path": on the circle at rest, the circle at full speed at once (a velocity step);
    - "ramp": on the circle, speed blended in over `ramp_time` (the fix), at the three heights
      for ω_n = 50 and at h = 0 for ω_n = 250; "ramp_acc6" the same at integrator accuracy 1e-6,
      "ramp_zoh" with a 100 Hz sampled controller (zero-order hold).
    """
    high = duration if high_gain_duration is None else high_gain_duration
    runs = {}

    def run(name, *args, **kwargs):
        runs[name] = simulate(circle_scenario(*args, log_period=log_period, **kwargs))

    for w in PAPER_OMEGAS:
        hs = PAPER_HEIGHTS if w in height_omegas else PAPER_HEIGHTS[:1]
        for h, z in hs:
            run(run_name("paper", w, h), h, z, w, duration=high if w >= 250 else duration)
    for w in (50.0, 250.0):
        # logged finely: the unsaturated e_y peaks at t = 1/ω_n (4 ms for ω_n = 250)
        runs[run_name("loose", w)] = simulate(circle_scenario(
            0.0, 3.0, w, duration=min(duration, 1.0), t_max=loose_t_max, log_period=5e-4))
        run(run_name("path", w), 0.0, 3.0, w, start="path", duration=min(duration, 5.0))
    for h, z in PAPER_HEIGHTS:
        run(run_name("ramp", 50.0, h), h, z, 50.0, start="path", ramp_time=ramp_time,
            duration=max(duration, 2 * ramp_time) / 2)
    run(run_name("ramp", 250.0), 0.0, 3.0, 250.0, start="path", ramp_time=ramp_time,
        duration=max(duration, 2 * ramp_time) / 2)
    run("ramp_acc6", 0.0, 3.0, 50.0, start="path", ramp_time=ramp_time, accuracy=1e-6,
        duration=2 * ramp_time)
    run("ramp_zoh", 0.0, 3.0, 50.0, start="path", ramp_time=ramp_time, period=0.01,
        duration=2 * ramp_time)
    runs["ramp_acc4"] = runs[run_name("ramp", 50.0)] if duration >= 4 * ramp_time else None
    if runs["ramp_acc4"] is None:
        run("ramp_acc4", 0.0, 3.0, 50.0, start="path", ramp_time=ramp_time,
            duration=2 * ramp_time)
    gains = {}
    for w in PAPER_OMEGAS:
        g = ControllerGains.from_natural_frequency(w, 1.0)
        gains[w] = (float(np.asarray(g.kp).reshape(-1)[0]), float(np.asarray(g.kv).reshape(-1)[0]))
    start_force = {name: float(np.linalg.norm(r.desired_wrench[0, :3]))
                   for name, r in runs.items()}
    return ControllerStudy(runs, float(duration), float(high), gains,
                           15.0 * 2.0 * np.pi / 60.0, start_force, 12 * 10_000.0)


def controller_claims(c: ControllerStudy) -> list[Claim]:
    """The numbered claims of section 3.2, one row each."""
    p10, p50, p250 = (run_name("paper", w) for w in PAPER_OMEGAS)
    l50, l250 = run_name("loose", 50.0), run_name("loose", 250.0)
    loose = c.runs[l50]
    e0 = np.array([15.0 - PAPER_START_X, 0.0, 0.0])
    de0 = np.array([0.0, c.start_velocity, 0.0])
    linear_gap = float(np.abs(loose.position_error() - linear_error(loose.t, e0, de0, 50.0)).max())
    floor = 1e-6
    overshoot_loose = sum(sign_changes(c.runs[n].position_error()[:, k], floor)
                          for n in (l50, l250) for k in (0, 1))
    overshoot_paper = sign_changes(c.runs[p50].position_error()[:, 0], floor)
    ts = {w: settling_time(c.runs[run_name("paper", w)]) for w in PAPER_OMEGAS}
    ts_loose50 = settling_time(loose)
    ratio_theory = c.theory_peak_y(10.0) / c.theory_peak_y(50.0)
    ratio_paper = c.peak(p10) / c.peak(p50)
    ramp = [c.runs[run_name("ramp", 50.0, h)] for h, _ in PAPER_HEIGHTS]
    ramp250 = c.runs[run_name("ramp", 250.0)]
    ramp_max_T = max(float(r.tensions.max()) for r in ramp + [ramp250])
    spread_ramp = c.height_spread(50.0, kind="ramp")
    sat = {h: saturated_until(c.runs[run_name("paper", 50.0, h)]) for h, _ in PAPER_HEIGHTS}
    after = max(sat.values()) + 1.0
    spread_after = c.height_spread(50.0, t_from=after)
    spread_start = c.height_spread(50.0)
    peaks_h = [c.peak(run_name("paper", 50.0, h)) for h, _ in PAPER_HEIGHTS]
    gain_text = "; ".join(f"ω_n = {w:g}: k_p = {kp:g}, k_v = {kv:g}"
                          for w, (kp, kv) in c.gains.items())
    expected = {10.0: (100, 20), 50.0: (2500, 100), 250.0: (62500, 500)}
    return [
        Claim("C1", "3.2, eq. 24–25", "Computed torque leaves a second-order error system "
              "s² + 2ζω_n s + ω_n² per axis", "second order",
              f"unsaturated run (t_max = {c.runs[l50].scenario.allocator.t_max:.0e} N) matches "
              f"the analytic e(t) to {linear_gap:.1e} m", _verdict(linear_gap < 1e-4),
              "The exact model cancels the dynamics (eq. 19–24)."),
        Claim("C2", "3.2, eq. 26–27", "Gains k_p = ω_n², k_v = 2ζω_n for ω_n = 10, 50, 250",
              "100/20, 2500/100, 62500/500", gain_text,
              _verdict(all(np.allclose(c.gains[w], v) for w, v in expected.items())),
              "The paper writes \"250 Hz\"; its gains are those of 250 rad/s."),
        Claim("C3", "3.2", "ζ = 1: no overshoot", "none",
              f"unsaturated: {overshoot_loose} sign changes of e_x, e_y; paper start, "
              f"saturated (ω_n = 50): e_x changes sign {overshoot_paper}×",
              _verdict(overshoot_loose == 0),
              "Holds in the linear regime; a saturated start is no longer the linear system."),
        Claim("C4", "3.2", "Low gains (ω_n = 10): large deflection in the first half period, "
              "long settling", "large for ~30 s",
              f"settled (|e| < {100 * SETTLED:g} cm) at t = {ts[10.0]:.2f} s of the 60 s lap; "
              f"peak e_y {1000 * c.peak(p10):.0f} mm", _verdict(ts[10.0] > 0.25 * 60.0),
              f"Critically damped: the error decays as e^(−ω_n t), time constant "
              f"{1 / 10.0:.1f} s."),
        Claim("C5", "3.2, fig. 9", "ω_n = 50: the path almost follows the desired one",
              "almost follows", f"settled at t = {ts[50.0]:.2f} s; steady error "
              f"{c.steady(p50):.1e} m", _verdict(np.isfinite(ts[50.0]) and ts[50.0] < 5.0), ""),
        Claim("C6", "3.2, fig. 10", "ω_n = 50: initial error in Y approaches 0.7 m", "~0.7 m",
              f"{1000 * c.peak(p50):.0f} mm (10 kN limit, saturated until "
              f"t = {saturated_until(c.runs[p50]):.2f} s); {1000 * c.peak(l50):.1f} mm "
              f"unsaturated (theory ė₀/(e ω_n) = {1000 * c.theory_peak_y(50.0):.1f} mm)",
              _verdict(abs(c.peak(p50) - 0.7) < 0.1),
              f"At t = 0 the command needs {c.start_force[p50] / 1e3:.0f} kN ≫ 12 × 10 kN: the "
              "start saturates; neither regime gives 0.7 m, and the linear one (the paper's "
              "pseudo-inverse, eq. 19, has no bound) gives ė₀/(e ω_n)."),
        Claim("C7", "3.2, fig. 10", "ω_n = 50 has ~10× less error than ω_n = 10", "~10×",
              f"peak e_y ratio {ratio_theory:.1f}× unsaturated; {ratio_paper:.2f}× from the "
              "paper's start", _verdict(abs(ratio_theory - 10.0) < 2.0),
              "In the linear regime the e_y peak ė₀/(e ω_n) scales as 1/ω_n: 50/10 = 5×."),
        Claim("C8", "3.2, fig. 10", "The settling time decreases significantly with the "
              "higher gains", "decreases",
              f"t_settle {ts[10.0]:.2f} s (ω_n = 10) vs {ts[50.0]:.2f} s (ω_n = 50; "
              f"{ts_loose50:.2f} s unsaturated)", _verdict(ts[50.0] < 0.8 * ts[10.0]),
              "Unsaturated it scales as 1/ω_n; from the paper's start the saturated phase "
              "sets it."),
        Claim("C9", "3.2, fig. 10", "Steady-state error within ±0.026 m (ω_n = 50)",
              "±2.6 cm", f"{c.steady(p50):.1e} m after the paper's start; with the ramp-in "
              f"{c.steady('ramp_acc4'):.1e} m at integrator accuracy 1e-4, "
              f"{c.steady('ramp_acc6'):.1e} m at 1e-6; 100 Hz hold: "
              f"{c.steady('ramp_zoh'):.1e} m", _verdict(0.005 < c.steady(p50) < 0.05),
              "The exact model with the feed-forward q̈_d has zero steady-state error: ours "
              "shrinks with the integrator tolerance. Sampling (100 Hz) or omitting q̈_d "
              f"(a_c/ω_n² = {15 * (2 * np.pi / 60) ** 2 / 2500 * 1e6:.0f} µm) does not reach "
              "2.6 cm; the paper's error source is not in its text."),
        Claim("C10", "3.2, fig. 11", "ω_n = 250: desired and actual paths look identical",
              "identical", f"from the paper's start: saturated until "
              f"t = {saturated_until(c.runs[p250]):.2f} s of {c.high_gain_duration:g} s, peak "
              f"e_y {c.peak(p250):.2f} m; with the ramp-in {c.peak(run_name('ramp', 250.0)):.1e} m",
              _verdict(c.peak(p250) < 0.05),
              f"The start command is {c.start_force[p250] / 1e6:.1f} MN; saturated high gains "
              "tumble through the transient."),
        Claim("C11", "3.2, fig. 12", "ω_n = 250: worst Y error about 2.5 cm", "2.5 cm",
              f"{1000 * c.peak(l250):.2f} mm unsaturated (theory "
              f"{1000 * c.theory_peak_y(250.0):.2f} mm); {c.peak(p250):.2f} m saturated",
              _verdict(abs(c.peak(l250) - 0.025) < 0.005 or abs(c.peak(p250) - 0.025) < 0.005),
              "ė₀/(e ω_n) with ė₀ = 1.57 m/s; with the 10 kN limit the start saturates."),
        Claim("C12", "3.2, fig. 11, 13; 4", "The same gains perform identically at (h, z) = "
              "(0, 3), (15, 18), (30, 33)", "essentially identical",
              f"unsaturated (ramp-in): same errors to {spread_ramp:.0e} m; from the paper's "
              f"start peak e_y {', '.join(f'{1000 * p:.0f}' for p in peaks_h)} mm (differ by "
              f"{1000 * (max(peaks_h) - min(peaks_h)):.0f} mm; the error time series by up to "
              f"{spread_start:.2f} m while saturated), the same to {spread_after:.0e} m after "
              f"t = {after:.1f} s",
              _verdict(spread_ramp < 1e-5),
              "Exact computed torque makes the error independent of J; only the saturation "
              "(the cables' capacity, which depends on h and z) tells the heights apart."),
        Claim("C13", "3.2 with 2.2's 10 kN", "(implicit) the simulated starts respect the "
              "10 kN tension limit", "not discussed",
              f"start commands {c.start_force[p10] / 1e3:.0f} kN (ω_n = 10), "
              f"{c.start_force[p50] / 1e3:.0f} kN (50), {c.start_force[p250] / 1e3:.0f} kN "
              f"(250); ramp-in from the path: max tension {ramp_max_T:.0f} N",
              _verdict(c.start_force[p50] <= c.capacity_limit),
              f"12 × 10 kN = {c.capacity_limit / 1e3:.0f} kN bounds the cables' pull. Start "
              f"on the path and ramp the speed in over {ramp[0].scenario.trajectory.ramp_time:g} s:"
              " no saturation."),
    ]
