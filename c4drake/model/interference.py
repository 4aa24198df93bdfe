"""Cables that must not touch: the least distance between every pair of cables and between each
cable and the frame's towers, at one pose, along a trajectory and over a workspace map.

A cable is a polyline: straight, its attachment point and its pulley (`straight_cables`), or
sagging, the points of its catenary (`CatenarySolution.points`, or `LoadedCatenarySolution`'s
under wind). The distance between two polylines is the least of the distances between their
segments, every pair at once; that between two segments is the closed form of Lumelsky (*Inf.
Process. Lett.* 21, 1985) as Ericson writes it (*Real-Time Collision Detection*, 2005, §5.1.9):
the stationary point of |p(s) − q(t)|² clamped to [0, 1]², with the four end-point-to-segment
distances as further candidates, so that (nearly) parallel segments are exact too. A sagging
cable's polyline of n points lies within the chord's sagitta κ ℓ² / 8 of the curve (ℓ = L / (n − 1),
κ the curvature: ~1 mm for 50 points on the C4's 8 mm cables).

Left out, with reason: the pairs that share an end (two upper cables of neighbouring corners on
one bottom vertex, e.g. 1a and 2b: 0 there by design; their distance is `inf`) and each cable's
own tower, the one that holds its pulley (`c4drake.model.frame.pulley_towers`). The towers are
their axes (subtract the section's half-width for the clearance to its surface); the crossbars,
the top members and the cables' diameters (subtract d for the clearance between surfaces) are
not modelled.
"""

import dataclasses

import numpy as np

from c4drake.errors import InputError
from c4drake.model.frame import FrameConfig, pulley_towers, tower_segments


def _dot(a, b):
    return (a * b).sum(axis=-1)


def _safe(x):
    return np.where(x > 0.0, x, 1.0)


def segment_distance(p0, p1, q0, q1):
    """The least distance between segments p0–p1 and q0–q1 (arrays (..., 3), broadcast) and the
    parameters (s, t) ∈ [0, 1]² of the closest points p0 + s (p1 − p0), q0 + t (q1 − q0)."""
    p0, p1, q0, q1 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (p0, p1, q0, q1)))
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, b = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2)
    c, f = _dot(d1, r), _dot(d2, r)
    denom = a * e - b * b
    general = denom > 1e-14 * a * e
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0),
                 0.0)
    t = np.where(e > 0.0, np.clip((b * s + f) / _safe(e), 0.0, 1.0), 0.0)
    s = np.where(a > 0.0, np.clip((b * t - c) / _safe(a), 0.0, 1.0), 0.0)
    # the four ends against the other segment
    zero, one = np.zeros_like(a), np.ones_like(a)
    s_all = np.stack([s, zero, one,
                      np.where(a > 0.0, np.clip(-c / _safe(a), 0.0, 1.0), 0.0),
                      np.where(a > 0.0, np.clip((b - c) / _safe(a), 0.0, 1.0), 0.0)])
    t_all = np.stack([t, np.where(e > 0.0, np.clip(f / _safe(e), 0.0, 1.0), 0.0),
                      np.where(e > 0.0, np.clip((b + f) / _safe(e), 0.0, 1.0), 0.0),
                      zero, one])
    gap = r + s_all[..., None] * d1 - t_all[..., None] * d2
    squared = _dot(gap, gap)
    best = np.argmin(squared, axis=0)[None]
    s, t, squared = (np.take_along_axis(x, best, axis=0)[0] for x in (s_all, t_all, squared))
    return np.sqrt(squared), s, t


