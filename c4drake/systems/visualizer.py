"""A Meshcat view of the C4 robot: frame, pulleys, end-effector, cables coloured by tension, paths.

`C4Visualizer` reads the plant's `ee_state`, `applied_tensions` and `slack` at a periodic publish
event and sets transforms and properties in Meshcat. Everything that moves is animated through
calls that a Meshcat recording captures (Drake's `MeshcatAnimation` holds `position`/`quaternion`
tracks from `SetTransform` and property tracks from `SetProperty`, but never `SetObject` or
`SetLine`), so the page of `Meshcat::StaticHtml()` replays the whole run offline:

- each cable is a scene node whose pose puts a unit-length cylinder between its pulley and its
  attachment point, and whose `scale` property (a recorded vector track) stretches the cylinder
  to the current cable length;
- each cable node holds one cylinder per colour: slack, and one per tension bin
  (`tension_bin_edges`); a publish toggles the `visible` property only when a cable changes bin;
- the travelled path (of P) and, while printing, the deposited bead (at the nozzle) are segments
  created as the end-effector moves: each is hidden from the start of the recording and shown from
  the time it is laid;
- the desired path is a static line; the lower pulleys and a desired-point marker move when their
  input ports are connected.

`add_visualizer` adds the system to a diagram and connects it to a `C4CablePlant`.
"""

from __future__ import annotations

import dataclasses
import html as html_lib
import logging
import pathlib
from typing import List, NamedTuple, Optional

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.geometry import Box, Cylinder, Meshcat, Rgba, Sphere, StartMeshcat
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import EventStatus, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.model.geometry import (C4Geometry, CORNER_DIAGONALS, CORNER_TANGENTS,
                                    c4_lower_anchor_points)
from c4drake.model.rigid_body import ORIENTATION, POSITION, cross_rows
from c4drake.model.trajectories import ContourWallTrajectory
from c4drake.validation import positive_number, vector3

_LOG = logging.getLogger(__name__)

_E_X = np.array([1.0, 0.0, 0.0])
_E_Z = np.array([0.0, 0.0, 1.0])
#: A unit segment along z, centred (3 × 2, for Meshcat.SetLine).
_UNIT_SEGMENT = np.asfortranarray([[0.0, 0.0], [0.0, 0.0], [-0.5, 0.5]])

#: matplotlib's viridis colour map at 0.2, 0.3, …, 1.0 (its darkest fifth left out, to stand out
#: from the background); taut tension bins sample it from low to high.
_VIRIDIS = np.array([[0.254, 0.265, 0.530], [0.207, 0.372, 0.553], [0.164, 0.471, 0.558],
                     [0.128, 0.567, 0.551], [0.135, 0.659, 0.518], [0.267, 0.749, 0.441],
                     [0.478, 0.821, 0.318], [0.741, 0.873, 0.150], [0.993, 0.906, 0.144]])
#: Colour of a slack cable (commanded tension ≤ 0): red, outside the viridis colours.
SLACK_COLOUR = (0.894, 0.102, 0.110)
DESIRED_PATH_COLOUR = (1.0, 0.498, 0.0)
TRAVELLED_PATH_COLOUR = (0.12, 0.12, 0.12)
BEAD_COLOUR = (0.78, 0.75, 0.70)
#: The shortest link between the cables and the part (a print's page).
CLEARANCE_COLOUR = (0.0, 0.6, 0.9)
FRAME_COLOUR = (0.55, 0.56, 0.58)
CROSSBAR_COLOUR = (0.30, 0.30, 0.34)
PULLEY_COLOUR = (0.20, 0.20, 0.22)
#: A hue (≈ 0.87) that no cable colour has, so that the cube stands out among the cables.
END_EFFECTOR_COLOUR = (0.85, 0.35, 0.75)


# ---------------------------------------------------------------------------------------------
# Pure functions
# ---------------------------------------------------------------------------------------------

def tension_colours(num_bins: int) -> np.ndarray:
    """`num_bins` RGB colours (num_bins, 3) sampled evenly from viridis, low to high tension."""
    s = np.linspace(0.0, len(_VIRIDIS) - 1.0, num_bins)
    return np.stack([np.interp(s, np.arange(len(_VIRIDIS)), _VIRIDIS[:, c]) for c in range(3)],
                    axis=1)


