"""The commands' figures (certify, compare, gains, workspace, statics, print, diagram,
montecarlo) show the run: the axes hold the data the command is about, caps and stopped runs are
marks, not values, legends and colour bars cover no plotted point, nothing is cut off, titles give
the conditions.
Built from small synthetic results (no simulation), except the statics figures (a 30° circle)."""

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.patches import Rectangle

from c4drake.plots import analysis, certify, comparison, printing, statics
from c4drake.plots.diagram import without_loggers
from c4drake.studies.certify import Certification, NonlinearCheck
from c4drake.studies.comparison import COLUMNS, Comparison
from c4drake.studies.gain_sweep import GainSweep


# --- what every figure must satisfy -------------------------------------------------------

def _renderer(fig):
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _inside(box, xy):
    return ((box.x0 <= xy[:, 0]) & (xy[:, 0] <= box.x1) & (box.y0 <= xy[:, 1])
            & (xy[:, 1] <= box.y1))


def _points(fig):
    """Display coordinates of every plotted data point inside its axes (lines of more than two
    points, scatter offsets; not reference lines or shading)."""
    out = []
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        box = ax.get_window_extent()
        for line in ax.get_lines():
            xy = np.asarray(line.get_xydata(), dtype=float)
            if len(xy) <= 2 and line.get_marker() in ("", "None", None):
                continue                                    # a reference line
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if len(xy):
                shown = line.get_transform().transform(xy)
                out.append(shown[_inside(box, shown)])
        for patch in ax.patches:                            # bars: their four corners
            if isinstance(patch, Rectangle) and np.isfinite(patch.get_height()):
                xy = patch.get_bbox().get_points()
                corners = np.array([xy[0], [xy[0, 0], xy[1, 1]], xy[1], [xy[1, 0], xy[0, 1]]])
                shown = ax.transData.transform(corners)
                out.append(shown[_inside(box, shown)])
        for c in ax.collections:
            if isinstance(c, PathCollection) and len(c.get_offsets()):
                xy = np.asarray(c.get_offsets(), dtype=float)
                shown = c.get_offset_transform().transform(xy[np.all(np.isfinite(xy), axis=1)])
                out.append(shown[_inside(box, shown)])
    return np.vstack(out) if out else np.empty((0, 2))


def _check_layout(fig, expect_legend=True):
    """Legends and colour bars cover no plotted point; everything drawn lies on the canvas."""
    renderer = _renderer(fig)
    points = _points(fig)
    assert len(points) > 0
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + fig.legends
    assert legends or not expect_legend
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    for artist in legends + bars:
        box = artist.get_window_extent(renderer)
        covered = _inside(box, points)
        assert not covered.any(), f"{artist} covers {covered.sum()} plotted points"
    for bar in bars:
        assert bar.get_ylabel() or bar.get_xlabel(), "a colour bar without a label"
    tight, pixel = fig.get_tightbbox(renderer), 1.0 / fig.dpi
    canvas = fig.bbox_inches
    assert (tight.x0 >= -pixel and tight.y0 >= -pixel and tight.x1 <= canvas.x1 + pixel
            and tight.y1 <= canvas.y1 + pixel), (tight.bounds, canvas.bounds)
    return renderer


def _axes_hold(ax, values, axis="y"):
    lo, hi = ax.get_ylim() if axis == "y" else ax.get_xlim()
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return lo <= v.min() and v.max() <= hi


# --- certify ------------------------------------------------------------------------------

def _certification(layers=3):
    xs = np.array([-24.0, 0.0, 24.0])
    grid = [(x, y) for x in xs for y in xs]
    heights = [(0.0, 3.0), (15.0, 18.0), (30.0, 33.0)][:layers]
    pos = np.array([[x, y, z] for _, z in heights for x, y in grid])
    layer = np.repeat(np.arange(layers), len(grid))
    n = len(pos)
    r = np.hypot(pos[:, 0], pos[:, 1]) / 34.0
    saturated = np.zeros(n, bool)
    saturated[[2, 8]] = True                       # (24, -24) and (24, 24) of the first layer
    radius = 0.99 + 0.008 * r
    radius[5] = 1.002                              # one unstable point
    gain = 2.0 + 3.0 * r
    gain[4] = np.inf                               # beyond the search
    delay = np.round(10.0 - 9.0 * r)
    delay[4] = np.inf
    for a in (radius, gain, delay):
        a[saturated] = np.nan
    return Certification("lqr_scheduled", "elastic", 0.001, heights, 0.0, layer, pos, saturated,
                         radius, gain, np.zeros(n), delay, np.zeros(n), failures=[""] * n)


