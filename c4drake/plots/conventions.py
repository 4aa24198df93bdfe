"""The figure of the model's conventions (diagrams/conventions.md), drawn from the geometry itself."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from c4drake.model.geometry import C4Geometry, CORNER_DIAGONALS, CORNER_TANGENTS

#: The end-effector position drawn in `conventions_figure`: the paper's circle at θ = 30°, m.
CONVENTIONS_POSITION = (15.0 * np.cos(np.pi / 6), 15.0 * np.sin(np.pi / 6), 5.0)


def _mark(ax, points, gid, style, **kwargs):
    """Plot (n, 2) points as markers; the Line2D's gid names them (for the tests)."""
    ax.plot(points[:, 0], points[:, 1], style, gid=gid, **kwargs)


def _label(ax, xy, text, offset, fontsize=8, **kwargs):
    ax.annotate(text, xy, xytext=offset, textcoords="offset points", ha="center", va="center",
                fontsize=fontsize, **kwargs)


def conventions_figure(geometry=None, position=CONVENTIONS_POSITION):
    """The C4's conventions drawn from `geometry` (diagrams/conventions.png).

    Top view of the frame (corners 1–4, crossbars, every cable), crossbar 1 with pulleys 1a, 1b and
    the end-effector cube from above; side view of the frame and of the cube. Returns (figure,
    anchors, attachments): the pulleys a_k and the attachment points P + b_k (at `position`) it
    drew, as {cable name: xyz}.
    """

    g = geometry or C4Geometry()
    P = np.asarray(position, dtype=float)
    A, B = g.anchor_points(), g.attachment_points(P)
    names = g.cable_names
    a, H, s, b = 0.5 * g.frame_side, g.frame_height, g.ee_side, g.crossbar_width
    corners = a * np.sign(CORNER_DIAGONALS[:, :2])
    colours = ["C0"] * 8 + ["C3"] * 4

    fig = Figure(figsize=(13.0, 8.6), layout="constrained")
    grid = fig.add_gridspec(2, 3)
    top, bar, cube = (fig.add_subplot(grid[0, k]) for k in range(3))
    side, cube_side = fig.add_subplot(grid[1, :2]), fig.add_subplot(grid[1, 2])

    square = np.vstack([corners, corners[:1]])
    top.plot(square[:, 0], square[:, 1], color="0.4", lw=1.5)
    for k in range(g.num_cables):
        top.plot(*np.c_[B[k, :2], A[k, :2]], color=colours[k], lw=0.6)
    for i in range(4):
        top.plot(*A[2 * i:2 * i + 2, :2].T, color="k", lw=3)
        _label(top, corners[i], f"corner {i + 1}\n(lower pulley {i + 5})",
               tuple(28 * np.sign(corners[i])))
    _mark(top, A[:, :2], "top anchors", "k.", ms=4)
    _mark(top, P[None, :2], "top position", "ks", ms=5)
    _label(top, P[:2], "P", (8, 8))
    top.annotate("", (0.35 * a, 0), (0, 0), arrowprops=dict(arrowstyle="->"))
    top.annotate("", (0, 0.35 * a), (0, 0), arrowprops=dict(arrowstyle="->"))
    _label(top, (0.35 * a, 0), "x", (8, -6))
    _label(top, (0, 0.35 * a), "y", (-6, 8))
    top.set_title("top view: frame (side a), crossbars (black),\nupper (blue) and lower (red) cables",
                  fontsize=9)
    top.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", xlim=(-1.6 * a, 1.6 * a),
            ylim=(-1.6 * a, 1.6 * a))

    c1 = corners[0]
    bar.plot([c1[0] - 2 * b, c1[0]], [c1[1], c1[1]], color="0.4", lw=1.5)
    bar.plot([c1[0], c1[0]], [c1[1] - 2 * b, c1[1]], color="0.4", lw=1.5)
    bar.plot(*A[:2, :2].T, color="k", lw=3)
    centre = A[:2, :2].mean(axis=0)
    for k in range(2):
        toward = (B[k, :2] - A[k, :2]) / np.linalg.norm(B[k, :2] - A[k, :2])
        bar.plot(*np.c_[A[k, :2], A[k, :2] + 0.8 * b * toward], color="C0", lw=1)
        _label(bar, A[k, :2], f"pulley {names[k]}", (-30, 12) if k == 0 else (36, -10))
    _mark(bar, A[:2, :2], "crossbar anchors", "ko", ms=5)
    for vec, text in ((CORNER_DIAGONALS[0], "d₁"), (CORNER_TANGENTS[0], "u₁")):
        tip = centre + 0.45 * b * vec[:2]
        bar.annotate("", tip, centre, arrowprops=dict(arrowstyle="->", color="C2"))
        _label(bar, tip, text, (10, 4), color="C2", fontsize=10)
    _label(bar, c1, f"corner 1, post with\nlower pulley 5 at h = {g.lower_pulley_heights[0]:g} m",
           (-20, 26))
    _mark(bar, c1[None, :], "crossbar post", "ks", ms=5)
    bar.set_title(f"crossbar 1 (top view) at z = H = {H:g} m, width b = {b:g} m,\n"
                  "perpendicular to the diagonal d₁; pulley 1a at its +u₁ end", fontsize=9)
    bar.set(xlabel="x (m)",
            ylabel="y (m)", aspect="equal", xlim=(c1[0] - 2 * b, c1[0] + 0.6 * b),
            ylim=(c1[1] - 2 * b, c1[1] + 0.6 * b))

    outline = np.vstack([B[[0, 4, 2, 6], :2][[0, 2, 1, 3]], B[:1, :2]])
    cube.plot(outline[:, 0], outline[:, 1], color="0.3", lw=1.5)
    for k in range(g.num_cables):
        toward = (A[k, :2] - B[k, :2]) / np.linalg.norm(A[k, :2] - B[k, :2])
        cube.plot(*np.c_[B[k, :2], B[k, :2] + 0.35 * s * toward], color=colours[k], lw=1)
    vertices = {}
    for k in range(8):
        vertices.setdefault(tuple(np.round(B[k, :2], 9)), []).append(names[k])
    for xy, cables in vertices.items():
        _label(cube, xy, " ".join(cables), tuple(16 * np.sign(np.round(np.subtract(xy, P[:2]), 9))))
    for k in range(8, 12):
        _label(cube, B[k, :2], names[k], tuple(-12 * CORNER_DIAGONALS[k - 8, :2]), color="C3")
    _mark(cube, B[:8, :2], "cube upper attachments", "o", color="C0", ms=5)
    _mark(cube, B[8:, :2], "cube lower attachments", "s", color="C3", ms=5)
    _mark(cube, P[None, :2], "cube position", "k+", ms=8)
    cube.set_title(f"end-effector from above: cube, side s = {s:g} m, rotated 45°;\n"
                   "blue: bottom vertices (upper), red: top-edge midpoints (lower)",
                   fontsize=9)
    cube.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
             xlim=(P[0] - 1.1 * s, P[0] + 1.1 * s), ylim=(P[1] - 1.1 * s, P[1] + 1.1 * s))

    xz = np.array([[-a, 0], [-a, H], [a, H], [a, 0]])
    side.plot(xz[:, 0], xz[:, 1], color="0.4", lw=1.5)
    side.axhline(0.0, color="0.6", lw=0.8)
    for k in range(g.num_cables):
        side.plot(*np.c_[B[k, [0, 2]], A[k, [0, 2]]], color=colours[k], lw=0.6)
    _mark(side, A[:, [0, 2]], "side anchors", "k.", ms=5)
    _mark(side, P[None, [0, 2]], "side position", "ks", ms=5)
    _label(side, P[[0, 2]], f"P = ({P[0]:.3g}, {P[1]:.3g}, {P[2]:.3g}) m", (0, -14))
    _label(side, A[8, [0, 2]], "lower pulleys\n5, 8", (34, 0))
    _label(side, A[9, [0, 2]], "lower pulleys\n6, 7", (-34, 0))
    side.set_title("side view (looking along +y): upper pulleys at z = H, lower pulleys on the "
                   "posts at z = h;\nthe end-effector's z is its centre P; gravity along −z",
                   fontsize=9)
    side.set(xlabel="x (m)", ylabel="z (m)",
             aspect="equal", xlim=(-1.25 * a, 1.25 * a), ylim=(-0.1 * H, 1.1 * H))

    for k in range(g.num_cables):
        toward = (A[k, [0, 2]] - B[k, [0, 2]]) / np.linalg.norm(A[k, [0, 2]] - B[k, [0, 2]])
        cube_side.plot(*np.c_[B[k, [0, 2]], B[k, [0, 2]] + 0.35 * s * toward], color=colours[k],
                       lw=1)
    box = P[[0, 2]] + 0.5 * s * np.array([[-np.sqrt(2), -1], [np.sqrt(2), -1], [np.sqrt(2), 1],
                                         [-np.sqrt(2), 1], [-np.sqrt(2), -1]])
    cube_side.plot(box[:, 0], box[:, 1], color="0.3", lw=1.5)
    _mark(cube_side, B[:8, [0, 2]], "cube side upper attachments", "o", color="C0", ms=5)
    _mark(cube_side, B[8:, [0, 2]], "cube side lower attachments", "s", color="C3", ms=5)
    _mark(cube_side, P[None, [0, 2]], "cube side position", "k+", ms=8)
    _label(cube_side, P[[0, 2]], "P (z)", (14, 0))
    cube_side.set_title("end-effector from the side: upper cables at z − s/2,\n"
                        "lower cables at z + s/2", fontsize=9)
    cube_side.set(xlabel="x (m)", ylabel="z (m)", aspect="equal",
                  xlim=(P[0] - 1.2 * s, P[0] + 1.2 * s), ylim=(P[2] - 1.0 * s, P[2] + 1.0 * s))
    fig.suptitle("C4 conventions: corners 1–4 counter-clockwise from (+x, +y); cable order "
                 + " ".join(names) + "; cable i a/b from crossbar i, cable 4+i from post i",
                 fontsize=10)
    for ax in (top, bar, cube, side, cube_side):
        ax.grid(True, alpha=0.3)
    anchors = {n: A[k].copy() for k, n in enumerate(names)}
    attachments = {n: B[k].copy() for k, n in enumerate(names)}
    return fig, anchors, attachments
