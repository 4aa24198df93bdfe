"""Maps of a certification over the workspace (`c4drake.studies.certify.Certification`)."""

from __future__ import annotations

import numpy as np

from c4drake.io import save_figure

#: The figures `plot_certification_maps` draws: (name, column, colour-bar label).
MAPS = (("spectral_radius", "spectral_radius", "spectral radius max |z| (stable < 1)"),
        ("gain_margin", "gain_margin", "gain margin k (loop gain × k stays stable)"),
        ("delay_margin", "delay_margin_samples", "delay margin (samples)"))


def plot_certification_map(certification, path, column, label):
    """One panel per layer: the points coloured by `column`; unstable points ringed red,
    points not linearised (saturated) as grey crosses, those whose certification failed as
    red crosses, values beyond the search drawn at the largest finite one (said in the
    title)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layers = certification.layers
    fig, axes = plt.subplots(1, len(layers), figsize=(4.6 * len(layers), 4.2), squeeze=False)
    values = np.asarray(getattr(certification, column), dtype=float)
    held = certification.held
    finite = held & np.isfinite(values)
    beyond = int((held & ~np.isfinite(values)).sum())
    top = values[finite].max() if finite.any() else 1.0
    shown = np.where(np.isfinite(values), values, top)
    low = shown[held].min() if held.any() else 0.0
    for i, (h, z) in enumerate(layers):
        ax = axes[0, i]
        at = certification.layer == i
        p = certification.positions
        sc = ax.scatter(p[at & held, 0], p[at & held, 1], c=shown[at & held], vmin=low,
                        vmax=max(top, low + 1e-12), cmap="viridis", s=40)
        bad = at & held & ~certification.stable
        ax.scatter(p[bad, 0], p[bad, 1], facecolors="none", edgecolors="r", s=90, lw=1.2,
                   label="unstable" if bad.any() else None)
        gone = at & certification.saturated
        ax.scatter(p[gone, 0], p[gone, 1], marker="x", c="0.5",
                   label="not linearised" if gone.any() else None)
        failed = at & certification.failed
        ax.scatter(p[failed, 0], p[failed, 1], marker="x", c="r",
                   label="failed" if failed.any() else None)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"h = {h:g} m, z = {z:g} m: {int((at & certification.stable).sum())} of "
                     f"{int(at.sum())} stable", fontsize=9)
        if bad.any() or gone.any() or failed.any():
            ax.legend(fontsize=7, loc="upper right")
        fig.colorbar(sc, ax=ax, shrink=0.8)
    title = (f"{label}: {certification.controller}, {certification.plant} plant, "
             f"Δt = {certification.period:g} s")
    if beyond:
        title += f"\n{beyond} points beyond the search limit, drawn at the largest value"
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, dpi=110)


def plot_certification_maps(certification, folder) -> list:
    """The three maps of `MAPS` as FOLDER/NAME.png."""
    from pathlib import Path

    return [plot_certification_map(certification, Path(folder) / f"{name}.png", column, label)
            for name, column, label in MAPS]