def tension_bins(tensions, slack, edges) -> np.ndarray:
    """Colour bin of each cable: 0 if slack, else 1 + the number of `edges` ≤ its tension.

    `slack` is a boolean (or 0/1) array; a cable whose tension is ≤ 0 counts as slack too.
    """
    tensions = np.asarray(tensions, dtype=float)
    bins = 1 + np.searchsorted(edges, tensions, side="right")
    return np.where(np.asarray(slack, dtype=bool) | (tensions <= 0.0), 0, bins)


def segment_frames(starts, ends):
    """Frames that put a unit segment along the z axis onto each segment starts[k] → ends[k].

    Returns the midpoints (n, 3), the rotations (n, 3, 3) with columns x, y, z — z along the
    segment, x horizontal (e_z × z normalised; e_x for a vertical segment), y = z × x — and the
    lengths (n,). A horizontal segment thus has y = e_z (a bead keeps its height vertical).
    """
    starts = np.asarray(starts, dtype=float)
    ends = np.asarray(ends, dtype=float)
    d = ends - starts
    lengths = np.sqrt((d * d).sum(axis=1))
    z = d / lengths[:, None]
    x = cross_rows(_E_Z, z)
    norms = np.sqrt((x * x).sum(axis=1))
    vertical = norms < 1e-12
    x[vertical] = _E_X
    norms[vertical] = 1.0
    x /= norms[:, None]
    y = cross_rows(z, x)
    return 0.5 * (starts + ends), np.stack([x, y, z], axis=2), lengths


def desired_path_points(trajectory, duration: Optional[float] = None, time_step: float = 0.05,
                        max_points: int = 20001) -> np.ndarray:
    """Points (N, 3) of a trajectory config's desired path q_d(t) (paper eq. 14) on [0, duration].

    `duration` defaults to the config's `duration()`, or one `period` for the circle.
    """
    if duration is None:
        duration = trajectory.duration()
    if duration is None:
        duration = getattr(trajectory, "period", None)
    if duration is None or not (np.isfinite(duration) and duration > 0.0):
        raise InputError(f"duration = {duration!r}: the desired path needs a positive, finite "
                         "duration (s)")
    n = int(np.clip(np.ceil(duration / time_step) + 1, 2, max_points))
    return np.asarray(trajectory.evaluate(np.linspace(0.0, duration, n))[0], dtype=float)


def notebook_iframe(page: str, height: int = 480) -> str:
    """An `<iframe>` holding a static Meshcat page, for `IPython.display.HTML` in a notebook."""
    return (f'<iframe srcdoc="{html_lib.escape(page, quote=True)}" '
            f'style="width: 100%; height: {int(height)}px; border: none"></iframe>')


