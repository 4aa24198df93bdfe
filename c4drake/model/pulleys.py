"""Swivelling pulleys of finite radius: where each cable leaves its pulley, how much of it is
wrapped on the sheave, the cable lengths, the structure matrix and the inverse and forward
kinematics with them (point pulleys: `c4drake.model.geometry`, `c4drake.model.kinematics`).

The model (Pott, *Cable-Driven Parallel Robots: Theory and Application*, Springer 2018, ch. 3,
the kinematics with pulleys; Pott, "Influence of pulley kinematics on cable-driven parallel
robots", Advances in Robot Kinematics 2012; as cdpyr's `analysis/kinematics/pulley.py` and
WireX's `doInverseKinematicsPulley` compute it). Pulley k turns about its swivel axis: the line
through the anchor a_k (today's point pulley) along the unit vector n_k, which points towards the
winch. The cable arrives along the axis and first touches the sheave at a_k, the fixed tangent
point of the incoming side. The sheave's plane holds the axis and turns about it to contain the
cable: e_k ⊥ n_k, the plane's direction from the axis towards the attachment point b_k, is the
part of b_k − a_k normal to n_k, and the swivel angle φ_k is e_k's angle about n_k from a
reference direction (`reference_directions`). The sheave's centre is m_k = a_k + r_k e_k, with
r_k the radius of the rope's centre line on the sheave. In the plane's coordinates (x along e,
y along n), with d = b − m = (b_x − r, b_y) and D = |d|, the cable leaves tangentially at the exit
point c = m + r ĉ:

    s = √(D² − r²),   ĉ = (r d − s Jd) / D²   (J the rotation by +90°),
    β = π + atan2(ĉ_y, ĉ_x) ∈ (0, 2π),      L = r β + s,

s the free (straight) length, β the wrap angle from the incoming tangent point (ĉ = (−1, 0)),
L the cable length from that point. At r = 0 it is the point pulley's L = ‖a − b‖.

The swivel angle and the exit point make the path length r β + ‖b − c(φ, β)‖ stationary (the
free span lies in the sheave's plane, which c leaves as φ turns, and is tangent to the sheave),
so (envelope theorem) ∂L/∂b = ∂‖b − c‖/∂b = −û, û = (c − b)/s, and ∂L/∂(P, δφ) = −Jᵀ with
J = [û ; r_k × û] (eq. 4 with the exit points for the anchors): the cables' wrench acts along the
exit point → attachment lines, and virtual work holds with the arcs included
(`structure_matrix_with_pulleys`).

Neglected: the pulleys' inertia and bearing friction (the tension is the same on both sides of
the sheave); the rope's bending stiffness (it follows the sheave exactly and leaves it at the
tangent point: the bending length √(EI/T) on which a real rope departs from that, ≈ 8 mm at 1 kN
for an 8 mm steel rope with EI ≈ 0.07 N·m², its 114 wires bending alone, is the scale of that
error); and anything on the sheave but the rope's centre line: r_k is the groove's radius plus
half the rope's diameter (4 mm for an 8 mm rope: taking the groove's radius instead shortens the
arc by 4 mm × β, 6–11 mm at the C4's wrap angles of 90°–150°).

The pure functions take float arrays and object arrays of AutoDiffXd (`pulley_exit_points`,
`cable_lengths_with_pulleys`, `structure_matrix_with_pulleys`); the forward kinematics and the
sagging exit points are float only.
"""

from __future__ import annotations

import dataclasses
import math
from typing import List, Optional, Union

import numpy as np

from c4drake.errors import InputError
from c4drake.model.catenary import CatenaryError, CatenarySolution, ElasticCatenary
from c4drake.model.geometry import C4_CABLE_NAMES, structure_matrix
from c4drake.model.kinematics import (DEFAULT_TOLERANCE, INCONSISTENT, NOT_CONVERGED, OK,
                                      STEP_TOLERANCE, TRUSTED_STEP, ForwardKinematics,
                                      _guess_pose, initial_guess, rotate)

#: Below this fraction of ‖b − a‖ the attachment point counts as on the swivel axis, where the
#: swivel angle is undefined; the sheave then stays at its reference direction.
ON_AXIS = 1e-12
#: `sagging_exit_points` stops when no exit point moves by more than this (m).
SAG_TOLERANCE = 1e-10
SAG_MAX_ITERATIONS = 20
_DIAGONAL = np.diag_indices(6)


