"""Tension distribution (section 2.2) against the paper's statements and independent checks."""

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver
from scipy.optimize import nnls as scipy_nnls

import c4drake
from c4drake.errors import InputError
from c4drake.model.tensions import (TensionQP, homogeneous_solution, min_uniform_null_vector,
                                    nnls_solution, null_space_projector, particular_solution,
                                    pseudoinverse, specified_values_solution)
from conftest import circle_positions, random_positions, random_rotation

LOWER = slice(8, 12)
UPPER = slice(0, 8)


@pytest.fixture
def circle(geometry):
    th, P = circle_positions()
    return th, geometry.jacobians(P)


def test_pseudoinverse_is_moore_penrose(geometry, rng):
    J = geometry.jacobian(random_positions(rng, 1, geometry)[0])
    np.testing.assert_allclose(pseudoinverse(J), np.linalg.pinv(J), atol=1e-12)
    N = null_space_projector(J)
    np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(N @ N, N, atol=1e-12)


def test_particular_solution_negative_only_in_lower_cables(circle, paper_wrench):
    th, Js = circle
    T = np.array([particular_solution(J, paper_wrench).tensions for J in Js])
    assert np.all(T[:, UPPER] > 0), "an upper cable went negative"
    assert np.any(T[:, LOWER] < 0), "the paper's figure 5 shows negative lower tensions"
    for J, t in zip(Js, T):
        assert np.linalg.norm(J @ t - paper_wrench) < 1e-9


def test_particular_solution_mirror_symmetry(geometry, paper_wrench):
    """t5(θ) = t8(−θ), t6(θ) = t7(−θ): the circle is symmetric about the x–z plane."""
    th, P = circle_positions()
    mirrored = P * np.array([1.0, -1.0, 1.0])
    T = np.array([particular_solution(J, paper_wrench).tensions for J in geometry.jacobians(P)])
    Tm = np.array([particular_solution(J, paper_wrench).tensions
                   for J in geometry.jacobians(mirrored)])
    np.testing.assert_allclose(T[:, 8], Tm[:, 11], atol=1e-9)
    np.testing.assert_allclose(T[:, 9], Tm[:, 10], atol=1e-9)
    # Upper pairs mirror as 1a ↔ 4b, 1b ↔ 4a, 2a ↔ 3b, 2b ↔ 3a.
    np.testing.assert_allclose(T[:, [0, 1, 2, 3]], Tm[:, [7, 6, 5, 4]], atol=1e-9)


def test_homogeneous_solution_balances_and_uses_null_space(circle, paper_wrench, rng):
    _, Js = circle
    for J in Js[::30]:
        h = rng.uniform(0, 500, 12)
        r = homogeneous_solution(J, paper_wrench, h)
        assert r.residual < 1e-9
        expected = pseudoinverse(J) @ paper_wrench + null_space_projector(J) @ h
        np.testing.assert_allclose(r.tensions, expected, atol=1e-9)


@pytest.mark.parametrize("t_min, t_max", [(0.0, None), (50.0, None), (0.0, 10_000.0)])
def test_min_uniform_null_vector_is_the_tight_value(geometry, paper_wrench, t_min, t_max):
    _, P = circle_positions()
    Js = geometry.jacobians(P)
    u = min_uniform_null_vector(geometry, P, paper_wrench, t_min=t_min, t_max=t_max)
    assert u.exists

    def tensions(c):
        return np.array([homogeneous_solution(J, paper_wrench, c).tensions for J in Js])

    upper = np.inf if t_max is None else t_max

    def within(T):
        return T.min() >= t_min - 1e-9 and T.max() <= upper + 1e-9

    assert within(tensions(u.c_min)) and within(tensions(u.c_max))
    assert not within(tensions(u.c_min - 1e-3))
    assert not within(tensions(u.c_max + 1e-3))


