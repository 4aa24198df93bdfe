"""Desired end-effector trajectories q_d(t) (paper eq. 14) with their first two derivatives.

The computed-torque law (eq. 15–19, 24) needs the desired position, velocity and acceleration
in the base frame {B}; the orientation is held at zero (paper section 3.1). Each config is a
dataclass that pydrake's `yaml_load_typed` can fill in, with

- `evaluate(t) -> (p, v, a)`: (3,) arrays for a scalar t, (..., 3) arrays for an array of times;
- `start_position()`: the desired point at t = 0;
- `duration()`: the time at which the motion ends (None for the periodic circle);
- `validate()`: raises `InputError` naming the bad field (call it after `yaml_load_typed`, which
  sets the fields after construction).

The circle and the contour-crafting wall are analytic; the waypoints use Drake's
`PiecewisePolynomial`.
"""

import dataclasses
import math
from typing import List, NamedTuple, Optional

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from c4drake.errors import InputError
from c4drake.validation import finite_number, increasing_times, positive_number, vector, vector3


# ---------------------------------------------------------------------------------------------
# Pure functions
# ---------------------------------------------------------------------------------------------

def ramp_progress(t, rate: float, ramp_time: float):
    """Progress s(t), ṡ, s̈ of a motion that starts from rest at t = 0 and reaches `rate`.

    The rate blends in with the quintic smoothstep ṡ = rate·σ(t/τ), σ(x) = 10x³ − 15x⁴ + 6x⁵,
    so s̈ and the jerk are continuous (s is C³); after the ramp s = rate·(t − τ/2), a lag of
    τ/2 behind a motion at full rate from t = 0. With τ = 0 the motion starts at full rate.
    Before t = 0 the motion is at rest at s = 0.
    """
    t = np.asarray(t, dtype=float)
    if ramp_time <= 0.0:
        moving = t >= 0.0
        return rate * np.maximum(t, 0.0), rate * moving, np.zeros_like(t)
    x = np.clip(t / ramp_time, 0.0, 1.0)
    x2 = x * x
    s = rate * (ramp_time * x2 * x2 * (2.5 - 3.0 * x + x2) + np.maximum(t - ramp_time, 0.0))
    sdot = rate * x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
    sddot = (30.0 * rate / ramp_time) * x2 * (1.0 - x) ** 2
    return s, sdot, sddot


def ramp_progress_scalar(t: float, rate: float, ramp_time: float):
    """`ramp_progress` for one float time, with `math` (the same operations, no numpy)."""
    if ramp_time <= 0.0:
        return rate * max(t, 0.0), rate * (t >= 0.0), 0.0
    x = min(max(t / ramp_time, 0.0), 1.0)
    x2 = x * x
    s = rate * (ramp_time * x2 * x2 * (2.5 - 3.0 * x + x2) + max(t - ramp_time, 0.0))
    sdot = rate * x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
    sddot = (30.0 * rate / ramp_time) * x2 * (1.0 - x) ** 2
    return s, sdot, sddot


def start_stop_progress(t, rate: float, ramp_time: float, total: float):
    """Progress from rest at s = 0 to rest at s = `total`, at `rate` between two ramps.

    The stop ramp mirrors the start ramp (σ(1 − x) = 1 − σ(x)), so the profile is the start
    profile minus itself delayed by D − τ, with D = total/rate + τ the end time.
    """
    end_time = total / rate + ramp_time
    s0, v0, a0 = ramp_progress(t, rate, ramp_time)
    s1, v1, a1 = ramp_progress(np.asarray(t, dtype=float) - (end_time - ramp_time), rate,
                               ramp_time)
    return s0 - s1, v0 - v1, a0 - a1


class PlanarPath(NamedTuple):
    """A closed planar path of line and arc segments, parametrised by arc length.

    Segment k starts at `starts[k]` with unit tangent `tangents[k]` (left normal `normals[k]`),
    has signed curvature `curvatures[k]` (0 for a line, ±1/r for an arc, + turning left) and
    arc length `breaks[k + 1] − breaks[k]`.
    """
    starts: np.ndarray
    tangents: np.ndarray
    normals: np.ndarray
    curvatures: np.ndarray
    breaks: np.ndarray

    @property
    def length(self) -> float:
        return float(self.breaks[-1])


