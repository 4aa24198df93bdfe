"""Plots of the sagging cables (`c4drake.studies.sag`), written atomically."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from c4drake.plots.workspace import save_figure  # noqa: E402


def plot_profiles(geometry, position, equilibria, path, n=200):
    """Each cable in its own vertical plane (horizontal distance from the end-effector against
    height): the straight chord and, per rope, the catenary of the sagging equilibrium.
    `equilibria` maps a rope label to a `SaggingEquilibrium` at `position`."""
    p = np.asarray(position, dtype=float)
    start, end = geometry.attachment_points(p), geometry.anchor_points()
    m = len(start)
    cols = 4
    fig, axes = plt.subplots((m + cols - 1) // cols, cols, figsize=(13, 2.6 * ((m + 3) // 4)),
                             layout="constrained", squeeze=False)
    d = end - start
    span = np.hypot(d[:, 0], d[:, 1])
    names = geometry.cable_names
    for k, ax in enumerate(axes.flat):
        if k >= m:
            ax.axis("off")
            continue
        ax.plot([0, span[k]], [start[k, 2], end[k, 2]], "k--", lw=0.8, label="chord (massless)")
        for label, e in equilibria.items():
            pts = e.catenary.points(n)[k]
            horizontal = np.hypot(*(pts[:, :2] - start[k, :2]).T)
            ax.plot(horizontal, pts[:, 2], lw=1.4,
                    label=f"{label}: {e.pulley_tensions[k]:.0f} N, sag {e.sag[k]:.2f} m")
        ax.set_title(f"{names[k]}", fontsize=9)
        ax.legend(fontsize=6)
        ax.grid(True, alpha=0.3)
    where = ", ".join(f"{v:g}" for v in np.round(p, 2))
    fig.suptitle(f"Cables at the sagging equilibrium, end-effector at ({where}) m "
                 "(horizontal distance from the attachment, m, against height, m)")
    return save_figure(fig, path)


def plot_circle(angles_deg, series, path, ylabel):
    """Quantities along the paper's circle: `series` maps a label to values per angle."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, values in series.items():
        ax.plot(angles_deg, values, label=label)
    ax.set_xlabel("angle on the circle (deg)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def plot_feasible_maps(maps, path):
    """One panel per rope: where the massless QP holds the end-effector (light) and where the
    sagging cables do too (dark), over the grid of `SagMap`s in `maps` (label → map)."""
    n = len(maps)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.4), squeeze=False, layout="constrained")
    for ax, (label, m) in zip(axes[0], maps.items()):
        code = m.massless_feasible.astype(float) + m.feasible.astype(float)
        ax.pcolormesh(m.grid.u, m.grid.v, code, cmap="Greens", vmin=0, vmax=2, shading="nearest")
        ax.set_title(f"{label}\nmassless {m.massless_feasible.mean():.0%}, "
                     f"sagging {m.feasible.mean():.0%}", fontsize=9)
        ax.set_xlabel(m.grid.u_label)
        ax.set_ylabel(m.grid.v_label)
    fig.suptitle(f"Wrench-feasible workspace, {next(iter(maps.values())).grid.title}: massless "
                 "only (light), also with sag (dark)")
    return save_figure(fig, path)