def test_min_uniform_null_vector_reports_none(geometry, paper_wrench):
    _, P = circle_positions()
    u = min_uniform_null_vector(geometry, P, paper_wrench, t_min=100.0, t_max=10_000.0)
    assert not u.exists
    assert "no uniform null vector" in u.reason


def test_nnls_never_negative_and_matches_scipy(circle, paper_wrench):
    _, Js = circle
    zeros = 0
    for J in Js:
        r = nnls_solution(J, paper_wrench)
        assert np.all(r.tensions >= 0.0)
        assert r.residual < 1e-8 and r.status == "ok"
        ref, ref_res = scipy_nnls(J, paper_wrench)
        assert abs(r.residual - ref_res) < 1e-8
        zeros += int(np.sum(r.tensions == 0.0))
    # lsqnonneg answers at a vertex: several cables exactly slack at each pose (non-smooth).
    assert zeros >= 4 * len(Js)


def test_nnls_does_not_depend_on_the_last_bits_of_j(geometry, paper_wrench, rng):
    """Another BLAS kernel changes J T and Jᵀ r in their last bits: so does J × (1 + 4 ε n), n
    normal. At the circle's poses (every 10°) and 30 random ones, five such J give NNLS's
    answer: the same loaded cables — at most 6, a vertex (J has rank 6) — and the tensions to
    1e-9 relative. Scaling w by c scales T by c (1e-3 ≤ c ≤ 1e3), the loaded set unchanged.
    Before the tolerance scaled with ‖w‖ and near-equal gradients were a tie, the answer
    changed at 63 of these 66 poses, with up to 10 cables loaded."""
    _, circle = circle_positions(step_deg=10.0)
    poses = np.vstack([circle, random_positions(rng, 30, geometry)])
    eps = np.finfo(float).eps
    for p in poses:
        J = geometry.jacobian(p, np.eye(3))
        r = nnls_solution(J, paper_wrench)
        loaded = r.tensions > 0.0
        assert r.status == "ok" and loaded.sum() <= 6
        for _ in range(5):
            other = nnls_solution(J * (1.0 + 4 * eps * rng.standard_normal(J.shape)),
                                  paper_wrench)
            np.testing.assert_array_equal(other.tensions > 0.0, loaded)
            np.testing.assert_allclose(other.tensions, r.tensions, rtol=0.0,
                                       atol=1e-9 * r.tensions.max())
        for c in (1e-3, 1e3):
            scaled = nnls_solution(J, c * paper_wrench).tensions
            np.testing.assert_array_equal(scaled > 0.0, loaded)
            np.testing.assert_allclose(scaled, c * r.tensions, rtol=0.0,
                                       atol=1e-9 * c * r.tensions.max())


def test_nnls_infeasible_wrench_is_least_squares(geometry, rng):
    """Upper cables alone cannot pull the platform down: NNLS returns the least-squares answer."""
    J = geometry.jacobian(np.array([3.0, -2.0, 20.0]))[:, :8]
    w = np.array([0.0, 0.0, -1000.0, 0.0, 0.0, 0.0])
    r = nnls_solution(J, w)
    ref, ref_res = scipy_nnls(J, w)
    assert r.status == "infeasible"
    assert abs(r.residual - ref_res) < 1e-8
    assert np.all(r.tensions >= 0)
    for _ in range(50):
        w = rng.normal(0, 1000, 6)
        r = nnls_solution(J, w)
        ref, ref_res = scipy_nnls(J, w)
        assert np.all(r.tensions >= 0) and abs(r.residual - ref_res) < 1e-6


def test_specified_values_fail_in_upper_cables(circle, paper_wrench):
    """Eq. 8 with uniform t5 … t8: some upper tension goes negative on the circle (section 2.2.3)."""
    _, Js = circle
    for t58 in (10.0, 100.0, 1000.0):
        T = np.array([specified_values_solution(J, paper_wrench, t58).tensions for J in Js])
        np.testing.assert_allclose(T[:, LOWER], t58)
        assert T[:, UPPER].min() < 0.0
        for J, t in zip(Js, T):
            assert np.linalg.norm(J @ t - paper_wrench) < 1e-9


