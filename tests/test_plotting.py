"""The result plots (path.png, errors.png, tensions.png): the axes hold the run, not its
transient; t_min and t_max are drawn; legends stay off the data; nothing is cut off."""

from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.patches import Rectangle, Polygon

from c4drake.plots.simulation import FIGURES, STARTUP_FACTOR, phases, tension_figure
from c4drake.run.results import Event, SimulationResult
from c4drake.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
WALL = DIAGRAMS / "contour_crafting_wall.yaml"


def _result(scenario, t, desired, position, tensions, status=None, events=(), name=""):
    n = len(t)
    zeros = np.zeros((n, 3))
    return SimulationResult(t=t, position=position, desired_position=desired,
                            orientation=zeros, velocity=zeros, desired_velocity=zeros,
                            angular_velocity=zeros, desired_wrench=np.zeros((n, 6)),
                            tensions=tensions, allocation_status=np.zeros(n) if status is None
                            else status, slack_events=[], scenario=scenario,
                            events=list(events), name=name)


def _wall(tensions, z, infeasible=()):
    """A wall-scenario result with the given tensions (N × 12) and desired heights (N,)."""
    n = len(z)
    t = np.linspace(0.0, 300.0, n)
    desired = np.column_stack([5.0 * np.cos(t / 50), 3.0 * np.sin(t / 50), z])
    status = np.zeros(n)
    status[list(infeasible)] = SimulationResult.status_names.index("infeasible")
    return _result(load_scenario(WALL), t, desired, desired + 1e-4, tensions, status)


def _wall_like(n=601, peak=270.0):
    """Tensions between 100 N and `peak`, on a helix from z = 3.0 to 3.1 m (the wall's range)."""
    phase = np.linspace(0.0, 6.0, n)[:, None] + np.arange(12)[None, :]
    return 100.0 + (peak - 100.0) * 0.5 * (1 + np.sin(phase)), np.linspace(3.0, 3.1, n)


def _ramped_break():
    """The cable-break scenario for 30 s: a 10 s ramp-in with 5 cm of error and tensions up to
    3 kN, then 0.2 mm of error and 100–270 N; cable 5 breaks at t = 15 s."""
    scenario = load_scenario(DIAGRAMS / "cable_break.yaml", duration=30.0)
    t = np.linspace(0.0, 30.0, 601)
    desired = np.column_stack([15 * np.cos(t / 60 * 2 * np.pi), 15 * np.sin(t / 60 * 2 * np.pi),
                               np.full_like(t, 3.0)])
    ramp = t < 10.0
    error = np.where(ramp, 0.05 * np.sin(np.pi * t / 10.0), 2e-4 * np.sin(t))
    position = desired - np.column_stack([error, 0.5 * error, 0.0 * error])
    T, _ = _wall_like(len(t))
    T[ramp] += 3000.0 * np.sin(np.pi * t[ramp] / 10.0)[:, None]
    return _result(scenario, t, desired, position, T,
                   events=[Event(15.0, "fault", "5", "cable_break")], name="cable_break")


@pytest.fixture(scope="module")
def main_job():
    """The README's main job, its first 3 s: the paper's circle started 1.67 m off the path."""
    from c4drake.run.simulation import simulate
    result = simulate(load_scenario(DIAGRAMS / "paper_circle.yaml", duration=3.0))
    result.name = "paper_circle"
    return result


