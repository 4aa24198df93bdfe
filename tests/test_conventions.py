"""diagrams/conventions.md and its figure against the geometry; no file points outside the repository."""

import subprocess
from pathlib import Path

import numpy as np
import pytest

from c4drake.plots.conventions import CONVENTIONS_POSITION, conventions_figure

ROOT = Path(__file__).resolve().parent.parent


def _drawn(fig, gid):
    """The (n, 2) data of the marker line named `gid` in any of the figure's axes."""
    lines = [line for ax in fig.axes for line in ax.get_lines() if line.get_gid() == gid]
    assert len(lines) == 1, f"{gid}: {len(lines)} lines"
    return np.column_stack(lines[0].get_data())


@pytest.mark.parametrize("heights", [[3.0] * 4, [3.0, 10.0, 20.0, 40.0]])
def test_conventions_figure_draws_the_geometry_points(geometry, heights):
    g = geometry.with_lower_pulley_heights(heights)
    P = np.asarray(CONVENTIONS_POSITION)
    fig, anchors, attachments = conventions_figure(g)
    A, B = g.anchor_points(), g.attachment_points(P)
    for k, name in enumerate(g.cable_names):
        np.testing.assert_array_equal(anchors[name], A[k])
        np.testing.assert_array_equal(attachments[name], B[k])
    # The conventions the document states, from the points (not from the code that made them):
    # corner i at 45° + 90°(i − 1), counter-clockwise from (+x, +y), carries lower pulley 4 + i.
    for i in range(4):
        phi = np.deg2rad(45.0 + 90.0 * i)
        corner = 25.0 * np.sqrt(2) * np.array([np.cos(phi), np.sin(phi)])
        np.testing.assert_allclose(A[8 + i, :2], corner, atol=1e-12)
        np.testing.assert_allclose(A[8 + i, 2], heights[i])
        # Lower cable 4 + i: midpoint of the top edge facing corner i.
        np.testing.assert_allclose(B[8 + i] - P, 0.5 * np.array([np.cos(phi), np.sin(phi), 1.0]),
                                   atol=1e-12)
    np.testing.assert_allclose(A[:8, 2], 50.0)
    np.testing.assert_allclose((B[:8] - P)[:, 2], -0.5)
    # What is drawn is those points, in each view's projection.
    np.testing.assert_array_equal(_drawn(fig, "top anchors"), A[:, :2])
    np.testing.assert_array_equal(_drawn(fig, "side anchors"), A[:, [0, 2]])
    np.testing.assert_array_equal(_drawn(fig, "crossbar anchors"), A[:2, :2])
    np.testing.assert_array_equal(_drawn(fig, "cube upper attachments"), B[:8, :2])
    np.testing.assert_array_equal(_drawn(fig, "cube lower attachments"), B[8:, :2])
    np.testing.assert_array_equal(_drawn(fig, "cube side upper attachments"), B[:8, [0, 2]])
    np.testing.assert_array_equal(_drawn(fig, "cube side lower attachments"), B[8:, [0, 2]])
    for view in ("top position", "cube position"):
        np.testing.assert_array_equal(_drawn(fig, view), P[None, :2])
    # Every labelled pulley names its cable at the drawn point.
    labels = {t.get_text(): np.asarray(t.xy) for ax in fig.axes for t in ax.texts}
    for k in range(2):
        np.testing.assert_array_equal(labels[f"pulley {g.cable_names[k]}"], A[k, :2])


def test_committed_conventions_figure_is_the_geometry_one(geometry, tmp_path):
    import matplotlib.image

    from c4drake.io import save_figure

    fresh = save_figure(conventions_figure(geometry)[0], tmp_path / "conventions.png", dpi=90)
    committed = matplotlib.image.imread(ROOT / "diagrams" / "conventions.png")
    drawn = matplotlib.image.imread(fresh)
    assert committed.shape == drawn.shape
    # Fonts may render a little differently elsewhere; a moved point or line changes far more.
    assert np.mean(np.abs(committed - drawn) > 0.25) < 2e-3, \
        "diagrams/conventions.png is stale: regenerate it (see diagrams/conventions.md)"


def test_conventions_document_names_the_figure():
    text = (ROOT / "diagrams" / "conventions.md").read_text(encoding="utf-8")
    assert "conventions.png" in text
    for word in ("1a 1b 2a 2b 3a 3b 4a 4b 5 6 7 8", "counter-clockwise", "J T = w"):
        assert word in text


def _tracked_files():
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True,
                             check=True).stdout
        return [ROOT / p for p in out.decode().split("\0") if p]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", ".venv", "__pycache__", ".pytest_cache", ".hypothesis", "results", "build"}
        return [p for p in ROOT.rglob("*")
                if p.is_file() and not skip.intersection(p.relative_to(ROOT).parts)]


def test_no_file_points_to_a_folder_users_do_not_have():
    needle = b"shared" + b"/"
    offenders = [str(p.relative_to(ROOT)) for p in _tracked_files()
                 if p.is_file() and needle in p.read_bytes()]
    assert not offenders, f"these files mention {needle.decode()!r}: {offenders}"
