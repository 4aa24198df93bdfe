"""Cables with mass as chains of point masses (issue 15, item 5): the dynamic reference for the
quasi-static catenary, as pure functions for all m cables at once.

Cable k, of unstretched free length ℓ_k (the winch's paid-out length, ℓ_k = ℓ0_k − r θ_k as in
`c4drake.model.cables.ElasticWinchCable`), is cut into N segments of unstretched length ℓ_k / N. Its
points, from the end-effector attachment (point 0) to the pulley (point N), are

    x_0 = attachment,  x_1 … x_{N−1} = the nodes (point masses μ ℓ_k / N),  x_N = pulley,

Lagrangian coordinate s_j = j ℓ_k / N. Segment j joins x_j and x_{j+1} and pulls both towards each
other with T_j = EA δ_j / (ℓ_k/N) + N c_k δ̇_j ≥ 0 (`c4drake.model.cables.elastic_tensions`: no push),
δ_j = |x_{j+1} − x_j| − ℓ_k / N; N dashpots N c_k in series give the massless cable's c_k. Each
node carries the weight of the cable from s_j − ℓ_k/2N to s_j + ℓ_k/2N; the two end half-segments'
weights w ℓ_k / 2N act on the attachment and the pulley (their inertia is neglected), so that the
end forces are the continuous cable's to O(1/N²):

    force on the attachment  F_0 = T_0 û_0 − (w ℓ_k / 2N) e_z,
    force on the pulley      F_N = −T_{N−1} û_{N−1} − (w ℓ_k / 2N) e_z,   the winch sees |F_N|.

The nodes' masses follow ℓ_k (cable reeled in leaves the span; its momentum flux is neglected).
Arrays: points (m, N+1, 3), nodes (m, N−1, 3). The dynamic functions take float arrays or object
arrays of AutoDiffXd; `static_chain` is float only.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractValue

from c4drake.errors import InputError
from c4drake.model.cables import SLACK_TENSION, unilateral
from c4drake.model.wrench import GRAVITY

_E_Z = np.array([0.0, 0.0, 1.0])


def _norms(d):
    return np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])


def _values(x):
    return x if x.dtype != object else ExtractValue(x.reshape(-1))[:, 0].reshape(x.shape)


def segment_tensions(points, velocities, segment_lengths, segment_length_rates,
                     axial_stiffness, segment_damping):
    """Tensions T_j (m, N) and unit vectors û_j (m, N, 3) from x_j towards x_{j+1} of every
    segment: Hooke's law on the unstretched segment length ℓ_k/N with its dashpot, tension only.

    `segment_lengths` ℓ_k/N and their rates (m,), `segment_damping` N c_k (m,).
    """
    d = points[:, 1:] - points[:, :-1]
    length = _norms(d)
    unit = d / length[..., None]
    dv = velocities[:, 1:] - velocities[:, :-1]
    rate = (unit * dv).sum(axis=-1) - segment_length_rates[:, None]
    stretch = length - segment_lengths[:, None]
    tension = (axial_stiffness * stretch / segment_lengths[:, None]
               + segment_damping[:, None] * rate)
    taut = (_values(stretch) >= 0.0) & (_values(tension) > SLACK_TENSION)
    return unilateral(tension, taut), unit


def chain_forces(tensions, unit, node_weights):
    """(forces on the nodes (m, N−1, 3) with their weights, force on the attachment (m, 3),
    force on the pulley (m, 3)) from the segments' `tensions`, `unit` vectors and each cable's
    node weight w ℓ_k / N (m,)."""
    pull = tensions[..., None] * unit
    half = 0.5 * node_weights[:, None] * _E_Z
    nodes = pull[:, 1:] - pull[:, :-1] - node_weights[:, None, None] * _E_Z
    return nodes, pull[:, 0] - half, -pull[:, -1] - half


def chain_points(attachments, nodes, pulleys):
    """The points x_0 … x_N (m, N+1, 3) of each chain."""
    return np.concatenate([attachments[:, None, :], nodes, pulleys[:, None, :]], axis=1)


def static_chain(start, end, unstretched_length, num_segments, weight_per_length,
                 axial_stiffness, tol=1e-12, max_iterations=60):
    """The static shape of the chains between `start` (attachments, (m, 3)) and `end`
    (pulleys, (m, 3)) with unstretched lengths L0 (m,), all N − 1 nodes in equilibrium.

    The discrete catenary: with t_j = (H ê_h, V_0 + j W_n) the force of segment j (towards the
    pulley, W_n = w L0 / N the node weight), the end is reached when
    Σ_j (L0/N)(1 + |t_j|/EA) t_j / |t_j| = end − start; Newton on (log H, V_0), vectorised.
    Returns (nodes (m, N−1, 3), force on start (m, 3), force on end (m, 3)); a cable that
    cannot be made taut within the iterations raises InputError. A vertical chord needs no
    horizontal force: it is solved with H → 0 (H floored at 1e-9 N·(EA + 1)).
    """
    start = np.atleast_2d(np.asarray(start, dtype=float))
    end = np.atleast_2d(np.asarray(end, dtype=float))
    L0 = np.broadcast_to(np.asarray(unstretched_length, dtype=float), (len(end),)).copy()
    N = int(num_segments)
    if N < 1 or not np.all(L0 > 0):
        raise InputError(f"num_segments = {num_segments!r}, unstretched_length = "
                         f"{L0.tolist()}: need N ≥ 1 and lengths > 0 (m)")
    w, EA = float(weight_per_length), float(axial_stiffness)
    chord = end - start
    l = np.hypot(chord[:, 0], chord[:, 1])
    h = chord[:, 2]
    e_h = np.where(l[:, None] > 0, chord * np.array([1.0, 1.0, 0.0]) / np.maximum(l, 1e-300)[:, None],
                   np.array([1.0, 0.0, 0.0]))
    ls = L0 / N
    Wn = w * ls
    j = np.arange(N)
    D = np.hypot(l, h)
    taut_tension = EA * np.maximum(D - L0, 0.0) / L0
    T0 = np.maximum(taut_tension, 0.5 * w * L0 + 1.0)
    H = np.maximum(T0 * l / D, 1e-9 * (EA + 1.0))
    V0 = T0 * h / D - 0.5 * w * L0
    y = np.log(H)
    for _ in range(max_iterations):
        H = np.exp(y)
        V = V0[:, None] + j * Wn[:, None]
        T = np.hypot(H[:, None], V)
        gx = (ls[:, None] * (H[:, None] / T + H[:, None] / EA)).sum(axis=1) - l
        gz = (ls[:, None] * (V / T + V / EA)).sum(axis=1) - h
        # derivatives of the horizontal and vertical spans by H and V_0
        dxdH = (ls[:, None] * (V * V / T**3 + 1.0 / EA)).sum(axis=1)
        dxdV = (ls[:, None] * (-H[:, None] * V / T**3)).sum(axis=1)
        dzdV = (ls[:, None] * (H[:, None] ** 2 / T**3 + 1.0 / EA)).sum(axis=1)
        a, b, c, d = dxdH * H, dxdV, dxdV * H, dzdV
        det = a * d - b * c
        dy = (d * gx - b * gz) / det
        dV = (a * gz - c * gx) / det
        step = np.minimum(1.0, 2.0 / np.maximum(np.abs(dy), 1e-300))
        y = y - step * dy
        V0 = V0 - step * dV
        if np.all(np.abs(gx) + np.abs(gz) <= tol * (1.0 + D)):
            break
    else:
        raise InputError(f"static_chain: no equilibrium found for unstretched lengths "
                         f"{L0.tolist()} (residual {np.max(np.abs(gx) + np.abs(gz)):.3g} m)")
    H = np.exp(y)
    V = V0[:, None] + j * Wn[:, None]
    T = np.hypot(H[:, None], V)
    seg = ls[:, None, None] * (1.0 + T / EA)[..., None] * (
        H[:, None, None] * e_h[:, None, :] + V[..., None] * _E_Z) / T[..., None]
    nodes = start[:, None, :] + np.cumsum(seg, axis=1)[:, :-1]
    t_first = H[:, None] * e_h + V[:, :1] * _E_Z
    t_last = H[:, None] * e_h + V[:, -1:] * _E_Z
    half = 0.5 * Wn[:, None] * _E_Z
    return nodes, t_first - half, -t_last - half


def static_chain_length(start, end, pulley_tension, num_segments, weight_per_length,
                        axial_stiffness, tol=1e-10, max_iterations=50):
    """The unstretched lengths L0 (m,) whose static chains carry `pulley_tension` (m,) N at
    their pulleys (the taut branch: L0 starts at the straight elastic cable's and shortens);
    Newton with a secant derivative on `static_chain`."""
    start = np.atleast_2d(np.asarray(start, dtype=float))
    end = np.atleast_2d(np.asarray(end, dtype=float))
    target = np.broadcast_to(np.asarray(pulley_tension, dtype=float), (len(end),))
    if np.any(target <= 0.5 * weight_per_length * np.linalg.norm(end - start, axis=1)):
        raise InputError(f"pulley_tension = {target.tolist()}: each must exceed half the weight "
                         "of its cable (N)")
    args = (num_segments, weight_per_length, axial_stiffness)

    def tension(L0):
        return np.linalg.norm(static_chain(start, end, L0, *args)[2], axis=1)

    EA = float(axial_stiffness)
    L0 = np.linalg.norm(end - start, axis=1) * EA / (EA + target)
    for _ in range(max_iterations):
        t = tension(L0)
        if np.all(np.abs(t - target) <= tol * target):
            return L0
        dL = 1e-7 * L0
        slope = (tension(L0 + dL) - t) / dL
        L0 = L0 - np.clip((t - target) / slope, -0.05 * L0, 0.05 * L0)
    raise InputError(f"pulley_tension = {target.tolist()}: no static chain carries it (below the "
                     "least tension a cable between these points can have?)")


def chain_accelerations(nodes, node_velocities, attachments, attachment_velocities, pulleys,
                        free_lengths, free_length_rates, num_segments, weight_per_length,
                        axial_stiffness, damping, g=GRAVITY):
    """The nodes' accelerations (m, N−1, 3), the forces on the attachments (m, 3), the
    tensions the winches see |F_N| (m,) and the tensions T_0 of the segments at the
    attachments (m,), for free lengths ℓ_k and rates ℓ̇_k (m,) and the
    massless cable's dashpots c_k (m,) (module docstring)."""
    N = num_segments
    points = chain_points(attachments, nodes, pulleys)
    zeros = 0.0 * pulleys
    velocities = chain_points(attachment_velocities, node_velocities, zeros)
    ls = free_lengths / N
    tension, unit = segment_tensions(points, velocities, ls, free_length_rates / N,
                                     axial_stiffness, N * damping)
    weights = weight_per_length * ls
    node_forces, on_attachment, on_pulley = chain_forces(tension, unit, weights)
    accel = node_forces / (weights / g)[:, None, None]
    return accel, on_attachment, _norms(on_pulley), tension[:, 0]


def chain_stiffness(points, unstretched_length, axial_stiffness):
    """K (3(N−1) × 3(N−1)) of one chain's nodes with both ends held, dF = −K dx: each taut
    segment adds (EA/ℓ_s) û ûᵀ + (T/|d|)(I − û ûᵀ), its axial and its geometric (string)
    stiffness, at the points x_0 … x_N (N+1, 3) of a state (e.g. `static_chain`'s)."""
    points = np.asarray(points, dtype=float)
    N = len(points) - 1
    ls = float(unstretched_length) / N
    d = points[1:] - points[:-1]
    length = _norms(d)
    unit = d / length[:, None]
    tension = np.maximum(axial_stiffness * (length - ls) / ls, 0.0)
    outer = unit[:, :, None] * unit[:, None, :]
    k = ((axial_stiffness / ls) * outer * (tension > 0)[:, None, None]
         + (tension / length)[:, None, None] * (np.eye(3) - outer))
    K = np.zeros((3 * (N + 1), 3 * (N + 1)))
    for j in range(N):
        a, b = slice(3 * j, 3 * j + 3), slice(3 * j + 3, 3 * j + 6)
        K[a, a] += k[j]
        K[b, b] += k[j]
        K[a, b] -= k[j]
        K[b, a] -= k[j]
    return K[3:-3, 3:-3]


def chain_modes(points, unstretched_length, weight_per_length, axial_stiffness, g=GRAVITY):
    """The natural frequencies ω (rad/s, ascending) of one chain with both ends held, and for
    each mode its axial share Σ (û·φ)² / Σ |φ|² (φ the node displacements, û the local
    tangent): near 0 for a transverse mode, near 1 for an axial one. Undamped, from
    K φ = ω² (μ ℓ_s) φ with `chain_stiffness`."""
    points = np.asarray(points, dtype=float)
    N = len(points) - 1
    node_mass = weight_per_length * float(unstretched_length) / N / g
    K = chain_stiffness(points, unstretched_length, axial_stiffness)
    omega2, modes = np.linalg.eigh(K / node_mass)
    tangent = points[2:] - points[:-2]
    tangent /= _norms(tangent)[:, None]
    shapes = modes.T.reshape(len(omega2), N - 1, 3)
    axial = ((shapes * tangent).sum(axis=-1) ** 2).sum(axis=1) / (shapes ** 2).sum(axis=(1, 2))
    return np.sqrt(np.maximum(omega2, 0.0)), axial


def chain_wrench(start, end, unstretched_length, num_segments, weight_per_length,
                 axial_stiffness, arms):
    """[Σ F_0 ; Σ r × F_0] (6,) of the static chains on the end-effector (moments about P,
    `arms` r_k the attachment points relative to P)."""
    force = static_chain(start, end, unstretched_length, num_segments, weight_per_length,
                         axial_stiffness)[1]
    return np.concatenate([force.sum(axis=0), np.cross(arms, force).sum(axis=0)])


def chain_equilibrium_lengths(start, end, unstretched_length, num_segments, weight_per_length,
                              axial_stiffness, arms, wrench, tol=1e-9, max_iterations=20):
    """The unstretched lengths nearest `unstretched_length` (least Σ δL0²) whose static chains
    supply `wrench` w (6,) on the end-effector: Gauss–Newton with a forward-difference
    Jacobian (6 × m). From the catenaries' lengths (`sagging_equilibrium`) this is the
    lumped-mass plant's own rest state, O(1/N²) away. InputError if it does not converge."""
    args = (start, end)
    rest = (num_segments, weight_per_length, axial_stiffness, arms)
    L0 = np.array(unstretched_length, dtype=float)
    w = np.asarray(wrench, dtype=float)
    scale = max(1.0, float(np.linalg.norm(w)))
    for _ in range(max_iterations):
        residual = chain_wrench(*args, L0, *rest) - w
        if np.linalg.norm(residual) <= tol * scale:
            return L0
        step = 1e-6 * L0
        J = np.column_stack([(chain_wrench(*args, L0 + step[k] * e, *rest) - w - residual)
                             / step[k] for k, e in enumerate(np.eye(L0.size))])
        L0 = L0 - np.linalg.lstsq(J, residual, rcond=None)[0]
    raise InputError(f"chain_equilibrium_lengths: the chains do not supply {w.tolist()} "
                     f"(residual {np.linalg.norm(residual):.3g})")
