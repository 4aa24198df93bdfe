"""The paper's tension study (section 2.2) as data: every method along the circle, the height
limit, and the comparison of the tension methods (`compare_methods`)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from c4drake.errors import InputError
from c4drake.model.feasibility import FeasibilityLP, check_tension_limits
from c4drake.model.geometry import C4Geometry
from c4drake.model.ropes import ROPES
from c4drake.model.sagging import tension_imbalance
from c4drake.model.tensions import (METHODS, SpecifiedValues, get_method, method_class,
                                    min_uniform_null_vector)
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.plots.statics import TITLES, circle_tensions_figure, height_study_figure  # noqa: F401

def circle_poses(centre=(0.0, 0.0, 5.0), radius=15.0, step_deg=1.0):
    """Angles (rad) and centre positions on a horizontal circle (paper figure 4)."""
    theta = np.deg2rad(np.arange(0.0, 360.0, step_deg))
    c = np.asarray(centre, dtype=float)
    return theta, np.column_stack([c[0] + radius * np.cos(theta), c[1] + radius * np.sin(theta),
                                   np.full_like(theta, c[2])])


@dataclasses.dataclass
class CircleStudy:
    """Tensions (N × 12) per method along the circle, with the choices that produced them."""

    theta: np.ndarray
    positions: np.ndarray
    tensions: dict
    status: dict
    residual: dict
    null_vector: float
    lower_tension: float
    t_min: float
    t_max: float

    def negative_cables(self, method, names):
        return [n for n, t in zip(names, self.tensions[method].min(axis=0)) if t < 0]


def circle_study(geometry=None, mass=PAPER_MASS, centre=(0.0, 0.0, 5.0), radius=15.0,
                 step_deg=1.0, t_min=10.0, t_max=10_000.0, lower_tension=100.0) -> CircleStudy:
    """Every registered tension-distribution method (`c4drake.model.tensions.METHODS`) along the
    paper's circle (section 2.2).

    The homogeneous solution uses the smallest uniform null vector c·1 that keeps every tension
    ≥ t_min on the whole circle (the paper chose its vector by trial and error); the specified-values
    method sets t_5 … t_8 = `lower_tension`. The methods that enforce bounds (the QP) keep
    t_min ≤ T ≤ t_max; the others' status says where they go negative (bounds [0, ∞)).
    """
    geometry = geometry or C4Geometry()
    theta, P = circle_poses(centre, radius, step_deg)
    return path_study(geometry, P, required_wrench(mass), t_min, t_max, lower_tension,
                      theta=theta)


def path_study(geometry, positions, wrench, t_min=10.0, t_max=10_000.0, lower_tension=100.0,
               num_upper=SpecifiedValues.NUM_UPPER, theta=None) -> CircleStudy:
    """Every registered tension-distribution method at each of N level `positions` (N, 3) for
    `wrench` (J T = w, eq. 3), as `circle_study` does along the paper's circle: any robot's
    geometry, its specified-values method with the first `num_upper` cables free (eq. 8).
    `t_min`, `t_max`: one value or one per cable. `theta`: the path parameter kept for the plots
    (default the sample index)."""
    P = np.asarray(positions, dtype=float)
    Js = geometry.jacobians(P)
    uniform = min_uniform_null_vector(geometry, P, wrench, t_min=t_min, t_max=t_max)
    c = uniform.c_min if uniform.exists else np.nan
    options = {"homogeneous": dict(null_vector=c),
               "specified_values": dict(lower_tensions=lower_tension, num_upper=num_upper)}
    tensions, status, residual = {}, {}, {}
    for name in METHODS:
        if name == "homogeneous" and not uniform.exists:
            continue
        bounds = ((t_min, t_max) if method_class(name).uses_bounds else (0.0, np.inf))
        method = get_method(name, t_min=bounds[0], t_max=bounds[1],
                            num_cables=geometry.num_cables, **options.get(name, {}))
        results = [method.solve(J, wrench) for J in Js]
        tensions[name] = np.array([r.tensions for r in results])
        status[name] = np.array([r.status for r in results])
        residual[name] = np.array([r.residual for r in results])
    theta = np.arange(len(P), dtype=float) if theta is None else theta
    return CircleStudy(theta, P, tensions, status, residual, c, lower_tension, t_min, t_max)


@dataclasses.dataclass
class HeightStudy:
    """The smallest (and largest) uniform null vector against centre height (section 2.2.1)."""

    z: np.ndarray
    lower_pulley_height: float
    centre_c_min: np.ndarray
    centre_c_max: np.ndarray
    circle_c_min: np.ndarray
    circle_c_max: np.ndarray
    t_min: float
    t_max: float | None


def height_study(geometry=None, mass=PAPER_MASS, lower_pulley_height=40.0,
                 z=np.arange(41.0, 49.51, 0.5), radius=15.0, step_deg=1.0, t_min=0.0,
                 t_max=10_000.0) -> HeightStudy:
    """The uniform null-space vector interval [c_min, c_max] at the frame centre and on a circle.

    NaN where no uniform vector keeps every tension in [t_min, t_max].
    """
    geometry = (geometry or C4Geometry()).with_lower_pulley_heights(lower_pulley_height)
    w = required_wrench(mass)
    rows = []
    for zi in np.asarray(z, dtype=float):
        _, P = circle_poses((0.0, 0.0, zi), radius, step_deg)
        for poses in (np.array([[0.0, 0.0, zi]]), P):
            u = min_uniform_null_vector(geometry, poses, w, t_min=t_min, t_max=t_max)
            rows.append((u.c_min, u.c_max) if u.exists else (np.nan, np.nan))
    rows = np.array(rows).reshape(len(z), 2, 2)
    return HeightStudy(np.asarray(z, dtype=float), lower_pulley_height, rows[:, 0, 0],
                       rows[:, 0, 1], rows[:, 1, 0], rows[:, 1, 1], t_min, t_max)


def plot_circle_tensions(study: CircleStudy, method: str, names,
                         xlabel="circle angle θ (deg)", where=""):
    """Tensions against the circle angle for one method (the paper's figures 5–7); a path
    study's against its `theta` (degrees of the run's phase, `xlabel`;
    `c4drake.plots.statics.circle_tensions_figure`)."""
    return circle_tensions_figure(study, method, names, xlabel, where)


def plot_height_study(study: HeightStudy):
    """`c4drake.plots.statics.height_study_figure`."""
    return height_study_figure(study)


#: Tensions within [t_min, t_max] to this × t_max count as within (`compare_methods`).
BOUND_RTOL = 1e-9
#: J T = w to this (N) counts as balanced (the issue's acceptance tolerance).
RESIDUAL_TOL = 1e-6
#: A change left after refining an interval of the circle to 2⁻³⁰ of its step larger than
#: this (N) is a jump: the tensions are discontinuous there.
JUMP_TOL = 1e-3


@dataclasses.dataclass
class MethodRow:
    """One method's figures in `compare_methods`.

    Successes are counted from the tensions, whatever the method's status says: J T = w to
    `RESIDUAL_TOL` and t_min ≤ T ≤ t_max to `BOUND_RTOL` × t_max. `peak` is the largest tension
    on the circle poses where it succeeds (NaN if none); `rate` the largest tension change
    between neighbouring circle poses per degree (N/deg, every pose); `jump` the largest change
    left after refining the candidate intervals (where the cables at a bound or the success
    change, and the three steepest) to 2⁻³⁰ of the step by bisection — `continuous` when it is
    ≤ `JUMP_TOL`, `jump_angle` where it is (deg); `time` the median wall-clock time of one `solve` on the circle (s);
    `cable_loss` the successes (of `loss_poses`) per lost cable; `sag_imbalance` the largest
    force its tensions leave unbalanced (N) at `sag_poses` circle poses when the cables are 8 mm
    steel catenaries instead of straight (`c4drake.model.sagging.tension_imbalance`; NaN where it
    returns a negative tension).
    """

    label: str
    circle_ok: int
    random_ok: int
    peak: float
    rate: float
    jump: float
    jump_angle: float
    continuous: bool
    time: float
    cable_loss: dict
    sag_imbalance: float = np.nan


@dataclasses.dataclass
class MethodComparison:
    """`compare_methods`: a row per method, the poses and the reference feasibility counts
    (poses where some tensions within the bounds balance w, by `FeasibilityLP`)."""

    rows: list
    theta: np.ndarray
    tensions: dict          # label → (N, m) along the circle
    num_random: int
    loss_poses: int
    feasible_circle: int
    feasible_random: int
    feasible_loss: dict     # lost cable → feasible poses of the circle with it lost
    t_min: float
    t_max: float
    step_deg: float

    def row(self, label) -> MethodRow:
        return next(r for r in self.rows if r.label == label)


def method_variants(t_min=10.0, t_max=10_000.0, num_cables=12, null_vector=None,
                    lower_tension=100.0, num_upper=8):
    """[(label, method)]: every registered method configured with [t_min, t_max] (p_norm as
    three rows, p = 1, 2, 4; homogeneous with h = `null_vector`·1, left out when None;
    specified_values with t5 … t8 = `lower_tension`)."""
    options = {"homogeneous": [("homogeneous", dict(null_vector=null_vector))],
               "specified_values": [("specified_values", dict(lower_tensions=lower_tension,
                                                              num_upper=num_upper))],
               "p_norm": [(f"p_norm (p = {p})", dict(p=p)) for p in (1, 2, 4)]}
    variants = []
    for name in METHODS:
        if name == "homogeneous" and null_vector is None:
            continue
        for label, extra in options.get(name, [(name, {})]):
            variants.append((label, get_method(name, t_min=t_min, t_max=t_max,
                                               num_cables=num_cables, **extra)))
    return variants


def random_poses(geometry, n, seed=19, margin=3.0):
    """n random centre positions inside the frame (`margin` m from its sides and top), above
    the lower pulleys by 1 m; seeded."""
    rng = np.random.default_rng(seed)
    half = 0.5 * geometry.frame_side - margin
    z_lo = max(geometry.lower_pulley_heights) + 1.0
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                            rng.uniform(z_lo, geometry.frame_height - margin, n)])


def _succeeds(J, w, T, t_min, t_max):
    tol = BOUND_RTOL * t_max
    return bool(np.linalg.norm(J @ T - w) <= RESIDUAL_TOL and np.all(T >= t_min - tol)
                and np.all(T <= t_max + tol))


def _pattern(J, w, result, t_min, t_max):
    """What may change where a method's tensions jump: success, the cables at t_min, t_max or
    ≤ 0, and the method's own active set."""
    T = result.tensions
    tol = 1e-6 * t_max
    active = () if result.active_set is None else tuple(np.asarray(result.active_set).tolist())
    return (_succeeds(J, w, T, t_min, t_max), tuple(T <= t_min + tol), tuple(T >= t_max - tol),
            tuple(T <= tol), active, result.status)