def test_delay_margin_of_one_value_has_one_whole_tick():
    c = _certification(1)
    c.delay_margin_samples = np.where(np.isfinite(c.delay_margin_samples), 12.0,
                                      c.delay_margin_samples)
    fig = certify.certification_figure(c, "delay_margin_samples", "delay margin", None,
                                       "delay margin (samples)")
    _check_layout(fig)
    bar = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"][0]
    lo, hi = bar.get_ylim()
    assert [t for t in bar.get_yticks() if lo <= t <= hi] == [12.0]


def _nonlinear(c):
    return [(6, "stable", NonlinearCheck(c.positions[6], 2.0, 1e-3, 106.0, "diverges")),
            (0, "stable", NonlinearCheck(c.positions[0], 2.0, 1e-3, 1e-6, "settles"))]


@pytest.mark.parametrize("layers", [1, 3])
@pytest.mark.parametrize("name,column,label,bar", certify.MAPS)
def test_certification_maps(layers, name, column, label, bar):
    c = _certification(layers)
    fig = certify.certification_figure(c, column, label, _nonlinear(c), bar)
    _check_layout(fig)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == layers
    for ax in panels:                              # every point, the corners too, inside
        assert _axes_hold(ax, c.positions[:, 0], "x") and _axes_hold(ax, c.positions[:, 1])
    first = " ".join(panels[0].get_title().split())
    assert "9 points: 6 stable, 1 unstable, 2 saturated (not linearised)" in first
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "saturated (not linearised)" in labels and "nonlinear run diverges" in labels
    assert "1 disagreeing with the linear verdict" in fig.get_suptitle()
    colourbar = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(colourbar) == 1 and colourbar[0].get_ylabel() == bar
    if column == "delay_margin_samples":           # whole samples: integer ticks only
        ticks = [t for t in colourbar[0].get_yticks()
                 if colourbar[0].get_ylim()[0] <= t <= colourbar[0].get_ylim()[1]]
        assert ticks and np.allclose(ticks, np.round(ticks))
    if column != "spectral_radius":                # beyond the search: a mark, not a colour
        assert certify.BEYOND[column] in labels


# --- compare ------------------------------------------------------------------------------

def _comparison():
    nan = np.nan
    spec = [("computed_torque", "elastic", "realistic_circle_z3", "ok", 2.1e-3, 3e-3, 60.0),
            ("computed_torque", "catenary", "realistic_circle_z3", "diverged", nan, 1.667,
             6.3e-6),
            ("composite", "elastic", "realistic_circle_z3", "ok", 4.3e-6, 5e-6, 60.0),
            ("composite", "catenary", "realistic_circle_z3", "slack", 8e-4, 1e-3, 60.0),
            ("cascade", "elastic", "realistic_circle_z3", "ok", nan, 2.8e-3, 1.0),
            ("cascade", "catenary", "realistic_circle_z3", "failed", nan, nan, 0.4)]
    rows = []
    for controller, plant, path, status, tracked, peak, t_end in spec:
        row = {k: nan for k in COLUMNS}
        row.update(controller=controller, plant=plant, path=path, status=status, failure="",
                   message="", peak_error_tracking=tracked, peak_error=peak, t_end=t_end)
        rows.append(row)
    return Comparison(rows, 1.0)


