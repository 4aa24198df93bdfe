"""Figures of the gain analysis (`c4drake.studies.linearization`, `c4drake.studies.gain_sweep`):
pole maps, stable regions, responses."""

from __future__ import annotations

import numpy as np

from c4drake.io import save_figure


def _figure(**kwargs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(**kwargs)


#: The paper's two high-gain designs, ω_n (rad/s), marked on the stability plots.
PAPER_OMEGA_N = (50.0, 250.0)


def _mark_paper_gains(ax, vertical):
    for omega in PAPER_OMEGA_N:
        (ax.axvline if vertical else ax.axhline)(omega, color="r", ls=":", lw=0.8)


def _finish(fig, ax, xlabel, ylabel, title, path, legend_size=8):
    """Labels, log grid and legend, then the figure saved to `path` (130 dpi)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=legend_size)
    return save_figure(fig, path, dpi=130)


def plot_pole_map(sweep, path, omega_index=None, zeta_index=0):
    """Closed-loop poles of every workspace point of a `GainSweep` for one (ω_n, ζ), coloured by
    the point's height; the unit circle (discrete) or the imaginary axis (continuous)."""
    fig, ax = _figure(figsize=(6.5, 5.5))
    i = len(sweep.omega_n) - 1 if omega_index is None else omega_index
    poles = sweep.poles[:, i, zeta_index]
    z = np.repeat(sweep.positions[:, 2], poles.shape[1])
    points = ax.scatter(poles.real.ravel(), poles.imag.ravel(), c=z, s=14, cmap="viridis")
    fig.colorbar(points, ax=ax, label="end-effector height z (m)")
    if sweep.discrete:
        t = np.linspace(0.0, 2 * np.pi, 400)
        ax.plot(np.cos(t), np.sin(t), "k--", lw=0.8, label="|z| = 1")
        ax.set_aspect("equal")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
    else:
        ax.axvline(0.0, color="k", ls="--", lw=0.8)
        ax.set_xlabel("Re s (1/s)")
        ax.set_ylabel("Im s (rad/s)")
    stable = sweep.stable[:, i, zeta_index].sum()
    sampling = f"Δt = {sweep.period * 1e3:g} ms" if sweep.discrete else "continuous"
    ax.set_title(f"closed-loop poles, ω_n = {sweep.omega_n[i]:g} rad/s, "
                 f"ζ = {sweep.zeta[zeta_index]:g}, {sampling}\n"
                 f"{stable} of {len(sweep.positions)} workspace points stable")
    ax.grid(alpha=0.3)
    return save_figure(fig, path, dpi=130)


def plot_largest_stable(sweep, path):
    """The largest stable ω_n at each point of a `GainSweep`, against radius, per height;
    points stable up to the search limit (inf) are counted in the title, not drawn."""
    fig, ax = _figure(figsize=(6.5, 4.5))
    unlimited = int(np.count_nonzero(np.isinf(sweep.largest_stable_omega_n)))
    radius = np.hypot(sweep.positions[:, 0], sweep.positions[:, 1])
    for j, zeta in enumerate(sweep.zeta):
        for z in np.unique(sweep.positions[:, 2]):
            at = sweep.positions[:, 2] == z
            value = np.where(np.isinf(sweep.largest_stable_omega_n[at, j]), np.nan,
                             sweep.largest_stable_omega_n[at, j])
            ax.plot(radius[at], value, "o", label=f"z = {z:g} m, ζ = {zeta:g}")
    _mark_paper_gains(ax, vertical=False)
    ax.set_yscale("log")
    title = "stability limit over the workspace (dotted: the paper's 50, 250 rad/s)"
    if unlimited:
        title += (f"\n{unlimited} of {sweep.largest_stable_omega_n.size} (point, ζ) stable up to "
                  "the search limit: not drawn")
    return _finish(fig, ax, "distance from the frame axis (m)", "largest stable ω_n (rad/s)",
                   title, path)


def plot_stable_region(periods, curves, path):
    """Stable region in the (ω_n, Δt) plane: `curves` {label: largest stable ω_n per period};
    the rigid double integrator's analytic limit ω_n Δt = 1 (ζ = 1) for reference."""
    fig, ax = _figure(figsize=(6.5, 4.5))
    periods = np.asarray(periods, dtype=float)
    ax.plot(1.0 / periods, periods * 1e3, "k--", lw=0.8, label="ω_n Δt = 1 (rigid, ζ = 1)")
    for label, omega in curves.items():
        ax.plot(omega, periods * 1e3, "o-", label=label)
        ax.fill_betweenx(periods * 1e3, 0.0, omega, alpha=0.1)
    _mark_paper_gains(ax, vertical=True)
    ax.set_xscale("log")
    ax.set_yscale("log")
    return _finish(fig, ax, "ω_n (rad/s)", "sample period Δt (ms)",
                   "stable (shaded, left of each curve) in the (ω_n, Δt) plane", path)


def plot_stiffness_study(stiffness, heights, largest, path):
    """Largest stable ω_n against the cables' axial stiffness EA, one line per height."""
    fig, ax = _figure(figsize=(6.5, 4.5))
    for k, z in enumerate(heights):
        ax.plot(np.asarray(stiffness) / 1e6, largest[k], "o-", label=f"z = {z:g} m")
    _mark_paper_gains(ax, vertical=False)
    ax.set_xscale("log")
    ax.set_yscale("log")
    return _finish(fig, ax, "axial stiffness EA (MN)", "largest stable ω_n (rad/s)",
                   "stability limit against cable stiffness and height", path)


def plot_frequency_response(omega, responses, path):
    """|H(jω)| of external force → position error; `responses` {label: (N, 3, 3) complex}."""
    fig, ax = _figure(figsize=(6.5, 4.5))
    for label, H in responses.items():
        for i, axis in enumerate("xyz"):
            ax.loglog(omega, np.abs(H[:, i, i]), label=f"{label}, {axis}")
    return _finish(fig, ax, "ω (rad/s)", "|e / F_R| (m/N)",
                   "disturbance response: external force → position error", path, legend_size=7)
