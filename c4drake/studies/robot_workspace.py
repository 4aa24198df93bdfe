"""The wrench-feasible workspace of any cable robot (`c4drake.model.robots.CableRobot`), orientation
included: tension margins at a pose (p, R) (`FeasibilityLP`, eq. 3 with J(p, R) of eq. 4 and
the gravity wrench of the rotated CoM), the total-orientation workspace (the positions feasible
for every orientation of a set, `orientation_box`) and maps of the largest feasible tilt.

Orientations are sampled: a position counts as feasible for a range of orientations when it is
feasible at every sample of the range (the corners and a grid inside), not certified between
samples.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from c4drake.errors import InputError
from c4drake.model.feasibility import DEFAULT_MARGIN_CAP, shared_lp
from c4drake.model.geometry import structure_matrix, unit_vectors
from c4drake.studies.workspace import Grid, _check_count, _feasible_intervals, _scan


def pose_jacobians(geometry, positions, R) -> np.ndarray:
    """J (eq. 4) at each of N positions (N, 3) with the platform at orientation R, (N, 6, m)."""
    r = geometry.body_points() @ np.asarray(R, dtype=float).T
    positions = np.asarray(positions, dtype=float).reshape(-1, 3)
    unit, _ = unit_vectors(geometry.anchor_points(), positions[:, None, :] + r)
    return structure_matrix(unit, r)


def tension_margins(robot, positions, R=None, wrench=None,
                    margin_cap=DEFAULT_MARGIN_CAP) -> np.ndarray:
    """s* of `FeasibilityLP` at each of N positions with orientation R (default level), for
    `wrench` (default the robot's gravity wrench at R, CoM offset included) within the robot's
    per-cable limits: feasible where ≥ 0 (N)."""
    R = np.eye(3) if R is None else np.asarray(R, dtype=float)
    w = robot.gravity_wrench(R) if wrench is None else np.asarray(wrench, dtype=float)
    lp = shared_lp(robot.geometry.num_cables, tuple(robot.t_min.tolist()),
                   tuple(robot.t_max.tolist()), float(margin_cap))
    return np.array([lp.solve(J, w).margin for J in pose_jacobians(robot.geometry, positions, R)])


def box_grid(box, n=40, z=None, y=None) -> Grid:
    """An n × n grid over the robot's box (2, 3): horizontal at height `z`, or the vertical
    x–z section at `y` (exactly one of them)."""
    n = _check_count(n)
    box = np.asarray(box, dtype=float)
    x = np.linspace(box[0, 0], box[1, 0], n)
    if (z is None) == (y is None):
        raise InputError("box_grid: give exactly one of z (horizontal) and y (vertical)")
    if z is not None:
        v = np.linspace(box[0, 1], box[1, 1], n)
        X, V = np.meshgrid(x, v)
        P = np.stack([X, V, np.full_like(X, float(z))], axis=-1)
        return Grid(P, x, v, "x (m)", "y (m)", f"z = {float(z):g} m")
    v = np.linspace(box[0, 2], box[1, 2], n)
    X, V = np.meshgrid(x, v)
    P = np.stack([X, np.full_like(X, float(y)), V], axis=-1)
    return Grid(P, x, v, "x (m)", "z (m)", f"vertical section y = {float(y):g} m")


def tilt_rotation(tilt, azimuth) -> np.ndarray:
    """R: a rotation by `tilt` (rad) about the horizontal axis (cos azimuth, sin azimuth, 0)."""
    axis = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    half = 0.5 * tilt
    quaternion = np.r_[np.cos(half), np.sin(half) * axis]
    return RotationMatrix(Quaternion(quaternion)).matrix()


def orientation_box(roll, pitch, yaw, samples=3) -> np.ndarray:
    """Rotations R = R_z(yaw) R_y(pitch) R_x(roll) sampling the box |roll| ≤ roll, |pitch| ≤
    pitch, |yaw| ≤ yaw (rad): `samples` values per angle from −limit to +limit (corners
    included), (samples³, 3, 3); a zero limit gives that angle 0 only."""
    samples = _check_count(samples)
    angles = []
    for name, limit in (("roll", roll), ("pitch", pitch), ("yaw", yaw)):
        limit = float(limit)
        if not (np.isfinite(limit) and 0.0 <= limit < np.pi / 2):
            raise InputError(f"{name} = {limit!r}: must be in [0, π/2) rad")
        angles.append(np.linspace(-limit, limit, samples) if limit > 0 else np.zeros(1))
    return np.array([RollPitchYaw(a, b, c).ToRotationMatrix().matrix()
                     for a in angles[0] for b in angles[1] for c in angles[2]])


@dataclasses.dataclass
class OrientationWorkspace:
    """Over `grid`: the worst tension margin over the orientations `rotations` (feasible for
    every one of them where ≥ 0, the total-orientation workspace) and the level margin."""

    grid: Grid
    rotations: np.ndarray
    worst_margin: np.ndarray
    level_margin: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return self.worst_margin >= 0.0

    def feasible_fraction(self) -> float:
        return float(self.feasible.mean())


def total_orientation_workspace(robot, grid: Grid, rotations) -> OrientationWorkspace:
    """The positions of `grid` wrench-feasible (eq. 3, gravity of the rotated CoM) at every
    orientation of `rotations` (K, 3, 3), and the margin at the level orientation."""
    P = grid.positions.reshape(-1, 3)
    shape = grid.positions.shape[:-1]
    level = tension_margins(robot, P).reshape(shape)
    worst = level.copy()
    for R in np.asarray(rotations, dtype=float):
        worst = np.minimum(worst, tension_margins(robot, P, R).reshape(shape))
    return OrientationWorkspace(grid, np.asarray(rotations), worst, level)


def largest_tilt(robot, position, max_tilt=np.deg2rad(30.0), azimuths=8, step=np.deg2rad(2.0),
                 tol=np.deg2rad(0.05)) -> float:
    """The largest tilt θ (rad, ≤ `max_tilt`) such that every tilt up to θ about `azimuths`
    horizontal axes (evenly spaced over 180°, both senses) is wrench-feasible at `position`:
    scanned every `step`, the first failure bisected to `tol`; 0 if the level pose fails
    (then −1: not even level)."""
    p = np.asarray(position, dtype=float).reshape(1, 3)
    directions = np.linspace(0.0, np.pi, int(azimuths), endpoint=False)

    def feasible(theta):
        return all(tension_margins(robot, p, tilt_rotation(sign * theta, a))[0] >= 0.0
                   for a in directions for sign in (1.0, -1.0))

    if not feasible(0.0):
        return -1.0
    tilts = _scan(0.0, float(max_tilt), float(step))
    ok = np.array([True] + [False] * (len(tilts) - 1))
    for k in range(1, len(tilts)):
        ok[k] = feasible(tilts[k])
        if not ok[k]:
            break
    if ok.all():
        return float(max_tilt)
    return _feasible_intervals(feasible, tilts[:k + 1], ok[:k + 1], tol)[0][1]


def largest_tilt_map(robot, grid: Grid, max_tilt=np.deg2rad(30.0), azimuths=8,
                     step=np.deg2rad(2.0), tol=np.deg2rad(0.05)) -> np.ndarray:
    """`largest_tilt` (rad) at every position of `grid`, shaped as the grid (−1: infeasible
    level)."""
    P = grid.positions.reshape(-1, 3)
    values = [largest_tilt(robot, p, max_tilt, azimuths, step, tol) for p in P]
    return np.array(values).reshape(grid.positions.shape[:-1])


def height_limits(robot, xy, box, step=0.05, tol=1e-3, R=None):
    """Feasible heights [(z_low, z_high), …] of P above `xy` within the box's z range, level
    (or at orientation R), ends bisected to `tol` (m)."""
    lo, hi = float(box[0][2]), float(box[1][2])

    def feasible(z):
        return tension_margins(robot, [[xy[0], xy[1], z]], R)[0] >= 0.0

    z = _scan(lo, hi, step)
    ok = tension_margins(robot, np.column_stack([np.full_like(z, xy[0]), np.full_like(z, xy[1]),
                                                 z]), R) >= 0.0
    return _feasible_intervals(feasible, z, ok, tol)