def _assert_kkt(J, w, T, qp, tol_bound=1e-6, tol_mult=1e-6):
    """Independent KKT check of min Σ q (T − T_ref)² s.t. J T = w, bounds."""
    lo, hi = qp.t_min, qp.t_max
    assert np.all(T >= lo - tol_bound) and np.all(T <= hi + tol_bound)
    assert np.linalg.norm(J @ T - w) < 1e-6
    grad = 2 * qp.weights * (T - qp.t_ref)
    at_lo = T <= lo + 1e-6
    at_hi = T >= hi - 1e-6
    free = ~(at_lo | at_hi)
    # Stationarity: grad = Jᵀν + μ_lo − μ_hi with μ ≥ 0 and μ = 0 off the bounds.
    A = np.hstack([J.T, np.eye(12)[:, at_lo], -np.eye(12)[:, at_hi]])
    sol, *_ = np.linalg.lstsq(A, grad, rcond=None)
    assert np.linalg.norm(A @ sol - grad) < 1e-6 * max(1.0, np.linalg.norm(grad))
    mu = sol[6:]
    assert np.all(mu >= -tol_mult * max(1.0, np.abs(grad).max()))
    assert free.sum() + at_lo.sum() + at_hi.sum() == 12


@pytest.mark.parametrize("t_min", [0.0, 100.0])
def test_qp_meets_kkt_along_the_circle(circle, paper_wrench, t_min):
    _, Js = circle
    qp = TensionQP(t_min=t_min, t_max=10_000.0)
    active = 0
    for J in Js:
        r = qp.solve(J, paper_wrench)
        assert r.status == "ok"
        assert r.residual < 1e-6
        _assert_kkt(J, paper_wrench, r.tensions, qp)
        active += int(np.any(r.tensions <= t_min + 1e-6))
    assert active > 0, "the circle should make some lower bound active"


def test_qp_beats_feasible_perturbations(geometry, paper_wrench, rng):
    """No feasible point near the answer has a lower cost (a brute-force optimality check)."""
    J = geometry.jacobian(np.array([15.0, 0.0, 5.0]))
    qp = TensionQP(t_min=50.0, t_max=10_000.0)
    T = qp.solve(J, paper_wrench).tensions
    N = np.linalg.svd(J)[2][6:].T  # null-space basis, 12 × 6
    cost = np.sum((T - qp.t_ref) ** 2)
    for _ in range(2000):
        Tp = T + N @ rng.normal(scale=rng.choice([1e-3, 1.0, 50.0]), size=6)
        if np.all(Tp >= qp.t_min) and np.all(Tp <= qp.t_max):
            assert np.sum((Tp - qp.t_ref) ** 2) >= cost - 1e-9


def test_qp_warm_active_set_gives_the_same_answer(circle, paper_wrench):
    _, Js = circle
    qp = TensionQP(t_min=100.0)
    previous = None
    for J in Js:
        cold = qp.solve(J, paper_wrench)
        guess = None if previous is None else previous.active_set
        warm = qp.solve(J, paper_wrench, active_set=guess)
        np.testing.assert_allclose(warm.tensions, cold.tensions, atol=1e-6)
        previous = warm