def _left_normals(e):
    return np.stack([-e[..., 1], e[..., 0]], axis=-1)


def _edges(vertices):
    """Edge vectors V_{i+1} − V_i of a closed polygon and their lengths."""
    edges = np.roll(vertices, -1, axis=0) - vertices
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    return edges, lengths


def _turning_angles(directions):
    """Signed angle δ_i from edge i−1 to edge i at vertex V_i, in (−π, π]."""
    e_in = np.roll(directions, 1, axis=0)
    cross = e_in[:, 0] * directions[:, 1] - e_in[:, 1] * directions[:, 0]
    dot = (e_in * directions).sum(axis=1)
    return np.arctan2(cross, dot)


def fillet_setbacks(vertices, radius: float) -> np.ndarray:
    """Distance d_i = r·tan(|δ_i|/2) from each vertex to the tangent points of its fillet."""
    edges, lengths = _edges(vertices)
    return radius * np.tan(0.5 * np.abs(_turning_angles(edges / lengths[:, None])))


def filleted_polygon_path(vertices, radius: float) -> PlanarPath:
    """The closed polygon V_0 … V_{n−1} with every corner rounded by an arc of `radius`.

    The path follows the vertex order and starts at the midpoint of the straight part of edge
    V_0 → V_1. The fillet at V_i is tangent to both edges, at distance d_i from V_i. The caller
    checks that the fillets fit (d_i + d_{i+1} ≤ |V_{i+1} − V_i|).
    """
    vertices = np.asarray(vertices, dtype=float)
    edges, lengths = _edges(vertices)
    e = edges / lengths[:, None]
    delta = _turning_angles(e)
    d = radius * np.tan(0.5 * np.abs(delta))
    d_next = np.roll(d, -1)
    straight = lengths - d - d_next
    line_starts = vertices + d[:, None] * e
    # Arc at V_{i+1}: it starts where straight i ends, with the tangent of edge i.
    arc_starts = vertices + (lengths - d_next)[:, None] * e
    arc_lengths = radius * np.abs(np.roll(delta, -1))
    arc_curvatures = np.sign(np.roll(delta, -1)) / radius
    half = 0.5 * straight[0]
    n = len(vertices)
    starts = np.empty((2 * n + 1, 2))
    tangents = np.empty((2 * n + 1, 2))
    curvatures = np.zeros(2 * n + 1)
    seg_lengths = np.empty(2 * n + 1)
    # Segments: second half of straight 0, arc 1, straight 1, arc 2, …, arc 0, first half of 0.
    starts[0] = line_starts[0] + half * e[0]
    tangents[0] = e[0]
    seg_lengths[0] = half
    starts[1:2 * n:2] = arc_starts
    tangents[1:2 * n:2] = e
    curvatures[1:2 * n:2] = arc_curvatures
    seg_lengths[1:2 * n:2] = arc_lengths
    starts[2:2 * n:2] = line_starts[1:]
    tangents[2:2 * n:2] = e[1:]
    seg_lengths[2:2 * n:2] = straight[1:]
    starts[2 * n] = line_starts[0]
    tangents[2 * n] = e[0]
    seg_lengths[2 * n] = half
    breaks = np.concatenate([[0.0], np.cumsum(seg_lengths)])
    return PlanarPath(starts, tangents, _left_normals(tangents), curvatures, breaks)


def evaluate_planar_path(path: PlanarPath, u, udot, uddot):
    """Point, velocity and acceleration on `path` at arc length u (taken modulo the lap length).

    On a segment with start A, tangent e, normal n and curvature κ, at φ = κ·(u − u_k):
    p = A + e sin φ/κ + n (1 − cos φ)/κ, tangent T = e cos φ + n sin φ, and
    v = T u̇, a = T ü + κ (n cos φ − e sin φ) u̇² (exact for lines and arcs alike).
    """
    u = np.mod(np.asarray(u, dtype=float), path.length)
    k = np.clip(np.searchsorted(path.breaks, u, side="right") - 1, 0, len(path.curvatures) - 1)
    w = u - path.breaks[k]
    kappa = path.curvatures[k]
    phi = kappa * w
    sin_term = (w * np.sinc(phi / np.pi))[..., None]                       # sin φ / κ
    cos_term = (0.5 * kappa * w * w * np.sinc(phi / (2.0 * np.pi)) ** 2)[..., None]  # (1−cos φ)/κ
    e, n = path.tangents[k], path.normals[k]
    c, s = np.cos(phi)[..., None], np.sin(phi)[..., None]
    tangent = e * c + n * s
    normal = n * c - e * s
    p = path.starts[k] + e * sin_term + n * cos_term
    udot = np.asarray(udot, dtype=float)[..., None]
    uddot = np.asarray(uddot, dtype=float)[..., None]
    v = tangent * udot
    a = tangent * uddot + (kappa[..., None] * udot * udot) * normal
    return p, v, a


