"""The optimisation-based tension methods (min_max, max_margin, p_norm, analytic_centre) against
independent solutions from scipy on the paper's circle and on random poses."""

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model.feasibility import FeasibilityLP
from c4drake.model.geometry import C4Geometry
from c4drake.model.tensions import METHODS, NonSmoothAllocation, TensionQP, get_method
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.systems.tension_allocator import TensionAllocator

from conftest import check_allocator_derivative, circle_positions, random_positions

optimize = pytest.importorskip("scipy.optimize")
scipy_linalg = pytest.importorskip("scipy.linalg")

W = required_wrench(PAPER_MASS)
T_MIN, T_MAX = 10.0, 10_000.0
CONFIGS = [("min_max", {}), ("max_margin", {}), ("p_norm", dict(p=1)), ("p_norm", dict(p=2)),
           ("p_norm", dict(p=4)), ("analytic_centre", {})]


def _jacobians():
    """J on the paper's circle (centre (0, 0, 5) m, radius 15 m, every 10°; lower pulleys at
    3 m) and at 50 random poses (centre positions, R = I)."""
    geometry = C4Geometry()
    _, circle = circle_positions(step_deg=10.0)
    poses = np.vstack([circle, random_positions(np.random.default_rng(19), 50, geometry)])
    return [geometry.jacobian(p, np.eye(3)) for p in poses]


JACOBIANS = _jacobians()


def _linprog(c, J, w, bounds, A_ub=None, b_ub=None):
    answer = optimize.linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=J, b_eq=w, bounds=bounds,
                              method="highs")
    return answer if answer.status == 0 else None


def test_the_four_methods_are_registered():
    assert {"min_max", "max_margin", "p_norm", "analytic_centre"} <= set(METHODS)
    result = get_method("min_max", t_min=0.0, t_max=10_000.0).solve(JACOBIANS[0], W)
    assert result.status == "ok" and result.residual < 1e-6


@pytest.mark.parametrize("name, options", CONFIGS)
def test_tensions_balance_w_within_the_bounds(name, options):
    """Every pose here is wrench-feasible (checked by scipy): status "ok", J T = w to 1e-6 N,
    t_min ≤ T ≤ t_max to 1e-9 N."""
    method = get_method(name, t_min=T_MIN, t_max=T_MAX, **options)
    for J in JACOBIANS:
        assert _linprog(np.zeros(12), J, W, [(T_MIN, T_MAX)] * 12) is not None
        result = method.solve(J, W)
        assert result.status == "ok"
        assert np.linalg.norm(J @ result.tensions - W) < 1e-6
        assert result.residual == pytest.approx(np.linalg.norm(J @ result.tensions - W),
                                                abs=1e-12)
        assert result.tensions.min() >= T_MIN - 1e-9 and result.tensions.max() <= T_MAX + 1e-9


def test_min_max_peak_is_scipys_lp_and_a_bisection_on_the_peak_bound():
    """The peak u* against HiGHS's LP (min u, T_k ≤ u) to 1e-9 relative, and against 50
    bisection steps on the bound u of the box [t_min, u] (feasibility LP per bound, HiGHS) to
    1e-6 relative, on every 4th pose."""
    method = get_method("min_max", t_min=T_MIN, t_max=T_MAX)
    A_ub = np.hstack([np.eye(12), -np.ones((12, 1))])
    for J in JACOBIANS:
        peak = method.solve(J, W).tensions.max()
        lp = _linprog(np.r_[np.zeros(12), 1.0], np.hstack([J, np.zeros((6, 1))]), W,
                      [(T_MIN, T_MAX)] * 12 + [(None, None)], A_ub, np.zeros(12))
        assert peak == pytest.approx(lp.fun, rel=1e-9)
    for J in JACOBIANS[::4]:
        lo, hi = T_MIN, T_MAX
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if _linprog(np.zeros(12), J, W, [(T_MIN, mid)] * 12) is None:
                lo = mid
            else:
                hi = mid
        assert method.solve(J, W).tensions.max() == pytest.approx(hi, rel=1e-6)


