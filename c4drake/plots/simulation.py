"""Plots of a `SimulationResult`: the paper's figures 9–13 and the cable tensions.

Each figure shows the run as it tracks: its axes are scaled to the log samples after the
transient (`Phases`: the trajectory's ramp-in, or the start-up from a start off the path),
which is shaded, clipped and its peak written; the errors' and the tensions' top panels show
the whole run, transient included (the error on a log scale, the tensions against t_min and
t_max). Legends sit beside the axes, never on the data.

The figures are plain `matplotlib.figure.Figure`s (rendered by Agg when saved): no pyplot, no
global backend change, so the functions are safe in scripts, tests and notebooks alike.
"""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path
from typing import Optional

import numpy as np
from matplotlib.figure import Figure

from c4drake.io import atomic_path
from c4drake.model.tensions import limit_text

#: The start-up from a start off the path ends at the first log sample where ‖e‖ is within
#: this factor of the steady-state error (the peak ‖e‖ over the run's last half, as
#: `SimulationResult.summary`'s steady_state_error).
STARTUP_FACTOR = 2.0

_PLANTS = {"rigid": "rigid cables", "elastic": "elastic cables on winches",
           "catenary": "sagging (catenary) cables on winches",
           "lumped_mass": "lumped-mass cables on winches"}


@dataclasses.dataclass(frozen=True)
class Phases:
    """A run split into its transient and the part the axes are scaled to.

    `start`: the index of the first log sample after the transient (0: no transient; None:
    the run ended inside it); `cause`: what the transient is ("ramp-in" or "start-up from …
    off the path"; "" without one); `end`: the time it ends (s, the run's last time when it
    never does).
    """

    start: Optional[int]
    cause: str
    end: float

    @property
    def clipped(self) -> bool:
        """Whether a transient precedes the samples the axes are scaled to (it is shaded)."""
        return self.start is not None and self.start > 0

    def steady(self, n: int) -> slice:
        """The log samples the axes are scaled to (all of them when the run never settled)."""
        return slice(self.start or 0, n)

    def transient_label(self) -> str:
        return f"{self.cause},{chr(10) if len(self.cause) > 20 else ' '}t < {self.end:.3g} s"


def phases(result) -> Phases:
    """Where the transient ends: the later of the trajectory's ramp-in (the result's own
    `after_ramp_in`, the mask of its tracking errors) and the start-up — the first log sample
    where ‖e‖ ≤ `STARTUP_FACTOR` × the steady-state error, t = 0 for a run started on its
    path. A start off the path (the paper's section 3.2, 1.67 m out) ends its start-up once
    the loop has pulled the error down to the level it keeps over the lap."""
    t = result.t
    after = result.after_ramp_in()
    ramp = int(np.argmax(after)) if after.any() else None
    e = np.linalg.norm(result.position_error(), axis=1)
    late = e[result.steady_state_samples()]
    near = e <= STARTUP_FACTOR * (np.nanmax(late) if np.isfinite(late).any() else np.inf)
    startup = int(np.argmax(near)) if near.any() else None
    startup_cause = f"start-up from {e[0]:.3g} m off the path"
    if ramp is None or startup is None:
        cause = f"ramp-in ({result.ramp_in_time():g} s)" if ramp is None else startup_cause
        return Phases(None, cause, float(t[-1]))
    start = max(ramp, startup)
    cause = "" if start == 0 else startup_cause if startup > ramp else "ramp-in"
    return Phases(start, cause, float(t[start]))


def _span(values, unit="m") -> str:
    """One value, or the range "lo–hi" when the values differ (to the 4 digits shown)."""
    lo, hi = (f"{v:.4g}" for v in (np.nanmin(values), np.nanmax(values)))
    return f"{lo} {unit}" if lo == hi else f"{lo}–{hi} {unit}"


def _controller(scenario) -> str:
    """The control law and its gains, as a reader of the paper names them."""
    gains = scenario.controller
    kind = gains.kind
    ct = (f"ω_n = {gains.omega_n:g} rad/s, ζ = {gains.zeta:g}" if gains.kp is None
          and gains.kv is None else "k_p, k_v as given")
    if kind == "cascade":
        c = gains.cascade
        text = (f"cascade: winch loops ω_i = {c.inner_bandwidth:g} rad/s, outer k_p = "
                f"{c.outer_kp:g}, k_i = {c.outer_ki:g} 1/s")
    elif kind == "lqr_scheduled":
        text = f"scheduled LQR (weights of {ct})"
    elif kind == "composite":
        text = f"composite: computed torque {ct} + stretch damping ζ_f = " \
               f"{gains.composite.fast_damping:g}"
    else:
        text = f"computed torque, {ct}"
    period = (f"{gains.period * 1e3:g} ms" if gains.period < 1.0 else f"{gains.period:g} s")
    return text + (f", sampled every {period}" if gains.period > 0 else "")