def _segments_intersect(p1, p2, q1, q2) -> bool:
    """True if the closed segments p1p2 and q1q2 share a point (orientation tests)."""
    def orient(a, b, c):
        value = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0.0 if abs(value) <= tol else value

    tol = 1e-12 * max(np.abs(np.concatenate([p1, p2, q1, q2])).max(), 1.0) ** 2
    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if d1 == d2 == d3 == d4 == 0.0:
        # Collinear: they meet if their extents overlap along the line.
        axis = int(np.argmax(np.abs(np.asarray(p2) - np.asarray(p1))))
        return (max(min(p1[axis], p2[axis]), min(q1[axis], q2[axis]))
                <= min(max(p1[axis], p2[axis]), max(q1[axis], q2[axis])))
    return d1 * d2 <= 0.0 and d3 * d4 <= 0.0


# ---------------------------------------------------------------------------------------------
# The paper's circle (section 2.2 and 3.2)
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass
class CircleTrajectory:
    """The paper's horizontal circle q_d(t) (eq. 14; section 2.2: centre (0, 0, 5), r = 15 m).

    p = centre + r (cos θ, sin θ, 0) with θ(t) = start_angle ± s(t) and s(t) from
    `ramp_progress`: at the full angular rate 2π/period from t = 0 when ramp_time = 0 (as in the
    paper), otherwise from rest with a smooth ramp of the angular rate over `ramp_time`. The
    paper's section 3.2 starts the robot at rest at (50/3, 0, z), off the circle: that is the
    scenario's `initial_position`, not part of the trajectory.
    """

    center: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 5.0])
    radius: float = 15.0
    period: float = 60.0
    start_angle: float = 0.0
    direction: str = "counterclockwise"
    ramp_time: float = 0.0

    DIRECTIONS = ("counterclockwise", "clockwise")

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        vector3(self.center, "trajectory.center")
        positive_number(self.radius, "trajectory.radius", "m")
        positive_number(self.period, "trajectory.period", "s")
        finite_number(self.start_angle, "trajectory.start_angle", "rad")
        finite_number(self.ramp_time, "trajectory.ramp_time", "s", 0.0)
        if self.direction not in self.DIRECTIONS:
            raise InputError(f"trajectory.direction = {self.direction!r}: must be one of "
                             f"{', '.join(self.DIRECTIONS)}")

    def angular_rate(self) -> float:
        """The nominal signed angular rate ±2π/period (rad/s)."""
        sign = 1.0 if self.direction == "counterclockwise" else -1.0
        return sign * 2.0 * np.pi / self.period

    def evaluate(self, t):
        """Desired position, velocity and acceleration at time(s) t."""
        if isinstance(t, (float, int)):
            return tuple(np.array(row) for row in self.evaluate_rows(float(t)))
        theta, omega, alpha = ramp_progress(t, self.angular_rate(), self.ramp_time)
        theta = theta + self.start_angle
        c, s = np.cos(theta), np.sin(theta)
        zero = np.zeros_like(c)
        radial = np.stack([c, s, zero], axis=-1)
        tangential = np.stack([-s, c, zero], axis=-1)
        r = self.radius
        p = np.asarray(self.center, dtype=float) + r * radial
        v = (r * omega)[..., None] * tangential
        a = (r * alpha)[..., None] * tangential - (r * omega * omega)[..., None] * radial
        return p, v, a

    def evaluate_rows(self, t: float):
        """`evaluate` at one float time as three 3-tuples of floats (`math`, no numpy): the
        trajectory source's fast path."""
        theta, omega, alpha = ramp_progress_scalar(t, self.angular_rate(), self.ramp_time)
        theta = theta + self.start_angle
        c, s = math.cos(theta), math.sin(theta)
        r = self.radius
        cx, cy, cz = self.center
        r_omega, r_alpha, r_omega2 = r * omega, r * alpha, r * omega * omega
        return ((cx + r * c, cy + r * s, cz + r * 0.0),
                (r_omega * -s, r_omega * c, r_omega * 0.0),
                (r_alpha * -s - r_omega2 * c, r_alpha * c - r_omega2 * s,
                 r_alpha * 0.0 - r_omega2 * 0.0))

    def start_position(self) -> np.ndarray:
        """The point on the circle at t = 0."""
        return self.evaluate(0.0)[0]

    def duration(self) -> Optional[float]:
        """None: the circle repeats for ever."""
        return None


