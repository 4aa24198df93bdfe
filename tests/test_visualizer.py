"""C4Visualizer: the Meshcat scene, its recording, the exported page and a headless-Chromium look.

The exported page is read back as the browser reads it: the base64 MessagePack commands that
Meshcat's StaticHtml() embeds are decoded (a small decoder below) and the animation's tracks are
compared with the plant's own outputs logged during the same simulation.
"""

import base64
import colorsys
import html
import os
import re
import shutil
import struct
import subprocess
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import matplotlib.image
import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Meshcat
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from c4drake.errors import InputError
from c4drake.model.geometry import CableRobotGeometry, C4Geometry
from c4drake.model.tensions import TensionQP
from c4drake.model.trajectories import CircleTrajectory, ContourWallTrajectory
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.systems.cable_plant import C4CablePlant
from c4drake.systems.visualizer import (END_EFFECTOR_COLOUR, SLACK_COLOUR, C4Visualizer,
                                        VisualizerConfig, add_visualizer, desired_path_points,
                                        notebook_iframe, replay_result, segment_frames,
                                        tension_bins, tension_colours)

GEOMETRY = C4Geometry()
START = np.array([5.0, 0.0, 10.0])
PERIOD = 1.0 / 30.0
DURATION = 1.5
SLACK_CABLE = 8                                  # cable 5 is commanded 0 N: slack
EDGES = [60.0, 150.0, 190.0, 1000.0]             # five taut colours; ≥ 1000 N stays unused


# ---------------------------------------------------------------------------------------------
# Reading the exported page: MessagePack commands embedded as base64 data URLs
# ---------------------------------------------------------------------------------------------

def _unpack(b, i):
    """One MessagePack value from bytes b at i (the subset Meshcat writes): (value, next i)."""
    c = b[i]
    i += 1
    if c <= 0x7F:
        return c, i
    if c >= 0xE0:
        return c - 0x100, i
    if 0x80 <= c <= 0x8F:
        return _unpack_map(b, i, c & 0x0F)
    if 0x90 <= c <= 0x9F:
        return _unpack_array(b, i, c & 0x0F)
    if 0xA0 <= c <= 0xBF:
        n = c & 0x1F
        return bytes(b[i:i + n]).decode(), i + n
    if c in (0xC0, 0xC2, 0xC3):
        return {0xC0: None, 0xC2: False, 0xC3: True}[c], i
    sized = {0xC4: 1, 0xC5: 2, 0xC6: 4, 0xD9: 1, 0xDA: 2, 0xDB: 4}
    if c in sized:
        w = sized[c]
        n = int.from_bytes(b[i:i + w], "big")
        raw = bytes(b[i + w:i + w + n])
        return (raw.decode() if c >= 0xD9 else raw), i + w + n
    scalars = {0xCA: ">f", 0xCB: ">d", 0xCC: ">B", 0xCD: ">H", 0xCE: ">I", 0xCF: ">Q",
               0xD0: ">b", 0xD1: ">h", 0xD2: ">i", 0xD3: ">q"}
    if c in scalars:
        n = struct.calcsize(scalars[c])
        return struct.unpack(scalars[c], b[i:i + n])[0], i + n
    if c in (0xDC, 0xDD, 0xDE, 0xDF):
        w = 2 if c in (0xDC, 0xDE) else 4
        n = int.from_bytes(b[i:i + w], "big")
        return (_unpack_array if c < 0xDE else _unpack_map)(b, i + w, n)
    if c in (0xC7, 0xC8, 0xC9, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8):   # ext: skipped over
        if c >= 0xD4:
            n = {0xD4: 1, 0xD5: 2, 0xD6: 4, 0xD7: 8, 0xD8: 16}[c]
        else:
            w = {0xC7: 1, 0xC8: 2, 0xC9: 4}[c]
            n = int.from_bytes(b[i:i + w], "big")
            i += w
        return None, i + 1 + n
    raise ValueError(f"MessagePack byte {c:#x} at {i - 1}")