def polyline_distance(P, Q):
    """The least distance between polylines P (..., n, 3) and Q (..., k, 3) (leading axes
    broadcast) over all their segment pairs, and the closest points on P and on Q (..., 3).

    Only the segment pairs that can hold the minimum are measured: a pair's distance is at least
    that of the segments' midpoints less their half-lengths, and at most the least midpoint
    distance is reached somewhere."""
    P, Q = np.asarray(P, dtype=float), np.asarray(Q, dtype=float)
    if P.ndim < 2 or Q.ndim < 2 or P.shape[-2] < 2 or Q.shape[-2] < 2 or P.shape[-1] != 3 \
            or Q.shape[-1] != 3:
        raise InputError(f"polylines: must be (…, n, 3) with n ≥ 2 points; got shapes {P.shape} "
                         f"and {Q.shape}")
    lead = np.broadcast_shapes(P.shape[:-2], Q.shape[:-2])
    P = np.broadcast_to(P, lead + P.shape[-2:]).reshape((-1,) + P.shape[-2:])
    Q = np.broadcast_to(Q, lead + Q.shape[-2:]).reshape((-1,) + Q.shape[-2:])
    mid_p, mid_q = 0.5 * (P[:, 1:] + P[:, :-1]), 0.5 * (Q[:, 1:] + Q[:, :-1])
    half_p = 0.5 * np.linalg.norm(P[:, 1:] - P[:, :-1], axis=-1)
    half_q = 0.5 * np.linalg.norm(Q[:, 1:] - Q[:, :-1], axis=-1)
    between = np.linalg.norm(mid_p[:, :, None, :] - mid_q[:, None, :, :], axis=-1)
    bound = between.min(axis=(1, 2))
    b, i, j = np.nonzero(between - half_p[:, :, None] - half_q[:, None, :]
                         <= bound[:, None, None])
    d, s, t = segment_distance(P[b, i], P[b, i + 1], Q[b, j], Q[b, j + 1])
    first = np.lexsort((d, b))
    first = first[np.r_[True, b[first][1:] != b[first][:-1]]]      # the least of each polyline pair
    b, i, j, s, t = b[first], i[first], j[first], s[first], t[first]
    on_p = P[b, i] + s[:, None] * (P[b, i + 1] - P[b, i])
    on_q = Q[b, j] + t[:, None] * (Q[b, j + 1] - Q[b, j])
    return (d[first].reshape(lead), on_p.reshape(lead + (3,)), on_q.reshape(lead + (3,)))


def straight_cables(geometry, positions, rotations=None) -> np.ndarray:
    """The straight cables from each attachment point to its pulley, (…, m, 2, 3), at end-effector
    positions (…, 3) and orientations (…, 3, 3) (default level)."""
    p = np.asarray(positions, dtype=float)
    arms = geometry.body_points() if rotations is None else np.einsum(
        "...ij,kj->...ki", np.asarray(rotations, dtype=float), geometry.body_points())
    attachments = p[..., None, :] + arms
    anchors = np.broadcast_to(geometry.anchor_points(), attachments.shape)
    return np.stack([attachments, anchors], axis=-2)


@dataclasses.dataclass(frozen=True)
class Interference:
    """The least distances (m) at one pose or a stack of them (leading axes …):
    `cable_distance` (…, m, m), symmetric, `inf` on the diagonal and for pairs sharing an end;
    `cable_points` (…, m, m, 3), [i, j] the point of cable i nearest cable j;
    `tower_distance` (…, m, T) from each cable to each tower's axis, `inf` for its own tower;
    `tower_points` (…, m, T, 3) on the cable and `on_tower` (…, m, T, 3) on the tower."""

    cable_distance: np.ndarray
    cable_points: np.ndarray
    tower_distance: np.ndarray
    tower_points: np.ndarray
    on_tower: np.ndarray

    @property
    def least_cable_distance(self) -> np.ndarray:
        """The least cable–cable distance (…), m."""
        return self.cable_distance.min(axis=(-2, -1))

    @property
    def closest_cables(self) -> np.ndarray:
        """The pair (i, j), i < j, at that distance (…, 2)."""
        m = self.cable_distance.shape[-1]
        k = np.argmin(self.cable_distance.reshape(self.cable_distance.shape[:-2] + (-1,)), -1)
        i, j = np.divmod(k, m)
        return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=-1)

    @property
    def least_tower_distance(self) -> np.ndarray:
        """The least cable–tower distance (…), m."""
        return self.tower_distance.min(axis=(-2, -1))

    def clear(self, clearance: float) -> np.ndarray:
        """True where every cable is at least `clearance` (m) from every other and from every
        tower (…)."""
        return (self.least_cable_distance >= clearance) & (self.least_tower_distance >= clearance)


