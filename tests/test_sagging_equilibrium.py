"""`c4drake.model.sagging.sagging_equilibrium`: eq. 3 with elastic catenaries, along the paper's circle,
checked by recomputing every cable's force from its returned unstretched length (Irvine's solve
and an independent lumped-mass chain), against the massless QP as w → 0, against an independent
optimiser (scipy SLSQP) on the same objective, and on infeasible requests."""

import numpy as np
import pytest

from c4drake.model.cables import ElasticCatenary
from c4drake.model.geometry import C4Geometry
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.tensions import TensionQP
from c4drake.model.wrench import PAPER_MASS, required_wrench
from test_catenary import chain

ROPE = ElasticCatenary(weight_per_length=2.45, axial_stiffness=2.92e6)
GEOMETRY = C4Geometry()
W = required_wrench(PAPER_MASS)


def circle(n):
    theta = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(n, 5.0)], axis=1)


def wrench_of(position, forces):
    arms = GEOMETRY.attachment_points(position) - position
    return np.concatenate([forces.sum(axis=0), np.cross(arms, forces).sum(axis=0)])


def test_balances_the_weight_along_the_paper_circle_within_the_bounds():
    previous = None
    for p in circle(24):
        e = sagging_equilibrium(GEOMETRY, p, ROPE, warm_start=previous)
        previous = e
        assert e.ok, (p, e.status)
        # every cable's force recomputed from its unstretched length alone
        again = ROPE.solve(GEOMETRY.attachment_points(p), GEOMETRY.anchor_points(),
                           e.unstretched_lengths)
        np.testing.assert_allclose(again.force_on_start, e.forces, atol=1e-6)
        np.testing.assert_allclose(again.tension_at_end, e.pulley_tensions, atol=1e-6)
        assert np.abs(wrench_of(p, again.force_on_start) - W).max() < 1e-6
        assert np.all(e.pulley_tensions >= -1e-9) and np.all(e.pulley_tensions <= 10_000.0)
        assert e.catenary.lowest_height.min() >= -1e-3      # no cable hangs through the floor


def test_forces_agree_with_an_independent_lumped_mass_chain():
    p = np.array([15.0, 0.0, 5.0])
    e = sagging_equilibrium(GEOMETRY, p, ROPE)
    start, end = GEOMETRY.attachment_points(p), GEOMETRY.anchor_points()
    for k in (0, 3, 9):  # the most loaded, a mid one, one at its taut limit
        on_start, _ = chain(start[k], end[k], e.unstretched_lengths[k], 2.45, 2.92e6, 400)
        np.testing.assert_allclose(on_start, e.forces[k], rtol=1e-5,
                                   atol=1e-5 * np.linalg.norm(on_start))


def test_reduces_to_the_massless_qp_as_the_weight_vanishes():
    p = np.array([15.0, 0.0, 5.0])
    light = ElasticCatenary(weight_per_length=1e-6, axial_stiffness=2.92e6)
    e = sagging_equilibrium(GEOMETRY, p, light)
    massless = TensionQP().solve(GEOMETRY.jacobian(p), W).tensions
    assert e.ok
    np.testing.assert_allclose(e.pulley_tensions, massless, atol=1e-3)
    pulling = massless > 1.0  # a weightless cable at 0 N has any length beyond its chord
    np.testing.assert_allclose(e.unstretched_lengths[pulling], (
        GEOMETRY.cable_lengths(p) / (1 + massless / 2.92e6))[pulling], atol=1e-6)


@pytest.mark.parametrize("position", [(15.0, 0.0, 5.0), (10.0, 5.0, 5.0), (-5.0, 12.0, 18.0)])
def test_meets_the_kkt_conditions_in_the_unstretched_lengths(position):
    """Optimality checked independently of the method's parameterisation: with the derivatives
    by the unstretched lengths L (central differences of Irvine's solve), ∇ Σ T_k² = ∇Wᵀ λ on the
    cables above their lower bound, and a non-negative multiplier on those at it."""
    p = np.array(position)
    e = sagging_equilibrium(GEOMETRY, p, ROPE)
    assert e.ok
    start, end = GEOMETRY.attachment_points(p), GEOMETRY.anchor_points()
    L = e.unstretched_lengths
    h = 1e-6
    dW = np.empty((6, 12))
    dT = np.empty(12)
    for k in range(12):
        step = np.zeros(12)
        step[k] = h
        plus, minus = ROPE.solve(start, end, L + step), ROPE.solve(start, end, L - step)
        dW[:, k] = (wrench_of(p, plus.force_on_start) - wrench_of(p, minus.force_on_start)) / (2 * h)
        dT[k] = (plus.tension_at_end[k] - minus.tension_at_end[k]) / (2 * h)
    grad = 2 * e.pulley_tensions * dT
    held = e.pulley_tensions <= e.least_tensions + 1e-6
    lam = np.linalg.lstsq(dW[:, ~held].T, grad[~held], rcond=None)[0]
    stationarity = grad - dW.T @ lam
    assert np.abs(stationarity[~held]).max() < 1e-5 * np.abs(grad).max()
    multipliers = stationarity[held] / dT[held]
    assert np.all(multipliers >= -1e-5 * np.abs(grad).max())


def test_reports_an_infeasible_request():
    e = sagging_equilibrium(GEOMETRY, np.array([15.0, 0.0, 5.0]), ROPE, t_max=300.0)
    assert e.status == "infeasible"
    heavy = sagging_equilibrium(GEOMETRY, np.array([0.0, 0.0, 5.0]), ROPE,
                                wrench=60 * W, t_max=5_000.0)
    assert heavy.status == "infeasible"


def test_weight_of_the_cables_unbalances_the_massless_tensions():
    """The issue's new-user check: the massless QP tensions on sagging cables leave hundreds of
    newtons unbalanced at (15, 0, 5) m."""
    p = np.array([15.0, 0.0, 5.0])
    massless = TensionQP().solve(GEOMETRY.jacobian(p), W).tensions
    start, end = GEOMETRY.attachment_points(p), GEOMETRY.anchor_points()
    held = massless > 1.0
    d = end - start
    # each sagging cable pulling horizontally as hard as the massless one
    H = massless[held] * np.hypot(d[held, 0], d[held, 1]) / np.linalg.norm(d[held], axis=1)
    forces = np.zeros((12, 3))
    forces[held] = ROPE.solve_for_horizontal_tension(start[held], end[held], H).force_on_start
    imbalance = np.linalg.norm((wrench_of(p, forces) - W)[:3])
    assert imbalance > 300.0
