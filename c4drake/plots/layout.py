"""What the commands' figures share: a constrained-layout `Figure` (no pyplot, no global
backend), legends beside or below the data (never on it), marks for values that are not
measurements (caps, runs that stopped, points not linearised), and axis limits held by the data.
"""

from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.figure import Figure

from c4drake.io import save_figure


def figure(width: float, height: float, **kwargs) -> Figure:
    """A `Figure` of `width` × `height` inches with constrained layout (nothing clipped or
    overlapping: colour bars, legends and titles are given room)."""
    return Figure(figsize=(width, height), layout="constrained", **kwargs)


def suptitle(fig: Figure, text: str, fontsize: float = 10.0):
    """The figure's title, each line wrapped to the figure's width (constrained layout does not
    wrap it, so a long title would run off a narrow figure)."""
    width = int(fig.get_figwidth() * 72.0 / (0.62 * fontsize))
    lines = [textwrap.fill(line, width) for line in text.split("\n")]
    return fig.suptitle("\n".join(lines), fontsize=fontsize)


def wrap(text: str, width_inches: float, fontsize: float = 9.0) -> str:
    """`text` wrapped to about `width_inches` at `fontsize` (an axes' title)."""
    width = int(width_inches * 72.0 / (0.62 * fontsize))
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))


def legend_beside(ax, **kwargs):
    """The axes' legend to their right, outside the data (constrained layout makes room)."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                     fontsize="small", **kwargs)


def legend_below(fig, handles, labels, ncols=None):
    """One legend for the whole figure, below its panels (outside every axes)."""
    if not handles:
        return None
    fit = max(1, int(fig.get_figwidth() / 2.6))
    return fig.legend(handles, labels, loc="outside lower center", fontsize="small",
                      ncols=ncols or min(len(handles), fit))


def padded(lo: float, hi: float, pad: float = 0.08, log: bool = False):
    """(lo, hi) widened by `pad` of their span (of their decades on a log axis)."""
    if log:
        a, b = np.log10(lo), np.log10(hi)
        span = b - a if b > a else 1.0
        return 10 ** (a - pad * span), 10 ** (b + pad * span)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - pad * span, hi + pad * span


def data_limits(values, pad: float = 0.08, log: bool = False):
    """Axis limits holding the finite (positive, on a log axis) `values`; None without any."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & ((v > 0) if log else True)]
    if v.size == 0:
        return None
    return padded(float(v.min()), float(v.max()), pad, log)


def save(fig: Figure, path, dpi: int = 120):
    """`fig` written to `path` atomically (`c4drake.io.save_figure`); the path."""
    return save_figure(fig, path, dpi=dpi)
