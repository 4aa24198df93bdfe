"""Plots of the wrench-feasible workspace (`c4drake.studies.workspace`), written atomically."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import SymLogNorm  # noqa: E402
import numpy as np  # noqa: E402

from c4drake.io import save_figure as _save  # noqa: E402
from c4drake.model.tensions import limit_text  # noqa: E402


def save_figure(fig, path):
    """Written atomically (`c4drake.io`: a temporary file beside it, then os.replace)."""
    return _save(fig, path, dpi=120, bbox_inches="tight")


def _heights_label(h):
    h = np.asarray(h)
    return f"h = {h[0]:g} m" if np.all(h == h[0]) else "h = " + ", ".join(f"{v:g}" for v in h)


def plot_map(wmap, path, quantity="tension_margin"):
    """One panel per lower-pulley setting: the margin (N, symmetric log scale) over the grid.

    The boundary of the feasible region is outlined in black.
    """
    values = getattr(wmap, quantity)
    g = wmap.grid
    n = len(wmap.pulley_heights)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 0.8, 4.2), squeeze=False,
                             layout="constrained")
    finite = values[np.isfinite(values)]
    vmax = max(float(np.max(np.abs(finite), initial=1.0)), 10.0)
    norm = SymLogNorm(linthresh=10.0, vmin=-vmax, vmax=vmax)
    image = None
    for ax, h, v, feasible in zip(axes[0], wmap.pulley_heights, values, wmap.feasible):
        image = ax.pcolormesh(g.u, g.v, np.clip(v, -vmax, vmax), cmap="RdYlGn", norm=norm,
                              shading="nearest")
        if 0 < feasible.sum() < feasible.size:
            ax.contour(g.u, g.v, feasible.astype(float), levels=[0.5], colors="k", linewidths=1.0)
        ax.set_title(f"{_heights_label(h)}: feasible {feasible.mean():.1%}")
        ax.set_xlabel(g.u_label)
        ax.set_ylabel(g.v_label)
        ax.set_aspect("equal")
    label = {"tension_margin": "tension margin s* (N)",
             "capacity_margin": "force capacity margin ρ (N)"}[quantity]
    t_max = "∞" if np.all(np.isinf(wmap.t_max)) else f"{limit_text(wmap.t_max)} N"
    per_cable = " per cable" if np.ndim(wmap.t_min) or np.ndim(wmap.t_max) else ""
    fig.suptitle(f"Wrench-feasible workspace, {g.title}, {limit_text(wmap.t_min)} N ≤ T ≤ "
                 f"{t_max}{per_cable}")
    fig.colorbar(image, ax=axes[0].tolist(), label=label, shrink=0.9)
    return save_figure(fig, path)


def _legend_beside(ax):
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8)


def plot_height_limits(pulley_heights, limits, path, conditions=""):
    """The feasible centre heights above each point against the lower-pulley height: each
    feasible interval a bar, one colour per curve, side by side at each h.

    `limits` maps a curve label to a list of `HeightLimits`, one per entry of `pulley_heights`.
    The ends of the search range (`HeightLimits.z_range`) are dotted: a bar reaching one is not
    limited there. `conditions` (tension limits, load) goes in the title.
    """
    fig, ax = plt.subplots(figsize=(8.0, 4.8), layout="constrained")
    h = np.asarray(pulley_heights, dtype=float)
    step = float(np.min(np.diff(np.unique(h)))) if len(np.unique(h)) > 1 else 10.0
    width = 0.7 * step / max(1, len(limits))
    ends, unlimited = set(), 0
    for k, (label, rows) in enumerate(limits.items()):
        x = h + (k - 0.5 * (len(limits) - 1)) * width
        named = False
        for xi, r in zip(x, rows):
            ends.update((round(r.z_range[0], 6), round(r.z_range[1], 6)))
            for lo, hi in r.intervals:
                ax.bar(xi, hi - lo, 0.9 * width, bottom=lo, color=f"C{k}",
                       label=None if named else label)
                named = True
            whole = len(r.intervals) == 1 and np.allclose(r.intervals[0], r.z_range, atol=1e-6)
            unlimited += int(whole)
    for k, z in enumerate(sorted(ends)):
        ax.axhline(z, color="0.4", ls=":", lw=0.8,
                   label="ends of the search range" if k == 0 else None)
    ax.set_xticks(np.unique(h))
    ax.set_xlabel("lower-pulley height h (m)")
    ax.set_ylabel("feasible centre height z (m)")
    total = sum(len(rows) for rows in limits.values())
    note = (f"; {unlimited} of {total} feasible over the whole search range (no limit)"
            if unlimited else "")
    ax.set_title("feasible centre heights above each point (bars) against the lower-pulley "
                 "height" + (f"\n{conditions}" if conditions else "") + note, fontsize=10,
                 wrap=True)
    ax.grid(True, axis="y", alpha=0.3)
    _legend_beside(ax)
    return save_figure(fig, path)


def plot_null_vector_study(study, labels, path, conditions=""):
    """The smallest (and largest) uniform null-space vector c of eq. 6 against z, per path;
    `conditions` (the lower pulleys' height, the tension limits) goes in the title."""
    fig, ax = plt.subplots(figsize=(8.0, 4.6), layout="constrained")
    for label, lo, hi, ok in zip(labels, study.c_min, study.c_max, study.exists):
        line, = ax.plot(study.z, np.where(ok, lo, np.nan), "-o", ms=3, label=f"{label}: smallest c")
        if np.any(np.isfinite(hi)):
            ax.plot(study.z, np.where(ok, hi, np.nan), "--", color=line.get_color(),
                    label=f"{label}: largest c (t_max)")
    ax.set_xlabel("end-effector centre height z (m)")
    ax.set_ylabel("uniform null-space vector c (N)")
    ax.set_yscale("log")
    ax.set_title("uniform null-space vector c·1 (eq. 6) against height"
                 + (f"\n{conditions}" if conditions else ""), fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    _legend_beside(ax)
    return save_figure(fig, path)


def plot_pulley_height_range(result, path, title=""):
    """Worst margin over the layer outline against the lower-pulley height; accepted h shaded."""
    fig, ax = plt.subplots(figsize=(8.0, 4.5), layout="constrained")
    ax.plot(result.heights, result.worst_margin, "-", color="k", lw=1.2,
            label="worst margin over the outline")
    for k, (lo, hi) in enumerate(result.intervals):
        ax.axvspan(lo, hi, color="tab:green", alpha=0.2, label="h accepted" if k == 0 else None)
    ax.axhline(result.margin, color="tab:red", lw=1, ls="--", label=f"required {result.margin:g} N")
    ax.set_xlabel("lower-pulley height h (m)")
    ax.set_ylabel(f"worst {result.kind} margin over the outline (N)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend_beside(ax)
    return save_figure(fig, path)


def plot_margin_panels(grid, panels, t_min, t_max, path):
    """One panel per (title, tension margin over `grid`) of a generic robot's map (N, symmetric
    log scale), the feasible region's boundary outlined in black; `t_min`, `t_max` one value or
    one per cable, in the title (None: panels with different limits, named in their titles)."""
    n = len(panels)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 0.8, 4.2), squeeze=False,
                             layout="constrained")
    finite = np.concatenate([v[np.isfinite(v)] for _, v in panels])
    vmax = max(float(np.max(np.abs(finite), initial=1.0)), 10.0)
    norm = SymLogNorm(linthresh=10.0, vmin=-vmax, vmax=vmax)
    image = None
    for ax, (title, v) in zip(axes[0], panels):
        feasible = v >= 0.0
        image = ax.pcolormesh(grid.u, grid.v, np.clip(v, -vmax, vmax), cmap="RdYlGn", norm=norm,
                              shading="nearest")
        if 0 < feasible.sum() < feasible.size:
            ax.contour(grid.u, grid.v, feasible.astype(float), levels=[0.5], colors="k",
                       linewidths=1.0)
        ax.set_title(f"{title}: feasible {feasible.mean():.1%}", fontsize="medium")
        ax.set_xlabel(grid.u_label)
        ax.set_ylabel(grid.v_label)
        ax.set_aspect("equal")
    limits = ""
    if t_min is not None:
        per_cable = " (per cable)" if np.ptp(t_min) > 0 or np.ptp(t_max) > 0 else ""
        limits = f", {limit_text(t_min)} N ≤ T ≤ {limit_text(t_max)} N{per_cable}"
    fig.suptitle(f"Wrench-feasible workspace, {grid.title}{limits}")
    fig.colorbar(image, ax=axes[0].tolist(), label="tension margin s* (N)", shrink=0.9)
    return save_figure(fig, path)


def plot_tilt_map(grid, tilts_deg, max_tilt_deg, path):
    """The largest feasible tilt (degrees) over `grid`; grey where even the level pose fails."""
    fig, ax = plt.subplots(figsize=(5.6, 4.6), layout="constrained")
    shown = np.ma.masked_less(tilts_deg, 0.0)
    ax.set_facecolor("0.8")
    image = ax.pcolormesh(grid.u, grid.v, shown, cmap="viridis", vmin=0.0, vmax=max_tilt_deg,
                          shading="nearest")
    ax.set(xlabel=grid.u_label, ylabel=grid.v_label, aspect="equal",
           title=f"largest feasible tilt, {grid.title} (grey: not even level)")
    fig.colorbar(image, ax=ax, label=f"tilt (degrees, searched up to {max_tilt_deg:g})")
    return save_figure(fig, path)


def plot_interference(grid, pulley_heights, distances, clearance, path, conditions=""):
    """One panel per lower-pulley setting: the least distance between two cables or a cable and a
    tower (m) over `grid` (`distances` (n_heights, n_v, n_u)), the interference-free region (at
    least `clearance` m) outlined in black, its share in each panel's title; `conditions` (the
    cables' model) in the figure's."""
    n = len(pulley_heights)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n + 0.8, 4.6), squeeze=False,
                             layout="constrained")
    values = np.asarray(distances, dtype=float)
    finite = values[np.isfinite(values)]
    vmax = max(float(np.max(finite, initial=0.0)), 2.0 * clearance, 1e-3)
    image = None
    for ax, h, v in zip(axes[0], pulley_heights, values):
        free = v >= clearance
        image = ax.pcolormesh(grid.u, grid.v, np.minimum(v, vmax), cmap="viridis", vmin=0.0,
                              vmax=vmax, shading="nearest")
        if 0 < free.sum() < free.size:
            ax.contour(grid.u, grid.v, free.astype(float), levels=[0.5], colors="k",
                       linewidths=1.0)
        least = float(np.min(v)) if np.isfinite(v).any() else np.inf
        ax.set_title(f"{_heights_label(np.atleast_1d(h))}: free {free.mean():.1%}, least "
                     f"{least:.3g} m",
                     fontsize="medium")
        ax.set_xlabel(grid.u_label)
        ax.set_ylabel(grid.v_label)
        ax.set_aspect("equal")
    fig.suptitle(f"Cable interference, {grid.title}: free where every cable is ≥ {clearance:g} m "
                 "from the others and the towers (black line)"
                 + (f"\n{conditions}" if conditions else ""), fontsize="medium")
    fig.colorbar(image, ax=axes[0].tolist(), label="least cable–cable or cable–tower distance (m)",
                 shrink=0.9)
    return save_figure(fig, path)
