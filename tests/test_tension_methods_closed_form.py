"""The closed-form family (closed_form, improved_closed_form, dykstra) against independent
solutions (numpy's pinv, scipy's SLSQP and HiGHS) on the paper's circle and on random poses."""

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.tensions import METHODS, get_method
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.systems.tension_allocator import TensionAllocator

from conftest import check_allocator_derivative, circle_positions, random_positions

optimize = pytest.importorskip("scipy.optimize")

W = required_wrench(PAPER_MASS)
NAMES = ["closed_form", "improved_closed_form", "dykstra"]
BOXES = [(10.0, 10_000.0), (50.0, 700.0)]


def _jacobians(geometry=C4Geometry()):
    """J on the paper's circle (centre (0, 0, 5) m, radius 15 m, every 10°; lower pulleys at
    3 m) and at 50 random poses (centre positions, R = I)."""
    _, circle = circle_positions(step_deg=10.0)
    poses = np.vstack([circle, random_positions(np.random.default_rng(19), 50, geometry)])
    return [geometry.jacobian(p, np.eye(3)) for p in poses], len(circle)


JACOBIANS, NUM_CIRCLE = _jacobians()


def _feasible(J, t_min, t_max):
    """HiGHS's verdict: some t_min ≤ T ≤ t_max with J T = w."""
    return optimize.linprog(np.zeros(12), A_eq=J, b_eq=W, bounds=[(t_min, t_max)] * 12,
                            method="highs").status == 0


FEASIBLE = {box: [_feasible(J, *box) for J in JACOBIANS] for box in BOXES}


def test_the_three_methods_are_registered():
    assert set(NAMES) <= set(METHODS)
    for name in NAMES:
        assert get_method(name, t_min=0.0, t_max=10_000.0).name == name


@pytest.mark.parametrize("box", BOXES)
@pytest.mark.parametrize("name", NAMES)
def test_ok_means_balanced_within_the_bounds(name, box):
    """Wherever a method reports "ok": J T = w to 1e-6 N and t_min ≤ T ≤ t_max to 1e-9 N; the
    residual reported is that of the tensions; a bounded method's tensions stay in the box
    whatever its status."""
    method = get_method(name, t_min=box[0], t_max=box[1])
    for J in JACOBIANS:
        result = method.solve(J, W)
        T = result.tensions
        assert result.residual == pytest.approx(np.linalg.norm(J @ T - W), abs=1e-12)
        if result.status == "ok":
            assert np.linalg.norm(J @ T - W) < 1e-6
        if result.status == "ok" or method.enforces_bounds:
            assert T.min() >= box[0] - 1e-9 and T.max() <= box[1] + 1e-9


@pytest.mark.parametrize("box", BOXES)
def test_closed_form_is_the_formula_and_says_when_it_leaves_the_bounds(box):
    """T = T_m + J⁺ (w − J T_m) with numpy's pinv, to 1e-9 relative to max |T|; status "ok"
    exactly where every tension is within the bounds (to 1e-9 × t_max), else "negative" or
    "above_max". Measured: in [10, 10 000] N (T_m = 5005 N, far above the load's tensions) it
    leaves the bounds at 20 of the circle's 36 poses and 34 of all 86; in the tight box
    [50, 700] N at none of the circle's and 30 of all 86 (every time a tension below t_min,
    "negative")."""
    t_min, t_max = box
    method = get_method("closed_form", t_min=t_min, t_max=t_max)
    mid = np.full(12, 0.5 * (t_min + t_max))
    outside = []
    for J in JACOBIANS:
        ref = mid + np.linalg.pinv(J) @ (W - J @ mid)
        result = method.solve(J, W)
        np.testing.assert_allclose(result.tensions, ref, rtol=0.0,
                                   atol=1e-9 * np.abs(ref).max())
        tol = 1e-9 * t_max
        low, high = ref.min() < t_min - tol, ref.max() > t_max + tol
        assert result.status == ("negative" if low else "above_max" if high else "ok")
        outside.append(low or high)
    assert (sum(outside[:NUM_CIRCLE]), sum(outside)) == {BOXES[0]: (20, 34),
                                                        BOXES[1]: (0, 30)}[box]