# ---------------------------------------------------------------------------------------------
# Contour-crafting wall
# ---------------------------------------------------------------------------------------------

class _WallPath(NamedTuple):
    planar: PlanarPath
    length_3d: float    # whole helical path (m)
    rise: float         # dz per metre of horizontal path


@dataclasses.dataclass
class ContourWallTrajectory:
    """A wall printed layer by layer along a closed outline at constant nozzle speed.

    The outline is a rectangle (`center` [x, y], `length` along x, `width` along y), or, when
    `outline` is given, the closed polygon of those [x, y] vertices (the rectangle fields are
    then ignored); every corner is rounded with an arc of `corner_radius`. The rectangle runs
    counter-clockwise from the midpoint of its +x side; a polygon follows its vertex order from
    the midpoint of the straight part of its first edge.

    The nozzle rises continuously, one `layer_height` per lap (a helix, as continuous contour
    crafting prints), from z = `base_height` (the end-effector centre) for `num_layers` laps.
    Its speed along this 3-D path is `nozzle_speed`, blended from rest and back to rest over
    `ramp_time` at the start and at the end (`ramp_progress`).
    """

    center: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    length: float = 10.0
    width: float = 6.0
    corner_radius: float = 1.0
    # Nested lists are spelled list[list[float]]: pydrake's yaml_load_typed cannot create a
    # typing.List[float] element.
    outline: list[list[float]] = dataclasses.field(default_factory=list)
    nozzle_speed: float = 0.2
    layer_height: float = 0.05
    num_layers: int = 3
    base_height: float = 3.0
    ramp_time: float = 5.0

    def __post_init__(self):
        self._cache_key = None
        self.validate()

    def vertices(self) -> np.ndarray:
        """The polygon's vertices (n, 2): the rectangle's corners or `outline`."""
        if self.outline:
            v = np.asarray(self.outline, dtype=float)
            if len(v) > 3 and np.array_equal(v[0], v[-1]):
                v = v[:-1]
            return v
        cx, cy = self.center
        hx, hy = 0.5 * self.length, 0.5 * self.width
        return np.array([[cx + hx, cy - hy], [cx + hx, cy + hy],
                         [cx - hx, cy + hy], [cx - hx, cy - hy]])

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        if self.outline:
            self._validate_outline()
        else:
            vector(self.center, "trajectory.center", 2, "m", broadcast=False)
            positive_number(self.length, "trajectory.length", "m")
            positive_number(self.width, "trajectory.width", "m")
        positive_number(self.corner_radius, "trajectory.corner_radius", "m")
        self._validate_fillets()
        positive_number(self.nozzle_speed, "trajectory.nozzle_speed", "m/s")
        positive_number(self.layer_height, "trajectory.layer_height", "m")
        if isinstance(self.num_layers, bool) or not isinstance(self.num_layers, int) \
                or self.num_layers < 1:
            raise InputError(f"trajectory.num_layers = {self.num_layers!r}: must be an integer "
                             "≥ 1")
        finite_number(self.base_height, "trajectory.base_height", "m")
        finite_number(self.ramp_time, "trajectory.ramp_time", "s", 0.0)
        lap = filleted_polygon_path(self.vertices(), self.corner_radius).length
        print_time = self._path_length_3d(lap) / self.nozzle_speed
        if self.ramp_time > print_time:
            raise InputError(
                f"trajectory.ramp_time = {self.ramp_time!r}: must be at most the print time at "
                f"full nozzle speed, {print_time:.6g} s, so that the start and stop ramps do "
                "not overlap")

    def _validate_outline(self) -> None:
        rows = self.outline
        try:
            v = np.asarray(rows, dtype=float)
        except (TypeError, ValueError):
            v = None
        if v is None or v.ndim != 2 or v.shape[1] != 2 or not np.all(np.isfinite(v)):
            raise InputError(f"trajectory.outline = {rows!r}: must be a list of [x, y] vertices "
                             "(finite numbers, m)")
        v = self.vertices()
        if len(v) < 3:
            raise InputError(f"trajectory.outline = {rows!r}: must have at least 3 vertices")
        _, lengths = _edges(v)
        scale = max(np.abs(v).max(), 1.0)
        for i in np.flatnonzero(lengths <= 1e-9 * scale):
            raise InputError(
                f"trajectory.outline = {rows!r}: vertices {i} and {(i + 1) % len(v)} coincide; "
                "the outline must be a simple closed polygon (do not repeat vertices)")
        n = len(v)
        for i in range(n):
            for j in range(i + 1, n):
                adjacent = j == i + 1 or (i == 0 and j == n - 1)
                if adjacent:
                    continue
                if _segments_intersect(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n]):
                    raise InputError(
                        f"trajectory.outline = {rows!r}: edges {i} and {j} cross or touch; the "
                        "outline must be a simple closed polygon")
        edges, _ = _edges(v)
        delta = _turning_angles(edges / lengths[:, None])
        for i in np.flatnonzero(np.abs(delta) > np.pi - 1e-9):
            raise InputError(
                f"trajectory.outline = {rows!r}: the outline folds back on itself at vertex {i}; "
                "it must be a simple closed polygon")

    def _validate_fillets(self) -> None:
        v = self.vertices()
        _, lengths = _edges(v)
        setbacks = fillet_setbacks(v, 1.0)      # per metre of radius
        need = setbacks + np.roll(setbacks, -1)
        with np.errstate(divide="ignore"):
            r_max = np.min(np.where(need > 0, lengths / need, np.inf))
        if self.corner_radius > r_max * (1.0 + 1e-12):
            raise InputError(
                f"trajectory.corner_radius = {self.corner_radius!r}: the corner fillets must fit "
                f"on the outline's edges; must be at most {r_max:.6g} m")

    def _derived(self) -> _WallPath:
        key = (tuple(self.center), self.length, self.width, self.corner_radius,
               tuple(map(tuple, self.outline)), self.nozzle_speed, self.layer_height,
               self.num_layers, self.base_height, self.ramp_time)
        if key != self._cache_key:
            self.validate()
            path = filleted_polygon_path(self.vertices(), self.corner_radius)
            self._wall_path = _WallPath(path, self._path_length_3d(path.length),
                                        self.layer_height / path.length)
            self._cache_key = key
        return self._wall_path

    def _path_length_3d(self, lap_length: float) -> float:
        return self.num_layers * float(np.hypot(lap_length, self.layer_height))

    def planar_path(self) -> PlanarPath:
        """The filleted outline as line and arc segments (one lap, horizontal)."""
        return self._derived().planar

    def lap_length(self) -> float:
        """Horizontal length of one lap of the filleted outline (m)."""
        return self._derived().planar.length

    def path_length(self) -> float:
        """Length of the whole helical nozzle path (m)."""
        return self._derived().length_3d

    def duration(self) -> float:
        """The build time: path length / nozzle speed + ramp_time (each ramp costs τ/2)."""
        return self.path_length() / self.nozzle_speed + self.ramp_time

    def evaluate(self, t):
        """Desired position, velocity and acceleration at time(s) t."""
        derived = self._derived()
        s, sdot, sddot = start_stop_progress(t, self.nozzle_speed, self.ramp_time,
                                             derived.length_3d)
        # 3-D arc length s → horizontal arc length u = s·lap/√(lap² + h²) (uniform helix).
        scale = self.num_layers * derived.planar.length / derived.length_3d
        u, udot, uddot = scale * s, scale * sdot, scale * sddot
        pxy, vxy, axy = evaluate_planar_path(derived.planar, u, udot, uddot)
        rise = derived.rise
        p = np.concatenate([pxy, (self.base_height + rise * u)[..., None]], axis=-1)
        v = np.concatenate([vxy, (rise * udot)[..., None]], axis=-1)
        a = np.concatenate([axy, (rise * uddot)[..., None]], axis=-1)
        return p, v, a

    def start_position(self) -> np.ndarray:
        """Where the nozzle starts: on the first layer at z = base_height."""
        return self.evaluate(0.0)[0]