def test_max_margin_is_the_workspace_lps_margin():
    """s* of the max-margin method equals FeasibilityLP's (same box) to 1e-9 relative, its
    tensions keep that distance from both bounds, and HiGHS finds the same s*."""
    method = get_method("max_margin", t_min=T_MIN, t_max=T_MAX)
    lp = FeasibilityLP(12, T_MIN, T_MAX)
    eye, ones = np.eye(12), np.ones((12, 1))
    A_ub = np.block([[-eye, ones], [eye, ones]])
    b_ub = np.r_[np.full(12, -T_MIN), np.full(12, T_MAX)]
    for J in JACOBIANS:
        T = method.solve(J, W).tensions
        s = lp.solve(J, W).margin
        assert method.margin == pytest.approx(s, rel=1e-9)
        assert min((T - T_MIN).min(), (T_MAX - T).min()) == pytest.approx(s, rel=1e-9)
        highs = _linprog(np.r_[np.zeros(12), -1.0], np.hstack([J, np.zeros((6, 1))]), W,
                         [(None, None)] * 13, A_ub, b_ub)
        assert -highs.fun == pytest.approx(s, rel=1e-9)


def test_one_norm_is_scipys_lp():
    method = get_method("p_norm", t_min=T_MIN, t_max=T_MAX, p=1)
    for J in JACOBIANS:
        lp = _linprog(np.ones(12), J, W, [(T_MIN, T_MAX)] * 12)
        assert method.solve(J, W).tensions.sum() == pytest.approx(lp.fun, rel=1e-9)


def _slsqp(objective, J, T0, bounds, scale):
    """scipy's SLSQP on τ = T / scale from T0: min objective(τ) s.t. J τ = w / scale, to
    ftol 1e-14. Where it stops at its line search's precision (status 8) its answer is kept:
    it must still balance w to 1e-6 N within the bounds."""
    answer = optimize.minimize(
        lambda tau: objective(tau)[0], T0 / scale, jac=lambda tau: objective(tau)[1],
        method="SLSQP", bounds=[(lo / scale, hi / scale) for lo, hi in bounds],
        constraints=[dict(type="eq", fun=lambda tau: J @ tau - W / scale,
                          jac=lambda tau: J)],
        options=dict(ftol=1e-14, maxiter=1000))
    assert answer.status in (0, 8), answer.message
    T = answer.x * scale
    assert np.linalg.norm(J @ T - W) < 1e-6
    assert all(lo - 1e-9 <= t <= hi + 1e-9 for t, (lo, hi) in zip(T, bounds))
    return T


@pytest.mark.parametrize("p", [2, 4])
def test_p_norm_is_optimal_to_the_tolerance_of_slsqp(p):
    """‖T‖_p of ours is no larger than SLSQP's (from the particular solution clipped to the
    bounds) to 1e-9 relative, and the tensions agree to 1e-6 of the largest (the optimum is
    unique: Σ T^p strictly convex on T ≥ t_min > 0)."""
    method = get_method("p_norm", t_min=T_MIN, t_max=T_MAX, p=p)
    scale = 300.0
    for J in JACOBIANS:
        T = method.solve(J, W).tensions
        start = np.clip(np.linalg.pinv(J) @ W, T_MIN, T_MAX)
        ref = _slsqp(lambda tau: (np.sum(tau ** p), p * tau ** (p - 1)), J, start,
                     [(T_MIN, T_MAX)] * 12, scale)
        assert np.sum((T / scale) ** p) <= np.sum((ref / scale) ** p) * (1 + 1e-9)
        np.testing.assert_allclose(T, ref, rtol=0.0, atol=1e-6 * T.max())


def test_two_norm_is_the_qp_with_zero_reference():
    method = get_method("p_norm", t_min=T_MIN, t_max=T_MAX, p=2)
    qp = TensionQP(T_MIN, T_MAX, t_ref=0.0)
    for J in JACOBIANS:
        np.testing.assert_allclose(method.solve(J, W).tensions, qp.solve(J, W).tensions,
                                   rtol=0.0, atol=1e-9)


def test_analytic_centre_against_a_null_space_newton_solve():
    """The centre against scipy's trust-region Newton (trust-exact) on the barrier in null-space
    coordinates T = T_0 + N z (scipy's null_space, T_0 = J⁺ w + N z_0 strictly inside from
    HiGHS's max-margin LP): tensions to 1e-6 of the largest; and its optimality condition,
    the barrier's gradient in the row space of J (residual ≤ 1e-9 of ‖g‖)."""
    method = get_method("analytic_centre", t_min=T_MIN, t_max=T_MAX)
    margin = get_method("max_margin", t_min=T_MIN, t_max=T_MAX)
    for J in JACOBIANS[::3]:
        T = method.solve(J, W).tensions
        N = scipy_linalg.null_space(J)
        start = margin.solve(J, W).tensions
        base = np.linalg.pinv(J) @ W

        def barrier(z):
            x = base + N @ z
            lo, hi = x - T_MIN, T_MAX - x
            if lo.min() <= 0 or hi.min() <= 0:
                return np.inf, np.zeros(len(z)), np.eye(len(z))
            g, h = 1.0 / hi - 1.0 / lo, 1.0 / lo ** 2 + 1.0 / hi ** 2
            return -np.sum(np.log(lo) + np.log(hi)), N.T @ g, N.T @ (h[:, None] * N)

        answer = optimize.minimize(lambda z: barrier(z)[0], N.T @ (start - base),
                                   jac=lambda z: barrier(z)[1], hess=lambda z: barrier(z)[2],
                                   method="trust-exact", options=dict(gtol=1e-12))
        np.testing.assert_allclose(T, base + N @ answer.x, rtol=0.0, atol=1e-6 * T.max())
        g = 1.0 / (T_MAX - T) - 1.0 / (T - T_MIN)
        assert np.linalg.norm(N.T @ g) <= 1e-9 * np.linalg.norm(g)