def default_swivel_axes(geometry) -> np.ndarray:
    """Vertical swivel axes, (m, 3). The C4's (`diagrams/conventions.md`): its corner posts are
    vertical and carry the cables from winches at their feet, so the upper pulleys' cables come
    up from below (n = −e_z), and the lower pulleys, carriages that ride up and down the posts
    (0–40 m, the paper's section 2.2.1), take theirs down the post from a deflection pulley at its
    top (n = +e_z), which works at every carriage height, h = 0 included. The paper does not say
    where its winches are: this is a choice, `PulleyConfig.swivel_axis` another. Any other robot:
    n = −e_z for the pulleys at or above the anchors' mean height, +e_z for those below."""
    z = geometry.anchor_points()[:, 2]
    upper = (np.arange(len(z)) < 8 if tuple(geometry.cable_names) == C4_CABLE_NAMES
             else z >= z.mean())
    axes = np.zeros((len(z), 3))
    axes[:, 2] = np.where(upper, -1.0, 1.0)
    return axes


def reference_directions(anchors, axes) -> np.ndarray:
    """Where each swivel angle is zero, (m, 3): the direction normal to the axis from the
    anchor towards the anchors' centroid (for the C4's vertical axes: towards the frame's
    axis, horizontally), or a fixed normal where that is along the axis. The swivel angle is
    positive about n by the right-hand rule."""
    anchors = np.asarray(anchors, dtype=float)
    toward = anchors.mean(axis=0) - anchors
    toward -= (toward * axes).sum(axis=1)[:, None] * axes
    size = np.linalg.norm(toward, axis=1)
    scale = np.maximum(np.linalg.norm(anchors - anchors.mean(axis=0), axis=1), 1.0)
    for k in np.flatnonzero(size <= 1e-9 * scale):
        other = np.eye(3)[int(np.argmin(np.abs(axes[k])))]
        toward[k] = other - (other @ axes[k]) * axes[k]
        size[k] = np.linalg.norm(toward[k])
    return toward / size[:, None]