# ---------------------------------------------------------------------------------------------
# General waypoints
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass
class WaypointTrajectory:
    """Positions at given times, interpolated with Drake's `PiecewisePolynomial`.

    `interpolation`: "cubic" (C² cubic spline, zero velocity at the first and last waypoint),
    "pchip" (shape-preserving cubic, `CubicShapePreserving`, zero end velocities; C¹ only) or
    "linear" (`FirstOrderHold`, zero acceleration, velocity jumps at the waypoints). Before the
    first and after the last time the point rests at the end waypoints with zero velocity and
    acceleration, as Drake's `TrajectorySource` outputs them.
    """

    times: List[float] = dataclasses.field(default_factory=lambda: [0.0, 10.0])
    positions: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.0, 0.0, 3.0], [10.0, 0.0, 3.0]])
    interpolation: str = "cubic"

    INTERPOLATIONS = ("cubic", "pchip", "linear")

    def __post_init__(self):
        self._cache_key = None
        self.validate()

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        times = increasing_times(self.times, "trajectory.times")
        try:
            positions = np.asarray(self.positions, dtype=float)
        except (TypeError, ValueError):
            positions = None
        if positions is None or positions.shape != (len(times), 3) \
                or not np.all(np.isfinite(positions)):
            raise InputError(f"trajectory.positions = {self.positions!r}: must be {len(times)} "
                             "[x, y, z] points (one per time, finite, m)")
        if self.interpolation not in self.INTERPOLATIONS:
            raise InputError(f"trajectory.interpolation = {self.interpolation!r}: must be one of "
                             f"{', '.join(self.INTERPOLATIONS)}")

    def piecewise_polynomial(self) -> PiecewisePolynomial:
        """The interpolating PiecewisePolynomial (3 rows)."""
        key = (tuple(self.times), tuple(map(tuple, self.positions)), self.interpolation)
        if key != self._cache_key:
            self.validate()
            breaks = [float(t) for t in self.times]
            samples = np.asarray(self.positions, dtype=float).T
            if self.interpolation == "cubic":
                pp = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                    breaks, samples, np.zeros(3), np.zeros(3))
            elif self.interpolation == "pchip":
                pp = PiecewisePolynomial.CubicShapePreserving(
                    breaks, samples, zero_end_point_derivatives=True)
            else:
                pp = PiecewisePolynomial.FirstOrderHold(breaks, samples)
            self._polynomials = (pp, pp.derivative(1), pp.derivative(2))
            self._cache_key = key
        return self._polynomials[0]

    def evaluate(self, t):
        """Desired position, velocity and acceleration at time(s) t."""
        self.piecewise_polynomial()
        pp, vel, acc = self._polynomials
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        inside = ((flat >= pp.start_time()) & (flat <= pp.end_time()))[:, None]
        p = pp.vector_values(flat).T
        v = np.where(inside, vel.vector_values(flat).T, 0.0)
        a = np.where(inside, acc.vector_values(flat).T, 0.0)
        shape = t.shape + (3,)
        return p.reshape(shape), v.reshape(shape), a.reshape(shape)

    def __getstate__(self):
        """Without the cached polynomials (Drake's are not picklable: a process pool)."""
        state = dict(self.__dict__, _cache_key=None)
        state.pop("_polynomials", None)
        return state

    def start_position(self) -> np.ndarray:
        """The first waypoint (held until times[0])."""
        return np.asarray(self.positions[0], dtype=float)

    def duration(self) -> float:
        """The time of the last waypoint (s)."""
        return float(self.times[-1])


