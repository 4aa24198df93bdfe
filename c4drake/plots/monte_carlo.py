"""The distribution of a Monte-Carlo's peak tracking error (`c4drake.studies.monte_carlo`)."""

from __future__ import annotations

import numpy as np

from c4drake.io import save_figure


def plot_peak_error_histogram(study, path, conditions=""):
    """Histogram of the runs' peak tracking error after the ramp-in (mm), its median and 95th
    percentile as lines, the runs that stopped early or raised counted in the title (they have
    no peak to plot); `conditions` (the scenario, the duration, the spreads) under the title.
    The legend sits beside the axes, so it covers no bar."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e = study.peak_errors()
    ended = ~study.failed()
    finite = e[ended & np.isfinite(e)] * 1e3
    fig, ax = plt.subplots(figsize=(7.5, 3.8), layout="constrained")
    if finite.size:
        ax.hist(finite, bins=min(40, max(5, finite.size // 5)), color="tab:blue", alpha=0.8,
                label=f"{finite.size} runs that ended")
        for q, style in ((50, "--"), (95, "-")):
            value = np.percentile(finite, q)
            ax.axvline(value, color="k", linestyle=style, label=f"{q}th percentile {value:.3g} mm")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=8)
    else:
        ax.text(0.5, 0.5, "no run ended: no peak error to show", ha="center", va="center",
                transform=ax.transAxes)
    stopped = int(np.sum(~ended))
    ax.set_xlabel("peak position error after the ramp-in (mm)")
    ax.set_ylabel("runs")
    ax.set_title(f"{len(e)} runs under model error"
                 + (f", {stopped} stopped early or failed (not shown)" if stopped else "")
                 + (f"\n{conditions}" if conditions else ""), fontsize=10)
    return save_figure(fig, path)