@dataclasses.dataclass
class PulleyConfig:
    """The pulleys of a robot: `radius` r_p (m, ≥ 0; the radius of the rope's centre line on the
    sheave, 0 the point pulley), one for all cables or one per cable in cable order;
    `swivel_axis` n, the swivel axis's direction towards the winch (normalised), one 3-vector
    for all or one per cable; None: `default_swivel_axes`."""

    radius: Union[float, List[float]] = 0.0
    swivel_axis: Optional[List] = None

    def __post_init__(self):
        self.validate()

    def validate(self, num_cables: Optional[int] = None) -> None:
        """InputError naming the field, its value and what is allowed; with `num_cables`, also
        the counts of per-cable values."""
        self.radii(num_cables or max(np.size(self.radius), 1))
        if self.swivel_axis is not None:
            self._given_axes(num_cables or (
                1 if np.ndim(self.swivel_axis) <= 1 else len(self.swivel_axis)))

    def radii(self, num_cables: int) -> np.ndarray:
        """r_p per cable, (m,)."""
        try:
            r = np.asarray(self.radius, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            r = np.empty(0)
        if isinstance(self.radius, bool) or (isinstance(self.radius, (list, tuple)) and any(
                isinstance(x, bool) for x in self.radius)):
            r = np.empty(0)
        if r.size == 1:
            r = np.repeat(r, num_cables)
        if r.shape != (num_cables,) or not np.all(np.isfinite(r)) or np.any(r < 0.0):
            raise InputError(f"pulleys.radius = {self.radius!r}: must be one number or one per "
                             f"cable ({num_cables}), each finite and ≥ 0 (m)")
        return r

    def axes(self, geometry) -> np.ndarray:
        """n per cable of `geometry`, unit vectors (m, 3)."""
        if self.swivel_axis is None:
            return default_swivel_axes(geometry)
        return self._given_axes(geometry.num_cables)

    def _given_axes(self, num_cables: int) -> np.ndarray:
        try:
            n = np.asarray(self.swivel_axis, dtype=float)
        except (TypeError, ValueError):
            n = np.empty(0)
        if n.shape == (3,):
            n = np.tile(n, (num_cables, 1))
        size = np.linalg.norm(n, axis=-1) if n.ndim == 2 else np.zeros(0)
        if n.shape != (num_cables, 3) or not np.all(np.isfinite(n)) or np.any(size <= 0.0):
            raise InputError(f"pulleys.swivel_axis = {self.swivel_axis!r}: must be one 3-vector "
                             f"or one per cable ({num_cables}), each finite and non-zero (the "
                             "direction towards the winch)")
        return n / size[:, None]


@dataclasses.dataclass
class PulleyExits:
    """Where each cable leaves its pulley (`pulley_exit_points`): `exit_points` c (..., m, 3),
    `centres` m of the sheaves (..., m, 3), `swivel_directions` e (the sheave's plane, from the
    axis towards the cable, (..., m, 3)), `swivel_angles` φ (rad, about n from
    `reference_directions`), `wrap_angles` β (rad), `free_lengths` s = ‖c − b‖ (m) and
    `directions` û (unit, attachment point → exit point, (..., m, 3)); `radii` r (m,)."""

    exit_points: np.ndarray
    centres: np.ndarray
    swivel_directions: np.ndarray
    swivel_angles: np.ndarray
    wrap_angles: np.ndarray
    free_lengths: np.ndarray
    directions: np.ndarray
    radii: np.ndarray

    @property
    def arc_lengths(self) -> np.ndarray:
        """r β, the cable on the sheave (m)."""
        return self.radii * self.wrap_angles

    @property
    def lengths(self) -> np.ndarray:
        """L = r β + s (m), from the incoming tangent point to the attachment point."""
        return self.arc_lengths + self.free_lengths


def _values(x):
    """Float values of a float array or an object array of AutoDiffXd (and floats)."""
    x = np.asarray(x)
    if x.dtype != object:
        return x
    return np.array([v.value() if hasattr(v, "value") else float(v) for v in x.flat]).reshape(
        x.shape)


def _dot(a, b):
    return (a * b).sum(axis=-1)


_ARRAYS: dict = {}


def _pulley_arrays(geometry, pulleys: PulleyConfig):
    """(anchors, n, reference directions, radii) of the geometry's pulleys, kept while the
    geometry's anchor array is the same object and the config's values the same."""
    if not isinstance(pulleys, PulleyConfig):
        raise InputError(f"pulleys = {pulleys!r}: must be a PulleyConfig")
    anchors = geometry.anchor_points()
    key = (id(anchors), repr(pulleys.radius), repr(pulleys.swivel_axis),
           tuple(geometry.cable_names))
    kept = _ARRAYS.get(key)
    if kept is None or kept[0] is not anchors:
        axes = pulleys.axes(geometry)
        kept = (anchors, axes, reference_directions(anchors, axes),
                pulleys.radii(len(anchors)))
        if len(_ARRAYS) > 64:
            _ARRAYS.clear()
        _ARRAYS[key] = kept
    return kept


def _swivel(w, axes, refs):
    """The sheave's in-plane direction e (..., m, 3) from a vector w in its plane, b_y = w·n
    and b_x = |w − b_y n| ≥ 0 (the reference direction where w is along the axis)."""
    by = _dot(w, axes)
    perp = w - by[..., None] * axes
    bx = np.sqrt(_dot(perp, perp))
    on_axis = _values(bx) <= ON_AXIS * np.sqrt(_values(_dot(w, w)))
    if on_axis.any():
        e = np.where(on_axis[..., None], refs, perp / np.where(on_axis, 1.0, bx)[..., None])
        bx = np.where(on_axis, 0.0, bx)
    else:
        e = perp / bx[..., None]
    return e, bx, by


def _angle_about(refs, e, axes):
    """The angle from refs to e about axes (right-handed), (..., m)."""
    c = refs[..., [1, 2, 0]] * e[..., [2, 0, 1]] - refs[..., [2, 0, 1]] * e[..., [1, 2, 0]]
    return np.arctan2(_dot(c, axes), _dot(refs, e))


def _exits(anchors, axes, refs, radii, attachments, names=None) -> PulleyExits:
    """`pulley_exit_points` on arrays: anchors, axes, refs (m, 3), radii (m,), attachments
    (..., m, 3)."""
    w = attachments - anchors
    e, bx, by = _swivel(w, axes, refs)
    dx = bx - radii
    D2 = dx * dx + by * by
    gap = _values(D2) - radii * radii
    if not np.all(gap > 0.0):
        bad = sorted(set(np.nonzero(~(gap > 0.0))[-1].tolist()))
        label = [names[k] for k in bad] if names is not None else bad
        raise InputError(f"attachment points of cables {label}: must lie outside their pulleys' "
                         f"sheaves (radius {radii[bad].tolist()} m about the centre)")
    s = np.sqrt(D2 - radii * radii)
    cx = (radii * dx + s * by) / D2
    cy = (radii * by - s * dx) / D2
    r3 = radii[:, None]
    centres = anchors + r3 * e
    exit_points = centres + r3 * (cx[..., None] * e + cy[..., None] * axes)
    beta = np.pi + np.arctan2(cy, cx)
    directions = cy[..., None] * e - cx[..., None] * axes
    return PulleyExits(exit_points, centres, e, _angle_about(refs, e, axes), beta, s,
                       directions, radii)


def _attachments(geometry, position, rotation):
    """P + R b_k, (m, 3), or (N, m, 3) for N positions (N, 3)."""
    p = np.asarray(position)
    arms = geometry.body_points() if rotation is None else \
        geometry.body_points() @ np.asarray(rotation).T
    return p[..., None, :] + arms, arms


def pulley_exit_points(geometry, pulleys: PulleyConfig, attachments) -> PulleyExits:
    """The exit points, wrap angles and swivel angles of straight cables from the geometry's
    pulleys (`pulleys`) to the `attachments` (m, 3) or (..., m, 3) (module docstring).
    InputError where an attachment point lies within its sheave."""
    anchors, axes, refs, radii = _pulley_arrays(geometry, pulleys)
    attachments = np.asarray(attachments)
    if attachments.shape[-2:] != anchors.shape:
        raise InputError(f"attachments: shape {attachments.shape}, must be (..., "
                         f"{len(anchors)}, 3)")
    return _exits(anchors, axes, refs, radii, attachments, geometry.cable_names)


def cable_lengths_with_pulleys(geometry, pulleys: PulleyConfig, position, rotation=None):
    """The inverse kinematics with pulleys: L_k = r_k β_k + ‖c_k − P − R b_k‖ (m), (m,) for
    one position (3,), (N, m) for N (N, 3), at the rotation R (default I)."""
    attachments, _ = _attachments(geometry, position, rotation)
    return pulley_exit_points(geometry, pulleys, attachments).lengths


#: The inverse kinematics (lengths for a pose) is the lengths' function itself.
inverse_kinematics_with_pulleys = cable_lengths_with_pulleys


def structure_matrix_with_pulleys(geometry, pulleys: PulleyConfig, position, rotation=None):
    """J = [û_k ; r_k × û_k] (6 × m, or (N, 6, m) for N positions) with û_k the unit vector
    from the attachment point to the exit point: the straight cables' wrench directions, and
    ∂L/∂(P, δφ) = −Jᵀ (module docstring)."""
    attachments, arms = _attachments(geometry, position, rotation)
    exits = pulley_exit_points(geometry, pulleys, attachments)
    return structure_matrix(exits.directions, arms)


def _lengths_and_jacobian(arrays, body, p, R):
    anchors, axes, refs, radii = arrays
    arms = body @ R.T
    exits = _exits(anchors, axes, refs, radii, p + arms)
    return exits.lengths, structure_matrix(exits.directions, arms)


def forward_kinematics_with_pulleys(geometry, pulleys: PulleyConfig, cable_lengths,
                                    guess=None, tolerance=DEFAULT_TOLERANCE,
                                    max_iterations=50) -> ForwardKinematics:
    """The pose whose pulley cable lengths (`cable_lengths_with_pulleys`) are `cable_lengths`
    ℓ (m, float, one per cable): Levenberg–Marquardt on min ‖L(P, R) − ℓ‖² as
    `c4drake.model.kinematics.gauss_newton` — (J Jᵀ + λ diag) δ = J (L − ℓ), P ← P + δ_p,
    R ← exp([δ_φ]×) R, λ = 0 while the cost falls (checked for steps over `TRUSTED_STEP`),
    stopping after a step below `STEP_TOLERANCE` — from `guess` as `forward_kinematics` takes it
    (default the point pulleys' `initial_guess`). Status `OK`, `INCONSISTENT` (the least-squares
    pose leaves a residual over `tolerance`, m: no pose fits; slack cables are not looked for)
    or `NOT_CONVERGED`."""
    arrays = _pulley_arrays(geometry, pulleys)
    anchors, body = arrays[0], geometry.body_points()
    m = len(anchors)
    lengths = np.asarray(cable_lengths, dtype=float).reshape(-1)
    if lengths.shape != (m,) or not math.isfinite(lengths.sum()) or lengths.min() <= 0.0:
        raise InputError(f"cable_lengths = {np.round(lengths, 6).tolist()}: must be {m} "
                         "positive, finite lengths (m), in cable order")
    if guess is None:
        p, R = initial_guess(anchors, body, lengths), np.eye(3)
    else:
        p, R = _guess_pose(guess, anchors, body, lengths)
    p, R = np.array(p, dtype=float), np.array(R, dtype=float)
    lam, cost, converged, iterations = 0.0, None, False, max_iterations
    L, J = _lengths_and_jacobian(arrays, body, p, R)
    r = L - lengths
    for k in range(1, max_iterations + 1):
        JJ = J @ J.T
        if lam > 0.0:
            JJ[_DIAGONAL] *= 1.0 + lam
        step = np.linalg.solve(JJ, J @ r)
        size = float(step @ step)
        p_new, R_new = p + step[:3], rotate(step[3:].tolist(), R)
        L, J_new = _lengths_and_jacobian(arrays, body, p_new, R_new)
        r_new = L - lengths
        if size < STEP_TOLERANCE**2:
            p, R, r, J, converged, iterations = p_new, R_new, r_new, J_new, True, k
            break
        if size < TRUSTED_STEP**2 and lam == 0.0:
            p, R, r, J, cost = p_new, R_new, r_new, J_new, None
            continue
        cost = float(r @ r) if cost is None else cost
        cost_new = float(r_new @ r_new)
        if cost_new <= cost:
            p, R, r, J, cost = p_new, R_new, r_new, J_new, cost_new
            lam = 0.0 if lam < 1e-6 else lam / 10.0
        else:
            lam = 1e-3 if lam == 0.0 else 10.0 * lam
            if lam > 1e12:
                iterations = k
                break
    status = NOT_CONVERGED if not converged else (
        OK if np.abs(r).max() <= tolerance else INCONSISTENT)
    return ForwardKinematics(p, R, r, status, iterations, np.zeros(m, dtype=bool), tolerance)


@dataclasses.dataclass
class SaggingPulleyExits(PulleyExits):
    """`PulleyExits` of sagging cables (`sagging_exit_points`, `sagging_lengths_with_pulleys`):
    the `catenary` from each attachment point (its start) to its exit point (its end), the
    unstretched lengths of its free span `free_unstretched_lengths` and of the whole cable from
    the incoming tangent point `unstretched_lengths` (m), the fixed point's `iterations` and its
    last `change` (the largest move of an exit point, m). `directions` are the catenaries' pulls
    on the attachment points (unit), `free_lengths` the chords ‖c − b‖."""

    catenary: CatenarySolution
    free_unstretched_lengths: np.ndarray
    unstretched_lengths: np.ndarray
    iterations: int
    change: float


def _sagging_fixed_point(geometry, pulleys, attachments, rope, free_span, tolerance,
                         max_iterations) -> SaggingPulleyExits:
    """The exit points' fixed point (`sagging_exit_points`); `free_span(b, c, β, T_B)` gives
    the free spans' unstretched lengths at exit points c, wrap angles β and the last pulley-end
    tensions T_B (zero at first)."""
    anchors, axes, refs, radii = _pulley_arrays(geometry, pulleys)
    m = len(anchors)
    b = np.ascontiguousarray(attachments, dtype=float)
    if b.shape != (m, 3) or not np.all(np.isfinite(b)):
        raise InputError(f"attachments: shape {b.shape}, must be ({m}, 3) finite points (m)")
    exits = _exits(anchors, axes, refs, radii, b, geometry.cable_names)
    c, e, beta = exits.exit_points, exits.swivel_directions, exits.wrap_angles
    tension = np.zeros(m)
    solution = None
    r3 = radii[:, None]
    for iteration in range(1, max_iterations + 1):
        free = free_span(b, c, beta, tension)
        solution = rope.solve(b, np.ascontiguousarray(c), free, solution)
        tension = _values(solution.tension_at_end)
        t = _values(solution.force_on_end) / tension[:, None]
        ty = _dot(t, axes)
        perp = t - ty[:, None] * axes
        e_new = perp * (np.where(_dot(perp, e) < 0.0, -1.0, 1.0)
                        / np.sqrt(_dot(perp, perp)))[:, None]
        cx, cy = ty, -_dot(t, e_new)
        c_new = anchors + r3 * ((1.0 + cx)[:, None] * e_new + cy[:, None] * axes)
        change = float(np.abs(c_new - c).max())
        if change <= tolerance:
            directions = _values(solution.force_on_start) / _values(
                solution.tension_at_start)[:, None]
            total = free + radii * beta / (1.0 + rope.compliance * tension)
            return SaggingPulleyExits(c, anchors + r3 * e, e, _angle_about(refs, e, axes), beta,
                                      np.linalg.norm(c - b, axis=1), directions, radii,
                                      solution, free, total, iteration, change)
        c, e, beta = c_new, e_new, np.pi + np.arctan2(cy, cx)
    raise CatenaryError(f"the sagging exit points did not converge in {max_iterations} "
                        f"iterations (last change {change:.3g} m, tolerance {tolerance:g} m)")


def sagging_exit_points(geometry, pulleys: PulleyConfig, attachments, rope: ElasticCatenary,
                        unstretched_lengths, tolerance=SAG_TOLERANCE,
                        max_iterations=SAG_MAX_ITERATIONS) -> SaggingPulleyExits:
    """The exit points of cables hanging as elastic catenaries of `rope` from the attachment
    points `attachments` (m, 3) to their pulleys, float.

    `unstretched_lengths` L0 (m,) run from each pulley's incoming tangent point a_k: the arc on
    the sheave and the free span. With the bearing frictionless the arc carries the tension
    T_B at the exit point, so its unstretched length is r β / (1 + T_B / EA), and the free
    span's L0 − r β / (1 + T_B / EA). A fixed point: from the straight cables' exit points, the
    catenary from b to c (`ElasticCatenary.solve`, warm-started from the last) gives the cable's
    tangent t at c; the sheave turns to hold t (e ∝ t − (t·n) n) and the exit point moves to
    where the sheave's tangent is t (ĉ = (t·n, −t·e)); until no exit point moves by more than
    `tolerance` (m). A step shrinks the change by about r / (the free span), 1e-3 to 2e-2 at the
    C4's scale: from the straight exits, 1–40 mm off, 4 or 5 catenaries reach 1e-10 m. The
    catenary returned ends at the exit points returned. `CatenaryError` if `max_iterations` do
    not reach `tolerance`; InputError where the arc takes all of a cable."""
    m = geometry.num_cables
    L0 = np.asarray(unstretched_lengths, dtype=float).reshape(-1)
    if L0.shape != (m,) or not np.all(np.isfinite(L0)) or L0.min() <= 0.0:
        raise InputError(f"unstretched_lengths = {L0.tolist()}: must be {m} positive, finite "
                         "lengths (m), in cable order")
    radii = pulleys.radii(m)

    def free_span(b, c, beta, tension):
        free = L0 - radii * beta / (1.0 + rope.compliance * tension)
        if free.min() <= 0.0:
            bad = np.flatnonzero(free <= 0.0).tolist()
            raise InputError(f"unstretched_lengths = {L0[bad].tolist()}: shorter than the arcs "
                             f"on the pulleys of cables {[geometry.cable_names[k] for k in bad]}")
        return free

    return _sagging_fixed_point(geometry, pulleys, attachments, rope, free_span, tolerance,
                                max_iterations)


def sagging_lengths_with_pulleys(geometry, pulleys: PulleyConfig, attachments,
                                 rope: ElasticCatenary, tensions, tolerance=SAG_TOLERANCE,
                                 max_iterations=SAG_MAX_ITERATIONS) -> SaggingPulleyExits:
    """The inverse of `sagging_exit_points`: the cables of `rope` from `attachments` (m, 3) over
    their pulleys with the tensions `tensions` T_B (N, one or m) at the exit points (what a load
    cell at the pulley reads); its `unstretched_lengths` are the winches' L0. The same fixed
    point, each free span the catenary of tension T_B at its end
    (`ElasticCatenary.unstretched_length`, its taut branch)."""
    m = geometry.num_cables
    wanted = np.asarray(tensions, dtype=float).reshape(-1)
    if wanted.size == 1:
        wanted = np.repeat(wanted, m)
    if wanted.shape != (m,) or not np.all(np.isfinite(wanted)) or wanted.min() <= 0.0:
        raise InputError(f"tensions = {tensions!r}: must be 1 or {m} positive numbers (N)")

    def free_span(b, c, beta, tension):
        return rope.unstretched_length(b, c, wanted, at="end")

    return _sagging_fixed_point(geometry, pulleys, attachments, rope, free_span, tolerance,
                                max_iterations)