def test_qp_matches_random_poses_and_weights(geometry, rng):
    qp = TensionQP(t_min=10.0, t_max=5_000.0, weights=rng.uniform(0.5, 2.0, 12),
                   t_ref=rng.uniform(10, 200, 12))
    from scipy.optimize import linprog
    solved = 0
    for p in random_positions(rng, 40, geometry):
        J = geometry.jacobian(p)
        w = c4drake.required_wrench(rng.uniform(50, 150), external_wrench=rng.normal(0, 50, 6))
        r = qp.solve(J, w)
        feasible = linprog(np.zeros(12), A_eq=J, b_eq=w, bounds=(qp.t_min[0], qp.t_max[0]),
                           method="highs").status == 0
        assert r.status == ("ok" if feasible else "infeasible"), (p, w)
        if feasible:
            _assert_kkt(J, w, r.tensions, qp)
            solved += 1
    assert solved >= 30  # most of the random requests are feasible: the KKT check ran on them


def test_qp_infeasible_gives_finite_bounded_closest_wrench(geometry, paper_wrench):
    J = geometry.jacobian(np.array([0.0, 0.0, 25.0]))
    qp = TensionQP(t_min=0.0, t_max=10_000.0)
    w = 100.0 * paper_wrench  # 100 kN up: beyond twelve 10 kN cables' vertical reach
    r = qp.solve(J, w)
    assert r.status == "infeasible"
    assert np.all(np.isfinite(r.tensions))
    assert np.all(r.tensions >= 0.0) and np.all(r.tensions <= 10_000.0)
    # Closest wrench: no tension vector in the box does better (compare with scipy's bounded LSQ).
    from scipy.optimize import lsq_linear
    ref = lsq_linear(J, w, bounds=(0.0, 10_000.0), tol=1e-12)
    assert r.residual <= np.linalg.norm(J @ ref.x - w) + 1e-3
    assert r.residual > 1.0


@pytest.mark.parametrize("kwargs, field", [({"t_min": -1.0}, "t_min"),
                                           ({"t_min": 10.0, "t_max": 5.0}, "t_max"),
                                           ({"weights": 0.0}, "weights"),
                                           ({"solver": "gurobi"}, "solver")])
def test_qp_rejects_bad_parameters(kwargs, field):
    with pytest.raises(InputError, match=field):
        TensionQP(**kwargs)


def test_nan_input_is_rejected(geometry, paper_wrench):
    J = geometry.jacobian(np.array([1.0, 2.0, 10.0]))
    with pytest.raises(InputError, match="NaN"):
        TensionQP().solve(J, paper_wrench * np.nan)
    with pytest.raises(InputError, match="NaN"):
        particular_solution(J * np.nan, paper_wrench)


def test_active_set_shortcut_equals_the_program(geometry, rng):
    """The warm-started active-set answer and the MathematicalProgram's agree (1e-6 N)."""
    fast, program = TensionQP(t_min=50.0), TensionQP(t_min=50.0, shortcuts=False)
    for p in random_positions(rng, 60, geometry):
        J = geometry.jacobian(p)
        w = c4drake.required_wrench(rng.uniform(80, 120), external_wrench=rng.normal(0, 30, 6))
        a, b = fast.solve(J, w), program.solve(J, w)
        assert a.status == b.status
        np.testing.assert_allclose(a.tensions, b.tensions, atol=1e-6)


@pytest.mark.parametrize("t_max", [1e6, 1e9, np.inf])
def test_qp_large_commands_with_loose_limits(t_max):
    """A 425 kN command (the paper's start, m k_p e at ω_n = 50) is feasible with loose limits;
    the scaled programs must find it, not call it infeasible or return zeros."""
    g = c4drake.C4Geometry(lower_pulley_heights=[0.0] * 4)
    J = g.jacobian(np.array([50.0 / 3.0, 0.0, 3.0]))
    w = c4drake.required_wrench(101.9) + np.array([-4.25e5, 0.0, 0.0, 0.0, 0.0, 0.0])
    r = TensionQP(t_max=t_max).solve(J, w)
    assert r.status == "ok"
    assert r.residual < 1e-6 * np.linalg.norm(w)
    assert r.tensions.min() >= 0.0 and r.tensions.max() > 1e5