def cable_interference(cables, towers, own_towers, shared_tolerance: float = 1e-9) -> Interference:
    """`Interference` of polylines `cables` (…, m, n, 3) with tower axes `towers` (T, 2, 3);
    `own_towers` (m,) the tower holding each cable's pulley (left out). Pairs whose ends lie
    within `shared_tolerance` (m) of each other count as sharing an end (left out)."""
    cables = np.asarray(cables, dtype=float)
    if cables.ndim < 3 or cables.shape[-1] != 3 or cables.shape[-2] < 2:
        raise InputError(f"cables: must be (…, m, n, 3) polylines with n ≥ 2; got {cables.shape}")
    lead, m = cables.shape[:-3], cables.shape[-3]
    i, j = np.triu_indices(m, 1)
    d, on_i, on_j = polyline_distance(cables[..., i, :, :], cables[..., j, :, :])
    ends = cables[..., [0, -1], :]
    gaps = np.linalg.norm(ends[..., i, :, None, :] - ends[..., j, None, :, :], axis=-1)
    d = np.where(gaps.min(axis=(-2, -1)) <= shared_tolerance, np.inf, d)
    distance = np.full(lead + (m, m), np.inf)
    points = np.zeros(lead + (m, m, 3))
    distance[..., i, j] = distance[..., j, i] = d
    points[..., i, j, :], points[..., j, i, :] = on_i, on_j
    towers = np.asarray(towers, dtype=float)
    to_tower, on_cable, on_tower = polyline_distance(cables[..., :, None, :, :],
                                                     towers[:, None, :, :].swapaxes(0, 1))
    own = np.arange(towers.shape[0])[None, :] == np.asarray(own_towers)[:, None]
    to_tower = np.where(own, np.inf, to_tower)
    return Interference(distance, points, to_tower, on_cable, on_tower)


def interference(geometry, frame: FrameConfig, positions, rotations=None,
                 cables=None) -> Interference:
    """`Interference` of a robot at end-effector poses (positions (…, 3), rotations (…, 3, 3)):
    the straight cables (vectorised over the poses), or `cables`, a function of (position,
    rotation or None) giving the (m, n, 3) polylines at one pose (e.g. the sagging equilibrium's
    `CatenarySolution.points`, wind included), called per pose."""
    towers = tower_segments(geometry, frame)
    own = pulley_towers(geometry, frame)
    p = np.asarray(positions, dtype=float)
    if cables is None:
        lines = straight_cables(geometry, p, rotations)
    else:
        flat = p.reshape(-1, 3)
        R = None if rotations is None else np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
        lines = np.array([cables(flat[k], None if R is None else R[k])
                          for k in range(flat.shape[0])])
        lines = lines.reshape(p.shape[:-1] + lines.shape[1:])
    return cable_interference(lines, towers, own)


@dataclasses.dataclass(frozen=True)
class InterferenceMap:
    """The least distances over a grid of end-effector positions (x (nx,), y (ny,), at height
    z): `cable_distance` and `tower_distance` (ny, nx), m, the `closest_cables` (ny, nx, 2), and
    `free` (ny, nx), True where both are at least `clearance` (m)."""

    x: np.ndarray
    y: np.ndarray
    z: float
    clearance: float
    cable_distance: np.ndarray
    tower_distance: np.ndarray
    closest_cables: np.ndarray
    free: np.ndarray


def interference_map(geometry, frame: FrameConfig, x, y, z: float, clearance: float,
                     rotation=None, cables=None) -> InterferenceMap:
    """`InterferenceMap` over the grid x × y at height z (level, or at one `rotation`), the
    interference-free region for `clearance` (m); `cables` as in `interference`."""
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if not (np.isfinite(clearance) and clearance >= 0.0):
        raise InputError(f"clearance = {clearance!r}: must be a finite number ≥ 0 (m)")
    X, Y = np.meshgrid(x, y)
    positions = np.stack([X, Y, np.full_like(X, float(z))], axis=-1)
    rotations = None if rotation is None else np.broadcast_to(
        np.asarray(rotation, dtype=float), X.shape + (3, 3))
    result = interference(geometry, frame, positions, rotations, cables)
    return InterferenceMap(x, y, float(z), float(clearance), result.least_cable_distance,
                           result.least_tower_distance, result.closest_cables,
                           result.clear(clearance))
