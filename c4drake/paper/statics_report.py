"""The paper's tension study (section 2.2) as data: every method along the circle, and the height limit."""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.geometry import C4Geometry
from c4drake.statics import PAPER_MASS, required_wrench
from c4drake.tensions import (METHODS, SpecifiedValues, get_method, method_class,
                              min_uniform_null_vector)

#: Figure titles (a method without one is titled by its name).
TITLES = {
    "particular": "Particular solution J⁺w (eq. 6–7, paper fig. 5)",
    "homogeneous": "Particular + homogeneous, h = c·1 (eq. 6, paper fig. 6)",
    "nnls": "lsqnonneg / NNLS (section 2.2.2, paper fig. 7)",
    "specified_values": "Specified lower tensions (eq. 8, section 2.2.3)",
    "qp": "Bounded QP (c4drake's allocator)",
}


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
    """Every registered tension-distribution method (`c4drake.tensions.METHODS`) along the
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
    `theta`: the path parameter kept for the plots (default the sample index)."""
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
                         xlabel="circle angle θ (deg)"):
    """Tensions against the circle angle for one method (the paper's figures 5–7); a path
    study's against its `theta` (degrees of the run's phase, `xlabel`)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    deg = np.rad2deg(study.theta)
    T = study.tensions[method]
    for k, name in enumerate(names):
        ax.plot(deg, T[:, k], lw=1.2, ls="-" if k < 8 else "--", label=f"t{name}")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("cable tension (N)")
    ax.set_xlim(0, 360)
    ax.set_title(TITLES.get(method, method), fontsize=10)
    ax.legend(ncol=6, fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_height_study(study: HeightStudy):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(study.z, study.centre_c_min, "o-", label="c_min, frame centre")
    ax.plot(study.z, study.circle_c_min, "s-", label="c_min, R = 15 m circle")
    if study.t_max is not None:
        ax.plot(study.z, study.centre_c_max, "o--", label="c_max, frame centre")
        ax.plot(study.z, study.circle_c_max, "s--", label="c_max, R = 15 m circle")
    ax.axhline(500.0, color="gray", lw=0.8, ls=":", label="paper: 500 N at z = 46 m")
    ax.set_xlabel("end-effector centre height z (m)")
    ax.set_ylabel("uniform null-space vector c (N)")
    ax.set_yscale("log")
    ax.set_title(f"Lower pulleys at h = {study.lower_pulley_height:g} m (section 2.2.1)",
                 fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