def _random_feasible_problems(geometry, rng, n, t_min, t_max):
    """Random poses and wrenches w = J T_rand, T_rand uniform in [t_min, t_max] (feasible)."""
    for p in random_positions(rng, n, geometry):
        J = geometry.jacobian(p, random_rotation(rng))
        yield J, J @ rng.uniform(t_min, t_max, geometry.num_cables)


def _quadprog_tensions(J, w, qp):
    """quadprog (Goldfarb–Idnani in C, the bench's peer) on min Σ q (T − T_ref)² s.t. J T = w,
    t_min ≤ T ≤ t_max: G = 2 Q, a = 2 Q T_ref, C = [Jᵀ, I, −I], b = [w, t_min, −t_max]."""
    import quadprog

    m = J.shape[1]
    C = np.hstack([J.T, np.eye(m), -np.eye(m)])
    b = np.concatenate([w, qp.t_min, -qp.t_max])
    return quadprog.solve_qp(np.diag(2 * qp.weights), 2 * qp.weights * qp.t_ref, C, b, 6)[0]


@pytest.mark.parametrize("t_min, t_max", [(0.0, 10_000.0), (100.0, 2_500.0)])
def test_dual_active_set_finds_the_optimum(geometry, rng, t_min, t_max):
    """Goldfarb–Idnani's active set gives quadprog's tensions (1e-6 · t_max) and meets the KKT
    conditions, also on the items where PDAS from no cable held does not converge."""
    pytest.importorskip("quadprog", reason="the test extra is not installed")
    weights, t_ref = rng.uniform(0.5, 2.0, 12), rng.uniform(t_min, 2 * t_min + 50.0, 12)
    qp = TensionQP(t_min, t_max, t_ref=t_ref, weights=weights)
    pdas_failures = upper_held = 0
    for J, w in _random_feasible_problems(geometry, rng, 150, t_min, t_max):
        pdas_failures += qp._active_set_solve(J, w, np.zeros(12, np.int8)) is None
        side = qp._dual_active_set(J, w)
        assert side is not None
        upper_held += int(np.any(side == -1))
        T = qp.tensions_on_active_set(J, w, side)
        _assert_kkt(J, w, T, qp)
        np.testing.assert_allclose(T, _quadprog_tensions(J, w, qp), atol=1e-6 * t_max)
        np.testing.assert_allclose(qp.solve(J, w).tensions, T, atol=1e-9 * t_max)
    assert pdas_failures > 0, "no item exercised the fallback"
    assert upper_held > 0, "no item held a cable at t_max"


def test_qp_needs_no_program_on_random_feasible_wrenches(geometry, rng):
    """PDAS, and Goldfarb–Idnani where PDAS cycles, answer every feasible item: the
    MathematicalProgram is never called (it used to be for about 9 % of such items)."""
    qp = TensionQP(0.0, 10_000.0)

    class Counting:
        calls = 0

        def Solve(self, prog):
            Counting.calls += 1
            return ClarabelSolver().Solve(prog)

    qp._solver = Counting()
    pdas_failures = 0
    for J, w in _random_feasible_problems(geometry, rng, 300, 0.0, 3_000.0):
        pdas_failures += qp._active_set_solve(J, w, np.zeros(12, np.int8)) is None
        r = qp.solve(J, w)
        assert r.status == "ok" and r.residual < 1e-6 * np.linalg.norm(w)
    assert pdas_failures > 0, "no item needed Goldfarb–Idnani"
    assert Counting.calls == 0