@pytest.mark.parametrize("name, options", CONFIGS)
def test_an_infeasible_request_is_reported_with_tensions_within_the_bounds(name, options):
    """A wrench 100× the weight: "infeasible", finite tensions within the bounds, the residual
    that of those tensions."""
    method = get_method(name, t_min=T_MIN, t_max=T_MAX, **options)
    for J in JACOBIANS[::10]:
        result = method.solve(J, 100.0 * W)
        assert result.status == "infeasible"
        T = result.tensions
        assert np.all(np.isfinite(T)) and T.min() >= T_MIN and T.max() <= T_MAX
        assert result.residual == pytest.approx(np.linalg.norm(J @ T - 100.0 * W), rel=1e-12)
        assert result.residual > 1.0


def test_a_degenerate_vertex_has_no_derivative():
    """At the paper's (15, 0, 5) m the circle's mirror symmetry leaves the min-max LP's optimum
    a face, not a vertex: NonSmoothAllocation says so rather than a derivative of one vertex."""
    J = JACOBIANS[0]
    method = get_method("min_max", t_min=0.0, t_max=T_MAX)
    with pytest.raises(NonSmoothAllocation, match="not unique or not regular") as error:
        method.differentiable_tensions(J, W, method.solve(J, W))
    assert error.value.structure.rank < 6


@pytest.mark.parametrize("name, options, field", [
    ("p_norm", dict(p=3), "p = 3"), ("p_norm", dict(p=True), "p = True"),
    ("analytic_centre", dict(t_max=np.inf), "t_max = inf"),
    ("max_margin", dict(margin_cap=-1.0), "margin_cap")])
def test_bad_options_name_the_field(name, options, field):
    with pytest.raises(InputError, match=field):
        get_method(name, **options)


@pytest.mark.parametrize("name, options", CONFIGS)
def test_allocator_derivative_matches_central_differences(name, options):
    """TensionAllocator with saturation "closest": its AutoDiffXd derivative of the tensions
    with respect to the end-effector state and w against central differences (steps 1e-5 m
    and rad, 1e-2 N and N·m) of the float allocation, to 1e-6 relative to the largest
    derivative, at a pose whose optimum is a regular vertex (LPs) or smooth."""
    geometry = C4Geometry()
    allocator = TensionAllocator(geometry, get_method(name, t_min=T_MIN, t_max=T_MAX, **options),
                                 saturation="closest")
    check_allocator_derivative(allocator, W)


@pytest.mark.parametrize("name, options", CONFIGS)
def test_status_is_scipys_feasibility_verdict_in_a_tight_box(name, options):
    """In the box [50, 700] N about a third of 100 random poses cannot hold the 1000 N load:
    "ok" exactly where HiGHS finds tensions within the box (and then J T = w to 1e-6 N and the
    bounds to 1e-9 N), "infeasible" elsewhere, with tensions within the box."""
    geometry = C4Geometry()
    method = get_method(name, t_min=50.0, t_max=700.0, **options)
    verdicts = []
    for p in random_positions(np.random.default_rng(5), 100, geometry):
        J = geometry.jacobian(p, np.eye(3))
        feasible = _linprog(np.zeros(12), J, W, [(50.0, 700.0)] * 12) is not None
        result = method.solve(J, W)
        assert result.status == ("ok" if feasible else "infeasible")
        T = result.tensions
        assert T.min() >= 50.0 - 1e-9 and T.max() <= 700.0 + 1e-9
        if feasible:
            assert np.linalg.norm(J @ T - W) < 1e-6
        verdicts.append(feasible)
    assert 10 < verdicts.count(False) < 90