def _unpack_array(b, i, n):
    out = []
    for _ in range(n):
        value, i = _unpack(b, i)
        out.append(value)
    return out, i


def _unpack_map(b, i, n):
    out = {}
    for _ in range(n):
        key, i = _unpack(b, i)
        out[key], i = _unpack(b, i)
    return out, i


def page_commands(page):
    """The Meshcat commands a static page replays, decoded."""
    blobs = re.findall(r'"data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)', page)
    return [_unpack(memoryview(base64.b64decode(blob)), 0)[0] for blob in blobs]


def page_tracks(page):
    """{path: {property: {frame: value}}} of the page's animation, and its frames per second."""
    animations = [c for c in page_commands(page) if c.get("type") == "set_animation"]
    assert len(animations) == 1, "the page holds no (or more than one) animation"
    tracks, fps = {}, set()
    for animation in animations[0]["animations"]:
        fps.add(animation["clip"]["fps"])
        tracks[animation["path"]] = {
            track["name"].lstrip("."): {key["time"]: key["value"] for key in track["keys"]}
            for track in animation["clip"]["tracks"]}
    assert len(fps) == 1
    return tracks, fps.pop()


def rotation(quaternion_xyzw):
    x, y, z, w = quaternion_xyzw
    return RotationMatrix(Quaternion(w=w, x=x, y=y, z=z)).matrix()


# ---------------------------------------------------------------------------------------------
# A short simulation: constant tensions that hold the end-effector at START, one cable slack
# ---------------------------------------------------------------------------------------------

def balancing_tensions():
    J = GEOMETRY.jacobian(START)
    result = TensionQP(t_min=50.0).solve(J, required_wrench(PAPER_MASS))
    assert result.status == "ok"
    tensions = result.tensions.copy()
    tensions[SLACK_CABLE] = 0.0
    return tensions


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tensions = balancing_tensions()
    builder = DiagramBuilder()
    plant = builder.AddSystem(C4CablePlant(GEOMETRY, PAPER_MASS, [PAPER_MASS / 6.0] * 3, actuation="tensions"))
    source = builder.AddSystem(ConstantVectorSource(tensions))
    builder.Connect(source.get_output_port(), plant.get_input_port(0))
    config = VisualizerConfig(publish_period=PERIOD, tension_bin_edges=EDGES,
                              camera_position=(START + [7.0, -10.0, 4.0]).tolist(),
                              camera_target=START.tolist())
    meshcat = Meshcat()
    visualizer = add_visualizer(builder, plant, meshcat=meshcat,
                                trajectory=CircleTrajectory(center=[0.0, 0.0, 10.0], radius=5.0),
                                config=config)
    state_log = LogVectorOutput(plant.GetOutputPort("ee_state"), builder, PERIOD)
    length_log = LogVectorOutput(plant.GetOutputPort("cable_lengths"), builder, PERIOD)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    plant.SetPosition(plant.GetMyContextFromRoot(simulator.get_mutable_context()), START)
    simulator.AdvanceTo(DURATION)
    page_file = visualizer.write_html(tmp_path_factory.mktemp("page") / "c4.html")
    context = simulator.get_context()
    return dict(tensions=tensions, visualizer=visualizer, diagram=diagram, page_file=page_file,
                page=page_file.read_text(encoding="utf-8"),
                states=state_log.FindLog(context), lengths=length_log.FindLog(context))


# ---------------------------------------------------------------------------------------------
# Pure functions
# ---------------------------------------------------------------------------------------------

def test_tension_bins_by_hand():
    tensions = [-5.0, 0.0, 50.0, 100.0, 299.9, 300.0, 5000.0, 5000.0]
    slack = [0, 0, 0, 0, 0, 0, 0, 1]
    assert tension_bins(tensions, slack, [100.0, 300.0]).tolist() == [0, 0, 1, 2, 2, 3, 3, 0]


def test_tension_colours_sample_viridis():
    """Evenly from viridis(0.2) to viridis(1.0): compared with matplotlib's own map."""
    for n in (2, 5, 9):
        expected = matplotlib.colormaps["viridis"](np.linspace(0.2, 1.0, n))[:, :3]
        np.testing.assert_allclose(tension_colours(n), expected, atol=0.02)
    assert np.all(np.abs(tension_colours(5) - SLACK_COLOUR).max(axis=1) > 0.3)


