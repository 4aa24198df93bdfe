"""Cable-robot geometry: anchor points, attachment points and the structure matrix (paper eq. 4).

The pure functions work on float arrays and on object arrays of AutoDiffXd alike (only +, -, *, /
and sqrt are used), so the Drake systems can call them for any scalar type.
"""

import dataclasses
from typing import List, Sequence

import numpy as np

from c4drake.errors import InputError
from c4drake.model.rigid_body import cross_rows
from c4drake.validation import positive_number

#: Rows x, y, z, x, y: the cyclic shifts (y, z, x) and (z, x, y) of a cross product are slices.
CYCLIC_ROWS = np.array([0, 1, 2, 0, 1])


def cyclic_rows(points) -> np.ndarray:
    """(m, 3) points as the (5, m) rows x, y, z, x, y (see `structure_matrix_at`)."""
    return np.ascontiguousarray(np.asarray(points, dtype=float).T[CYCLIC_ROWS])


def _cable_vectors_at(anchors5, body_t, p, R):
    """Moment arms r_k = R b_k and cable vectors a_k − P − r_k at the pose (p, R), as
    (5, m) cyclic rows; `R` is `rotation_rows`' 9-tuple, `p` 3 floats (float only)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    arms = np.array(((r00, r01, r02), (r10, r11, r12), (r20, r21, r22), (r00, r01, r02),
                     (r10, r11, r12))) @ body_t
    x, y, z = p
    v = anchors5 - np.array(((x,), (y,), (z,), (x,), (y,)))
    v -= arms
    return arms, v


def structure_matrix_at(anchors5, body_t, p, R) -> np.ndarray:
    """J = [L̂_k ; r_k × L̂_k] (eq. 4) at the pose (p, R), 6 × m, float only.

    The computation of `unit_vectors` and `structure_matrix` in the layout of whole rows:
    `anchors5` are the anchors as `cyclic_rows`, `body_t` the body points transposed (3, m),
    `R` the 9-tuple of `rotation_rows` and `p` 3 floats; with the rows x, y, z, x, y the
    cross product r × L̂ is two products of row slices.
    """
    arms, v = _cable_vectors_at(anchors5, body_t, p, R)
    vv = v[:3] * v[:3]
    unit = v / np.sqrt(vv[0] + vv[1] + vv[2])
    J = np.empty((6, v.shape[1]))
    J[:3] = unit[:3]
    np.multiply(arms[1:4], unit[2:5], out=J[3:])
    J[3:] -= arms[2:5] * unit[1:4]
    return J


def cable_wrench_at(anchors5, body_t, p, R, tensions):
    """The cables' wrench J(p, R) T about P (eq. 3–4) without forming J, float only.

    f = Σ T_k L̂_k and M = Σ r_k × T_k L̂_k from S = Σ_k r_k (T_k L̂_k)ᵀ (3 × 3),
    M = (S_yz − S_zy, S_zx − S_xz, S_xy − S_yx); arguments as `structure_matrix_at`.
    Returns (f, M), two 3-tuples of floats.
    """
    arms, v = _cable_vectors_at(anchors5, body_t, p, R)
    v = v[:3]
    vv = v * v
    scale = tensions / np.sqrt(vv[0] + vv[1] + vv[2])
    (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = (arms[:3] @ (v * scale).T).tolist()
    f0, f1, f2 = (v @ scale).tolist()
    return (f0, f1, f2), (s12 - s21, s20 - s02, s01 - s10)


def cable_vectors(anchors, attachments):
    """Vectors from each platform attachment point to its frame anchor (pulley), (..., m, 3)."""
    return anchors - attachments


def unit_vectors(anchors, attachments):
    """Unit cable directions L̂_k, from the platform towards the pulley (paper eq. 1), and the
    cable lengths."""
    v = cable_vectors(anchors, attachments)
    lengths = np.sqrt((v * v).sum(axis=-1))
    return v / lengths[..., None], lengths


def structure_matrix(unit, moment_arms):
    """The paper's Jacobian J = [L̂_k ; r_k × L̂_k] (eq. 4), 6 × m, columns in cable order.

    `unit` (..., m, 3) are the unit vectors L̂_k, `moment_arms` r_k the attachment points relative
    to the end-effector centre P (broadcast against `unit`); a stack of poses gives (..., 6, m).
    """
    return np.swapaxes(np.concatenate([unit, cross_rows(moment_arms, unit)], axis=-1), -1, -2)


class CableRobotGeometry:
    """Any cable-driven parallel robot: m frame anchors a_k and m platform points b_k.

    `body_points` are given in the platform frame relative to its reference point P, so that the
    attachment points in the base frame are P + R b_k.
    """

    def __init__(self, anchors, body_points, names: Sequence[str] | None = None):
        anchors = np.array(anchors, dtype=float)
        body_points = np.array(body_points, dtype=float)
        if anchors.ndim != 2 or anchors.shape[1] != 3 or anchors.shape != body_points.shape:
            raise InputError(
                f"anchors and body_points must both be (m, 3) arrays; got {anchors.shape} and "
                f"{body_points.shape}")
        anchors.flags.writeable = False
        body_points.flags.writeable = False
        self._anchors = anchors
        self._body_points = body_points
        self._names = tuple(names) if names is not None else tuple(
            str(k + 1) for k in range(len(anchors)))
        if len(self._names) != len(anchors):
            raise InputError(f"names has {len(self._names)} entries, expected {len(anchors)}")

    @property
    def num_cables(self) -> int:
        return len(self.body_points())

    @property
    def cable_names(self) -> tuple[str, ...]:
        return self._names

    def anchor_points(self) -> np.ndarray:
        """Frame anchor (pulley) points a_k in the base frame, (m, 3)."""
        return self._anchors

    def body_points(self) -> np.ndarray:
        """Platform attachment points b_k in the platform frame, relative to P, (m, 3)."""
        return self._body_points

    def moment_arms(self, R=None) -> np.ndarray:
        """r_k = R b_k, the attachment points relative to P in the base frame, (m, 3)."""
        b = self.body_points()
        return b if R is None else b @ np.asarray(R).T

    def attachment_points(self, p, R=None) -> np.ndarray:
        """Attachment points P + R b_k in the base frame, (m, 3)."""
        return np.asarray(p)[None, :] + self.moment_arms(R)

    def cable_vectors(self, p, R=None) -> np.ndarray:
        """Vectors from each attachment point to its pulley, (m, 3)."""
        return cable_vectors(self.anchor_points(), self.attachment_points(p, R))

    def cable_lengths(self, p, R=None) -> np.ndarray:
        """Straight-line cable lengths ‖a_k − P − R b_k‖, (m,)."""
        v = self.cable_vectors(p, R)
        return np.sqrt((v * v).sum(axis=1))

    def unit_vectors(self, p, R=None) -> np.ndarray:
        """Unit vectors L̂_k, attachment point → pulley, (m, 3)."""
        return unit_vectors(self.anchor_points(), self.attachment_points(p, R))[0]

    def jacobian(self, p, R=None) -> np.ndarray:
        """Structure matrix J (paper eq. 4), 6 × m, moments about the platform centre P."""
        r = self.moment_arms(R)
        unit, _ = unit_vectors(self.anchor_points(), np.asarray(p)[None, :] + r)
        return structure_matrix(unit, r)

    def jacobians(self, positions) -> np.ndarray:
        """J at each of N translation-only poses (N, 3) at once, (N, 6, m)."""
        r = self.body_points()
        positions = np.asarray(positions, dtype=float)
        unit, _ = unit_vectors(self.anchor_points(), positions[:, None, :] + r)
        return structure_matrix(unit, r)


C4_CABLE_NAMES = ("1a", "1b", "2a", "2b", "3a", "3b", "4a", "4b", "5", "6", "7", "8")


_PHI = np.deg2rad(45.0 + 90.0 * np.arange(4))


#: d_i, outward along corner i's diagonal, and u_i = e_z × d_i, its counter-clockwise tangent.
CORNER_DIAGONALS = np.stack([np.cos(_PHI), np.sin(_PHI), np.zeros(4)], axis=1)


CORNER_TANGENTS = np.stack([-np.sin(_PHI), np.cos(_PHI), np.zeros(4)], axis=1)


_E_Z = np.array([0.0, 0.0, 1.0])


def c4_upper_anchor_points(frame_side, frame_height, crossbar_width) -> np.ndarray:
    """Upper pulleys ia, ib at the ±u_i ends of crossbar i, centred at C_i − (b/2) d_i, (8, 3)."""
    d, u = CORNER_DIAGONALS, CORNER_TANGENTS
    corners = np.column_stack([0.5 * frame_side * np.sign(d[:, :2]),
                               np.full(4, float(frame_height))])
    centres = corners - 0.5 * crossbar_width * d
    return np.stack([centres + 0.5 * crossbar_width * u,
                     centres - 0.5 * crossbar_width * u], axis=1).reshape(8, 3)


def c4_lower_anchor_points(frame_side, lower_pulley_heights):
    """Lower pulleys 5 … 8 on corner posts 1 … 4 at heights h_5 … h_8, (4, 3).

    The heights may be AutoDiffXd (the plant's pulley-height input port); the result then has
    dtype object.
    """
    xy = 0.5 * frame_side * np.sign(CORNER_DIAGONALS[:, :2])
    h = np.asarray(lower_pulley_heights)
    return np.column_stack([xy.astype(h.dtype), h])


def c4_body_points(ee_side) -> np.ndarray:
    """Attachment points relative to P in the end-effector frame, in cable order, (12, 3).

    Upper ia, ib: (s/2)(d_i ± u_i − e_z), the bottom vertices; lower 4+i: (s/2)(d_i + e_z), the
    midpoint of the top edge facing corner i.
    """
    d, u = CORNER_DIAGONALS, CORNER_TANGENTS
    half = 0.5 * ee_side
    upper = np.stack([half * (d + u - _E_Z), half * (d - u - _E_Z)], axis=1).reshape(8, 3)
    return np.vstack([upper, half * (d + _E_Z)])


@dataclasses.dataclass
class C4Geometry(CableRobotGeometry):
    """The C4 robot of the paper, in metres, as `diagrams/conventions.md` draws it.

    A dataclass so that scenario files can hold it; the anchor and body points are derived from
    the fields (and recomputed only when a field changes).
    """

    frame_side: float = 50.0
    frame_height: float = 50.0
    crossbar_width: float = 1.0
    ee_side: float = 1.0
    lower_pulley_heights: List[float] = dataclasses.field(
        default_factory=lambda: [3.0, 3.0, 3.0, 3.0])

    def __post_init__(self):
        self.lower_pulley_heights = [float(h) for h in self.lower_pulley_heights]
        self.validate()
        self._names = C4_CABLE_NAMES
        self._cache_key = None

    def validate(self) -> None:
        """Raise ValueError naming the first field that is out of range."""
        for name in ("frame_side", "frame_height", "crossbar_width", "ee_side"):
            positive_number(getattr(self, name), f"geometry.{name}", "m")
        if self.ee_side >= self.frame_side:
            raise InputError(f"geometry.ee_side = {self.ee_side!r}: must be smaller than "
                             f"frame_side = {self.frame_side!r}")
        if self.crossbar_width >= self.frame_side:
            raise InputError(f"geometry.crossbar_width = {self.crossbar_width!r}: must be smaller "
                             f"than frame_side = {self.frame_side!r}")
        heights = list(self.lower_pulley_heights)
        if len(heights) != 4:
            raise InputError(f"geometry.lower_pulley_heights = {heights!r}: must have 4 entries "
                             "(h_5 … h_8)")
        for k, h in enumerate(heights):
            if not (isinstance(h, (int, float)) and np.isfinite(h)
                    and 0.0 <= h <= self.frame_height):
                raise InputError(
                    f"geometry.lower_pulley_heights[{k}] = {h!r}: must lie in "
                    f"[0, frame_height = {self.frame_height!r}] m")

    def with_lower_pulley_heights(self, heights) -> "C4Geometry":
        """A copy with the four lower pulleys at `heights` (a scalar sets all four)."""
        heights = np.broadcast_to(np.asarray(heights, dtype=float), (4,))
        return dataclasses.replace(self, lower_pulley_heights=[float(h) for h in heights])

    def _points(self):
        key = (self.frame_side, self.frame_height, self.crossbar_width, self.ee_side,
               tuple(self.lower_pulley_heights))
        if key != self._cache_key:
            anchors = np.vstack([
                c4_upper_anchor_points(self.frame_side, self.frame_height, self.crossbar_width),
                c4_lower_anchor_points(self.frame_side, np.array(self.lower_pulley_heights))])
            body = c4_body_points(self.ee_side)
            anchors.flags.writeable = False
            body.flags.writeable = False
            self._anchors, self._body_points, self._cache_key = anchors, body, key
        return self._anchors, self._body_points

    def anchor_points(self) -> np.ndarray:
        return self._points()[0]

    def body_points(self) -> np.ndarray:
        return self._points()[1]