# ---------------------------------------------------------------------------------------------
# Orientation profiles
# ---------------------------------------------------------------------------------------------

def rpy_angular_kinematics(rpy, rpy_dot, rpy_ddot):
    """ω and α (base frame) of R = R_z(yaw) R_y(pitch) R_x(roll) from θ, θ̇, θ̈ (..., 3):
    ω = ṙ a + ṗ b + ẏ e_z with a = R_z R_y e_x = (cy cp, sy cp, −sp), b = R_z e_y = (−sy, cy, 0),
    and α = ω̇ = r̈ a + ṙ ȧ + p̈ b + ṗ ḃ + ÿ e_z."""
    r, p, y = np.moveaxis(np.asarray(rpy, dtype=float), -1, 0)
    dr, dp, dy = np.moveaxis(np.asarray(rpy_dot, dtype=float), -1, 0)
    ddr, ddp, ddy = np.moveaxis(np.asarray(rpy_ddot, dtype=float), -1, 0)
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    zero = np.zeros_like(cp)
    a = np.stack([cy * cp, sy * cp, -sp], axis=-1)
    b = np.stack([-sy, cy, zero], axis=-1)
    e_z = np.stack([zero, zero, zero + 1.0], axis=-1)
    a_dot = np.stack([-sy * dy * cp - cy * sp * dp, cy * dy * cp - sy * sp * dp, -cp * dp],
                     axis=-1)
    b_dot = np.stack([-cy * dy, -sy * dy, zero], axis=-1)
    omega = dr[..., None] * a + dp[..., None] * b + dy[..., None] * e_z
    alpha = (ddr[..., None] * a + dr[..., None] * a_dot + ddp[..., None] * b
             + dp[..., None] * b_dot + ddy[..., None] * e_z)
    return omega, alpha


