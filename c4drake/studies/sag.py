"""How wrong the massless cable is for a 50 m C4: the paper's straight cables (eq. 4) against
elastic catenaries (`c4drake.model.catenary`), at a pose and along the paper's circle, for the ropes of
`c4drake.model.ropes`.

Static throughout: the cables' inertia is neglected (the catenary is quasi-static).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.model.sagging import sagging_equilibrium, tension_imbalance
from c4drake.model.tensions import TensionQP
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.studies.workspace import height_limit


@dataclasses.dataclass
class SagComparison:
    """One pose, one rope: the massless QP's tensions T⁰ and the sagging equilibrium's.

    `force_imbalance`, `moment_imbalance` (N, N·m): what the massless tensions leave unbalanced
    when the cables sag (`tension_imbalance`);
    `sag` (m), `direction_change` (deg, between the cable's force on the end-effector and its
    chord), `pulley_tensions` (N) and `length_difference` (m, the unstretched length a winch pays
    out minus the massless (straight, elastic) one) per cable, at the sagging equilibrium;
    `cable_weight_share`: the twelve cables' weight Σ w L0_k over the end-effector's weight. A cable
    the massless QP leaves at 0 N has no massless length (nan)."""

    position: np.ndarray
    massless_tensions: np.ndarray
    force_imbalance: float
    moment_imbalance: float
    sag: np.ndarray
    direction_change: np.ndarray
    pulley_tensions: np.ndarray
    length_difference: np.ndarray
    cable_weight_share: float
    status: str


def compare_at(geometry, position, rope, wrench=None, t_min=0.0, t_max=10_000.0,
               warm_start=None):
    """`SagComparison` at `position` (identity orientation) for `rope` (an ElasticCatenary);
    returns it and the `SaggingEquilibrium` (to warm-start the next pose)."""
    p = np.asarray(position, dtype=float)
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    start, end = geometry.attachment_points(p), geometry.anchor_points()
    d = end - start
    chord = np.linalg.norm(d, axis=1)
    T0 = TensionQP(t_min, t_max, num_cables=geometry.num_cables).solve(
        geometry.jacobian(p), w).tensions
    pulling = T0 > 1e-6
    imbalance = tension_imbalance(geometry, p, rope, T0, w)
    e = sagging_equilibrium(geometry, p, rope, w, t_min, t_max, warm_start=warm_start)
    unit = d / chord[:, None]
    cosine = np.einsum("ij,ij->i", e.forces, unit) / np.linalg.norm(e.forces, axis=1)
    straight_lengths = np.where(pulling, chord / (1.0 + T0 / rope.axial_stiffness), np.nan)
    comparison = SagComparison(
        position=p, massless_tensions=T0,
        force_imbalance=float(np.linalg.norm(imbalance[:3])),
        moment_imbalance=float(np.linalg.norm(imbalance[3:])), sag=e.sag,
        direction_change=np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))),
        pulley_tensions=e.pulley_tensions,
        length_difference=e.unstretched_lengths - straight_lengths,
        cable_weight_share=float(rope.weight_per_length * e.unstretched_lengths.sum()
                                 / (PAPER_MASS * 9.81)), status=e.status)
    return comparison, e


def along_circle(geometry, rope, n=72, centre=(0.0, 0.0, 5.0), radius=15.0, **limits):
    """`compare_at` at n points of the paper's circle (warm-started from point to point)."""
    theta = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    out, previous = [], None
    for a in theta:
        p = np.asarray(centre) + radius * np.array([np.cos(a), np.sin(a), 0.0])
        c, previous = compare_at(geometry, p, rope, warm_start=previous, **limits)
        out.append(c)
    return out


def sag_height_limit(geometry, rope, xy=(0.0, 0.0), wrench=None, t_min=0.0, t_max=10_000.0,
                     tol=1e-3, z_range=None):
    """The highest centre height above `xy` where the sagging cables hold the end-effector within
    [t_min, t_max] (`sagging_equilibrium` ok), by bisection from the massless limit downwards."""

    massless = height_limit(geometry, xy, wrench, t_min, t_max, tol=tol, z_range=z_range)
    x, y = float(xy[0]), float(xy[1])

    def ok(z):
        return sagging_equilibrium(geometry, [x, y, z], rope, wrench, t_min, t_max).ok

    high = massless.highest
    low = massless.lowest
    if not np.isfinite(high) or not ok(low):
        return massless.highest, float("nan")
    if ok(high):
        return massless.highest, high
    while high - low > tol:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if ok(mid) else (low, mid)
    return massless.highest, low


def static_pose(geometry, rope, unstretched_lengths, wrench=None, guess=None,
                iterations=30, tol=1e-10):
    """The end-effector's static position (translation only; its rotation is held at identity,
    as the parallelogram cables hold it) on catenaries of these unstretched lengths: Newton on
    Σ F_k(p) = the force part of w, with the catenaries' stiffness (dF/dp = −K)."""
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    p = np.array(guess, dtype=float)
    end = geometry.anchor_points()
    s = None
    for _ in range(iterations):
        s = rope.solve(geometry.attachment_points(p), end, unstretched_lengths,
                       None if s is None else s.guess)
        r = s.force_on_start.sum(axis=0) - w[:3]
        if np.linalg.norm(r) <= tol * max(1.0, np.linalg.norm(w)):
            break
        p = p + np.linalg.solve(s.stiffness.sum(axis=0), r)
    return p


