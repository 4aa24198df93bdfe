"""Figures of the gain analysis (`c4drake.studies.linearization`, `c4drake.studies.gain_sweep`):
pole maps, stable regions, responses."""

from __future__ import annotations

import numpy as np

from c4drake.plots.layout import data_limits, figure, legend_beside, save, suptitle, wrap


def _figure(**kwargs):
    fig = figure(*kwargs.pop("figsize", (6.5, 4.5)))
    return fig, fig.add_subplot()


#: The paper's two high-gain designs, ω_n (rad/s), marked on the stability plots.
PAPER_OMEGA_N = (50.0, 250.0)


def _mark_paper_gains(ax, vertical):
    for k, omega in enumerate(PAPER_OMEGA_N):
        (ax.axvline if vertical else ax.axhline)(
            omega, color="r", ls=":", lw=0.8,
            label="the paper's ω_n = 50, 250 rad/s" if k == 0 else None)


def _finish(fig, ax, xlabel, ylabel, title, path, legend_size=8):
    """Labels, log grid and the legend beside the axes, then the figure saved to `path`
    (130 dpi)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(wrap(title, fig.get_figwidth() * 0.75, 10), fontsize=10)
    ax.grid(alpha=0.3, which="both")
    legend_beside(ax)
    return save(fig, path, dpi=130)


def _sampling(sweep) -> str:
    return f"sampled every {sweep.period * 1e3:g} ms" if sweep.discrete else "continuous control"


def _heights(positions) -> np.ndarray:
    return np.unique(np.round(positions[:, 2], 9))


def pole_map_figure(sweep, omega_index=None, zeta_index=None):
    """Closed-loop poles of every workspace point of a `GainSweep` for one ω_n, one panel per
    ζ (`zeta_index` None: every ζ of the sweep), each height its colour (one height: named in
    the title); the unit circle (discrete) or the imaginary axis (continuous). A continuous
    map's imaginary axis spans at least half its real axis, so that a real double pole's
    rounding noise is not blown up into a spread."""
    i = len(sweep.omega_n) - 1 if omega_index is None else omega_index
    zetas = range(len(sweep.zeta)) if zeta_index is None else [zeta_index]
    heights = _heights(sweep.positions)
    fig = figure(max(6.5, 4.6 * len(zetas) + 2.0), 5.0)
    axes = fig.subplots(1, len(zetas), squeeze=False)[0]
    held = ~sweep.failed
    for ax, j in zip(axes, zetas):
        poles = sweep.poles[held, i, j]
        z_of = sweep.positions[held, 2]
        for k, z in enumerate(heights):
            at = np.isclose(z_of, z)
            ax.plot(poles[at].real.ravel(), poles[at].imag.ravel(), "o", color=f"C{k}",
                    ms=max(3.0, 8.0 - 2.0 * k), alpha=0.8, label=f"z = {z:g} m" if len(heights) > 1 else "poles")
        finite = poles[np.isfinite(poles)]
        if sweep.discrete:
            t = np.linspace(0.0, 2 * np.pi, 400)
            ax.plot(np.cos(t), np.sin(t), "k--", lw=0.8, label="|z| = 1")
            ax.set_aspect("equal")
            ax.set(xlabel="Re z", ylabel="Im z")
        else:
            ax.axvline(0.0, color="k", ls="--", lw=0.8, label="Re s = 0")
            x = data_limits(np.r_[finite.real, 0.0]) or (-1.0, 1.0)
            half = max(float(np.max(np.abs(finite.imag), initial=0.0)) * 1.1,
                       0.25 * (x[1] - x[0]))
            ax.set(xlim=x, ylim=(-half, half), xlabel="Re s (1/s)", ylabel="Im s (rad/s)")
        stable = int(sweep.stable[held, i, j].sum())
        ax.set_title(f"ζ = {sweep.zeta[j]:g}: {stable} of {int(held.sum())} points stable",
                     fontsize=9)
        ax.grid(alpha=0.3)
    legend_beside(axes[-1])
    where = (f"z = {heights[0]:g} m" if len(heights) == 1 else
             f"z = {', '.join(f'{z:g}' for z in heights)} m")
    suptitle(fig, f"closed-loop poles at ω_n = {sweep.omega_n[i]:g} rad/s, {_sampling(sweep)}, "
                  f"{int(held.sum())} workspace points at {where}")
    return fig


def plot_pole_map(sweep, path, omega_index=None, zeta_index=None):
    """`pole_map_figure` written to `path`."""
    return save(pole_map_figure(sweep, omega_index, zeta_index), path, dpi=130)


def largest_stable_figure(sweep, search_limit=None):
    """The largest stable ω_n at each point of a `GainSweep`, against radius, per height and
    ζ; a point stable up to the search limit (inf) is an open triangle on the axes' top edge,
    not a value (`search_limit`, rad/s, in the legend when given)."""
    fig, ax = _figure(figsize=(7.5, 4.6))
    largest = sweep.largest_stable_omega_n
    radius = np.hypot(sweep.positions[:, 0], sweep.positions[:, 1])
    top = ax.get_xaxis_transform()
    unlimited = 0
    k = 0
    for j, zeta in enumerate(sweep.zeta):
        for z in _heights(sweep.positions):
            at = np.isclose(sweep.positions[:, 2], z) & ~sweep.failed
            value = largest[at, j]
            ax.plot(radius[at], np.where(np.isinf(value), np.nan, value), "o", color=f"C{k}",
                    label=f"z = {z:g} m, ζ = {zeta:g}")
            beyond = np.isinf(value)
            unlimited += int(beyond.sum())
            ax.plot(radius[at][beyond], np.full(beyond.sum(), 0.96), "^", mfc="none",
                    mec=f"C{k}", ms=8, transform=top)
            k += 1
    if unlimited:
        ax.plot([], [], "^", mfc="none", mec="0.3", ms=8,
                label="stable up to the search limit" + (
                    f" ω_n = {search_limit:g} rad/s" if search_limit else ""))
    _mark_paper_gains(ax, vertical=False)
    ax.set_yscale("log")
    finite = largest[np.isfinite(largest)]
    limits = data_limits(np.r_[finite, PAPER_OMEGA_N], pad=0.1, log=True)
    if limits is not None:
        ax.set_ylim(limits[0], 10 ** (np.log10(limits[1]) + 0.12 * np.log10(
            limits[1] / limits[0]) + 0.1))
    ax.set_xlim(data_limits(radius, pad=0.06))
    title = f"stability limit over the workspace, {_sampling(sweep)}"
    if unlimited:
        title += f"; {unlimited} of {largest.size} (point, ζ) stable up to the search limit"
    return fig, ax, title


def plot_largest_stable(sweep, path, search_limit=None):
    """`largest_stable_figure` written to `path`."""
    fig, ax, title = largest_stable_figure(sweep, search_limit)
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


def frequency_response_figure(omega, responses, where=""):
    """|H(jω)| of external force → position error along x, y and z; `responses` {label:
    (N, 3, 3) complex}, one colour per label, one line style per axis; axes whose responses
    coincide (to 1e-6 relative) are one line, named together ("x, y"); `where`: the point and
    the conditions (in the title)."""
    fig, ax = _figure(figsize=(7.5, 4.6))
    styles = ("-", "--", ":")
    for k, (label, H) in enumerate(responses.items()):
        curves = [np.abs(H[:, i, i]) for i in range(3)]
        groups = []
        for i, curve in enumerate(curves):
            same = next((g for g in groups if np.allclose(curves[g[0]], curve, rtol=1e-6,
                                                          atol=0.0)), None)
            (same.append(i) if same is not None else groups.append([i]))
        for g in groups:
            ax.loglog(omega, curves[g[0]], color=f"C{k}", ls=styles[g[0]], lw=1.4,
                      label=f"{label}: {', '.join('xyz'[i] for i in g)}")
    title = "disturbance response: external force → position error"
    return fig, ax, title + (f"\n{where}" if where else "")


def plot_frequency_response(omega, responses, path, where=""):
    """`frequency_response_figure` written to `path`."""
    fig, ax, title = frequency_response_figure(omega, responses, where)
    return _finish(fig, ax, "ω (rad/s)", "|e / F_R| (m/N)", title, path, legend_size=7)