def test_comparison_marks_stopped_runs_and_scales_to_the_measured_errors():
    fig = comparison.comparison_figure(_comparison(), max_error=0.1)
    _check_layout(fig)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    measured = np.array([2.1e-3, 4.3e-6, 8e-4, 2.8e-3]) * 1e3      # mm
    assert lo <= measured.min() and measured.max() <= hi
    bars = [p.get_height() for p in ax.patches if p.get_height() > 0]
    values = bars + [y for line in ax.get_lines() if line.get_transform() == ax.transData
                     for y in np.ravel(line.get_ydata())]
    assert max(values) <= 2.8 * 1.001   # the 100 mm cap and the 1667 mm start are no values
    assert np.allclose(sorted(bars), sorted([2.1, 4.3e-3, 0.8]))
    times = [t.get_text() for t in ax.texts]
    assert "t = 6.3e-06 s" in times and "t = 0.4 s" in times
    legend = ax.get_legend()
    hatched = [h.get_label() for h in legend.legend_handles if getattr(h, "get_hatch", None)
               and h.get_hatch()]
    assert hatched == ["a cable went slack"]       # the controllers' entries are plain
    assert "100 mm" in fig.get_suptitle()


# --- gains --------------------------------------------------------------------------------

def _sweep(period=0.0, zetas=(0.7, 1.0), heights=(3.0, 18.0)):
    pos = np.array([[x, 0.0, z] for z in heights for x in (0.0, 15.0)])
    omega = np.array([10.0, 50.0])
    P, W, Z = len(pos), len(omega), len(zetas)
    poles = np.empty((P, W, Z, 4), complex)
    for i, w in enumerate(omega):
        for j, zeta in enumerate(zetas):
            s = -zeta * w + 1j * w * np.sqrt(max(0.0, 1 - zeta ** 2))
            noise = 1e-7 * np.arange(P)[:, None]      # a double pole's rounding noise
            poles[:, i, j] = np.array([s, np.conj(s), s, np.conj(s)])[None, :] + noise * 1j
            if period:
                poles[:, i, j] = np.exp(poles[:, i, j] * period)
    margin = (np.abs(poles).max(axis=3) if period else poles.real.max(axis=3))
    stable = margin < (1.0 if period else 0.0)
    largest = np.full((P, Z), 300.0)
    largest[0] = np.inf                          # stable up to the search limit
    return GainSweep(pos, omega, np.asarray(zetas), period, poles, margin, stable,
                     np.ones((P, W, Z)), largest, failures=[""] * P)


@pytest.mark.parametrize("period", [0.0, 0.001])
def test_pole_map_shows_every_zeta_and_does_not_blow_up_noise(period):
    sweep = _sweep(period)
    fig = analysis.pole_map_figure(sweep, 1)
    _check_layout(fig)
    panels = [ax for ax in fig.axes if ax.lines]
    assert len(panels) == 2 and "ζ = 0.7" in panels[0].get_title() \
        and "ζ = 1" in panels[1].get_title()
    for ax, j in zip(panels, range(2)):
        poles = sweep.poles[:, 1, j].ravel()
        assert _axes_hold(ax, poles.real, "x") and _axes_hold(ax, poles.imag)
        lo, hi = ax.get_ylim()
        x0, x1 = ax.get_xlim()
        assert hi - lo >= 0.4 * (x1 - x0)          # not scaled to 1e-7 of noise
    labels = [t.get_text() for t in panels[-1].get_legend().get_texts()]
    assert "z = 3 m" in labels and "z = 18 m" in labels


def test_largest_stable_marks_the_search_limit():
    fig, ax, title = analysis.largest_stable_figure(_sweep(), 1e5)
    analysis.legend_beside(ax)
    _check_layout(fig)
    assert _axes_hold(ax, [300.0, 50.0, 250.0])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("search limit ω_n = 100000 rad/s" in t for t in labels)
    assert "2 of 8 (point, ζ) stable up to the search limit" in title


def test_disturbance_response_names_each_curve_once():
    omega = np.logspace(-1, 3, 50)
    H = np.zeros((50, 3, 3), complex)
    for i, k in enumerate((1.0, 1.0, 2.0)):          # x and y coincide
        H[:, i, i] = 1e-4 / (1 + 1j * omega / (10 * k))
    fig, ax, title = analysis.frequency_response_figure(
        omega, {"ω_n = 10, ζ = 1": H, "ω_n = 50, ζ = 1": H / 25}, "at [0, 0, 3] m")
    analysis.legend_beside(ax)
    _check_layout(fig)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["ω_n = 10, ζ = 1: x, y", "ω_n = 10, ζ = 1: z", "ω_n = 50, ζ = 1: x, y",
                      "ω_n = 50, ζ = 1: z"]
    assert "at [0, 0, 3] m" in title