def _title(result) -> str:
    """The run's conditions: scenario, controller, plant, robot, height, faults."""
    scenario = result.scenario
    heights = getattr(scenario.geometry, "lower_pulley_heights", None)
    robot = (f"h = {_span(heights)}" if heights is not None
             else scenario.geometry.robot().name or "generic robot")
    plant = _PLANTS.get(scenario.plant.model, scenario.plant.model)
    if scenario.estimator.source == "estimate":
        plant += ", controller on the estimated state"
    lines = [f"{result.name + ': ' if result.name else ''}{_controller(scenario)}",
             f"{plant}; {robot}, z = {_span(result.desired_position[:, 2])}"]
    lines[-1] += "".join(f"; {_fault_text(e)}" for e in _faults(result))
    if result.partial:
        lines.append(f"partial: {result.message}")
    return "\n".join(textwrap.fill(line, 110) for line in lines)


def _faults(result):
    return [e for e in result.events if e.kind == "fault"]


def _fault_text(event) -> str:
    return f"cable {event.cable}: {event.detail.replace('_', ' ')} at t = {event.time:g} s"


def _length_unit(peak: float):
    """(scale, unit) that writes the length `peak` (m) with 1–3 digits before the point."""
    for scale, unit in ((1.0, "m"), (1e-3, "mm"), (1e-6, "µm")):
        if peak >= scale:
            return scale, unit
    return 1e-9, "nm"


def _length(value: float) -> str:
    scale, unit = _length_unit(abs(value))
    return f"{value / scale:.3g} {unit}"


def _limits(values, include=(), pad=0.08):
    """Axis limits holding `values` and the numbers `include`, `pad` of their span to spare."""
    values = np.concatenate([np.ravel(values), np.ravel(include)])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = float(values.min()), float(values.max())
    span = hi - lo if hi > lo else max(abs(hi), 1e-12)
    return lo - pad * span, hi + pad * span


def _legend(ax, **kwargs):
    """The legend beside the axes (on the right), so it never covers the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              fontsize="small", **kwargs)


def _mark_time(ax, result, split: Phases, label: bool):
    """Shade the transient and the infeasible commands, and draw the faults, on a time axis."""
    t = result.t
    if split.clipped:
        ax.axvspan(t[0], split.end, color="0.5", alpha=0.2, lw=0,
                   label=split.transient_label() if label else None)
    infeasible = result.allocation_status == result.status_names.index("infeasible")
    if np.any(infeasible):
        ax.fill_between(t, 0, 1, where=infeasible, transform=ax.get_xaxis_transform(),
                        color="C3", alpha=0.15, lw=0,
                        label="command infeasible" if label else "_infeasible")
    for event in _faults(result):
        ax.axvline(event.time, color="k", lw=0.9, ls="-.",
                   label=(f"fault: {_fault_text(event)}" if label else None))
    ax.set_xlim(t[0], t[-1])
    ax.grid(True, alpha=0.3)


def _after(split: Phases) -> str:
    """The panel title's "after the transient" part."""
    if split.start is None:
        return f"the whole run: it ended within its {split.cause}"
    return f"after the {split.cause.split(' ')[0]}, t ≥ {split.end:.3g} s" if split.clipped \
        else "the whole run"


def path_figure(result) -> Figure:
    """Desired and actual path in the x–y plane (the paper's figures 9, 11 and 13), the
    transient drawn apart; the axes hold the desired path, the start and the path after the
    transient."""
    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    ax, key = fig.subplots(1, 2, width_ratios=(2.4, 1.0))
    split = phases(result)
    p, pd = result.position, result.desired_position
    steady = split.steady(len(result.t))
    ax.plot(pd[:, 0], pd[:, 1], "--", color="C0", label="desired")
    if split.clipped:
        ax.plot(p[:split.start + 1, 0], p[:split.start + 1, 1], color="C1", lw=1.0,
                label=f"actual, {split.transient_label()}")
    peak = np.max(np.linalg.norm(result.position_error()[steady], axis=1))
    extent = np.ptp(np.vstack([pd[:, :2], p[steady, :2]]), axis=0).max()
    hidden = " (too small to see here)" if peak < 0.005 * extent else ""
    ax.plot(p[steady, 0], p[steady, 1], color="C3", lw=1.0,
            label=f"actual, {_after(split).split(':')[0]}:\n‖e‖ ≤ {_length(peak)}{hidden}")
    ax.plot(*p[0, :2], "o", color="C3", ms=4, label="start")
    for event in _faults(result):
        k = min(np.searchsorted(result.t, event.time), len(result.t) - 1)
        ax.plot(*p[k, :2], "X", color="k", ms=7, label=f"fault: {_fault_text(event)}")
    box = np.vstack([pd[:, :2], p[steady, :2], p[:1, :2]])
    centre, half = (box.max(axis=0) + box.min(axis=0)) / 2, np.ptp(box, axis=0) / 2
    half = np.full(2, 1.05 * max(half.max(), 1e-3))     # square: a short run stays readable
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
           xlim=centre[0] + half[0] * np.r_[-1, 1], ylim=centre[1] + half[1] * np.r_[-1, 1])
    ax.ticklabel_format(useOffset=False)
    ax.set_title("path in the x–y plane", fontsize="medium")
    key.axis("off")     # the legend's own cell: a fixed aspect and constrained layout agree
    key.legend(*ax.get_legend_handles_labels(), loc="center left", fontsize="small")
    ax.grid(True, alpha=0.3)
    fig.suptitle(_title(result), fontsize="medium")
    return fig