@dataclasses.dataclass
class OrientationProfile:
    """The platform's desired orientation θ_d(t) (roll, pitch, yaw, rad; R = R_z R_y R_x) at
    given times, a C² cubic spline with zero rates at both ends, held before the first and after
    the last time; it starts level (`rpy[0]` = 0, the platform starts at rest, level).
    `evaluate(t)` gives (θ_d, ω_d, α_d), the rates in the base frame."""

    times: List[float] = dataclasses.field(default_factory=lambda: [0.0, 10.0])
    rpy: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])

    def __post_init__(self):
        self._cache_key = None
        self.validate()

    def validate(self) -> None:
        """Raise InputError naming the first field that is out of range."""
        times = increasing_times(self.times, "orientation.times")
        try:
            rpy = np.asarray(self.rpy, dtype=float)
        except (TypeError, ValueError):
            rpy = None
        if rpy is None or rpy.shape != (len(times), 3) or not np.all(np.isfinite(rpy)):
            raise InputError(f"orientation.rpy = {self.rpy!r}: must be {len(times)} [roll, "
                             "pitch, yaw] (rad, one per time, finite)")
        if np.any(np.abs(rpy[:, 1]) >= 1.5):
            raise InputError(f"orientation.rpy = {self.rpy!r}: pitch must stay within ±1.5 rad "
                             "(roll-pitch-yaw are singular at ±π/2)")
        if np.any(rpy[0] != 0.0):
            raise InputError(f"orientation.rpy[0] = {self.rpy[0]!r}: must be [0, 0, 0] (the "
                             "platform starts level, at rest)")

    def __getstate__(self):
        """Without the cached polynomials (Drake's are not picklable: a process pool)."""
        state = dict(self.__dict__, _cache_key=None)
        state.pop("_pp", None)
        return state

    def _polynomials(self):
        key = (tuple(self.times), tuple(map(tuple, self.rpy)))
        if key != self._cache_key:
            self.validate()
            pp = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                [float(t) for t in self.times], np.asarray(self.rpy, dtype=float).T,
                np.zeros(3), np.zeros(3))
            self._pp = (pp, pp.derivative(1), pp.derivative(2))
            self._cache_key = key
        return self._pp

    def evaluate(self, t):
        """(θ_d, ω_d, α_d) at time(s) t, (3,) each for a scalar t, (..., 3) for an array."""
        pp, vel, acc = self._polynomials()
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        inside = ((flat >= pp.start_time()) & (flat <= pp.end_time()))[:, None]
        rpy = pp.vector_values(flat).T
        rates = np.where(inside, vel.vector_values(flat).T, 0.0)
        accelerations = np.where(inside, acc.vector_values(flat).T, 0.0)
        omega, alpha = rpy_angular_kinematics(rpy, rates, accelerations)
        shape = t.shape + (3,)
        return rpy.reshape(shape), omega.reshape(shape), alpha.reshape(shape)
