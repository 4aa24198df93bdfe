"""The result plots (path.png, errors.png, tensions.png): axis limits and titles as drawn."""

from pathlib import Path

import numpy as np
import pytest

from c4drake.plots.simulation import FIGURES, tension_figure
from c4drake.scenario import load_scenario
from c4drake.results import SimulationResult

WALL = Path(__file__).resolve().parent.parent / "diagrams" / "contour_crafting_wall.yaml"


def _result(tensions, z, infeasible=()):
    """A wall-scenario result with the given tensions (N × 12) and desired heights (N,)."""
    scenario = load_scenario(WALL)
    n = len(z)
    t = np.linspace(0.0, 300.0, n)
    desired = np.column_stack([5.0 * np.cos(t / 50), 3.0 * np.sin(t / 50), z])
    status = np.zeros(n)
    status[list(infeasible)] = SimulationResult.status_names.index("infeasible")
    zeros = np.zeros((n, 3))
    return SimulationResult(t=t, position=desired + 1e-4, desired_position=desired,
                            orientation=zeros, velocity=zeros, desired_velocity=zeros,
                            angular_velocity=zeros, desired_wrench=np.zeros((n, 6)),
                            tensions=tensions, allocation_status=status, slack_events=[],
                            scenario=scenario)


def _wall_like(n=601, peak=270.0):
    """Tensions between 100 N and `peak`, on a helix from z = 3.0 to 3.1 m (the wall's range)."""
    phase = np.linspace(0.0, 6.0, n)[:, None] + np.arange(12)[None, :]
    return 100.0 + (peak - 100.0) * 0.5 * (1 + np.sin(phase)), np.linspace(3.0, 3.1, n)


def test_tension_axis_is_scaled_to_the_tensions_not_to_t_max():
    T, z = _wall_like()
    fig = tension_figure(_result(T, z))
    for ax, cables in zip(fig.axes, (slice(0, 8), slice(8, 12))):
        lo, hi = ax.get_ylim()
        data_lo, data_hi = T[:, cables].min(), T[:, cables].max()
        span = data_hi - data_lo
        # The data fill the axis (within 10 % of their span at either end), not 2 % of 0–10 kN.
        assert data_lo - 0.1 * span <= lo <= data_lo and data_hi <= hi <= data_hi + 0.1 * span
        # t_min is a line; t_max = 10 kN, far above, is named on the axes instead.
        assert [line.get_label() for line in ax.get_lines()
                if line.get_label().startswith("t_")] == ["t_min = 100 N"]
        assert any(text.get_text() == "t_max = 10000 N, off the axis" for text in ax.texts)


def test_tension_axis_shows_t_max_as_a_line_when_the_tensions_reach_it():
    T, z = _wall_like(peak=9_800.0)
    fig = tension_figure(_result(T, z))
    for ax in fig.axes:
        lo, hi = ax.get_ylim()
        span = 10_000.0 - 100.0
        assert 100.0 - 0.1 * span <= lo < 100.0 and 10_000.0 < hi <= 10_000.0 + 0.1 * span
        limits = [line for line in ax.get_lines() if line.get_label().startswith("t_")]
        assert [line.get_label() for line in limits] == ["t_min = 100 N", "t_max = 10000 N"]
        assert [line.get_ydata()[0] for line in limits] == [100.0, 10_000.0]
        assert not ax.texts


def _title_inside_figure(fig, ax, margin=0.01):
    """Whether the title lies inside the figure with `margin` (a fraction of its width) to spare."""
    fig.canvas.draw()
    box, width = ax.title.get_window_extent(), fig.bbox.width
    inside = box.x0 >= margin * width and box.x1 <= (1 - margin) * width
    return inside and box.y1 <= fig.bbox.height, ax.title


@pytest.mark.parametrize("name", sorted(FIGURES))
@pytest.mark.parametrize("infeasible", [(), range(100, 140)])
def test_titles_give_the_height_range_fit_and_mention_shading_only_if_shaded(name, infeasible):
    T, z = _wall_like()
    fig = FIGURES[name](_result(T, z, infeasible))
    ax = fig.axes[0]
    inside, title = _title_inside_figure(fig, ax)
    assert inside, f"{name}: the title {title.get_text()!r} is cut off"
    assert "z = 3–3.1 m" in title.get_text() and "h = 0 m" in title.get_text()
    shaded = [c for a in fig.axes for c in a.collections if c.get_label() == "_infeasible"]
    if name == "tensions":
        assert ("shaded" in title.get_text()) == bool(infeasible) == bool(shaded)


def test_title_of_a_level_path_gives_one_height():
    T, z = _wall_like()
    fig = FIGURES["path"](_result(T, np.full_like(z, 5.0)))
    assert "z = 5 m," in fig.axes[0].get_title()