def _peak_outside(values, limits) -> Optional[float]:
    """The largest in magnitude of `values` outside the axis `limits` (None: all inside)."""
    lo, hi = limits
    values = np.asarray(values, dtype=float)
    outside = values[(values < lo) | (values > hi)]
    return None if outside.size == 0 else float(outside[np.argmax(np.abs(outside))])


def _panel_title(ax, what: str, split: Phases, note: str = ""):
    """A left-aligned panel title: what it shows, over which samples, and a note below."""
    ax.set_title(f"{what}, {_after(split)}" + (f"\n{note}" if note else ""), fontsize="medium",
                 loc="left")


def error_figure(result) -> Figure:
    """Position errors e = q_d − q_r (eq. 16) versus time: with a transient over 10× the
    error after it, e_x, e_y, e_z over the transient (the paper's figures 10 and 12); ‖e‖ of
    the whole run on a log scale; then e_x, e_y, e_z scaled to the samples after the
    transient, each in a unit that fits."""
    split = phases(result)
    t, e = result.t, result.position_error()
    norm = np.linalg.norm(e, axis=1)
    steady = split.steady(len(t))
    peak = float(np.max(norm[steady]))
    before = slice(0, split.start if split.clipped else 0)
    large = split.clipped and norm[before].max() > 10.0 * peak    # off the lap's axis
    fig = Figure(figsize=(10.0, 9.0 if large else 6.5), layout="constrained")
    axes = fig.subplots(3 if large else 2, 1)
    top, bottom = axes[-2:]
    bottom.sharex(top)
    top.tick_params(labelbottom=False)
    if large:                     # the paper's figures 10 and 12: the transient as it is
        start = axes[0]
        scale, unit = _length_unit(float(norm[before].max()))
        for k, name in enumerate("xyz"):
            start.plot(t, e[:, k] / scale, color=f"C{k}", lw=1.0, label=f"e_{name}")
        _mark_time(start, result, split, label=False)
        start.set_xlim(t[0], min(t[-1], t[0] + 2.0 * (split.end - t[0])))
        start.set(xlabel="t (s)", ylabel=f"e ({unit})")
        start.set_title(f"position error e = p_d − p: the {split.cause.split(' ')[0]} "
                        "(shaded) and as long again", fontsize="medium", loc="left")
        _legend(start)
    positive = norm > 0
    if positive.any():
        top.semilogy(t, np.where(positive, norm, np.nan), color="k", lw=1.0, label="‖e‖")
        lows = [np.percentile(norm[positive], 1.0)]
        if positive[steady].any():
            lows.append(norm[steady][positive[steady]].min())
        top.set_ylim(0.5 * min(lows), 2.0 * norm.max())
    else:
        top.plot(t, norm, color="k", lw=1.0, label="‖e‖")
    top.plot(t[int(np.argmax(norm))], norm.max(), "v", color="C3", ms=5,
             label=f"peak: {_length(float(norm.max()))}")
    if split.clipped:
        top.axhline(peak, color="C3", lw=0.8, ls=":",
                    label=f"peak after the {split.cause.split(' ')[0]}: {_length(peak)}")
    _mark_time(top, result, split, label=True)
    top.set_ylabel("‖e‖ (m, log scale)")
    top.set_title("‖e‖, the whole run", fontsize="medium", loc="left")
    _legend(top)
    scale, unit = _length_unit(peak)
    for k, name in enumerate("xyz"):
        bottom.plot(t, e[:, k] / scale, color=f"C{k}", lw=1.0, label=f"e_{name}")
    limits = _limits(e[steady] / scale)
    bottom.set_ylim(*limits)
    _mark_time(bottom, result, split, label=False)
    bottom.set_ylabel(f"e ({unit})")
    bottom.set_xlabel("t (s)")
    out = _peak_outside(e[before] / scale, limits)
    _panel_title(bottom, "e_x, e_y, e_z", split,
                 "" if out is None else f"the transient clipped: peak ‖e‖ "
                                        f"{_length(float(norm[before].max()))} (see above)")
    _legend(bottom)
    fig.suptitle(_title(result), fontsize="medium")
    return fig