def test_segment_frames_put_the_unit_segment_on_each_segment(rng):
    starts = rng.uniform(-20, 20, (50, 3))
    ends = rng.uniform(-20, 20, (50, 3))
    starts[0], ends[0] = [1.0, 2.0, 3.0], [1.0, 2.0, 7.0]          # vertical
    mids, R, lengths = segment_frames(starts, ends)
    np.testing.assert_allclose(lengths, np.linalg.norm(ends - starts, axis=1), rtol=1e-14)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    half = np.einsum("nij,j->ni", R, [0.0, 0.0, 0.5]) * lengths[:, None]
    np.testing.assert_allclose(mids + half, ends, atol=1e-12)
    np.testing.assert_allclose(mids - half, starts, atol=1e-12)
    np.testing.assert_allclose(R[:, 2, 0], 0.0, atol=1e-15)          # x axis horizontal
    np.testing.assert_allclose(R[0, :, 0], [1.0, 0.0, 0.0])
    _, R_flat, _ = segment_frames([[0.0, 0.0, 3.0]], [[2.0, 1.0, 3.0]])
    np.testing.assert_allclose(R_flat[0, :, 1], [0.0, 0.0, 1.0], atol=1e-15)   # y up


def test_desired_path_points_follow_the_trajectory():
    circle = CircleTrajectory(center=[0.0, 0.0, 5.0], radius=15.0, period=60.0)
    points = desired_path_points(circle)
    assert len(points) == 1201
    np.testing.assert_allclose(np.linalg.norm(points[:, :2], axis=1), 15.0, rtol=1e-12)
    np.testing.assert_allclose(points[0], points[-1], atol=1e-9)       # one whole lap
    with pytest.raises(InputError, match="duration"):
        desired_path_points(circle, duration=-1.0)


def test_notebook_iframe_holds_the_page():
    page = '<html><script>let a = "x" < 1 && true;</script></html>'
    frame = notebook_iframe(page, height=300)
    srcdoc = re.fullmatch(r'<iframe srcdoc="([^"]*)" style="[^"]*300px[^"]*"></iframe>', frame)
    assert srcdoc is not None
    assert html.unescape(srcdoc.group(1)) == page


# ---------------------------------------------------------------------------------------------
# The recorded animation in the exported page
# ---------------------------------------------------------------------------------------------

def test_page_holds_the_end_effector_animation(run):
    tracks, fps = page_tracks(run["page"])
    assert fps == pytest.approx(1.0 / PERIOD)
    log = run["states"]
    frames = np.rint(log.sample_times() * fps).astype(int)
    np.testing.assert_allclose(frames, log.sample_times() * fps, atol=1e-9)
    ee = tracks["/c4/end_effector"]
    assert sorted(ee["position"]) == frames.tolist()                  # one frame per publish
    recorded = np.array([ee["position"][k] for k in frames])
    np.testing.assert_allclose(recorded, log.data()[:3].T, atol=1e-12)
    # The end-effector moved: its recorded position at two times differs.
    assert np.linalg.norm(recorded[-1] - recorded[0]) > 0.2
    np.testing.assert_allclose(recorded[0], START, atol=1e-12)
    for k, x in zip(frames, log.data().T):
        R = RollPitchYaw(x[3:6]).ToRotationMatrix().matrix()
        np.testing.assert_allclose(rotation(ee["quaternion"][k]), R, atol=1e-12)


