"""Figures of the tension study (`c4drake.paper.statics_report`): tensions along the circle or
a scenario's path per method, and the uniform null vector against height. Titles give the
conditions (the path, the lower pulleys, the bounds, the method's parameters); legends sit
beside the axes, never on the peaks."""

from __future__ import annotations

import numpy as np

from c4drake.plots.layout import data_limits, figure, legend_beside, wrap

#: What each method is, for the title (a method without one is titled by its name).
TITLES = {
    "particular": "Particular solution J⁺w (eq. 6–7, paper fig. 5)",
    "homogeneous": "Particular + homogeneous, h = c·1 (eq. 6, paper fig. 6)",
    "nnls": "lsqnonneg / NNLS (section 2.2.2, paper fig. 7)",
    "specified_values": "Specified lower tensions (eq. 8, section 2.2.3)",
    "qp": "Bounded QP (c4drake's allocator)",
    "p_norm": "p-norm min ‖T‖_p, p = 2 (Gosselin and Grenier 2011)",
}

#: The methods whose tensions are bounded by [t_min, t_max] (the others by [0, ∞)).
UNBOUNDED = ("particular", "homogeneous", "nnls", "specified_values")


def path_text(positions) -> str:
    """The path of `positions` (N, 3): a horizontal circle's centre and radius, else its
    extent."""
    p = np.asarray(positions, dtype=float)
    centre = p.mean(axis=0)
    r = np.hypot(*(p[:, :2] - centre[:2]).T)
    if np.ptp(p[:, 2]) < 1e-9 and np.ptp(r) < 1e-6 * max(r.max(), 1.0):
        c = np.round(centre, 6) + 0.0
        return f"circle centre ({c[0]:g}, {c[1]:g}, {c[2]:g}) m, R = {r.mean():.4g} m"
    return f"{len(p)} poses, z = {p[:, 2].min():.3g}–{p[:, 2].max():.3g} m"


def conditions(study, method, where="") -> str:
    """The conditions of `method`'s tensions in a circle or path study."""
    bounds = ("tensions unbounded (may go negative)" if method in UNBOUNDED
              else f"{np.min(study.t_min):g} N ≤ T ≤ {np.max(study.t_max):g} N")
    extra = {"homogeneous": f", c = {study.null_vector:.4g} N",
             "specified_values": f", lower cables at {study.lower_tension:g} N"}.get(method, "")
    return f"{where or path_text(study.positions)}; {bounds}{extra}"


def circle_tensions_figure(study, method: str, names, xlabel="circle angle θ (deg)", where=""):
    """Tensions against the circle angle (or a path's phase, `xlabel`) for one method; the
    bounds dotted; `where`: the robot and the path (default: the path of the study's poses)."""
    fig = figure(9.0, 4.8)
    ax = fig.add_subplot()
    deg = np.rad2deg(study.theta)
    T = study.tensions[method]
    for k, name in enumerate(names):
        ax.plot(deg, T[:, k], lw=1.2, ls="-" if k < 8 else "--", label=f"t{name}")
    ax.axhline(0.0, color="k", lw=0.8)
    if method not in UNBOUNDED:
        for name, limits in (("t_min", study.t_min), ("t_max", study.t_max)):
            for limit in np.unique(np.ravel(limits)):
                if np.isfinite(limit) and limit <= 1.5 * np.nanmax(T):
                    ax.axhline(limit, color="0.3", lw=0.8, ls=":" if name == "t_min" else "-.",
                               label=f"{name} = {limit:g} N")
    limits = data_limits(np.r_[T.ravel(), 0.0])
    if limits is not None:
        ax.set_ylim(limits)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("cable tension (N)")
    ax.set_xlim(deg.min(), deg.max() if deg.max() > deg.min() else deg.min() + 1.0)
    ax.set_title(wrap(f"{TITLES.get(method, method)}\n{conditions(study, method, where)}", 7.0,
                      10), fontsize=10)
    legend_beside(ax, ncols=1 if len(names) <= 12 else 2)
    ax.grid(alpha=0.3)
    return fig


def height_study_figure(study):
    """The uniform null-space vector interval [c_min, c_max] against height (section 2.2.1),
    at the frame centre and on the R = 15 m circle, the paper's 500 N at z = 46 m dotted."""
    fig = figure(8.5, 4.6)
    ax = fig.add_subplot()
    ax.plot(study.z, study.centre_c_min, "o-", label="c_min, frame centre")
    ax.plot(study.z, study.circle_c_min, "s-", label="c_min, R = 15 m circle")
    if study.t_max is not None:
        ax.plot(study.z, study.centre_c_max, "o--", label="c_max, frame centre")
        ax.plot(study.z, study.circle_c_max, "s--", label="c_max, R = 15 m circle")
    ax.axhline(500.0, color="gray", lw=0.8, ls=":", label="paper: 500 N at z = 46 m")
    ax.set_xlabel("end-effector centre height z (m)")
    ax.set_ylabel("uniform null-space vector c (N)")
    ax.set_yscale("log")
    bounds = (f"{study.t_min:g} N ≤ T ≤ {study.t_max:g} N" if study.t_max is not None
              else f"T ≥ {study.t_min:g} N")
    ax.set_title(f"uniform null vector c·1 (eq. 6), lower pulleys at h = "
                 f"{study.lower_pulley_height:g} m (section 2.2.1); {bounds}", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    legend_beside(ax)
    return fig