def _limit_lines(ax, t_min, t_max, show_max=True):
    """t_min and t_max (each one value, or the cables' own: a line per distinct value)."""
    for values, style, name in ((t_min, ":", "t_min"), (t_max, "--", "t_max")):
        if name == "t_max" and not show_max:
            continue
        distinct = np.unique(values)
        for k, value in enumerate(distinct):
            ax.axhline(value, color="k", lw=0.8, ls=style,
                       label=f"{name} = {limit_text(distinct)} N" if k == 0 else None)


def _tension_axis(ax, T, t_min, t_max) -> str:
    """Scale the axis to the tensions T and t_min; draw t_min, and t_max too when it lies near
    the data. Returns a note naming t_max when it is off the axis ("" otherwise)."""
    lo, hi = _limits(T, include=np.unique(t_min), pad=0.0)
    span = hi - lo
    shown = np.max(t_max) <= hi + 0.5 * max(span, 1e-3 * max(abs(hi), 1.0))
    if shown:
        hi = float(np.max(t_max))
    ax.set_ylim(*_limits([lo, hi]))
    _limit_lines(ax, t_min, t_max, show_max=shown)
    return "" if shown else f"t_max = {limit_text(np.unique(t_max))} N, off the axis"


def tension_figure(result) -> Figure:
    """The commanded cable tensions versus time: the whole run's range over the cables against
    t_min and t_max, then the C4's upper pairs and lower cables apart (a generic robot's in two
    halves of its cable order), scaled to the tensions after the transient."""
    fig = Figure(figsize=(10.0, 8.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True, height_ratios=(1.0, 1.6, 1.6))
    split = phases(result)
    t, names, m = result.t, result.cable_names, len(result.cable_names)
    steady = split.steady(len(t))
    t_min, t_max = result.scenario.allocator.bounds(m)
    T = result.tensions
    overview = axes[0]
    overview.fill_between(t, T.min(axis=1), T.max(axis=1), color="C0", alpha=0.5, lw=0.5,
                          label=f"lowest to highest of the {m} cables")
    _limit_lines(overview, t_min, t_max)
    overview.set_ylim(*_limits(T, include=(t_min.min(), t_max.max()), pad=0.05))
    _mark_time(overview, result, split, label=True)
    overview.set_ylabel("T (N)")
    overview.set_title("commanded tensions, the whole run", fontsize="medium", loc="left")
    _legend(overview)
    groups = (((slice(0, 8), "upper cables"), (slice(8, 12), "lower cables")) if m == 12
              else ((slice(0, m // 2), f"cables 1 … {m // 2}"),
                    (slice(m // 2, m), f"cables {m // 2 + 1} … {m}")))
    for ax, (cables, label) in zip(axes[1:], groups):
        for k in range(m)[cables]:
            ax.plot(t, T[:, k], lw=1.0, label=names[k])
        notes = [_tension_axis(ax, T[steady, cables], t_min[cables], t_max[cables])]
        before = T[:split.start if split.clipped else 0, cables]
        out = _peak_outside(before, ax.get_ylim())
        if out is not None:
            k = np.argwhere(before == out)[0, 1]
            notes.insert(0, f"the transient clipped: peak {out:.5g} N "
                            f"(cable {names[range(m)[cables][k]]})")
        _mark_time(ax, result, split, label=False)
        ax.set_ylabel("T (N)")
        _panel_title(ax, label, split, "; ".join(n for n in notes if n))
        _legend(ax, ncol=2 if m > 12 else 1)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(_title(result), fontsize="medium")
    return fig


FIGURES = {"path": path_figure, "errors": error_figure, "tensions": tension_figure}


def save_plots(result, directory, prefix: str = "", dpi: int = 120) -> list[Path]:
    """Write path.png, errors.png and tensions.png (each atomically) into `directory`."""
    directory = Path(directory)
    paths = []
    for name, make in FIGURES.items():
        path = directory / f"{prefix}{name}.png"
        fig = make(result)
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
        paths.append(path)
    return paths