# --- workspace ----------------------------------------------------------------------------

def test_height_limits_mark_the_search_range_not_a_limit(tmp_path, monkeypatch):
    from c4drake.plots import workspace
    from c4drake.studies.workspace import HeightLimits

    figures = []
    monkeypatch.setattr(workspace, "save_figure", lambda fig, path: figures.append(fig) or path)
    rows = [HeightLimits(np.zeros(2), [(0.5, 49.5)], (0.5, 49.5)),
            HeightLimits(np.zeros(2), [(0.5, 20.0), (24.0, 46.2)], (0.5, 49.5))]
    workspace.plot_height_limits([3.0, 40.0], {"(0, 0), t_max = 10000 N": rows},
                                 tmp_path / "h.png", "0 N ≤ T ≤ 10000 N, load 1000 N")
    fig = figures[0]
    _check_layout(fig)
    ax = fig.axes[0]
    bars = sorted((round(p.get_y(), 6), round(p.get_y() + p.get_height(), 6))
                  for p in ax.patches)
    assert bars == [(0.5, 20.0), (0.5, 49.5), (24.0, 46.2)]      # the gap is shown
    assert "1 of 2 feasible over the whole search range" in ax.get_title()
    assert "10000 N" in ax.get_title()


# --- statics ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def circle():
    from c4drake.paper.statics_report import circle_study
    return circle_study(step_deg=30.0)


@pytest.mark.parametrize("method", ["particular", "homogeneous", "qp", "p_norm"])
def test_statics_tensions_figure(circle, method):
    from c4drake.model.geometry import C4_CABLE_NAMES

    fig = statics.circle_tensions_figure(circle, method, C4_CABLE_NAMES)
    _check_layout(fig)
    ax = fig.axes[0]
    assert _axes_hold(ax, circle.tensions[method])
    title = ax.get_title()
    assert "circle centre (0, 0, 5) m, R = 15 m" in title
    assert ("10 N ≤ T ≤ 10000 N" in title) == (method in ("qp", "p_norm"))
    if method == "p_norm":
        assert "p = 2" in title


def test_statics_height_figure():
    from c4drake.paper.statics_report import height_study

    study = height_study(z=np.arange(41.0, 49.51, 2.0), step_deg=30.0)
    fig = statics.height_study_figure(study)
    _check_layout(fig)
    assert "h = 40 m" in fig.axes[0].get_title() and "10000 N" in fig.axes[0].get_title()


# --- print --------------------------------------------------------------------------------

def _print():
    t = np.linspace(0.0, 20.0, 401)
    travel = (t > 9.5) & (t < 10.5)
    e = np.where(travel, 0.05, 1e-3 + 5e-4 * np.sin(t))       # 50 mm on the travel
    error = np.column_stack([e, 0 * e, 0 * e])
    T = 200.0 + 50.0 * np.sin(t[:, None] + np.arange(12))
    T[travel] += 7000.0                                       # the lift between layers
    scenario = SimpleNamespace(plant=SimpleNamespace(model="rigid"),
                               allocator=SimpleNamespace(t_min=100.0, t_max=10_000.0))
    result = SimpleNamespace(t=t, tensions=T, scenario=scenario)
    layers = [SimpleNamespace(layer=0, z=2.2, start_time=0.0, clearance=0.35),
              SimpleNamespace(layer=1, z=2.3, start_time=9.5, clearance=0.30)]
    samples = printing.clearance_samples(len(t), 100)
    clearance = 0.36 - 0.02 * np.cos(t[samples])
    return result, layers, ~travel, error, samples, clearance