def _projection(J, t_min, t_max, start):
    """min ‖T − T_m‖² s.t. J T = w, t_min ≤ T ≤ t_max by scipy's SLSQP on τ = T / t_max."""
    s = t_max
    mid = 0.5 * (t_min + t_max) / s
    answer = optimize.minimize(
        lambda tau: np.sum((tau - mid) ** 2), start / s, jac=lambda tau: 2.0 * (tau - mid),
        method="SLSQP", bounds=[(t_min / s, t_max / s)] * 12,
        constraints=[dict(type="eq", fun=lambda tau: J @ tau - W / s, jac=lambda tau: J)],
        options=dict(ftol=1e-14, maxiter=1000))
    assert answer.status in (0, 8), answer.message
    return answer.x * s


@pytest.mark.parametrize("box", BOXES)
def test_dykstra_is_the_projection_of_the_midpoint_and_its_status_is_highs(box):
    """"ok" exactly where HiGHS finds tensions in the box, "infeasible" elsewhere (13 of 86
    poses in [50, 700] N, none in [10, 10 000] N); where feasible the tensions equal SLSQP's
    projection of T_m onto the feasible set to 1e-6 relative to max T."""
    t_min, t_max = box
    method = get_method("dykstra", t_min=t_min, t_max=t_max)
    for J, feasible in zip(JACOBIANS, FEASIBLE[box]):
        result = method.solve(J, W)
        assert result.status == ("ok" if feasible else "infeasible")
        if feasible:
            start = np.clip(np.linalg.pinv(J) @ W, t_min, t_max)
            ref = _projection(J, t_min, t_max, start)
            np.testing.assert_allclose(result.tensions, ref, rtol=0.0,
                                       atol=1e-6 * result.tensions.max())
    assert FEASIBLE[box].count(False) == {BOXES[0]: 0, BOXES[1]: 13}[box]


@pytest.mark.parametrize("box", BOXES)
def test_improved_closed_form_success_where_highs_finds_tensions(box):
    """Never "ok" where HiGHS finds no tensions in the box; on these 86 poses it succeeds on
    every feasible one (86 of 86 in [10, 10 000] N, 73 of 73 in [50, 700] N)."""
    method = get_method("improved_closed_form", t_min=box[0], t_max=box[1])
    ok = [method.solve(J, W).status == "ok" for J in JACOBIANS]
    feasible = FEASIBLE[box]
    assert not any(o and not f for o, f in zip(ok, feasible))
    assert (sum(ok), sum(feasible)) == {BOXES[0]: (86, 86), BOXES[1]: (73, 73)}[box]


def test_improved_closed_form_in_a_tighter_box():
    """200 random poses in the box [100, 600] N: "ok" exactly where HiGHS finds tensions (98
    of the 200). The paper's caveat — the method is not complete, it can fix a cable that the
    feasible distributions do not hold at its bound — was not met on the C4 here nor on the
    poses above."""
    geometry = C4Geometry()
    method = get_method("improved_closed_form", t_min=100.0, t_max=600.0)
    ok = feasible = 0
    for p in random_positions(np.random.default_rng(7), 200, geometry):
        J = geometry.jacobian(p, np.eye(3))
        f = _feasible(J, 100.0, 600.0)
        o = method.solve(J, W).status == "ok"
        assert o == f
        ok, feasible = ok + o, feasible + f
    assert ok == feasible == 98


@pytest.mark.parametrize("name", NAMES)
def test_allocator_derivative_matches_central_differences(name):
    """TensionAllocator (saturation "closest") in float balances w to 1e-6 N, and its
    AutoDiffXd derivative with respect to the end-effector state and w matches central
    differences (steps 1e-5 m and rad, 1e-2 N and N·m) of the float allocation to 1e-6
    relative to the largest derivative."""
    geometry = C4Geometry()
    allocator = TensionAllocator(geometry, name, t_min=10.0, t_max=10_000.0,
                                 saturation="closest")
    check_allocator_derivative(allocator, W)


@pytest.mark.parametrize("name, options, field", [
    ("closed_form", dict(t_max=np.inf), "t_max = inf"),
    ("improved_closed_form", dict(t_max=np.inf), "t_max = inf"),
    ("dykstra", dict(tol=0.0), "tol"), ("dykstra", dict(max_iterations=5), "max_iterations")])
def test_bad_options_name_the_field(name, options, field):
    with pytest.raises(InputError, match=field):
        get_method(name, **options)