def test_page_cables_match_the_plant(run):
    """Each cable's recorded length is the plant's `cable_lengths`; its ends are the pulley and
    the attachment point; the visible colour is its tension bin (cable 5 slack)."""
    tracks, fps = page_tracks(run["page"])
    visualizer = run["visualizer"]
    frames = np.rint(run["lengths"].sample_times() * fps).astype(int)
    anchors = GEOMETRY.anchor_points()
    states = run["states"].data().T
    for k in range(12):
        cable = tracks[visualizer.cable_path(k)]
        lengths = np.array([cable["scale"][f] for f in frames])
        np.testing.assert_allclose(lengths[:, :2], 1.0)
        np.testing.assert_allclose(lengths[:, 2], run["lengths"].data()[k], rtol=1e-12)
        for f, x in zip(frames[[0, -1]], states[[0, -1]]):
            axis = rotation(cable["quaternion"][f])[:, 2] * 0.5 * cable["scale"][f][2]
            R = RollPitchYaw(x[3:6]).ToRotationMatrix().matrix()
            attachment = x[:3] + R @ GEOMETRY.body_points()[k]
            ends = np.array(cable["position"][f]) + np.outer([-1.0, 1.0], axis)
            np.testing.assert_allclose(ends, [anchors[k], attachment], atol=1e-9)
    tensions = run["tensions"]
    for k in range(12):
        expected = 0 if k == SLACK_CABLE else 1 + sum(tensions[k] >= e for e in EDGES)
        for j in range(len(EDGES) + 2):
            visible = tracks[visualizer.bin_path(k, j)]["visible"]
            assert set(visible.values()) == {j == expected}, (k, j)
            assert min(visible) == 0


def test_scene_objects_and_static_paths_are_in_the_page(run):
    objects = {c["path"] for c in page_commands(run["page"]) if c.get("type") == "set_object"}
    for path in ["/c4/frame/post_1", "/c4/frame/top_4", "/c4/crossbars/3", "/c4/pulleys/1a",
                 "/c4/pulleys/8", "/c4/end_effector/cube", "/c4/desired_path",
                 "/c4/cables/5/slack", "/c4/travelled_path/0"]:
        assert path in objects, path
    tracks, _ = page_tracks(run["page"])
    segments = sorted((int(p.rsplit("/", 1)[1]), t) for p, t in tracks.items()
                      if p.startswith("/c4/travelled_path/"))
    assert len(segments) >= 2
    shown = [min(f for f, v in t["visible"].items() if v) for _, t in segments]
    assert all(t["visible"][0] is False for _, t in segments[1:])
    assert shown == sorted(shown)                    # laid in order as the end-effector moves


# ---------------------------------------------------------------------------------------------
# The page in headless Chromium
# ---------------------------------------------------------------------------------------------

def chromium_executable():
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path is not None:
            return path
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail("chromium is missing: .ci/run must install Debian's `chromium` package")
    pytest.skip("chromium is not installed (Debian: apt-get install chromium)")


def hue_mask(image, rgb, tolerance=0.02):
    """Pixels of the same hue as `rgb` (shading changes brightness, not hue), saturated."""
    hue = colorsys.rgb_to_hsv(*rgb)[0]
    top, bottom = image.max(axis=2), image.min(axis=2)
    chroma = top - bottom
    r, g, b = (image[..., c] for c in range(3))
    safe = np.where(chroma > 0, chroma, 1.0)
    h = np.where(top == r, ((g - b) / safe) % 6.0,
                 np.where(top == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0)) / 6.0
    distance = np.abs((h - hue + 0.5) % 1.0 - 0.5)
    return (distance < tolerance) & (chroma > 0.4 * top) & (top > 0.1)


FETCH = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
                   r'\.then\(res => res\.arrayBuffer\(\)\)\s*'
                   r'\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);')


def fixed_frame_page(page, time, width, height):
    """The page made to draw one fixed frame, whatever the machine's load: every command applied
    at once and in order (instead of by asynchronous fetches), the animation paused at `time` (s),
    the frame rendered at width × height by the viewer's own `capture_image` and put into the DOM
    (element `#frame`, a PNG data URL), all before the page's load event."""
    page, n = FETCH.subn(lambda m: 'viewer.handle_command_bytearray(Uint8Array.from(atob("'
                         + m.group(1) + '"), c => c.charCodeAt(0)));', page)
    draw = ("<script>viewer.animator.pause(); "
            f"viewer.animator.seek({float(time)!r}); "
            "const frame = document.createElement('pre'); frame.id = 'frame'; "
            f"frame.textContent = viewer.capture_image({int(width)}, {int(height)}); "
            "document.body.appendChild(frame);</script>\n")
    marker = '<script id="embedded-json">'
    assert page.count(marker) == 1
    return page.replace(marker, draw + marker), n