def test_print_errors_figure_is_scaled_to_the_printing():
    result, layers, on, error, _, _ = _print()
    fig = printing.print_errors_figure(result, layers, on, error, "two.gcode")
    _check_layout(fig)
    top, bottom = [ax for ax in fig.axes]
    assert _axes_hold(top, np.linalg.norm(error[on], axis=1) * 1e3)
    assert top.get_ylim()[1] < 10.0                           # not the 50 mm of the travel
    assert "travel peaks at 50 mm" in top.get_title(loc="left")
    assert _axes_hold(bottom, result.tensions[on]) and bottom.get_ylim()[1] < 1000.0
    assert "travel peaks at 7250 N" in bottom.get_title(loc="left")
    assert "two.gcode: 2 of 2 layers (Z = 2.2, 2.3 m)" in fig.get_suptitle()
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert "travel (not printing)" in labels and "while printing" in labels


def test_print_clearance_figure():
    result, layers, on, _, samples, clearance = _print()
    fig = printing.print_clearance_figure(result, layers, on, samples, clearance, "two.gcode")
    _check_layout(fig)
    ax = fig.axes[0]
    assert _axes_hold(ax, np.r_[clearance, 0.30, 0.35])
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("smallest: 0.34 m") for t in labels)
    assert len(printing.clearance_samples(10_000)) == printing.CLEARANCE_SAMPLES


# --- diagram ------------------------------------------------------------------------------

def test_diagram_folds_the_loggers_into_one_note():
    from c4drake.build import build_closed_loop
    from c4drake.commands.diagram import sorted_edges
    from c4drake.scenario import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parent.parent / "diagrams"
                             / "paper_circle.yaml")
    text = build_closed_loop(scenario).diagram.GetGraphvizString(max_depth=1)
    assert text.count("VectorLogSink") >= 6
    folded = sorted_edges(without_loggers(text))
    assert "VectorLogSink</B>" not in folded
    assert "logged (VectorLogSink): ee_state, desired_position" in folded
    for name in ("plant", "controller", "allocator", "trajectory_source"):
        assert f"name={name}" in folded
    nodes = set(re.findall(r"^(s\d+) \[", folded, re.M))
    for line in folded.splitlines():
        if "->" in line:
            a, b = (part.split(":")[0].strip() for part in line.split("->"))
            assert a in nodes and b in nodes                  # no edge to a removed node


# --- montecarlo ---------------------------------------------------------------------------

def test_monte_carlo_histogram_counts_the_stopped_runs_and_its_legend_covers_no_bar(
        tmp_path, monkeypatch):
    from c4drake.plots import monte_carlo as plots
    from c4drake.studies.monte_carlo import MonteCarlo

    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig) or path)
    rng = np.random.default_rng(3)
    ended = [{"peak_error_tracking": e, "failure": ""} for e in rng.lognormal(-5.0, 0.4, 60)]
    stopped = [{"peak_error_tracking": np.inf, "failure": "diverged"},
               {"peak_error_tracking": np.nan, "failure": "RuntimeError: x"}]
    study = MonteCarlo(np.zeros((62, 7)), ended + stopped, 1.0, 0)
    plots.plot_peak_error_histogram(study, tmp_path / "h.png", "realistic_circle_z3.yaml, 1 s")
    fig = figures[0]
    _check_layout(fig)
    ax = fig.axes[0]
    peaks = np.array([r["peak_error_tracking"] for r in ended]) * 1e3
    assert _axes_hold(ax, peaks, "x")
    title = ax.get_title()
    assert "62 runs" in title and "2 stopped early or failed (not shown)" in title
    assert "realistic_circle_z3.yaml, 1 s" in title
    assert sum(p.get_height() for p in ax.patches) == 60