# ---------------------------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass
class VisualizerConfig:
    """Options of `C4Visualizer` (yaml-loadable; sizes are drawn sizes in metres).

    `publish_period` is in simulated seconds and is also the recording's frame period (the page
    plays back in real time; its controls have a time scale). The default, 0.04 s (25 frames per
    second), lies on the 0.01 s grid of the usual control and log periods, so that the publish
    events add no integrator steps; about 3 kB of page per frame. `tension_bin_edges` (N, strictly
    increasing) split taut cables into len + 1 colours of viridis; slack cables are red.
    `nozzle_offset` is where the bead is laid, in the end-effector frame relative to P
    (None: the centre of the bottom face, (0, 0, −s/2)). The travelled path (a line
    `path_line_width` pixels wide) and the bead get a segment each time the point has moved
    `trail_spacing`, up to `max_trail_segments` segments in all. The camera looks from
    `camera_position` at `camera_target` (m, base frame).
    """

    publish_period: float = 0.04
    record: bool = True
    prefix: str = "c4"
    tension_bin_edges: List[float] = dataclasses.field(
        default_factory=lambda: [100.0, 300.0, 1000.0, 3000.0])
    cable_radius: float = 0.15
    marker_radius: float = 0.15
    path_line_width: float = 2.0
    member_width: float = 0.4
    trail_spacing: float = 0.25
    max_trail_segments: int = 4000
    bead_width: float = 0.4
    nozzle_offset: Optional[List[float]] = None
    camera_position: List[float] = dataclasses.field(default_factory=lambda: [60.0, -80.0, 48.0])
    camera_target: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 18.0])

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        positive_number(self.publish_period, "visualizer.publish_period", "s")
        if not isinstance(self.record, bool):
            raise InputError(f"visualizer.record = {self.record!r}: must be true or false")
        if not (isinstance(self.prefix, str) and self.prefix.strip("/")
                and "/" not in self.prefix.strip("/")):
            raise InputError(f"visualizer.prefix = {self.prefix!r}: must be a non-empty name "
                             "without '/'")
        try:
            edges = np.asarray(self.tension_bin_edges, dtype=float)
        except (TypeError, ValueError):
            edges = None
        if edges is None or edges.ndim != 1 or not 1 <= len(edges) <= 9 \
                or not np.all(np.isfinite(edges)) or edges[0] <= 0 or np.any(np.diff(edges) <= 0):
            raise InputError(f"visualizer.tension_bin_edges = {self.tension_bin_edges!r}: must "
                             "be 1 to 9 positive, strictly increasing tensions (N)")
        for name in ("cable_radius", "marker_radius", "member_width", "trail_spacing",
                     "bead_width"):
            positive_number(getattr(self, name), f"visualizer.{name}", "m")
        positive_number(self.path_line_width, "visualizer.path_line_width", "px")
        if isinstance(self.max_trail_segments, bool) \
                or not isinstance(self.max_trail_segments, int) or self.max_trail_segments < 0:
            raise InputError(f"visualizer.max_trail_segments = {self.max_trail_segments!r}: "
                             "must be an integer ≥ 0")
        if self.nozzle_offset is not None:
            vector3(self.nozzle_offset, "visualizer.nozzle_offset")
        position = vector3(self.camera_position, "visualizer.camera_position")
        if np.allclose(position, vector3(self.camera_target, "visualizer.camera_target")):
            raise InputError(f"visualizer.camera_position = {self.camera_position!r}: must "
                             "differ from camera_target")


class DepositWindow(NamedTuple):
    """The bead is laid at the nozzle between `start` and `end` (s), `layer_height` high (m);
    the visualiser takes one window or a list of them (a print's extrusions)."""
    start: float
    end: float
    layer_height: float


class _Trail:
    """Segments laid behind a moving point: scene paths `<root>/<k>`, one unit-length object
    each (along z, centred), drawn by `draw(meshcat, path)`; `drop` lowers them (m)."""

    def __init__(self, root, draw, drop):
        self.root, self.draw, self.drop = root, draw, drop
        self.count = 0
        self.last = None      # where the last segment ends
        self.current = None   # the latest point seen, at time `current_time`
        self.current_time = None


# ---------------------------------------------------------------------------------------------
# The system
# ---------------------------------------------------------------------------------------------