def test_page_in_headless_chromium_shows_the_scene(run, tmp_path):
    chromium = chromium_executable()
    page, replaced = fixed_frame_page(run["page"], 0.0, 800, 600)
    assert replaced == len(page_commands(run["page"])) > 0
    page_file = tmp_path / "c4_fixed_frame.html"
    page_file.write_text(page, encoding="utf-8")
    command = [chromium, "--headless", "--no-sandbox", "--disable-gpu",
               "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--disable-dev-shm-usage", "--force-device-scale-factor=1",
               f"--user-data-dir={tmp_path / 'profile'}", "--window-size=800,600",
               "--dump-dom", page_file.resolve().as_uri()]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    frame = re.search(r'<pre id="frame">data:image/png;base64,([A-Za-z0-9+/=]+)</pre>', done.stdout)
    assert done.returncode == 0 and frame, done.stderr[-2000:]
    screenshot = tmp_path / "c4.png"
    screenshot.write_bytes(base64.b64decode(frame.group(1)))
    image = matplotlib.image.imread(screenshot)[..., :3].astype(float)
    assert image.shape == (600, 800, 3)
    assert image.std() > 0.05                                          # not blank
    visualizer, tensions = run["visualizer"], run["tensions"]
    used = set(tension_bins(tensions, tensions <= 0.0, EDGES).tolist())
    assert used == {0, 1, 2, 3, 4}
    counts = {j: int(hue_mask(image, visualizer.bin_colour(j)).sum())
              for j in range(len(EDGES) + 2)}
    for j in used:
        assert counts[j] > 300, counts                                # cable colours appear
    assert counts[0] > 300, counts                                    # the slack cable (red)
    assert counts[5] < 0.02 * min(counts[j] for j in used), counts    # no cable ≥ 1000 N
    assert hue_mask(image, END_EFFECTOR_COLOUR).sum() > 100           # the end-effector cube


# ---------------------------------------------------------------------------------------------
# Contour crafting: the deposited bead grows layer by layer; moving lower pulleys
# ---------------------------------------------------------------------------------------------

def test_contour_wall_bead_is_laid_as_printed():
    wall = ContourWallTrajectory(center=[0.0, 0.0], length=4.0, width=3.0, corner_radius=0.5,
                                 nozzle_speed=2.0, layer_height=0.2, num_layers=2,
                                 base_height=3.0, ramp_time=0.5)
    meshcat = Meshcat()
    builder = DiagramBuilder()
    plant = builder.AddSystem(C4CablePlant(GEOMETRY, PAPER_MASS, [PAPER_MASS / 6.0] * 3, actuation="tensions"))
    config = VisualizerConfig(publish_period=PERIOD, trail_spacing=0.2)
    visualizer = add_visualizer(builder, plant, meshcat=meshcat, trajectory=wall, config=config)
    visualizer.Reset()
    end = wall.duration()
    times = np.arange(0.0, end + 2.0, PERIOD)
    path, _, _ = wall.evaluate(times)
    path[times > end] += np.outer(times[times > end] - end, [0.0, 0.0, 0.5])  # rises afterwards
    for t, p in zip(times, path):
        visualizer.Draw(np.concatenate([p, np.zeros(9)]), np.full(12, 200.0), time=t)
    tracks, fps = page_tracks(visualizer.static_html())
    beads = sorted((int(p.rsplit("/", 1)[1]), t) for p, t in tracks.items()
                   if p.startswith("/c4/deposited_path/"))
    travelled = [p for p in tracks if p.startswith("/c4/travelled_path/")]
    lengths = np.array([t["scale"][min(t["scale"])][2] for _, t in beads])
    centres = np.array([t["position"][min(t["position"])] for _, t in beads])
    laid = np.array([min(f for f, v in t["visible"].items() if v) for _, t in beads])
    assert np.all(lengths[:-1] >= config.trail_spacing - 1e-9)      # the last one closes it
    # The bead covers the printed path (chords of the arcs are a little shorter).
    assert lengths.sum() == pytest.approx(wall.path_length(), rel=0.01)
    # It is laid at the nozzle (bottom face, s/2 below P), its top there, in the order printed,
    # and never after the print ends, while the travelled path goes on.
    nozzle_z = path[:, 2] - 0.5 * GEOMETRY.ee_side
    assert centres[:, 2].min() >= nozzle_z.min() - 0.1 - 1e-9
    assert centres[:, 2].max() <= nozzle_z[times <= end].max() - 0.1 + 1e-9
    assert np.all(np.diff(laid) >= 0) and laid[-1] <= end * fps + 1
    assert np.all(np.diff(centres[:, 2]) > -1e-9)                   # the layers grow upwards
    first_layer = laid[centres[:, 2] < nozzle_z.min() - 0.1 + 0.5 * wall.layer_height]
    assert first_layer.max() < laid.max()                          # layer 2 after layer 1
    assert all(t["visible"][0] is False for _, t in beads[1:])
    assert len(travelled) > len(beads)


