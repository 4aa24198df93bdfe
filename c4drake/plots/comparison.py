"""The controllers compared (`c4drake.studies.comparison`): peak tracking error per case.

A bar is a measured error (the peak after the ramp-in); a run that ended inside its ramp-in is
an open circle at its peak over the run; a run that diverged (stopped at `--max-error`) or
failed is not a value: it is a cross on the axes' top edge, labelled with the time it stopped.
The axis is scaled to the measured errors only.
"""

from __future__ import annotations

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from c4drake.plots.layout import data_limits, figure, save, suptitle

#: The stopped runs' marks: status → (colour, label).
STOPPED = {"diverged": ("C3", "diverged: error past the limit, stopped at the t written"),
           "failed": ("k", "failed: stopped at the t written")}


def _case_label(plant, path):
    return f"{plant}\n{path.replace('realistic_', '')}"


def comparison_figure(study, max_error=None):
    """Peak position error after the ramp-in (mm, log scale) of each controller on each plant
    and path; `max_error` (m): the error at which a run was stopped (in the title)."""
    rows = study.rows
    cases = sorted({(r["plant"], r["path"]) for r in rows})
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig = figure(max(7.0, 1.2 * len(cases) + 3.5), 4.8)
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(controllers))
    top = ax.get_xaxis_transform()
    measured, marks = [], {}
    for k, controller in enumerate(controllers):
        colour = f"C{k}"
        for j, case in enumerate(cases):
            row = next((r for r in rows if r["controller"] == controller
                        and (r["plant"], r["path"]) == case), None)
            if row is None:
                continue
            x = j + (k - 0.5 * (len(controllers) - 1)) * width
            status = row["status"]
            tracked = row["peak_error_tracking"]
            if status in ("ok", "slack") and np.isfinite(tracked):
                ax.bar(x, tracked * 1e3, width, color=colour, edgecolor="k" if status == "slack"
                       else colour, hatch=".." if status == "slack" else None, lw=0.6)
                measured.append(tracked * 1e3)
                if status == "slack":
                    marks["slack"] = Patch(facecolor="w", edgecolor="k", hatch="..",
                                           label="a cable went slack")
            elif status in ("ok", "slack") and np.isfinite(row["peak_error"]):
                ax.plot([x], [row["peak_error"] * 1e3], "o", mfc="none", mec=colour, ms=9,
                        mew=1.6)
                measured.append(row["peak_error"] * 1e3)
                marks["ramp"] = Line2D([], [], ls="", marker="o", mfc="none", mec="0.3", ms=9,
                                       label="run ends inside its ramp-in: peak over the run")
            else:
                stop_colour, text = STOPPED.get(status, STOPPED["failed"])
                ax.plot([x], [0.97], "X", color=stop_colour, mec="w", ms=11, transform=top,
                        clip_on=False, zorder=4)
                ax.annotate(f"t = {row['t_end']:.3g} s", (x, 0.93), xycoords=top,
                            ha="center", va="top", fontsize=7, rotation=90,
                            color=stop_colour)
                marks[status] = Line2D([], [], ls="", marker="X", color=stop_colour, mec="w",
                                       ms=11, label=text)
    limits = data_limits(measured, pad=0.1, log=True)
    ax.set_yscale("log")
    if limits is not None:
        # room above the bars for the stopped runs' marks and their times
        ax.set_ylim(limits[0], 10 ** (np.log10(limits[1]) + 0.4 * np.log10(
            limits[1] / limits[0]) + 0.4))
    else:
        ax.set_ylim(1e-3, 1e3)
    ax.set_xticks(range(len(cases)))
    ax.set_xticklabels([_case_label(*case) for case in cases], fontsize=8)
    ax.set_xlim(-0.6, len(cases) - 0.4)
    ax.set_ylabel("peak position error after the ramp-in (mm)")
    ax.grid(True, axis="y", which="both", alpha=0.3)
    handles = [Patch(color=f"C{k}", label=c) for k, c in enumerate(controllers)]
    handles += list(marks.values())
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
              fontsize="small")
    stopped = sum(1 for r in rows if r["status"] not in ("ok", "slack"))
    cap = f", a run stopped once its error exceeds {max_error * 1e3:g} mm" if max_error else ""
    suptitle(fig, f"controllers compared on the estimated state: {len(rows)} cases, "
                  f"{stopped} stopped{cap}")
    return fig


def plot_comparison(study, path, max_error=None):
    """`comparison_figure` written to `path`."""
    return save(comparison_figure(study, max_error), path, dpi=120)