def _renderer(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _panels(fig):
    """The axes that hold data (the path figure's legend has a cell of its own)."""
    return [ax for ax in fig.axes if ax.lines or ax.collections]


def _shown(ax, values):
    lo, hi = ax.get_ylim()
    return lo <= np.min(values) and np.max(values) <= hi


# --- the axes hold the run after its transient ----------------------------------------------

def test_main_job_tensions_are_scaled_to_the_lap_not_the_start(main_job):
    r = main_job
    lap = r.t >= 1.5                       # the start-up is over well before: ‖e‖ < 1 µm
    assert np.linalg.norm(r.position_error()[lap], axis=1).max() < 1e-6
    fig = tension_figure(r)
    overview, upper, lower = fig.axes
    for ax, cables in ((upper, slice(0, 8)), (lower, slice(8, 12))):
        T = r.tensions[lap, cables]
        data = max(T.max(), 0.0) - min(T.min(), 0.0)            # t_min = 0 N is drawn too
        lo, hi = ax.get_ylim()
        assert _shown(ax, T) and hi - lo <= 1.2 * data, (ax.get_ylim(), T.min(), T.max())
    # The start (up to t_max = 10 kN) stays visible on the whole-run panel.
    assert _shown(overview, r.tensions) and _shown(overview, [0.0, 10_000.0])


def test_main_job_tracking_error_is_scaled_to_the_lap(main_job):
    r = main_job
    lap = r.t >= 1.5
    e = r.position_error()
    steady_peak = np.abs(e[lap]).max()
    fig = FIGURES["errors"](r)
    components, whole, after = fig.axes
    # The lap's error panel spans less than 10× the lap's peak, not the start's 2 m; its unit
    # fits (nm here: the lap's error is ≈ 0.1 µm).
    unit = {"m": 1.0, "mm": 1e-3, "µm": 1e-6, "nm": 1e-9}[after.get_ylabel()[3:-1]]
    lo, hi = (v * unit for v in after.get_ylim())
    assert lo <= e[lap].min() and e[lap].max() <= hi
    assert hi - lo < 10.0 * steady_peak, (hi - lo, steady_peak)
    assert 1.0 <= steady_peak / unit < 1000.0
    # The whole run, on a log scale, holds both the start's 2 m and the lap's level.
    norm = np.linalg.norm(e, axis=1)
    assert whole.get_yscale() == "log" and _shown(whole, [norm.max(), norm[lap].min()])
    # The paper's figure 10 (e_x, e_y of the whole run, in m) is kept on top.
    assert components.get_ylabel() == "e (m)" and _shown(components, e)


def test_main_job_path_axes_hold_the_path_and_the_start(main_job):
    r = main_job
    ax = FIGURES["path"](r).axes[0]
    points = np.vstack([r.desired_position[:, :2], r.position[r.t >= 1.5, :2],
                        r.position[:1, :2]])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 <= points[:, 0].min() and points[:, 0].max() <= x1
    assert y0 <= points[:, 1].min() and points[:, 1].max() <= y1
    assert max(x1 - x0, y1 - y0) <= 1.2 * np.ptp(points, axis=0).max()


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_each_figure_scales_to_the_samples_after_the_ramp_in(name):
    """With a ramp-in (the result's own mask, `after_ramp_in`), the time panels' limits hold
    the data after it, within a small factor of their range."""
    r = _ramped_break()
    after = r.after_ramp_in()
    assert phases(r).end == r.t[after][0] == 10.0
    fig = FIGURES[name](r)
    if name == "path":
        (x0, x1), (y0, y1) = fig.axes[0].get_xlim(), fig.axes[0].get_ylim()
        assert max(x1 - x0, y1 - y0) <= 1.2 * 30.0
    elif name == "errors":
        e = r.position_error()[after] * 1e6                      # µm: the steady 0.2 mm
        ax = fig.axes[-1]
        assert ax.get_ylabel() == "e (µm)" and _shown(ax, e)
        assert np.ptp(ax.get_ylim()) < 10 * np.abs(e).max()
    else:
        for ax, cables in zip(fig.axes[1:], (slice(0, 8), slice(8, 12))):
            T = r.tensions[after, cables]
            assert _shown(ax, T) and np.ptp(ax.get_ylim()) <= 1.2 * T.max(), ax.get_ylim()


def test_the_transient_is_shaded_and_its_clipped_peak_written(main_job):
    r = main_job
    split = phases(r)
    e = np.linalg.norm(r.position_error(), axis=1)
    level = STARTUP_FACTOR * e[r.steady_state_samples()].max()
    # The start-up ends at the first sample within the steady level (≈ 1.1 s here).
    assert 0.8 < split.end < 1.5 and e[split.start] <= level < e[:split.start].min()
    for name in FIGURES:
        fig = FIGURES[name](r)
        if name == "path":
            labels = fig.axes[0].get_legend_handles_labels()[1]
            assert any(label.startswith("actual, start-up") for label in labels)
            continue
        for ax in fig.axes:
            spans = [p for p in ax.patches if isinstance(p, (Rectangle, Polygon))
                     and p.get_facecolor()[:3] == pytest.approx((0.5, 0.5, 0.5))]
            assert spans, f"{name}: no shaded transient on {ax.get_title(loc='left')!r}"
            span = spans[0]
            x = (span.get_xy()[:, 0] if isinstance(span, Polygon)
                 else np.array([span.get_x(), span.get_x() + span.get_width()]))
            assert (x.min(), x.max()) == pytest.approx((0.0, split.end))
    tensions = tension_figure(r)
    for ax, cables in zip(tensions.axes[1:], (slice(0, 8), slice(8, 12))):
        peak = r.tensions[:split.start, cables].max()
        assert f"the transient clipped: peak {peak:.5g} N" in ax.get_title(loc="left")
    errors = FIGURES["errors"](r)
    assert "the transient clipped: peak ‖e‖ 2.08 m" in errors.axes[-1].get_title(loc="left")


def test_a_run_inside_its_ramp_in_is_shown_whole():
    r = _ramped_break()
    short = _result(r.scenario, r.t[:100], r.desired_position[:100], r.position[:100],
                    r.tensions[:100])
    split = phases(short)
    assert split.start is None and split.cause == "ramp-in (10 s)"
    fig = tension_figure(short)
    assert "it ended within its ramp-in (10 s)" in fig.axes[1].get_title(loc="left")
    for ax, cables in zip(fig.axes[1:], (slice(0, 8), slice(8, 12))):
        assert _shown(ax, short.tensions[:, cables])


# --- t_min and t_max, legends, clipping, titles ---------------------------------------------

def _limit_values(ax, name):
    return [line.get_ydata()[0] for line in ax.get_lines() if line.get_label().startswith(name)]


def test_tension_panel_draws_t_min_and_t_max_as_lines(main_job):
    overview = tension_figure(main_job).axes[0]
    assert _limit_values(overview, "t_min") == [0.0] and _limit_values(overview, "t_max") == [
        10_000.0]
    assert _shown(overview, [0.0, 10_000.0])


def test_tension_axis_is_scaled_to_the_tensions_not_to_t_max():
    T, z = _wall_like()
    fig = tension_figure(_wall(T, z))
    for ax, cables in zip(fig.axes[1:], (slice(0, 8), slice(8, 12))):
        lo, hi = ax.get_ylim()
        data_lo, data_hi = T[:, cables].min(), T[:, cables].max()
        span = data_hi - data_lo
        # The data fill the axis (within 10 % of their span at either end), not 2 % of 0–10 kN.
        assert data_lo - 0.1 * span <= lo <= data_lo and data_hi <= hi <= data_hi + 0.1 * span
        # t_min is a line; t_max = 10 kN, far above, is named in the panel's title instead.
        assert _limit_values(ax, "t_min") == [100.0] and _limit_values(ax, "t_max") == []
        assert "t_max = 10000 N, off the axis" in ax.get_title(loc="left")


def test_tension_axis_shows_t_max_as_a_line_when_the_tensions_reach_it():
    T, z = _wall_like(peak=9_800.0)
    fig = tension_figure(_wall(T, z))
    for ax in fig.axes[1:]:
        lo, hi = ax.get_ylim()
        span = 10_000.0 - 100.0
        assert 100.0 - 0.1 * span <= lo < 100.0 and 10_000.0 < hi <= 10_000.0 + 0.1 * span
        assert _limit_values(ax, "t_min") == [100.0] and _limit_values(ax, "t_max") == [
            10_000.0]
        assert "off the axis" not in ax.get_title(loc="left")


def _inside(box, xy):
    """Which display points `xy` (k × 2) lie inside the bounding box `box`."""
    return ((box.x0 <= xy[:, 0]) & (xy[:, 0] <= box.x1) & (box.y0 <= xy[:, 1])
            & (xy[:, 1] <= box.y1))


def _data_points(fig):
    """Display coordinates of every plotted point drawn inside its axes."""
    points = []
    for ax in _panels(fig):
        box = ax.get_window_extent()
        artists = [(line, line.get_xydata()) for line in ax.get_lines()
                   if len(line.get_xydata()) > 2]                  # not t_min/t_max, t_fault
        artists += [(c, np.vstack([p.vertices for p in c.get_paths()]))
                    for c in ax.collections if isinstance(c, PolyCollection)
                    and c.get_transform().contains_branch(ax.transData)]
        for artist, xy in artists:
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            shown = artist.get_transform().transform(xy)
            points.append(shown[_inside(box, shown)])
    return np.vstack(points)


CASES = {"main job": None, "ramp-in and break": _ramped_break,
         "filling the axes": lambda: _wall(*_wall_like())}


def _case(name, main_job):
    return main_job if CASES[name] is None else CASES[name]()


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("name", sorted(FIGURES))
def test_legends_cover_no_data_and_nothing_is_cut_off(name, case, main_job):
    fig = FIGURES[name](_case(case, main_job))
    renderer = _renderer(fig)
    points = _data_points(fig)
    assert len(points) > len(fig.axes) * 100
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + fig.legends
    assert legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        inside = _inside(box, points)
        assert not inside.any(), f"{name}: the legend covers {inside.sum()} plotted points"
    # Everything drawn (titles, labels, legends) lies inside the canvas, to a pixel.
    tight, canvas = fig.get_tightbbox(renderer), fig.bbox_inches
    pixel = 1.0 / fig.dpi
    assert (tight.x0 >= -pixel and tight.y0 >= -pixel and tight.x1 <= canvas.x1 + pixel
            and tight.y1 <= canvas.y1 + pixel), (name, tight.bounds, canvas.bounds)


def test_titles_name_the_scenario_the_controller_and_the_plant(main_job):
    for name in FIGURES:
        title = FIGURES[name](main_job).get_suptitle()
        assert title.startswith("paper_circle: computed torque, ω_n = 50 rad/s, ζ = 1")
        assert "rigid cables; h = 0 m, z = 3 m" in title
    cascade = load_scenario(DIAGRAMS / "realistic_circle_z3.yaml", duration=20.0)
    r = _ramped_break()
    title = FIGURES["errors"](_result(cascade, r.t, r.desired_position, r.position,
                                      r.tensions)).get_suptitle()
    assert ("cascade: winch loops ω_i = 50 rad/s, outer k_p = 0.5, k_i = 0.5 1/s, sampled every "
            "1 ms") in title and "ω_n" not in title
    assert "sagging (catenary) cables on winches, controller on the estimated state" in title
    assert "cable 5: cable break at t = 15 s" in FIGURES["path"](r).get_suptitle()


@pytest.mark.parametrize("name", sorted(FIGURES))
@pytest.mark.parametrize("infeasible", [(), range(100, 140)])
def test_titles_give_the_height_range_and_infeasible_commands_are_shaded_if_any(name,
                                                                                infeasible):
    T, z = _wall_like()
    fig = FIGURES[name](_wall(T, z, infeasible))
    title = fig.get_suptitle()
    assert "z = 3–3.1 m" in title and "h = 0 m" in title
    shaded = [c for a in fig.axes for c in a.collections
              if c.get_label() in ("command infeasible", "_infeasible")]
    if name != "path":
        assert bool(shaded) == bool(infeasible)


def test_title_of_a_level_path_gives_one_height():
    T, z = _wall_like()
    fig = FIGURES["path"](_wall(T, np.full_like(z, 5.0)))
    assert "z = 5 m" in fig.get_suptitle() and "z = 5–" not in fig.get_suptitle()