@TemplateSystem.define("C4Visualizer_", T_list=(float, AutoDiffXd))
def C4Visualizer_(T):

    class Impl(LeafSystem_[T]):
        """Draws the C4 robot in Meshcat at a periodic publish event (and on ForcedPublish).

        @system
        name: C4Visualizer
        input_ports:
        - ee_state
        - applied_tensions
        - slack (optional; else a tension ≤ 0 is slack)
        - lower_pulley_heights (optional; else the geometry's heights)
        - desired_position (optional; draws a marker at q_d)
        @endsystem

        At initialization (Simulator.Initialize) it deletes its scene path, draws the static
        scene and, with `config.record`, restarts the Meshcat recording. Call
        `PublishRecording()` after the simulation (or `static_html()` / `write_html()`, which
        do) so that the page holds the animation.
        """

        def _construct(self, meshcat, geometry, config=None, desired_path=None, deposit=None,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(meshcat, Meshcat):
                raise InputError(f"meshcat = {meshcat!r}: must be a pydrake.geometry.Meshcat")
            if not isinstance(geometry, C4Geometry):
                raise InputError(f"geometry = {geometry!r}: must be a c4drake.model.geometry."
                                 "C4Geometry (the visualiser draws the C4 frame)")
            config = VisualizerConfig() if config is None else dataclasses.replace(config)
            config.validate()
            if desired_path is not None:
                desired_path = np.array(desired_path, dtype=float)
                if desired_path.ndim != 2 or desired_path.shape[1] != 3 \
                        or len(desired_path) < 2 or not np.all(np.isfinite(desired_path)):
                    raise InputError(f"desired_path has shape {desired_path.shape}: must be "
                                     "(N ≥ 2, 3) finite points (m)")
            windows = ()
            if deposit is not None:
                one = len(deposit) == 3 and all(np.isscalar(x) for x in deposit)
                windows = tuple(DepositWindow(*map(float, w))
                                for w in ([deposit] if one else deposit))
                for w in windows:
                    if not (np.isfinite(w.start) and np.isfinite(w.end) and w.end > w.start
                            and w.layer_height > 0):
                        raise InputError(f"deposit = {tuple(w)!r}: must be (start, end, "
                                         "layer_height) with end > start and layer_height > 0")
            self._meshcat = meshcat
            self._geometry = dataclasses.replace(geometry)
            self._config = config
            self._desired_path = desired_path
            self._windows = windows
            self._deposit = windows[0] if windows else None

            self._root = "/" + config.prefix.strip("/")
            names = geometry.cable_names
            self._edges = np.array(config.tension_bin_edges, dtype=float)
            self._bin_names = ["slack"] + [f"tension_{k}" for k in range(len(self._edges) + 1)]
            self._bin_colours = np.vstack([SLACK_COLOUR, tension_colours(len(self._edges) + 1)])
            self._cable_paths = [f"{self._root}/cables/{name}" for name in names]
            self._bin_paths = [[f"{path}/{b}" for b in self._bin_names]
                               for path in self._cable_paths]
            self._upper_anchors = np.array(geometry.anchor_points()[:8], dtype=float)
            self._body_points = np.array(geometry.body_points(), dtype=float)
            self._anchors = np.array(geometry.anchor_points(), dtype=float)
            s = geometry.ee_side
            self._nozzle = (np.array([0.0, 0.0, -0.5 * s]) if config.nozzle_offset is None
                            else np.array(config.nozzle_offset, dtype=float))
            # A recorded time maps to frame floor(t·fps); the offset keeps n·period on frame n.
            self._time_offset = 1e-3 * config.publish_period

            self._ee_state = self.DeclareVectorInputPort("ee_state", 12)
            self._tensions = self.DeclareVectorInputPort("applied_tensions", len(names))
            self._slack = self.DeclareVectorInputPort("slack", len(names))
            self._heights = self.DeclareVectorInputPort("lower_pulley_heights", 4)
            self._desired = self.DeclareVectorInputPort("desired_position", 3)
            self.DeclarePeriodicPublishEvent(config.publish_period, 0.0, self._on_publish)
            self.DeclareForcedPublishEvent(self._on_publish)
            self.DeclareInitializationPublishEvent(self._on_initialization)
            self._drawn = False

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._meshcat, other._geometry, other._config,
                            other._desired_path, other._windows or None,
                            converter=converter)

        @property
        def meshcat(self) -> Meshcat:
            return self._meshcat

        @property
        def config(self) -> VisualizerConfig:
            return dataclasses.replace(self._config)

        def cable_path(self, k: int) -> str:
            """The scene path of cable k (cable order), e.g. "/c4/cables/1a"."""
            return self._cable_paths[k]

        def bin_path(self, k: int, bin_index: int) -> str:
            """The scene path of cable k's cylinder for colour bin `bin_index` (0 = slack)."""
            return self._bin_paths[k][bin_index]

        def bin_colour(self, bin_index: int) -> np.ndarray:
            """RGB of colour bin `bin_index` (0 = slack, then low to high tension)."""
            return self._bin_colours[bin_index].copy()

        def end_effector_path(self) -> str:
            return f"{self._root}/end_effector"

        # ----- drawing ---------------------------------------------------------------------

        def _rgba(self, colour, alpha=1.0):
            return Rgba(*map(float, colour), alpha)

        def _draw_scene(self):
            """Deletes the scene path (paths laid before included) and draws the static parts,
            the cable objects and the view."""
            mc, g, cfg, root = self._meshcat, self._geometry, self._config, self._root
            mc.Delete(root)
            a, H, b, w = g.frame_side, g.frame_height, g.crossbar_width, cfg.member_width
            frame = self._rgba(FRAME_COLOUR)
            corners = 0.5 * a * np.sign(CORNER_DIAGONALS[:, :2])
            for i, (x, y) in enumerate(corners):
                mc.SetObject(f"{root}/frame/post_{i + 1}", Box(w, w, H), frame)
                mc.SetTransform(f"{root}/frame/post_{i + 1}", RigidTransform([x, y, 0.5 * H]))
            for i, (x, y) in enumerate(corners):
                along_x = i % 2 == 0   # members from corner 1 to 2 and 3 to 4 run along x
                size = (a + w, w, w) if along_x else (w, a + w, w)
                centre = [0.0, y, H] if along_x else [x, 0.0, H]
                mc.SetObject(f"{root}/frame/top_{i + 1}", Box(*size), frame)
                mc.SetTransform(f"{root}/frame/top_{i + 1}", RigidTransform(centre))
            crossbar = self._rgba(CROSSBAR_COLOUR)
            for i in range(4):
                centre = np.append(corners[i], H) - 0.5 * b * CORNER_DIAGONALS[i]
                yaw = np.arctan2(CORNER_TANGENTS[i, 1], CORNER_TANGENTS[i, 0])
                path = f"{root}/crossbars/{i + 1}"
                mc.SetObject(path, Box(b, 0.5 * w, 0.5 * w), crossbar)
                mc.SetTransform(path, RigidTransform(RotationMatrix.MakeZRotation(yaw),
                                                     centre - [0.0, 0.0, 0.25 * w]))
            pulley = self._rgba(PULLEY_COLOUR)
            for k, name in enumerate(g.cable_names[:8]):
                path = f"{root}/pulleys/{name}"
                mc.SetObject(path, Sphere(0.6 * w), pulley)
                mc.SetTransform(path, RigidTransform(self._upper_anchors[k]))
            for k, name in enumerate(g.cable_names[8:]):
                path = f"{root}/pulleys/{name}"
                mc.SetObject(path, Box(2.0 * w, 2.0 * w, 1.5 * w), pulley)
                mc.SetTransform(path, RigidTransform(self._anchors[8 + k]))

            s = g.ee_side
            mc.SetObject(f"{root}/end_effector/cube", Box(s, s, s),
                         self._rgba(END_EFFECTOR_COLOUR))
            mc.SetTransform(f"{root}/end_effector/cube",
                            RigidTransform(RotationMatrix.MakeZRotation(0.25 * np.pi),
                                           np.zeros(3)))
            for k in range(len(self._cable_paths)):
                for j, path in enumerate(self._bin_paths[k]):
                    mc.SetObject(path, Cylinder(cfg.cable_radius, 1.0),
                                 self._rgba(self._bin_colours[j]))
                    mc.SetProperty(path, "visible", False)
            if self._desired_path is not None:
                mc.SetLine(f"{root}/desired_path", self._desired_path.T, cfg.path_line_width,
                           self._rgba(DESIRED_PATH_COLOUR))
                mc.SetObject(f"{root}/desired_position", Sphere(cfg.marker_radius),
                             self._rgba(DESIRED_PATH_COLOUR))
                mc.SetProperty(f"{root}/desired_position", "visible", False)
            self._set_view()
            # A line keeps its width in pixels at any distance; the bead is a box.
            line_rgba = self._rgba(TRAVELLED_PATH_COLOUR)
            self._travelled = _Trail(
                f"{root}/travelled_path",
                lambda mc, path: mc.SetLine(path, _UNIT_SEGMENT, cfg.path_line_width, line_rgba),
                0.0)
            if self._deposit is not None:
                bead = Box(cfg.bead_width, self._deposit.layer_height, 1.0)
                bead_rgba = self._rgba(BEAD_COLOUR)
                self._bead = _Trail(f"{root}/deposited_path",
                                    lambda mc, path: mc.SetObject(path, bead, bead_rgba),
                                    0.5 * self._deposit.layer_height)
                mc.SetObject(f"{root}/clearance", Cylinder(0.5 * cfg.cable_radius, 1.0),
                             self._rgba(CLEARANCE_COLOUR))
                mc.SetProperty(f"{root}/clearance", "visible", False)
            else:
                self._bead = None
            self._clearance_shown = None
            self._bins = np.full(len(self._cable_paths), -1)
            self._first_time = None
            self._last_time = None
            self._marker_shown = False
            self._warned = False
            self._drawn = True

        def _set_view(self):
            """Camera and lights for a 50 m scene: Meshcat's defaults are sized for a desk
            (far plane at 100 m, point lights that reach 10 m)."""
            mc, cfg = self._meshcat, self._config
            position = np.array(cfg.camera_position, dtype=float)
            target = np.array(cfg.camera_target, dtype=float)
            camera = Meshcat.PerspectiveCamera()
            camera.fov = 50.0
            camera.near = 0.05
            camera.far = 20.0 * (np.linalg.norm(position - target) + self._geometry.frame_side)
            mc.SetCamera(camera)
            mc.SetCameraPose(position, target)
            reach = 2.0 * self._geometry.frame_side
            mc.SetProperty("/Lights/AmbientLight/<object>", "intensity", 0.9)
            for name, sign in (("PointLightNegativeX", 1.0), ("PointLightPositiveX", -1.0)):
                mc.SetProperty(f"/Lights/{name}/<object>", "distance", 0.0)
                mc.SetTransform(f"/Lights/{name}",
                                RigidTransform([sign * reach, sign * reach, 1.5 * reach]))

        def _on_initialization(self, context):
            self.Reset()
            return EventStatus.Succeeded()

        def Reset(self):
            """Redraws the scene from scratch and, with `config.record`, restarts the Meshcat
            recording at one frame per publish period (what Simulator.Initialize triggers)."""
            self._draw_scene()
            if self._config.record:
                self._meshcat.StartRecording(1.0 / self._config.publish_period, True)

        def _value(self, port, context):
            x = port.Eval(context)
            return x if T is float else np.array([xi.value() for xi in x])

        def _on_publish(self, context):
            t = float(context.get_time() if T is float else context.get_time().value())
            self.Draw(self._value(self._ee_state, context),
                      self._value(self._tensions, context),
                      (self._value(self._slack, context) > 0.5
                       if self._slack.HasValue(context) else None),
                      (self._value(self._heights, context)
                       if self._heights.HasValue(context) else None),
                      (self._value(self._desired, context)
                       if self._desired.HasValue(context) else None),
                      t)
            return EventStatus.Succeeded()

        def Draw(self, ee_state, tensions, slack=None, lower_pulley_heights=None,
                 desired_position=None, time=None, clearance=None):
            """Sets the scene for one state (and records it at `time` when recording);
            `clearance` (a print's page): the shortest link between the cables and the part,
            (point on the cable, point on the part), or None to hide it."""
            if not self._drawn:
                self._draw_scene()
            mc = self._meshcat
            t = None if time is None else time + self._time_offset
            if time is not None:
                mc.SetSimulationTime(time)
                if self._first_time is None:
                    self._first_time = t
                self._last_time = t
            p = np.asarray(ee_state[POSITION], dtype=float)
            rpy = RollPitchYaw(np.asarray(ee_state[ORIENTATION], dtype=float))
            R = rpy.ToRotationMatrix()
            mc.SetTransform(self.end_effector_path(), RigidTransform(rpy, p), t)

            if lower_pulley_heights is None:
                anchors = self._anchors
            else:
                lower = c4_lower_anchor_points(self._geometry.frame_side,
                                               np.asarray(lower_pulley_heights, dtype=float))
                anchors = np.vstack([self._upper_anchors, lower])
                for k, name in enumerate(self._geometry.cable_names[8:]):
                    mc.SetTransform(f"{self._root}/pulleys/{name}", RigidTransform(lower[k]), t)
            attachments = p + self._body_points @ R.matrix().T
            mids, rotations, lengths = segment_frames(anchors, attachments)
            for k, path in enumerate(self._cable_paths):
                mc.SetTransform(path, RigidTransform(RotationMatrix(rotations[k]), mids[k]), t)
                mc.SetProperty(path, "scale", [1.0, 1.0, float(lengths[k])], t)

            tensions = np.asarray(tensions, dtype=float)
            bins = tension_bins(tensions, tensions <= 0.0 if slack is None else slack,
                                self._edges)
            for k in np.flatnonzero(bins != self._bins):
                if self._bins[k] < 0:
                    for j, path in enumerate(self._bin_paths[k]):
                        mc.SetProperty(path, "visible", bool(j == bins[k]), t)
                else:
                    mc.SetProperty(self._bin_paths[k][self._bins[k]], "visible", False, t)
                    mc.SetProperty(self._bin_paths[k][bins[k]], "visible", True, t)
                self._bins[k] = bins[k]

            if desired_position is not None and self._desired_path is not None:
                mc.SetTransform(f"{self._root}/desired_position",
                                RigidTransform(np.asarray(desired_position, dtype=float)), t)
                if not self._marker_shown:
                    mc.SetProperty(f"{self._root}/desired_position", "visible", True, t)
                    self._marker_shown = True
            self._extend(self._travelled, p, t)
            if self._deposit is not None:
                self._draw_clearance(clearance, t)
            if self._bead is not None and time is not None:
                if any(w.start <= time <= w.end for w in self._windows):
                    self._extend(self._bead, p + R.multiply(self._nozzle), t)
                elif self._bead.last is not None:    # a window has closed: end its bead
                    self._extend(self._bead, self._bead.current, self._bead.current_time,
                                 force=True)
                    self._bead.last = None

        def _draw_clearance(self, clearance, t):
            mc, path = self._meshcat, f"{self._root}/clearance"
            shown = clearance is not None and bool(np.any(np.asarray(clearance[0])
                                                          != np.asarray(clearance[1])))
            if shown:
                mids, rotations, lengths = segment_frames(np.asarray(clearance[0])[None],
                                                          np.asarray(clearance[1])[None])
                mc.SetTransform(path, RigidTransform(RotationMatrix(rotations[0]), mids[0]), t)
                mc.SetProperty(path, "scale", [1.0, 1.0, float(lengths[0])], t)
            if shown != self._clearance_shown:
                mc.SetProperty(path, "visible", shown, t)
                self._clearance_shown = shown

        def _extend(self, trail, point, t, force=False):
            """Lays a segment from the trail's last point to `point` once it is far enough."""
            trail.current, trail.current_time = point.copy(), t
            if trail.last is None:
                trail.last = point.copy()
                return
            d = point - trail.last
            step = float(np.sqrt(d @ d))
            if step < (1e-9 if force else self._config.trail_spacing):
                return
            if self._travelled.count + (0 if self._bead is None else self._bead.count) \
                    >= self._config.max_trail_segments:
                if not self._warned:
                    _LOG.warning("C4Visualizer: max_trail_segments = %d reached; the paths "
                                 "stop here", self._config.max_trail_segments)
                    self._warned = True
                return
            mc = self._meshcat
            path = f"{trail.root}/{trail.count}"
            drop = np.array([0.0, 0.0, trail.drop])
            mids, rotations, lengths = segment_frames((trail.last - drop)[None],
                                                      (point - drop)[None])
            trail.draw(mc, path)
            mc.SetTransform(path, RigidTransform(RotationMatrix(rotations[0]), mids[0]), t)
            mc.SetProperty(path, "scale", [1.0, 1.0, float(lengths[0])], t)
            if t is not None and t > self._first_time:
                mc.SetProperty(path, "visible", False, self._first_time)
            mc.SetProperty(path, "visible", True, t)
            trail.count += 1
            trail.last = point.copy()

        # ----- recording -------------------------------------------------------------------

        def PublishRecording(self):
            """Closes the paths at the last pose, keys every animated visibility at the last
            frame (so that each animation clip runs to the end) and publishes the recording."""
            if not self._drawn or self._last_time is None:
                self._meshcat.PublishRecording()
                return
            mc, t = self._meshcat, self._last_time
            for trail in (self._travelled, self._bead):
                if trail is None:
                    continue
                if trail.current is not None:
                    self._extend(trail, trail.current, trail.current_time, force=True)
                for k in range(trail.count):
                    mc.SetProperty(f"{trail.root}/{k}", "visible", True, t)
            if self._clearance_shown is not None:
                mc.SetProperty(f"{self._root}/clearance", "visible", self._clearance_shown, t)
            for k in range(len(self._cable_paths)):
                if self._bins[k] >= 0:
                    for j, path in enumerate(self._bin_paths[k]):
                        mc.SetProperty(path, "visible", bool(j == self._bins[k]), t)
            mc.PublishRecording()

        def static_html(self) -> str:
            """The self-contained Meshcat page (scene and recorded animation) as a string."""
            self.PublishRecording()
            return self._meshcat.StaticHtml()

        def write_html(self, filename) -> pathlib.Path:
            """Writes `static_html()` to `filename` (a page that opens offline)."""
            path = pathlib.Path(filename)
            try:
                path.write_text(self.static_html(), encoding="utf-8")
            except OSError as e:
                raise InputError(f"html = {str(filename)!r}: cannot write the page ({e})") \
                    from None
            return path

    return Impl


