"""Maps of a certification over the workspace (`c4drake.studies.certify.Certification`).

One panel per layer, every panel on one colour scale with one labelled colour bar; what is not
a measured value is a mark, not a colour: unstable points ringed, saturated points (not
linearised) and failed ones crossed, values beyond the search (gain margin ≥ the search limit,
any delay) as open triangles, and the nonlinear checks (`--nonlinear`) as their verdicts. The
marks' legend sits below the panels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import BoundaryNorm, Normalize
from matplotlib.lines import Line2D
from matplotlib.ticker import FormatStrFormatter

from c4drake.plots.layout import figure, legend_below, padded, save, suptitle, wrap

#: The figures `plot_certification_maps` draws: (name, column, what it is (the title), the
#: colour bar's label with its unit).
MAPS = (("spectral_radius", "spectral_radius", "spectral radius max |z| (stable < 1)",
         "spectral radius max |z| (1)"),
        ("gain_margin", "gain_margin", "gain margin k (loop gain × k stays stable)",
         "gain margin k (1)"),
        ("delay_margin", "delay_margin_samples", "delay margin (whole samples of Δt)",
         "delay margin (samples)"))

#: What a value beyond the search means, per column.
BEYOND = {"gain_margin": "gain margin beyond the search", "delay_margin_samples": "any delay",
          "spectral_radius": "beyond the search"}

#: The nonlinear verdicts' marks: (marker, colour, label).
NONLINEAR = {"settles": ("D", "C2", "nonlinear run settles"),
             "diverges": ("D", "C3", "nonlinear run diverges"),
             "undecided": ("D", "C1", "nonlinear run undecided"),
             "failed": ("D", "k", "nonlinear run failed")}


def counts_text(certification, mask) -> str:
    """"N points: a stable, b unstable, c saturated (not linearised), d failed" (zeros left
    out) for the points of `mask` — the vocabulary of the console and summary.json."""
    c = certification
    parts = [(int((mask & c.stable).sum()), "stable"),
             (int((mask & c.held & ~c.stable).sum()), "unstable"),
             (int((mask & c.saturated).sum()), "saturated (not linearised)"),
             (int((mask & c.failed).sum()), "failed")]
    return f"{int(mask.sum())} points: " + ", ".join(f"{n} {what}" for n, what in parts
                                                     if n or what == "stable")


#: Values this close (relative) are one value on a colour bar: 7 digits show no difference.
EQUAL = 1e-7


def _one_value(values):
    """The value of finite `values` that agree to `EQUAL` (their mean), or None."""
    finite = values[np.isfinite(values)]
    if finite.size and np.ptp(finite) <= EQUAL * max(np.abs(finite).max(), 1e-300):
        return float(finite.mean())
    return None


def _norm(values, column):
    """The colour scale of the finite values: whole samples as discrete colours."""
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if column == "delay_margin_samples":
        edges = np.arange(np.floor(lo), np.floor(hi) + 2.0) - 0.5
        return BoundaryNorm(edges, 256)
    if hi - lo <= EQUAL * max(abs(lo), abs(hi), 1e-300):      # one value: one colour, mid-scale
        pad = max(abs(lo), 1.0) * 1e-3
        return Normalize(lo - pad, hi + pad)
    return Normalize(lo, hi)


def certification_figure(certification, column, label, nonlinear=None, bar_label=None):
    """The map of `column` (a `Certification` attribute), one panel per layer, titled by
    `label`, its colour bar by `bar_label` (default `label`); `nonlinear`: the rows of
    `nonlinear_agreement` [(index, linear verdict, NonlinearCheck)] to mark."""
    c = certification
    layers = c.layers
    values = np.asarray(getattr(c, column), dtype=float)
    held = c.held
    norm = _norm(values[held], column)
    fig = figure(max(6.5, 4.0 * len(layers) + 1.4), 4.8)
    axes = fig.subplots(1, len(layers), squeeze=False, sharex=True, sharey=True)[0]
    p = c.positions
    x_lim = padded(float(p[:, 0].min()), float(p[:, 0].max()), 0.1)
    y_lim = padded(float(p[:, 1].min()), float(p[:, 1].max()), 0.1)
    marks = {}
    image = None
    checks = [(k, check) for k, _, check in (nonlinear or [])]
    for i, (h, z) in enumerate(layers):
        ax = axes[i]
        at = c.layer == i
        shown = at & held & np.isfinite(values)
        image = ax.scatter(p[shown, 0], p[shown, 1], c=values[shown], norm=norm,
                           cmap="viridis", s=46, zorder=2)
        beyond = at & held & ~np.isfinite(values)
        ax.scatter(p[beyond, 0], p[beyond, 1], marker="^", facecolors="none", edgecolors="k",
                   s=60, zorder=2)
        bad = at & held & ~c.stable
        ax.scatter(p[bad, 0], p[bad, 1], facecolors="none", edgecolors="r", s=130, lw=1.4,
                   zorder=3)
        gone = at & c.saturated
        ax.scatter(p[gone, 0], p[gone, 1], marker="x", c="0.45", s=46, zorder=2)
        failed = at & c.failed
        ax.scatter(p[failed, 0], p[failed, 1], marker="x", c="r", s=46, zorder=2)
        for mask, key, handle in (
                (beyond, BEYOND[column], Line2D([], [], ls="", marker="^", mfc="none",
                                                mec="k")),
                (bad, "unstable (linear)", Line2D([], [], ls="", marker="o", mfc="none",
                                                  mec="r", ms=9)),
                (gone, "saturated (not linearised)", Line2D([], [], ls="", marker="x",
                                                            color="0.45")),
                (failed, "certification failed", Line2D([], [], ls="", marker="x",
                                                        color="r"))):
            if mask.any():
                marks[key] = handle
        for k, check in checks:
            if c.layer[k] != i:
                continue
            marker, colour, text = NONLINEAR.get(check.verdict, NONLINEAR["failed"])
            ax.scatter([p[k, 0]], [p[k, 1]], marker=marker, facecolors="none",
                       edgecolors=colour, s=170, lw=1.6, zorder=4)
            marks[text] = Line2D([], [], ls="", marker=marker, mfc="none", mec=colour, ms=11,
                                 mew=1.6)
        ax.set(xlim=x_lim, ylim=y_lim, aspect="equal", xlabel="x (m)")
        ax.grid(True, alpha=0.3)
        ax.set_title(wrap(f"h = {h:g} m, z = {z:g} m\n{counts_text(c, at)}", 3.6), fontsize=9)
    axes[0].set_ylabel("y (m)")
    bar = fig.colorbar(image, ax=list(axes), shrink=0.85, label=bar_label or label)
    if column == "delay_margin_samples":            # whole samples: a tick per sample (≤ 11)
        lo, hi = np.ceil(norm.vmin), np.floor(norm.vmax)
        bar.set_ticks(np.arange(lo, hi + 1, max(1.0, np.ceil((hi - lo + 1) / 11))))
    bar.formatter = FormatStrFormatter("%.7g")     # never an offset
    single = None if column == "delay_margin_samples" else _one_value(values[held])
    if single is not None:                         # one tick, not seven equal labels
        bar.set_ticks([single])
        bar.set_label(f"{bar_label or label} (every point {single:.7g})")
    bar.update_ticks()
    disagree = [k for k, verdict, check in (nonlinear or [])
                if (verdict == "stable") != (check.verdict == "settles")]
    title = (f"{label}: {c.controller} on the {c.plant} plant, sampled every {c.period:g} s, "
             f"tension margin ≥ {c.min_margin:g} N\n{counts_text(c, np.ones(len(p), bool))}")
    if nonlinear:
        runs = f"{len(nonlinear)} nonlinear run" + ("s" if len(nonlinear) > 1 else "")
        title += (f"; {runs}, {len(disagree)} disagreeing with the linear verdict" if disagree
                  else f"; {runs}, agreeing with the linear verdict")
    suptitle(fig, title)
    legend_below(fig, list(marks.values()), list(marks))
    return fig


def plot_certification_map(certification, path, column, label, nonlinear=None, bar_label=None):
    """`certification_figure` written to `path`."""
    return save(certification_figure(certification, column, label, nonlinear, bar_label), path,
                dpi=110)


def plot_certification_maps(certification, folder, nonlinear=None) -> list:
    """The three maps of `MAPS` as FOLDER/NAME.png."""
    return [plot_certification_map(certification, Path(folder) / f"{name}.png", column, label,
                                   nonlinear, bar_label)
            for name, column, label, bar_label in MAPS]
