"""Figures of a simulated print (`c4drake print`): the nozzle error and the cable tensions over
the print, and the cables' clearance to the part along the path; each layer's segment is
marked (its number, Z and pulley height), the travel shaded grey, printing in colour.

The error axis is scaled to the printing samples (what the bead shows); travel errors beyond
it are clipped, their peak written in the panel's title.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from c4drake.plots.layout import data_limits, figure, legend_beside, save, suptitle

#: The figures `plot_print` writes.
FILES = ("print_errors.png", "print_clearance.png")
#: Clearance samples taken along a print (evenly spaced log samples).
CLEARANCE_SAMPLES = 300


def clearance_samples(n: int, count: int = CLEARANCE_SAMPLES) -> np.ndarray:
    """Indices of at most `count` evenly spaced samples of `n` (the first and last included)."""
    return np.unique(np.linspace(0, n - 1, min(n, count)).round().astype(int))


def _mark_segments(ax, layers, t_end, label: bool):
    """Each segment's start as a thin line with its layer number on top."""
    for k, layer in enumerate(layers):
        start = layer.start_time
        if start > t_end:
            break
        ax.axvline(start, color="0.35", lw=0.7, ls="--",
                   label="start of a layer's segment" if label and k == 0 else None)
        if label:
            ax.annotate(f"{layer.layer + 1}", (start, 1.0), xycoords=ax.get_xaxis_transform(),
                        xytext=(3, -2), textcoords="offset points", ha="left", va="top",
                        fontsize=7, color="0.3")


def _shade_travel(ax, t, printing, label: bool):
    ax.fill_between(t, 0, 1, where=~printing, transform=ax.get_xaxis_transform(), color="0.5",
                    alpha=0.25, lw=0, label="travel (not printing)" if label else None)


def _conditions(result, layers, name="") -> str:
    shown = [lp for lp in layers if lp.start_time <= result.t[-1]]
    zs = ", ".join(f"{lp.z:g}" for lp in shown[:6]) + (" …" if len(shown) > 6 else "")
    return (f"{name or 'the print'}: {len(shown)} of {len(layers)} layers "
            f"(Z = {zs} m), {result.scenario.plant.model} plant, {result.t[-1]:.4g} s simulated")


def print_errors_figure(result, layers, printing, nozzle_error, name=""):
    """Nozzle error ‖e‖ (mm; printing coloured, travel grey) and the tension envelope (min and
    max over the cables, N, against t_min and t_max) over the print; `layers`: the plan's
    `LayerPlan`s, `printing`: per log sample, whether the nozzle lays material."""
    t = result.t
    e = np.linalg.norm(np.asarray(nozzle_error).reshape(len(t), -1), axis=1) * 1e3
    printing = np.asarray(printing, dtype=bool)
    fig = figure(10.0, 6.4)
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(t, np.where(printing, np.nan, e), color="0.45", lw=0.9, label="while travelling")
    top.plot(t, np.where(printing, e, np.nan), color="C0", lw=1.1, label="while printing")
    limits = data_limits(np.r_[e[printing], 0.0] if printing.any() else e, pad=0.1)
    note = ""
    if limits is not None:
        top.set_ylim(0.0, limits[1])
        outside = e[~printing & (e > limits[1])]
        if outside.size:
            note = f"; travel peaks at {outside.max():.3g} mm (off the axis)"
    peak = f"peak while printing {e[printing].max():.3g} mm" if printing.any() else "no printing"
    top.set_title(f"nozzle error ‖e‖: {peak}{note}", fontsize=9, loc="left")
    top.set_ylabel("nozzle error (mm)")
    T = np.asarray(result.tensions)
    steady = T[printing] if printing.any() else T
    bottom.plot(t, T.max(axis=1), color="C3", lw=1.0, label="largest tension")
    bottom.plot(t, T.min(axis=1), color="C2", lw=1.0, label="smallest tension")
    allocator = result.scenario.allocator
    t_min, t_max = np.max(allocator.t_min), np.min(allocator.t_max)
    bottom.axhline(t_min, color="C2", ls=":", lw=0.9, label=f"t_min = {t_min:g} N")
    if np.isfinite(t_max) and t_max <= 1.3 * steady.max():
        bottom.axhline(t_max, color="C3", ls=":", lw=0.9, label=f"t_max = {t_max:g} N")
    t_limits = data_limits(np.r_[steady.ravel(), t_min], pad=0.08)
    bottom.set_ylim(t_limits)
    tension_note = ""
    if T.max() > t_limits[1]:
        tension_note = (f"; travel peaks at {T.max():.4g} N at t = {t[np.argmax(T.max(axis=1))]:.3g}"
                        " s (off the axis)")
    bottom.set_ylabel("cable tension (N)")
    bottom.set_xlabel("time (s)")
    bottom.set_title(f"tensions over every cable while printing: {steady.min():.4g}–"
                     f"{steady.max():.4g} N{tension_note}", fontsize=9, loc="left")
    for k, ax in enumerate((top, bottom)):
        _shade_travel(ax, t, printing, label=True)
        _mark_segments(ax, layers, t[-1], label=True)
        ax.set_xlim(t[0], t[-1])
        ax.grid(True, alpha=0.3)
        legend_beside(ax)
    suptitle(fig, "nozzle error and cable tensions over the print (numbers: the layers)\n"
             + _conditions(result, layers, name))
    return fig