C4Visualizer = C4Visualizer_[None]


def add_visualizer(builder, plant, geometry=None, meshcat=None, trajectory=None, config=None, *,
                   duration=None, desired_position=None, lower_pulley_heights=None):
    """Adds a `C4Visualizer` to `builder` and connects it to `plant` (a `C4CablePlant`).

    `meshcat`: a Meshcat instance, or None to start one (`StartMeshcat()`, on localhost; its URL
    is `visualizer.meshcat.web_url()`). `trajectory`: a trajectory config (its desired path is
    drawn over `duration`, default its own; a `ContourWallTrajectory` also lays the deposited
    bead while it prints) or an (N, 3) array of desired points, or None. `desired_position` and
    `lower_pulley_heights` are optional output ports to show (a marker at q_d, moving pulleys).
    Call `visualizer.PublishRecording()` or `write_html(...)` after the simulation.
    """
    geometry = plant.geometry if geometry is None else geometry
    if meshcat is None:
        meshcat = StartMeshcat()
    deposit = None
    if trajectory is None or isinstance(trajectory, np.ndarray) \
            or isinstance(trajectory, (list, tuple)):
        desired_path = None if trajectory is None else np.asarray(trajectory, dtype=float)
    else:
        desired_path = desired_path_points(trajectory, duration)
        if isinstance(trajectory, ContourWallTrajectory):
            deposit = DepositWindow(0.0, trajectory.duration(), trajectory.layer_height)
    visualizer = builder.AddNamedSystem(
        "visualizer", C4Visualizer(meshcat, geometry, config, desired_path, deposit))
    builder.Connect(plant.GetOutputPort("ee_state"), visualizer.GetInputPort("ee_state"))
    builder.Connect(plant.GetOutputPort("applied_tensions"),
                    visualizer.GetInputPort("applied_tensions"))
    builder.Connect(plant.GetOutputPort("slack"), visualizer.GetInputPort("slack"))
    if desired_position is not None:
        builder.Connect(desired_position, visualizer.GetInputPort("desired_position"))
    if lower_pulley_heights is not None:
        builder.Connect(lower_pulley_heights, visualizer.GetInputPort("lower_pulley_heights"))
    return visualizer