def position_errors(geometry, rope, position, t_min=0.0, t_max=10_000.0,
                    weight_error=0.01):
    """Where the end-effector stands (m, distance from `position`) when the winches pay out
    (a) the massless lengths (the paper's inverse kinematics, straight elastic cables) and (b) the
    sagging equilibrium's lengths computed with a rope weight off by `weight_error` (a model error
    of the sag-aware inverse kinematics). nan where no tensions in [t_min, t_max] hold the pose."""
    p = np.asarray(position, dtype=float)
    w = required_wrench(PAPER_MASS)
    massless = TensionQP(t_min, t_max, num_cables=geometry.num_cables).solve(
        geometry.jacobian(p), w)
    straight = geometry.cable_lengths(p) / (1.0 + massless.tensions / rope.axial_stiffness)
    naive = static_pose(geometry, rope, straight, guess=p)
    wrong = type(rope)(rope.weight_per_length * (1.0 + weight_error), rope.axial_stiffness)
    e = sagging_equilibrium(geometry, p, wrong, w, t_min, t_max)
    modelled = static_pose(geometry, rope, e.unstretched_lengths, guess=p)
    return (float(np.linalg.norm(naive - p)) if massless.ok else float("nan"),
            float(np.linalg.norm(modelled - p)) if e.ok else float("nan"))


@dataclasses.dataclass
class EffectiveStiffness:
    """At the sagging equilibrium: each cable's axial stiffness along its chord, û_kᵀ K_k û_k
    (N/m, K_k the catenary's stiffness at the end-effector), against the straight elastic
    cable's EA / L0_k; and the lowest natural frequency of the end-effector's translation on the
    twelve cables (rad/s, √(λ_min(Σ K_k) / m)) with sag and with straight elastic cables at the same
    tensions (Σ EA/L û ûᵀ + T/L (I − û ûᵀ))."""

    axial: np.ndarray
    straight_axial: np.ndarray
    lowest_frequency: float
    straight_lowest_frequency: float


def effective_stiffness(geometry, position, rope, mass=PAPER_MASS, **limits):
    p = np.asarray(position, dtype=float)
    e = sagging_equilibrium(geometry, p, rope, **limits)
    K = e.catenary.stiffness
    d = geometry.anchor_points() - geometry.attachment_points(p)
    chord = np.linalg.norm(d, axis=1)
    u = d / chord[:, None]
    axial = np.einsum("mi,mij,mj->m", u, K, u)
    straight_axial = rope.axial_stiffness / e.unstretched_lengths
    T = e.pulley_tensions
    outer = u[:, :, None] * u[:, None, :]
    straight = (straight_axial[:, None, None] * outer
                + (T / chord)[:, None, None] * (np.eye(3) - outer)).sum(axis=0)
    sym = 0.5 * (K.sum(axis=0) + K.sum(axis=0).T)
    return EffectiveStiffness(axial, straight_axial,
                              float(np.sqrt(max(np.linalg.eigvalsh(sym)[0], 0.0) / mass)),
                              float(np.sqrt(np.linalg.eigvalsh(straight)[0] / mass)))


@dataclasses.dataclass
class SagMap:
    """The wrench-feasible workspace with sagging cables over a `Grid`
    (`c4drake.studies.workspace`): `feasible` where `sagging_equilibrium` holds the end-effector
    within [t_min, t_max], `massless_feasible` where the massless QP does, `peak_tension` the
    sagging equilibrium's largest pulley tension (N, NaN where infeasible)."""

    grid: object
    feasible: np.ndarray
    massless_feasible: np.ndarray
    peak_tension: np.ndarray


def feasible_map(geometry, grid, rope, wrench=None, t_min=0.0, t_max=10_000.0, progress=None):
    """`SagMap` of `grid` for `rope`, each row warm-started from its previous point."""
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    P = grid.positions
    shape = P.shape[:2]
    feasible = np.zeros(shape, dtype=bool)
    massless = np.zeros(shape, dtype=bool)
    peak = np.full(shape, np.nan)
    qp = TensionQP(t_min, t_max, num_cables=geometry.num_cables)
    for i in range(shape[0]):
        previous = None
        for j in range(shape[1]):
            p = P[i, j]
            massless[i, j] = qp.solve(geometry.jacobian(p), w).ok
            e = sagging_equilibrium(geometry, p, rope, w, t_min, t_max,
                                    warm_start=previous if previous is not None and previous.ok
                                    else None)
            previous = e
            feasible[i, j] = e.ok
            if e.ok:
                peak[i, j] = e.pulley_tensions.max()
        if progress is not None:
            progress(i + 1, shape[0])
    return SagMap(grid, feasible, massless, peak)