def print_clearance_figure(result, layers, printing, samples, clearance, name=""):
    """The smallest distance between a cable and the part (m) at the log samples `samples`
    (`run.print_simulation.print_clearances`), printing coloured, travel grey, each layer's
    planned smallest clearance a step."""
    t = result.t
    printing = np.asarray(printing, dtype=bool)
    ts, c = t[samples], np.asarray(clearance, dtype=float)
    on = printing[samples]
    fig = figure(10.0, 4.6)
    ax = fig.add_subplot()
    ax.plot(ts, np.where(on, np.nan, c), ".", color="0.45", ms=3, label="travel")
    ax.plot(ts, np.where(on, c, np.nan), ".", color="C0", ms=3, label="printing")
    starts = [lp.start_time for lp in layers] + [t[-1]]
    for k, lp in enumerate(layers):
        if lp.start_time > t[-1]:
            break
        ax.plot([starts[k], min(starts[k + 1], t[-1])], [lp.clearance] * 2, color="C1", lw=1.5,
                label="planned smallest clearance of the layer" if k == 0 else None)
    finite = c[np.isfinite(c)]
    if finite.size:
        k = int(np.nanargmin(c))
        ax.plot([ts[k]], [c[k]], "v", color="C3", ms=8,
                label=f"smallest: {c[k]:.3g} m at t = {ts[k]:.3g} s")
    limits = data_limits(np.r_[finite, [lp.clearance for lp in layers
                                        if lp.start_time <= t[-1]], 0.0], pad=0.08)
    if limits is not None:
        ax.set_ylim(0.0, limits[1])
    _shade_travel(ax, t, printing, label=True)
    _mark_segments(ax, layers, t[-1], label=True)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("cable clearance to the part (m)")
    ax.grid(True, alpha=0.3)
    legend_beside(ax)
    suptitle(fig, "cables' clearance to the part printed so far (simulated pose, straight "
             "cables)\n" + _conditions(result, layers, name))
    return fig


def plot_print(result, plan, nozzle_error, samples, clearance, folder) -> list:
    """The two figures of `FILES` into `folder`: `print_errors_figure` and
    `print_clearance_figure` of a simulated print (`plan`: its `PrintPlan`)."""
    printing = plan.trajectory.printing(result.t)
    folder, name = Path(folder), Path(str(plan.trajectory.toolpath)).name
    return [save(print_errors_figure(result, plan.layers, printing, nozzle_error, name),
                 folder / FILES[0]),
            save(print_clearance_figure(result, plan.layers, printing, samples, clearance,
                                        name), folder / FILES[1])]