def replay_result(result, meshcat=None, config=None):
    """Records a finished simulation (a `c4drake.run.results.SimulationResult`) into Meshcat from
    its logs, without simulating again, and returns the visualiser (e.g. for `static_html()`).

    A frame per log sample, at most 60 per second: `config.publish_period` is set to the log
    period (no less than 1/60 s). The commanded tensions give the colours (≤ 0 is slack, as the
    plant's `slack` output).
    """
    t = np.asarray(result.t, dtype=float)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
        raise InputError(f"result.t has {t.size} samples: a replay needs ≥ 2 increasing times")
    config = VisualizerConfig() if config is None else dataclasses.replace(config)
    config.publish_period = max(float(np.median(np.diff(t))), 1.0 / 60.0)
    scenario = result.scenario
    trajectory = scenario.trajectory
    deposit = (DepositWindow(0.0, trajectory.duration(), trajectory.layer_height)
               if isinstance(trajectory, ContourWallTrajectory) else None)
    visualizer = C4Visualizer(StartMeshcat() if meshcat is None else meshcat, scenario.geometry,
                              config, np.asarray(result.desired_position, dtype=float), deposit)
    visualizer.Reset()
    states = np.hstack([result.position, result.orientation, np.zeros((len(t), 6))])
    next_time = -np.inf
    for k in range(len(t)):
        if t[k] >= next_time or k == len(t) - 1:
            visualizer.Draw(states[k], result.tensions[k],
                            desired_position=result.desired_position[k], time=t[k])
            next_time = t[k] + 0.999 * config.publish_period
    visualizer.PublishRecording()
    return visualizer