def test_moving_lower_pulleys_and_their_cables():
    heights = np.array([3.0, 10.0, 20.0, 40.0])
    meshcat = Meshcat()
    visualizer = C4Visualizer(meshcat, GEOMETRY, VisualizerConfig(publish_period=PERIOD))
    visualizer.Reset()
    p = np.array([2.0, -3.0, 15.0])
    rpy = np.array([0.05, -0.1, 0.2])
    for k, t in enumerate([0.0, PERIOD]):
        h = GEOMETRY.lower_pulley_heights if k == 0 else heights
        visualizer.Draw(np.concatenate([p, rpy, np.zeros(6)]), np.full(12, 200.0),
                        lower_pulley_heights=h, time=t)
    tracks, _ = page_tracks(visualizer.static_html())
    moved = GEOMETRY.with_lower_pulley_heights(heights)
    R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
    for j, name in enumerate(["5", "6", "7", "8"]):
        np.testing.assert_allclose(tracks[f"/c4/pulleys/{name}"]["position"][1],
                                   moved.anchor_points()[8 + j], atol=1e-12)
    np.testing.assert_allclose([tracks[visualizer.cable_path(k)]["scale"][1][2]
                                for k in range(12)], moved.cable_lengths(p, R), rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# Bad input and scalar conversion
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("publish_period", 0.0), ("publish_period", float("nan")), ("tension_bin_edges", []),
    ("tension_bin_edges", [300.0, 100.0]), ("tension_bin_edges", [-1.0]), ("cable_radius", -0.1),
    ("max_trail_segments", -1), ("nozzle_offset", [0.0, 0.0]), ("prefix", "a/b"),
    ("camera_position", [0.0, 0.0, 18.0]), ("record", "yes")])
def test_bad_config_is_an_input_error(field, value):
    with pytest.raises(InputError, match=f"visualizer.{field}"):
        VisualizerConfig(**{field: value})


def test_bad_arguments_are_input_errors(tmp_path):
    meshcat = Meshcat()
    with pytest.raises(InputError, match="meshcat"):
        C4Visualizer(None, GEOMETRY)
    plain = CableRobotGeometry(GEOMETRY.anchor_points(), GEOMETRY.body_points())
    with pytest.raises(InputError, match="C4Geometry"):
        C4Visualizer(meshcat, plain)
    with pytest.raises(InputError, match="desired_path"):
        C4Visualizer(meshcat, GEOMETRY, desired_path=np.zeros((5, 2)))
    with pytest.raises(InputError, match="deposit"):
        C4Visualizer(meshcat, GEOMETRY, deposit=(10.0, 5.0, 0.05))
    visualizer = C4Visualizer(meshcat, GEOMETRY)
    with pytest.raises(InputError, match="html"):
        visualizer.write_html(tmp_path / "missing" / "c4.html")