def test_workspace_map_and_null_vector_figures(tmp_path, monkeypatch):
    from c4drake.plots import workspace

    figures = []
    monkeypatch.setattr(workspace, "save_figure", lambda fig, path: figures.append(fig) or path)
    u, v = np.meshgrid(np.linspace(-24.0, 24.0, 13), np.linspace(-24.0, 24.0, 13))
    margin = 800.0 - 2.0 * (u ** 2 + v ** 2)
    grid = SimpleNamespace(u=u, v=v, u_label="x (m)", v_label="y (m)", title="z = 3 m")
    wmap = SimpleNamespace(grid=grid, pulley_heights=[np.zeros(4), np.full(4, 15.0)],
                           tension_margin=np.stack([margin, margin - 300.0]),
                           feasible=np.stack([margin >= 0, margin >= 300.0]),
                           t_min=10.0, t_max=10_000.0)
    workspace.plot_map(wmap, tmp_path / "m.png")
    fig = figures[-1]
    renderer = _renderer(fig)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    bar, = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bar.get_ylabel() == "tension margin s* (N)"
    box = bar.get_window_extent(renderer)
    for ax in panels:                                   # the colour bar beside the maps
        assert not box.overlaps(ax.get_window_extent(renderer))
        assert ax.get_xlim() == (-26.0, 26.0) and ax.get_ylim() == (-26.0, 26.0)   # the grid
    tight, pixel = fig.get_tightbbox(renderer), 1.0 / fig.dpi
    assert (tight.x0 >= -pixel and tight.y0 >= -pixel and tight.x1 <= fig.bbox_inches.x1 + pixel
            and tight.y1 <= fig.bbox_inches.y1 + pixel)
    assert "10 N ≤ T ≤ 10000 N" in fig._suptitle.get_text()
    assert [ax.get_title().split(":")[0] for ax in fig.axes[:2]] == ["h = 0 m", "h = 15 m"]

    study = SimpleNamespace(z=np.linspace(5.0, 45.0, 9), c_min=[np.linspace(50.0, 400.0, 9)],
                            c_max=[np.linspace(5000.0, 900.0, 9)], exists=[np.ones(9, bool)])
    workspace.plot_null_vector_study(study, ["centre"], tmp_path / "n.png",
                                     "lower pulleys at h = 40 m, 10 N ≤ T ≤ 10000 N")
    fig = figures[-1]
    _check_layout(fig)
    ax = fig.axes[0]
    assert _axes_hold(ax, np.concatenate([study.c_min[0], study.c_max[0]]))
    assert "h = 40 m" in ax.get_title()


def test_a_map_of_one_value_has_one_tick_that_names_it():
    c = _certification(1)
    held = c.held
    c.spectral_radius[held] = 0.9573396 + 1e-12 * np.arange(held.sum())
    fig = certify.certification_figure(c, "spectral_radius", "spectral radius", None, "max |z|")
    bar, = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert [t.get_text() for t in bar.get_yticklabels()] == ["0.9573396"]
    assert bar.get_ylabel() == "max |z| (every point 0.9573396)"


def test_workspace_interference_figure(tmp_path, monkeypatch):
    from c4drake.plots import workspace

    figures = []
    monkeypatch.setattr(workspace, "save_figure", lambda fig, path: figures.append(fig) or path)
    u, v = np.meshgrid(np.linspace(-24.0, 24.0, 13), np.linspace(-24.0, 24.0, 13))
    distance = 0.02 + 0.01 * np.hypot(u, v)
    grid = SimpleNamespace(u=u, v=v, u_label="x (m)", v_label="y (m)", title="z = 5 m")
    workspace.plot_interference(grid, [3.0, 20.0], np.stack([distance, distance + 0.1]), 0.05,
                                tmp_path / "i.png", "straight cables")
    fig = figures[-1]
    renderer = _renderer(fig)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    bar, = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert bar.get_ylabel() == "least cable–cable or cable–tower distance (m)"
    box = bar.get_window_extent(renderer)
    for ax in panels:                                   # the colour bar beside the maps
        assert not box.overlaps(ax.get_window_extent(renderer))
        assert ax.get_xlim() == (-26.0, 26.0) and ax.get_ylim() == (-26.0, 26.0)
    tight, pixel = fig.get_tightbbox(renderer), 1.0 / fig.dpi
    assert (tight.x0 >= -pixel and tight.y0 >= -pixel and tight.x1 <= fig.bbox_inches.x1 + pixel
            and tight.y1 <= fig.bbox_inches.y1 + pixel)
    title = fig._suptitle.get_text()
    assert "z = 5 m" in title and "≥ 0.05 m" in title and "straight cables" in title
    free = (distance >= 0.05).mean()
    assert panels[0].get_title() == f"h = 3 m: free {free:.1%}, least 0.02 m"
    assert panels[1].get_title().startswith("h = 20 m: free 100.0%")
