"""Forward kinematics: the end-effector's 6-DoF pose from its (over-determined) cable lengths.

The inverse map is the geometry's (`CableRobotGeometry.cable_lengths`):
L_k(p, R) = ‖a_k − p − R b_k‖.
Its derivative is the structure matrix of eq. 4 (`lengths_and_jacobian`):
dL_k = −L̂_k · dp − (r_k × L̂_k) · δφ, i.e. ∂L/∂(p, φ) = −Jᵀ, with δφ the rotation vector of a
small rotation R ← exp([δφ]×) R in {B}. The pose that fits the m measured lengths ℓ in the least-
squares sense, min ‖L(p, R) − ℓ‖², is found by Gauss–Newton with Levenberg–Marquardt damping:
(J Jᵀ + λ I) δ = J (L − ℓ). Lengths that no pose fits (a cable too short, or too long: slack) get a
status saying so, never a pose silently.

AutoDiffXd lengths: the pose is solved on the values and its derivative is that of the least-
squares solution at zero residual (implicit-function theorem): d(p, φ) = −(J Jᵀ)⁻¹ J dℓ.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import RollPitchYaw, RollPitchYaw_, RotationMatrix, RotationMatrix_

from c4drake.errors import InputError
from c4drake.model import catenary_kernels
from c4drake.model import kinematics_kernels as kernels
from c4drake.model.geometry import cyclic_rows
from c4drake.model.jit import ENABLED
from c4drake.model.rigid_body import cross_rows, rotation_rows
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import PAPER_MASS, required_wrench

#: Statuses of `forward_kinematics` (`UNSTABLE`: sagging cables only).
OK, SLACK, INCONSISTENT, NOT_CONVERGED, UNSTABLE = ("ok", "slack", "inconsistent", "not_converged",
                                                    "unstable")
#: Default largest |L_k(pose) − ℓ_k| (m) for the lengths to count as consistent.
DEFAULT_TOLERANCE = 1e-6
#: Default largest |T_k(pose) − T̃_k| (N) for measured tensions to count as consistent.
DEFAULT_TENSION_TOLERANCE = 1e-3
#: The sagging-cable fit's wrench balance counts as met below this fraction of |w| (N, N·m).
WRENCH_RTOL = 1e-9

#: Gauss–Newton stops after a step below this (m, and rad × 1 m); converging quadratically, the
#: error left is then of the order of STEP_TOLERANCE² / (the shortest cable), ≈ 1e-13 m.
STEP_TOLERANCE = 1e-6
#: Steps below this (m) are taken without checking that the cost falls (near the fit).
TRUSTED_STEP = 1e-2
_DIAGONAL = np.diag_indices(6)
#: The fewest taut cables a pose is fitted to when others are slack: six lengths fit some pose
#: whatever they are, so only a seventh checks them.
MIN_TAUT = 7


@dataclasses.dataclass
class ForwardKinematics:
    """The pose (`position` P, 3; `rotation` R, 3 × 3) fitting the cable lengths, the `residual`
    L_k(P, R) − ℓ_k (m, per cable: > 0 the measured cable is too short for the pose, < 0 it is
    longer than its chord, slack), the `status` (`OK`; `SLACK`: fitted by the taut cables, the
    `slack` ones longer than their chords; `INCONSISTENT`: no pose fits within `tolerance`, the pose
    is only the least-squares one; `NOT_CONVERGED`) and the Gauss–Newton `iterations`."""

    position: np.ndarray
    rotation: np.ndarray
    residual: np.ndarray
    status: str
    iterations: int
    slack: np.ndarray
    tolerance: float

    @property
    def ok(self) -> bool:
        """True when the pose fits the (taut) cables within `tolerance`."""
        return self.status in (OK, SLACK)

    @property
    def max_residual(self) -> float:
        residual = _values(self.residual)
        if residual.shape == self.slack.shape:
            residual = residual[~self.slack]
        return float(np.max(np.abs(residual), initial=0.0))

    @property
    def rpy(self) -> np.ndarray:
        """(roll, pitch, yaw) of `rotation` (R = R_z R_y R_x, the state's convention)."""
        if self.rotation.dtype == object:
            return RollPitchYaw_[AutoDiffXd](RotationMatrix_[AutoDiffXd](self.rotation)).vector()
        return RollPitchYaw(RotationMatrix(self.rotation)).vector()


def _values(x):
    x = np.asarray(x)
    return x if x.dtype != object else ExtractValue(x).reshape(x.shape)


def initial_guess(anchors, body_points, lengths) -> np.ndarray:
    """A position for R = I from the squared lengths: ‖(a_k − b_k) − p‖² = ℓ_k² differenced
    against their mean is linear in p (least squares); the centroid of the c_k = a_k − b_k if
    that is singular."""
    c = anchors - body_points
    q = (c * c).sum(axis=1) - lengths * lengths
    A = 2.0 * (c - c.mean(axis=0))
    b = q - q.mean()
    p, *_ = np.linalg.lstsq(A, b, rcond=None)
    return p if np.all(np.isfinite(p)) else c.mean(axis=0)


def _guess_pose(guess, anchors, body_points, lengths):
    if guess is None:
        return initial_guess(anchors, body_points, lengths), np.eye(3)
    if isinstance(guess, ForwardKinematics):
        if guess.position.dtype == object:
            return _values(guess.position).astype(float), _values(guess.rotation).astype(float)
        return guess.position, guess.rotation
    if isinstance(guess, (tuple, list)) and len(guess) == 2 and np.size(guess[0]) == 3:
        p, R = guess
        R = np.asarray(R, dtype=float)
        if R.shape == (3,):
            R = np.array(rotation_rows(*R.tolist())).reshape(3, 3)
        if R.shape != (3, 3) or not math.isfinite(R.sum()):
            raise InputError(f"guess rotation = {R.tolist()}: must be 3 × 3 or roll-pitch-yaw (3)")
        return np.asarray(p, dtype=float).reshape(3), R
    p = np.asarray(guess, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError(f"guess = {guess!r}: must be a position (3), (position, rotation) or a "
                         "ForwardKinematics result")
    return p, np.eye(3)


#: Rows x, y, z, x, y: with them a cross product r × u is two products of row slices.
_CYCLIC = np.array([0, 1, 2, 0, 1])

try:  # numpy's own kernel of `np.linalg.solve`, without its per-call checks (≈ 4 µs less)
    from numpy.linalg._umath_linalg import solve1 as _solve
except ImportError:  # pragma: no cover - another numpy layout
    _solve = np.linalg.solve


def lengths_and_jacobian(anchors5, body_t, p, R):
    """L_k(p, R) (m) and J (6 × m, eq. 4) at the pose, float; `anchors5` the anchors as the
    rows x, y, z, x, y (5 × m), `body_t` the body points (3 × m)."""
    arms5 = R.take(_CYCLIC, axis=0) @ body_t
    v5 = anchors5 - arms5
    v5 -= p.take(_CYCLIC)[:, None]
    v = v5[:3]
    lengths = np.sqrt((v * v).sum(axis=0))
    u5 = v5 / lengths
    moments = arms5[1:4] * u5[2:5]
    moments -= arms5[2:5] * u5[1:4]
    return lengths, np.concatenate((u5[:3], moments))


def cable_lengths_at(anchors5, body_t, p, R):
    """L_k(p, R) alone (m), arguments as `lengths_and_jacobian`."""
    v = anchors5[:3] - R @ body_t
    v -= p[:, None]
    return np.sqrt((v * v).sum(axis=0))


def rotate(phi, R) -> np.ndarray:
    """exp([φ]×) R: R turned by |φ| about φ / |φ| in {B} (Rodrigues' formula), float."""
    x, y, z = phi
    a2 = x * x + y * y + z * z
    if a2 < 1e-16:
        s, c = 1.0, 0.5
    else:
        a = math.sqrt(a2)
        s, c = math.sin(a) / a, (1.0 - math.cos(a)) / a2
    return np.array(((1.0 - c * (y * y + z * z), c * x * y - s * z, c * x * z + s * y),
                     (c * x * y + s * z, 1.0 - c * (x * x + z * z), c * y * z - s * x),
                     (c * x * z - s * y, c * y * z + s * x, 1.0 - c * (x * x + y * y)))) @ R


def gauss_newton(anchors5, body_t, lengths, p, R, max_iterations=50):
    """Levenberg–Marquardt on min ‖L(p, R) − ℓ‖² from (p, R), float: (J Jᵀ + λ diag) δ =
    J (L − ℓ), p ← p + δ_p, R ← exp([δ_φ]×) R; λ = 0 (Gauss–Newton) while the cost falls
    (checked for steps over `TRUSTED_STEP`). Stops after a step below `STEP_TOLERANCE`: near a
    fit the error left is of the order of the step's square over the cable lengths. Returns
    (p, R, residual L − ℓ, J, iterations, converged)."""
    lam = 0.0
    L, J = lengths_and_jacobian(anchors5, body_t, p, R)
    r = L - lengths
    cost = None
    for k in range(1, max_iterations + 1):
        JJ = J @ J.T
        if lam > 0.0:
            JJ[_DIAGONAL] *= 1.0 + lam
        step = _solve(JJ, J @ r)
        x, y, z, *phi = step.tolist()
        size = x * x + y * y + z * z + phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2
        p_new = p + step[:3]
        R_new = rotate(phi, R)
        if size < STEP_TOLERANCE**2:
            return p_new, R_new, cable_lengths_at(anchors5, body_t, p_new, R_new) - lengths, J, \
                k, True
        L, J_new = lengths_and_jacobian(anchors5, body_t, p_new, R_new)
        r_new = L - lengths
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
                return p, R, r, J, k, False
    return p, R, r, J, max_iterations, False


def _compiled_gauss_newton(anchors, body, lengths, p, R, max_iterations=50):
    """`gauss_newton` by its kernel (`kinematics_kernels.gauss_newton`): anchors and body points
    as (m, 3) contiguous floats."""
    return kernels.gauss_newton(anchors, body, lengths, np.ascontiguousarray(p, dtype=float),
                                np.ascontiguousarray(R, dtype=float), int(max_iterations),
                                STEP_TOLERANCE, TRUSTED_STEP)


def _with_derivatives(p, R, J, lengths_ad):
    """(P, R) as AutoDiffXd with d(p, φ) = −(J Jᵀ)⁻¹ J dℓ (zero-residual least squares)."""
    d = -np.linalg.solve(J @ J.T, J) @ ExtractGradient(lengths_ad)
    position = InitializeAutoDiff(p, d[:3]).reshape(3)
    phi = InitializeAutoDiff(np.zeros(3), d[3:]).reshape(3)
    zero = 0.0 * phi[0]
    K = np.array(((zero, -phi[2], phi[1]), (phi[2], zero, -phi[0]), (-phi[1], phi[0], zero)))
    return position, (np.eye(3) + K) @ R


_ARRAYS = {}


def _arrays(geometry):
    """(anchors, body points, anchors as rows x, y, z, x, y, body points transposed, anchors
    and body points as contiguous floats), kept while the geometry's anchor and body arrays are
    the same objects."""
    anchors, body = geometry.anchor_points(), geometry.body_points()
    kept = _ARRAYS.get(id(geometry))
    if kept is None or kept[0] is not anchors or kept[1] is not body:
        kept = (anchors, body, cyclic_rows(anchors), np.ascontiguousarray(body.T),
                np.ascontiguousarray(anchors, dtype=float),
                np.ascontiguousarray(body, dtype=float))
        if len(_ARRAYS) > 64:
            _ARRAYS.clear()
        _ARRAYS[id(geometry)] = kept
    return kept


def _check_lengths(lengths, m):
    if lengths.shape != (m,) or not math.isfinite(lengths.sum()) or lengths.min() <= 0.0:
        raise InputError(f"cable_lengths = {np.round(lengths, 6).tolist()}: must be {m} "
                         "positive, finite lengths (m), in cable order")


def forward_kinematics(geometry, cable_lengths, guess=None, cable=None,
                       tolerance=DEFAULT_TOLERANCE, max_iterations=50, wrench=None,
                       tensions=None, tension_tolerance=DEFAULT_TENSION_TOLERANCE
                       ) -> ForwardKinematics:
    """The end-effector pose whose cable lengths L_k(P, R) = ‖a_k − P − R b_k‖ are
    `cable_lengths` ℓ (m, one per cable in cable order; float, or AutoDiffXd for the pose's
    derivatives), by Levenberg–Marquardt (`gauss_newton`) from `guess`: a `ForwardKinematics`
    result (the warm start when tracking), a position, or (position, rotation 3 × 3 or
    roll-pitch-yaw); default `initial_guess`.

    If the least-squares pose leaves a residual beyond `tolerance` (m), the cables longest over
    their chords are taken as slack one by one while at least `MIN_TAUT` remain: status `SLACK`
    if the taut ones then fit, else `INCONSISTENT` (the least-squares pose of all cables, not to be
    used as the pose).

    `cable`: None for straight cables (rigid, or stretched lengths); an `ElasticCatenary` for
    cables with weight and elasticity: `cable_lengths` are then the unstretched lengths L0 the
    winches pay out (`sagging_forward_kinematics`, with `wrench`, `tensions` and
    `tension_tolerance`).
    """
    if cable is not None:
        return sagging_forward_kinematics(geometry, cable_lengths, cable, guess, wrench,
                                          tensions, tension_tolerance, 2 * max_iterations)
    anchors, body, anchors5, body_t, anchors_c, body_c = _arrays(geometry)
    m = len(anchors)
    lengths_in = np.asarray(cable_lengths)
    autodiff = lengths_in.dtype == object
    lengths = (ExtractValue(lengths_in).reshape(-1) if autodiff
               else lengths_in.astype(float, copy=False).reshape(-1))
    compiled = ENABLED and not autodiff and lengths.shape == (m,)
    if compiled:
        lengths = np.ascontiguousarray(lengths)
        if guess is None:  # the guess from the lengths needs them checked first
            _check_lengths(lengths, m)
        p, R = _guess_pose(guess, anchors, body, lengths)
        points, solve = (anchors_c, body_c), _compiled_gauss_newton
        p, R, r, J, iterations, code, largest = kernels.solve_pose(
            anchors_c, body_c, lengths, np.ascontiguousarray(p, dtype=float),
            np.ascontiguousarray(R, dtype=float), int(max_iterations), STEP_TOLERANCE,
            TRUSTED_STEP)
        converged = code == 1
    if not compiled or code < 0:
        _check_lengths(lengths, m)
        p, R = _guess_pose(guess, anchors, body, lengths)
        points, solve = (anchors5, body_t), gauss_newton
        p, R, r, J, iterations, converged = solve(*points, lengths, p, R, max_iterations)
        largest = max(r.max(), -r.min())
    slack = np.zeros(m, dtype=bool)
    status = OK if converged else NOT_CONVERGED
    if converged and largest > tolerance:
        status, p, R, r, J, slack, iterations = _fit_taut(anchors5, body_t, lengths, p, R, r,
                                                          J, tolerance, max_iterations,
                                                          iterations, points, solve)
    if autodiff:
        taut = ~slack
        position, rotation = _with_derivatives(p, R, J, lengths_in.reshape(-1)[taut])
        return ForwardKinematics(position, rotation, r, status, iterations, slack, tolerance)
    return ForwardKinematics(p, R, r, status, iterations, slack, tolerance)


def _fit_taut(anchors5, body_t, lengths, p, R, r, J, tolerance, max_iterations, iterations,
              points, solve):
    """Take the cable longest over its chord (most negative residual) as slack while more than
    `MIN_TAUT` remain and the others do not fit; (status, p, R, residual of all cables, J of
    the taut ones, slack mask, iterations). `solve(*points, …)`: `gauss_newton` on `points`
    (its arrays, cables as columns) or its kernel (cables as rows)."""
    m = len(lengths)
    slack = np.zeros(m, dtype=bool)
    everything = (p, R, r, J)
    while (~slack).sum() > MIN_TAUT:
        candidate = np.where(slack, np.inf, r)
        k = int(np.argmin(candidate))
        if candidate[k] >= -tolerance:
            break
        slack[k] = True
        taut = ~slack
        subset = [a[:, taut] if solve is gauss_newton else np.ascontiguousarray(a[taut])
                  for a in points]
        p, R, _, J, n, converged = solve(*subset, np.ascontiguousarray(lengths[taut]), p, R,
                                         max_iterations)
        iterations += n
        r = cable_lengths_at(anchors5, body_t, p, R) - lengths
        if not converged:
            break
        if np.abs(r[taut]).max() <= tolerance and r[slack].max() <= tolerance:
            return SLACK, p, R, r, J, slack, iterations
    return (INCONSISTENT, *everything, np.zeros(m, dtype=bool), iterations)


def length_sensitivity(geometry, position, rotation=None) -> np.ndarray:
    """G = ∂(P, φ)/∂ℓ = −(J Jᵀ)⁻¹ J (6 × m): the pose error of forward kinematics per unit
    error of each cable length (at zero residual, eq. 4's J at the pose)."""
    J = geometry.jacobian(np.asarray(position, dtype=float), rotation)
    return -np.linalg.solve(J @ J.T, J)


def worst_case_position_error(geometry, position, length_error, rotation=None) -> float:
    """max ‖δP‖ over all length errors |δℓ_k| ≤ `length_error` (m): the largest of
    ‖G_p s‖ over the sign vectors s — the vertices of the box — bounded here per axis as
    √Σ_i (Σ_k |G_ik|)² (the norm of the per-axis worst cases, an upper bound, exact per axis)."""
    G = length_sensitivity(geometry, position, rotation)[:3]
    return float(length_error * np.sqrt(((np.abs(G).sum(axis=1)) ** 2).sum()))


def skew(v) -> np.ndarray:
    """[v]×, the cross-product matrix of each (..., 3) vector: [v]× u = v × u."""
    v = np.asarray(v, dtype=float)
    S = np.zeros(v.shape + (3,))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def catenary_wrench(geometry, rope, unstretched_lengths, p, R, guess=None):
    """The cables' wrench on the end-effector about P, [Σ f_k ; Σ r_k × f_k], with each cable an
    elastic catenary of unstretched length L0_k from its attachment P + R b_k to its pulley;
    its derivative with respect to (P, φ) (6 × 6, δφ a small rotation in {B}), the pulley
    tensions and their derivative (m × 6), and the catenary solution (float).

    With d a_k = dP − [r_k]× δφ and K_k = −∂f_k/∂a_k (the rope's stiffness):
    df_k = −K_k d a_k, d(r_k × f_k) = [f_k]× [r_k]× δφ + [r_k]× df_k."""
    arms = geometry.body_points() @ R.T
    solution = rope.solve(p + arms, geometry.anchor_points(), unstretched_lengths, guess)
    f = solution.force_on_start
    K = solution.stiffness
    arm_skew = skew(arms)
    d_start = np.concatenate([np.broadcast_to(np.eye(3), K.shape), -arm_skew], axis=2)
    df = -K @ d_start                                                     # (m, 3, 6)
    dM = arm_skew @ df
    dM[:, :, 3:] += skew(f) @ arm_skew
    wrench = np.concatenate([f.sum(axis=0), cross_rows(arms, f).sum(axis=0)])
    jacobian = np.concatenate([df.sum(axis=0), dM.sum(axis=0)])
    g = solution.d_tension_at_end_d_start                                 # (m, 3)
    d_tension = np.concatenate([g, cross_rows(arms, g)], axis=1)
    return wrench, jacobian, solution.tension_at_end, d_tension, solution


def _balance_forces(geometry, rope, L0, w, p, R, max_iterations, rope_guess=None):
    """Newton's method on the force balance Σ f_k(P) = w_f over P alone, R held: the first stage
    of `sagging_forward_kinematics`, which keeps the full fit from turning the end-effector into
    another (unstable) balance from a guess far off. `rope_guess`: a `CatenarySolution` or
    (H, V) (2 × m) to start the first catenary from. Returns (P, the last catenary)."""
    for _ in range(max_iterations):
        balance, J, _, _, solution = catenary_wrench(geometry, rope, L0, p, R, rope_guess)
        rope_guess = solution
        error = balance[:3] - w[:3]
        step = -np.linalg.solve(J[:3, :3], error)
        length = float(np.linalg.norm(step))
        if length > 0.5:
            step *= 0.5 / length
        p = p + step
        if length < 1e-6:
            break
    return p, rope_guess


#: The last sagging forward kinematics' catenary per (geometry, rope) (a `CatenarySolution`, or
#: a kernel's rows): the next call starts its first catenary from it (a warm start only: the
#: pose is the same to the catenary's tolerance, ~1e-12 m).
_ROPE_GUESSES: dict = {}
_STATUSES = {kernels.POSE_OK: OK, kernels.POSE_INCONSISTENT: INCONSISTENT,
             kernels.POSE_NOT_CONVERGED: NOT_CONVERGED, kernels.POSE_UNSTABLE: UNSTABLE}
_NO_ARRAY = np.empty((0, 0))


def _last_rope_guess(geometry, rope, m, compiled):
    """The kept catenary of (geometry, rope) as `compiled` (kernel rows) or numpy (a
    `CatenarySolution` or (H, V)) wants it; None if there is none for m cables."""
    kept = _ROPE_GUESSES.get((id(geometry), id(rope)))
    if kept is None or kept[0] is not geometry or kept[1] is not rope:
        return None
    last = kept[2]
    if isinstance(last, np.ndarray):
        if last.shape != (catenary_kernels.NUM_ROWS, m):
            return None
        return last if compiled else last[[catenary_kernels.ROW_H, catenary_kernels.ROW_V]]
    if last.horizontal_tension.shape != (m,):
        return None
    return last.rows if compiled else last


def _keep_rope_guess(geometry, rope, guess):
    if len(_ROPE_GUESSES) > 64:
        _ROPE_GUESSES.clear()
    _ROPE_GUESSES[(id(geometry), id(rope))] = (geometry, rope, guess)


def sagging_forward_kinematics(geometry, unstretched_lengths, rope, guess=None, wrench=None,
                               tensions=None, tension_tolerance=DEFAULT_TENSION_TOLERANCE,
                               max_iterations=100) -> ForwardKinematics:
    """Elasto-geometric forward kinematics: the pose at which cables of unstretched lengths
    `unstretched_lengths` L0 (m, what the winch encoders give), hanging as the elastic catenaries
    of `rope` (`ElasticCatenary`), hold the end-effector in static equilibrium (eq. 3 with the
    catenaries' forces): Σ f_k = w_f, Σ r_k × f_k = w_M for the wrench `wrench` w the cables
    must supply (default `required_wrench` of the paper's 1000 N end-effector). Six equations
    for the six coordinates, solved by Levenberg–Marquardt from `guess` (as
    `forward_kinematics`; default the straight-cable pose of the lengths L0).

    `tensions` (N, optional: the load cells at the pulleys) adds the residuals T_k − T̃_k,
    weighted by 1 / `tension_tolerance` against the balance's 1 / (`WRENCH_RTOL` |w|): status
    `INCONSISTENT` where they cannot all be met within `tension_tolerance`. The `residual` is
    the balance's (6: N, N·m), then the tensions' (m, N).

    The same lengths can balance the load at more than one pose; status `UNSTABLE` where the
    balance found is unstable (the stiffness −sym ∂w/∂(P, φ) not positive definite: the load
    would not stay there), so not the robot's pose. A first stage balances the forces over P
    alone, the orientation held (`_balance_forces`). The default guess keeps the end-effector
    level (R = I), as the C4's is by design."""
    m = geometry.num_cables
    L0 = np.asarray(unstretched_lengths, dtype=float).reshape(-1)
    if L0.shape != (m,) or not math.isfinite(L0.sum()) or L0.min() <= 0.0:
        raise InputError(f"cable_lengths = {np.round(L0, 6).tolist()}: must be {m} positive, "
                         "finite unstretched lengths (m), in cable order")
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    measured = None if tensions is None else np.asarray(tensions, dtype=float).reshape(-1)
    if measured is not None and (measured.shape != (m,) or not math.isfinite(measured.sum())):
        raise InputError(f"tensions = {tensions!r}: must be {m} finite tensions (N)")
    scale = WRENCH_RTOL * max(float(np.linalg.norm(w)), 1.0)
    if guess is None:
        p, R = forward_kinematics(geometry, L0).position, np.eye(3)
    else:
        p, R = _guess_pose(guess, geometry.anchor_points(), geometry.body_points(), L0)
    rope_guess = _last_rope_guess(geometry, rope, m, ENABLED)
    if ENABLED:
        found = _compiled_sagging_pose(geometry, rope, L0, w, p, R, measured,
                                       tension_tolerance, scale, max_iterations, rope_guess)
        if found is not None:
            return found

    def fit(p, R, rope_guess):
        balance, J, T, dT, solution = catenary_wrench(geometry, rope, L0, p, R, rope_guess)
        r, A = (balance - w) / scale, J / scale
        if measured is not None:
            r = np.concatenate([r, (T - measured) / tension_tolerance])
            A = np.vstack([A, dT / tension_tolerance])
        return r, A, np.concatenate([balance - w, [] if measured is None else T - measured]), \
            solution

    p, rope_guess = _balance_forces(geometry, rope, L0, w, p, R, max_iterations, rope_guess)
    lam, converged = 0.0, False
    r, A, residual, rope_guess = fit(p, R, rope_guess)
    cost = float(r @ r)
    for iterations in range(1, max_iterations + 1):
        AA = A.T @ A
        if lam > 0.0:
            AA[_DIAGONAL] *= 1.0 + lam
        step = -np.linalg.solve(AA, A.T @ r)
        p_new, R_new = p + step[:3], rotate(step[3:].tolist(), R)
        trial = fit(p_new, R_new, rope_guess)
        if float(trial[0] @ trial[0]) <= cost or float(step @ step) < 1e-24:
            p, R, (r, A, residual, rope_guess) = p_new, R_new, trial
            cost = float(r @ r)
            if float(step @ step) < (1e-3 * STEP_TOLERANCE) ** 2:
                converged = True
                break
            lam = 0.0 if lam < 1e-6 else lam / 10.0
        else:
            lam = 1e-3 if lam == 0.0 else 10.0 * lam
            if lam > 1e12:
                break
    fits = (np.abs(residual[:6]).max() <= 1e3 * scale
            and (measured is None or np.abs(residual[6:]).max() <= tension_tolerance))
    status = NOT_CONVERGED if not converged else (OK if fits else INCONSISTENT)
    if status == OK and np.linalg.eigvalsh(-(A[:6] + A[:6].T) / 2.0).min() <= 0.0:
        status = UNSTABLE
    _keep_rope_guess(geometry, rope, rope_guess)
    return ForwardKinematics(p, R, residual, status, iterations, np.zeros(m, dtype=bool),
                             tension_tolerance)


def _compiled_sagging_pose(geometry, rope, L0, w, p, R, measured, tension_tolerance, scale,
                           max_iterations, rope_guess):
    """`sagging_forward_kinematics`' two stages by `kinematics_kernels.sagging_pose`; None
    where a catenary fails (the numpy path then raises its error)."""
    anchors, body, *_, anchors_c, body_c = _arrays(geometry)
    p, R, residual, code, iterations, last = kernels.sagging_pose(
        anchors_c, body_c, np.ascontiguousarray(L0), rope.weight_per_length, rope.compliance,
        np.ascontiguousarray(w, dtype=float), np.array(p, dtype=float),
        np.ascontiguousarray(R, dtype=float),
        np.empty(0) if measured is None else np.ascontiguousarray(measured),
        float(tension_tolerance), scale, int(max_iterations), STEP_TOLERANCE,
        _NO_ARRAY if rope_guess is None else rope_guess)
    if code == kernels.CATENARY_FAILED:
        return None
    _keep_rope_guess(geometry, rope, last)
    return ForwardKinematics(p, R, residual, _STATUSES[code], iterations,
                             np.zeros(len(L0), dtype=bool), tension_tolerance)



def sagging_inverse_kinematics(geometry, position, rope, wrench=None, t_min=0.0, t_max=10_000.0,
                               rotation=None, warm_start=None, t_ref=None):
    """The inverse of `sagging_forward_kinematics`: the unstretched lengths (m,) each winch must
    pay out so that elastic catenaries of `rope` hold the end-effector at `position` (and
    `rotation`) against `wrench`, with the pulley tensions `c4drake.model.sagging.sagging_equilibrium`
    chooses within [t_min, t_max] (nearest `t_ref`, default t_min); returns that `SaggingEquilibrium` (`unstretched_lengths`,
    `status`, …). Straight cables need no such choice: their lengths are the chords."""

    return sagging_equilibrium(geometry, position, rope, wrench, t_min, t_max, rotation=rotation,
                               warm_start=warm_start, t_ref=t_ref)