def test_qp_is_silent_on_singular_active_sets():
    """On the symmetry plane y = 0 some active sets have an exactly singular 6 × 6 system;
    PDAS treats them without a RuntimeWarning and Goldfarb–Idnani says when no bounded tensions
    exist."""
    import warnings

    g = c4drake.C4Geometry(lower_pulley_heights=[0.0] * 4)
    J = g.jacobian(np.array([50.0 / 3.0, 0.0, 3.0]))
    w = c4drake.required_wrench(101.9) + np.array([-4.25e5, 0.0, 0.0, 0.0, 0.0, 0.0])
    qp = TensionQP(t_max=1e6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = qp.solve(J, w)
        assert r.status == "ok"
        _assert_kkt(J, w, r.tensions, qp)
        far = qp._dual_active_set(J, 100.0 * w)  # beyond twelve 1 MN cables
    assert far is None


def test_qp_default_reference_is_t_min(geometry, paper_wrench):
    """T_ref defaults to t_min (`TensionQP`'s docstring): the optimum for t_min = 200 N is the
    KKT point of min ‖T − 200‖² (checked with T_ref = 200 N written out), not that of
    min ‖T‖², which differs here by more than 1 N."""
    from types import SimpleNamespace

    J = geometry.jacobian(np.array([8.0, -6.0, 10.0]))
    default = TensionQP(t_min=200.0).solve(J, paper_wrench)
    zero = TensionQP(t_min=200.0, t_ref=0.0).solve(J, paper_wrench)
    assert default.status == zero.status == "ok"
    reference = SimpleNamespace(t_min=np.full(12, 200.0), t_max=np.full(12, 10_000.0),
                                t_ref=np.full(12, 200.0), weights=np.ones(12))
    _assert_kkt(J, paper_wrench, default.tensions, reference)
    assert np.abs(default.tensions - zero.tensions).max() > 1.0


def test_structure_of_optima(geometry, paper_wrench):
    """`TensionQP.structure`: a generic optimum is smooth (one piece, its own active set); one
    built with a vanishing bound multiplier (T_ref chosen so that stationarity holds with μ = 0
    at a cable held at t_min) has two pieces, held and released; on the frame diagonal five
    cables span five wrench directions. Every piece's fixed-active-set tensions pass through the
    optimum and balance w."""
    qp = TensionQP(t_min=100.0)
    J = geometry.jacobian(np.array([15.0, 0.0, 3.0]))
    r = qp.solve(J, paper_wrench)
    st = qp.structure(J, r.tensions)
    assert st.smooth and len(st.pieces) == 1 and st.describe() == ""
    np.testing.assert_array_equal(st.pieces[0], r.active_set)
    assert np.any(r.active_set != 0)

    T = np.linspace(150.0, 700.0, 12)
    T[5] = 100.0  # at t_min with multiplier 0: T − T_ref = Jᵀν exactly
    nu = np.array([1.0, -2.0, 3.0, 0.5, -0.5, 0.2])
    weak = TensionQP(t_min=100.0, t_ref=T - J.T @ nu)
    w = J @ T
    r = weak.solve(J, w)
    np.testing.assert_allclose(r.tensions, T, atol=1e-8)
    st = weak.structure(J, r.tensions)
    assert not st.smooth and st.rank == 6 and len(st.pieces) == 2
    assert sorted(p[5] for p in st.pieces) == [0, 1]
    assert "multiplier vanishes" in st.describe()

    diagonal = TensionQP(t_min=0.0)
    J_d = c4drake.C4Geometry(lower_pulley_heights=[0.0] * 4).jacobian(np.array([23.0, 23.0, 3.0]))
    r_d = diagonal.solve(J_d, paper_wrench)
    st_d = diagonal.structure(J_d, r_d.tensions)
    assert not st_d.smooth and st_d.rank == 5 and len(st_d.pieces) == 2
    assert "span only 5 of the 6 wrench directions" in st_d.describe()
    for qp_, J_, w_, st_, T_ in ((weak, J, w, st, T), (diagonal, J_d, paper_wrench, st_d,
                                                       r_d.tensions)):
        for piece in st_.pieces:
            T_piece = qp_.tensions_on_active_set(J_, w_, piece)
            np.testing.assert_allclose(T_piece, T_, atol=1e-6)
            np.testing.assert_allclose(J_ @ T_piece, w_, atol=1e-6)