def _refined_jump(method, geometry, w, centre, radius, a, b, Ta, Tb, halvings=30):
    """(largest change, angle) across [a, b] (rad) after `halvings` bisections, each keeping
    the half whose ends differ more."""
    def tensions(angle):
        p = np.array([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle),
                      centre[2]])
        return method.solve(geometry.jacobian(p, np.eye(3)), w).tensions

    for _ in range(halvings):
        mid = 0.5 * (a + b)
        Tm = tensions(mid)
        if np.abs(Tm - Ta).max() >= np.abs(Tb - Tm).max():
            b, Tb = mid, Tm
        else:
            a, Ta = mid, Tm
    return float(np.abs(Tb - Ta).max()), 0.5 * (a + b)


def compare_methods(geometry=None, mass=PAPER_MASS, centre=(0.0, 0.0, 5.0), radius=15.0,
                    step_deg=1.0, num_random=200, t_min=10.0, t_max=10_000.0,
                    lower_tension=100.0, lost=("1a", "5"), loss_step_deg=10.0,
                    seed=19, sag_step_deg=30.0) -> MethodComparison:
    """Every registered tension method (`method_variants`) along the paper's circle (centre
    (0, 0, 5) m, R = 15 m, `step_deg`), on `num_random` random centre positions
    (`random_poses`, R = I) and along the circle (every `loss_step_deg`) with each cable of
    `lost` broken — its column dropped from J (eq. 4), the method configured for m − 1
    cables, as `c4drake.studies.cable_loss` does — for the end-effector of `mass` (J T = w,
    eq. 3). The figures per method are `MethodRow`'s. The homogeneous solution takes the
    smallest uniform vector c·1 keeping every circle tension ≥ t_min (`circle_study`'s).
    `t_min`, `t_max`: one value each or one per cable (a lost cable's dropped with it).
    Times are wall-clock on this machine, to compare methods within one run only.
    """
    geometry = geometry or C4Geometry()
    m = geometry.num_cables
    t_min, t_max = check_tension_limits(t_min, t_max, m)
    theta, P = circle_poses(centre, radius, step_deg)
    w = required_wrench(mass)
    Js = geometry.jacobians(P)
    Jr = geometry.jacobians(random_poses(geometry, num_random, seed)) if num_random else []
    uniform = min_uniform_null_vector(geometry, P, w, t_min=t_min, t_max=t_max)
    c = uniform.c_min if uniform.exists else None
    names = list(geometry.cable_names)
    lost = list(lost)
    for name in lost:
        if name not in names:
            raise InputError(f"lost = {name!r}: must be cable names of the geometry "
                             f"({', '.join(names)})")
    _, P_loss = circle_poses(centre, radius, loss_step_deg)
    J_loss = geometry.jacobians(P_loss)
    keep = {name: np.arange(m) != names.index(name) for name in lost}
    limits = {name: tuple(v if np.ndim(v) == 0 else v[keep[name]] for v in (t_min, t_max))
              for name in lost}
    upper = len(names) - 4
    loss_variants = {name: dict(method_variants(*limits[name], m - 1, c, lower_tension,
                                                upper - (names.index(name) < upper)))
                     for name in lost}

    def feasible(Jset, num_cables, bounds=(t_min, t_max)):
        lp = FeasibilityLP(num_cables, *bounds)
        return int(sum(lp.solve(J, w).margin >= 0.0 for J in Jset))


    rope = ROPES["steel_6x19_iwrc_8mm"].catenary()
    every = max(1, int(round(sag_step_deg / step_deg))) if sag_step_deg else 0
    sag_poses = list(range(0, len(P), every)) if every else []
    rows, tensions = [], {}
    for label, method in method_variants(t_min, t_max, m, c, lower_tension, upper):
        results, times = [], []
        for J in Js:
            start = time.perf_counter()
            results.append(method.solve(J, w))
            times.append(time.perf_counter() - start)
        T = np.array([r.tensions for r in results])
        ok = [_succeeds(J, w, r.tensions, t_min, t_max) for J, r in zip(Js, results)]
        change = np.abs(np.roll(T, -1, axis=0) - T).max(axis=1)  # pose i to i + 1 (wrapping)
        patterns = [_pattern(J, w, r, t_min, t_max) for J, r in zip(Js, results)]
        candidates = {i for i in range(len(Js)) if patterns[i] != patterns[(i + 1) % len(Js)]}
        candidates |= set(np.argsort(change)[-3:].tolist())
        jump, jump_angle = 0.0, np.nan
        for i in sorted(candidates):
            j = (i + 1) % len(Js)
            size, angle = _refined_jump(method, geometry, w, centre, radius, theta[i],
                                        theta[i] + np.deg2rad(step_deg), T[i], T[j])
            if size > jump:
                jump, jump_angle = size, float(np.rad2deg(angle) % 360.0)
        random_ok = sum(_succeeds(J, w, method.solve(J, w).tensions, t_min, t_max)
                        for J in Jr)
        loss = {}
        for name in lost:
            reduced = loss_variants[name][label]
            loss[name] = sum(_succeeds(Jk, w, reduced.solve(Jk, w).tensions, *limits[name])
                             for Jk in J_loss[:, :, keep[name]])
        peak = float(T[ok].max()) if any(ok) else np.nan
        sagging = [np.linalg.norm(tension_imbalance(geometry, P[i], rope, T[i], w)[:3])
                   if np.all(T[i] >= 0.0) else np.nan for i in sag_poses]
        rows.append(MethodRow(label, int(sum(ok)), int(random_ok), peak,
                              float(change.max() / step_deg), jump, jump_angle,
                              jump <= JUMP_TOL, float(np.median(times)), loss,
                              float(np.max(sagging)) if sag_poses else np.nan))
        tensions[label] = T
    return MethodComparison(rows, theta, tensions, len(Jr), len(P_loss), feasible(Js, m),
                            feasible(Jr, m),
                            {name: feasible(J_loss[:, :, keep[name]], m - 1, limits[name])
                             for name in lost},
                            t_min, t_max, step_deg)


def plot_method_tensions(comparison: MethodComparison, labels, names):
    """Tensions against the circle angle, one panel per method of `labels`, the bounds dashed."""
    import matplotlib.pyplot as plt

    cols = 3
    rows = -(-len(labels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(12, 2.8 * rows), sharex=True, squeeze=False)
    deg = np.rad2deg(comparison.theta)
    for ax, label in zip(axes.flat, labels):
        T = comparison.tensions[label]
        for k, name in enumerate(names):
            ax.plot(deg, T[:, k], lw=1.0, ls="-" if k < 8 else "--", label=f"t{name}")
        for limit in np.unique(comparison.t_min):
            ax.axhline(limit, color="k", lw=0.6, ls=":")
        ax.set_title(label, fontsize=9)
        ax.set_xlim(0, 360)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(labels):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("circle angle θ (deg)")
    for ax in axes[:, 0]:
        ax.set_ylabel("tension (N)")
    axes.flat[0].legend(ncol=4, fontsize=6, loc="best")
    fig.tight_layout()
    return fig