def test_diagram_with_visualizer_converts_to_autodiff(run):
    """The AutoDiffXd copy has the same ports and states, and its time derivatives are the float
    diagram's, with the gradient of a central difference of them."""
    diagram = run["diagram"]
    ad = diagram.ToAutoDiffXd()
    assert (ad.num_input_ports(), ad.num_output_ports()) == (diagram.num_input_ports(),
                                                             diagram.num_output_ports())
    assert (ad.num_continuous_states(), ad.num_discrete_state_groups(),
            ad.num_abstract_states()) == (diagram.num_continuous_states(),
                                          diagram.num_discrete_state_groups(),
                                          diagram.num_abstract_states())
    assert [s.get_name() for s in ad.GetSystems()] == [s.get_name() for s in diagram.GetSystems()]
    context, ad_context = diagram.CreateDefaultContext(), ad.CreateDefaultContext()
    x = np.concatenate([START + [0.3, -0.2, 0.1], [0.02, -0.03, 0.05], [0.1, 0.2, -0.1],
                        [0.01, 0.02, -0.03]])
    assert diagram.num_continuous_states() == x.size

    def derivatives(state):
        context.SetContinuousState(state)
        return diagram.EvalTimeDerivatives(context).CopyToVector()

    ad_context.SetContinuousState(InitializeAutoDiff(x))
    xdot = ad.EvalTimeDerivatives(ad_context).CopyToVector()
    np.testing.assert_allclose(ExtractValue(xdot)[:, 0], derivatives(x), rtol=1e-12, atol=1e-12)
    h = 1e-6
    central = np.column_stack([(derivatives(x + h * e) - derivatives(x - h * e)) / (2 * h)
                               for e in np.eye(x.size)])
    np.testing.assert_allclose(ExtractGradient(xdot), central, rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Replaying a logged result; no visualiser unless asked for
# ---------------------------------------------------------------------------------------------

def test_replay_of_a_logged_result():
    wall = ContourWallTrajectory(center=[2.0, -1.0], length=3.0, width=2.0, corner_radius=0.4,
                                 nozzle_speed=1.0, layer_height=0.1, num_layers=1,
                                 base_height=4.0, ramp_time=0.5)
    t = np.arange(0.0, wall.duration(), 0.05)
    position = wall.evaluate(t)[0]
    tensions = np.tile(np.linspace(-10.0, 2000.0, 12), (len(t), 1))
    result = SimpleNamespace(t=t, position=position, orientation=np.zeros_like(position),
                             tensions=tensions, desired_position=position,
                             scenario=SimpleNamespace(geometry=GEOMETRY, trajectory=wall))
    visualizer = replay_result(result, Meshcat())
    tracks, fps = page_tracks(visualizer.static_html())
    assert fps == pytest.approx(20.0)
    ee = tracks["/c4/end_effector"]["position"]
    np.testing.assert_allclose([ee[k] for k in sorted(ee)], position, atol=1e-12)
    assert tracks[visualizer.bin_path(0, 0)]["visible"][0] is True       # −10 N: slack
    assert tracks[visualizer.bin_path(11, 4)]["visible"][0] is True      # 2000 N: ≥ 1000 N
    beads = [t for p, t in tracks.items() if p.startswith("/c4/deposited_path/")]
    laid = sum(next(iter(bead["scale"].values()))[2] for bead in beads)
    assert laid == pytest.approx(wall.path_length(), rel=0.02)         # the whole outline


def test_closed_loop_without_visualisation_has_no_visualizer():
    """Visualisation costs nothing when it is off: the plain closed loop has no visualiser."""
    simulation = pytest.importorskip("c4drake.build")
    scenario = pytest.importorskip("c4drake.scenario").load_scenario(
        Path(__file__).parents[1] / "diagrams" / "paper_circle.yaml")
    loop = simulation.build_closed_loop(scenario)
    assert not any(isinstance(s, C4Visualizer) for s in loop.diagram.GetSystems())
    assert not any(s.get_name() == "visualizer" for s in loop.diagram.GetSystems())
