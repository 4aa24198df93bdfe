"""The puncture method against an independent computation (numpy's pinv and a bisection on the
segment from J⁺w to the closed form), CASPR's formula, and its derivative and pieces."""

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.tensions import METHODS, NonSmoothAllocation, get_method
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.systems.tension_allocator import TensionAllocator

from conftest import allocation, check_allocator_derivative, circle_positions, random_positions

W = required_wrench(PAPER_MASS)
BOXES = [(10.0, 10_000.0), (50.0, 700.0)]
GEOMETRY = C4Geometry()


def _jacobians():
    """J on the paper's circle (every 10°) and at 50 random centre positions (R = I)."""
    _, circle = circle_positions(step_deg=10.0)
    poses = np.vstack([circle, random_positions(np.random.default_rng(19), 50, GEOMETRY)])
    return [GEOMETRY.jacobian(p, np.eye(3)) for p in poses], len(circle)


JACOBIANS, NUM_CIRCLE = _jacobians()


def _inside(T, t_min, t_max):
    tol = 1e-9 * t_max
    return T.min() >= t_min - tol and T.max() <= t_max + tol


def _reference(J, t_min, t_max):
    """(tensions, ok) from numpy's pinv: J⁺w if inside, else the first point of the segment
    J⁺w → T_cf inside the box by 200 bisection steps on s ∈ [0, 1] (the set of s inside is
    an interval ending at 1 when T_cf is inside), else T_cf and not ok."""
    pinv = np.linalg.pinv(J)
    mid = np.full(12, 0.5 * (t_min + t_max))
    T_p, T_cf = pinv @ W, mid + pinv @ (W - J @ mid)
    if _inside(T_p, t_min, t_max):
        return T_p, True
    if not _inside(T_cf, t_min, t_max):
        return T_cf, False
    lo, hi = 0.0, 1.0
    for _ in range(200):
        s = 0.5 * (lo + hi)
        inside = np.all(T_p + s * (T_cf - T_p) >= t_min) and np.all(
            T_p + s * (T_cf - T_p) <= t_max)
        lo, hi = (lo, s) if inside else (s, hi)
    return T_p + hi * (T_cf - T_p), True


def test_puncture_is_registered():
    assert "puncture" in METHODS
    method = get_method("puncture", t_min=10.0, t_max=10_000.0)
    assert method.name == "puncture" and method.uses_bounds and not method.enforces_bounds


@pytest.mark.parametrize("box", BOXES)
def test_puncture_equals_the_bisection_and_says_where_it_fails(box):
    """Tensions equal the independent reference to 1e-6 relative to max |T|; "ok" exactly where
    it is, with J T = w to 1e-6 N, t_min ≤ T ≤ t_max, and a cable on its bound unless J⁺w is
    itself inside; elsewhere the closed form, unclipped, "negative" or "above_max". Measured:
    in [10, 10 000] N (T_m = 5005 N) ok on 16 of the circle's 36 poses and 52 of all 86 (the
    closed form leaves the bounds at the others); in [50, 700] N on all 36 and 56 of 86 (13
    poses of the 86 have no tensions in that box at all)."""
    t_min, t_max = box
    method = get_method("puncture", t_min=t_min, t_max=t_max)
    ok = []
    for J in JACOBIANS:
        result = method.solve(J, W)
        ref, ref_ok = _reference(J, t_min, t_max)
        np.testing.assert_allclose(result.tensions, ref, rtol=0.0, atol=1e-6 * np.abs(ref).max())
        assert result.ok == ref_ok
        assert result.residual == pytest.approx(np.linalg.norm(J @ result.tensions - W),
                                                abs=1e-12)
        assert np.linalg.norm(J @ result.tensions - W) < 1e-6
        T = result.tensions
        if ref_ok:
            assert _inside(T, t_min, t_max)
            on_bound = np.minimum(np.abs(T - t_min), np.abs(T - t_max)).min()
            assert on_bound <= 1e-9 * t_max or _inside(np.linalg.pinv(J) @ W, t_min, t_max)
        else:
            assert result.status == ("negative" if T.min() < t_min else "above_max")
        ok.append(result.ok)
    assert (sum(ok[:NUM_CIRCLE]), sum(ok)) == {BOXES[0]: (16, 52), BOXES[1]: (36, 56)}[box]


def test_puncture_is_caspr_where_caspr_applies():
    """CASPR's id_cf_pm tests only t_min on the segment: s = max_k (t_min − T_p,k) / (T_cf,k −
    T_p,k) over the cables of J⁺w below t_min. Where J⁺w is nowhere above t_max that is the
    same point, to 1e-9 relative (every "ok" pose of the circle in [50, 700] N)."""
    method = get_method("puncture", t_min=50.0, t_max=700.0)
    mid = np.full(12, 375.0)
    for J in JACOBIANS[:NUM_CIRCLE]:
        pinv = np.linalg.pinv(J)
        T_p = pinv @ W
        offset = (np.eye(12) - pinv @ J) @ mid
        assert T_p.max() <= 700.0
        low = T_p < 50.0
        s = max(0.0, np.max((50.0 - T_p[low]) / offset[low], initial=0.0))
        np.testing.assert_allclose(method.solve(J, W).tensions, T_p + s * offset, rtol=1e-9)


def test_an_upper_bound_crossed_by_j_plus_w_bounds_the_segment_too():
    """At θ = 0 with t_max = 700 N but 0.7 × J⁺w's t1a for t1a, the segment enters the box
    through t1a's t_max: the answer is the bisection's, t1a at its t_max, where CASPR's
    lower-bound-only rule stops 18.7 N above it."""
    J = JACOBIANS[0]
    pinv = np.linalg.pinv(J)
    T_p = pinv @ W
    t_max = np.full(12, 700.0)
    t_max[0] = 0.7 * T_p[0]
    result = get_method("puncture", t_min=10.0, t_max=t_max).solve(J, W)
    assert result.ok and result.active_set.tolist() == [-1] + [0] * 11
    assert result.tensions[0] == pytest.approx(t_max[0], rel=1e-12)
    offset = (np.eye(12) - pinv @ J) @ (0.5 * (10.0 + t_max))
    low = T_p < 10.0
    caspr = T_p + np.max((10.0 - T_p[low]) / offset[low]) * offset
    assert caspr[0] - t_max[0] == pytest.approx(18.71, abs=0.01)
    lo, hi = 0.0, 1.0  # the bisection on the segment, per-cable bounds
    for _ in range(200):
        s = 0.5 * (lo + hi)
        T = T_p + s * offset
        lo, hi = (lo, s) if np.all(T >= 10.0) and np.all(T <= t_max) else (s, hi)
    np.testing.assert_allclose(result.tensions, T_p + hi * offset, atol=1e-9 * 700.0)


@pytest.mark.parametrize("t_max", [10_000.0, 3000.0])
def test_allocator_derivative_matches_central_differences(t_max):
    """At the conftest pose the puncture piece is active (cable 6 at t_min): TensionAllocator's
    AutoDiffXd derivative matches central differences (conftest's tolerances)."""
    allocator = TensionAllocator(GEOMETRY, "puncture", t_min=10.0, t_max=t_max)
    x = np.r_[4.0, -3.0, 12.0, 0.02, -0.015, 0.03, np.zeros(6)]
    J = allocator.jacobian(x)
    result = allocator.allocate(J, W)
    assert result.ok and result.active_set.tolist() == [0] * 9 + [1, 0, 0]
    check_allocator_derivative(allocator, W)


def _circle(deg):
    """The end-effector state on the paper's circle at `deg` (R = I, at rest)."""
    th = np.deg2rad(deg)
    return np.r_[15.0 * np.cos(th), 15.0 * np.sin(th), 5.0, np.zeros(9)]


def _crossing_cable(method, deg):
    J = GEOMETRY.jacobian(_circle(deg)[:3], np.eye(3))
    result = method.solve(J, W)
    return int(np.flatnonzero(result.active_set)[0]), J, result


def test_where_the_crossing_cable_changes_two_pieces_meet_continuously():
    """In [50, 700] N the cable crossing last changes from t7 to t8 at 90° of the circle, on
    the robot's mirror plane x = 0, where t7 and t8 are mirror images and cross together: a
    tie, which rounding breaks either way, so the bracket starts off it, at 80° (t7) and 100°
    (t8). The switch (60 bisection steps in the angle) is at 90° to 1e-9°; the tensions on
    both sides agree to 1e-9 N (continuous), `structure` lists the two pieces, and the
    allocator system's AutoDiffXd allocation raises `NonSmoothAllocation` naming them; 95° is
    smooth."""
    from pydrake.autodiffutils import InitializeAutoDiff

    method = get_method("puncture", t_min=50.0, t_max=700.0)
    lo, hi = 80.0, 100.0
    k_lo = _crossing_cable(method, lo)[0]
    assert (k_lo, _crossing_cable(method, hi)[0]) == (10, 11)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _crossing_cable(method, mid)[0] == k_lo else (lo, mid)
    assert lo == pytest.approx(90.0, abs=1e-9) and hi == pytest.approx(90.0, abs=1e-9)
    (_, J_lo, r_lo), (_, _, r_hi) = _crossing_cable(method, lo), _crossing_cable(method, hi)
    np.testing.assert_allclose(r_lo.tensions, r_hi.tensions, atol=1e-9)
    structure = method.structure(J_lo, r_lo.tensions)
    assert not structure.smooth and len(structure.pieces) == 2
    assert "t7 at t_min; t8 at t_min" in structure.describe(GEOMETRY.cable_names)
    _, J_95, r_95 = _crossing_cable(method, 95.0)
    assert method.structure(J_95, r_95.tensions).smooth
    allocator = TensionAllocator(GEOMETRY, "puncture", t_min=50.0, t_max=700.0).ToAutoDiffXd()
    z = InitializeAutoDiff(np.r_[_circle(lo), W])[:, 0]
    with pytest.raises(NonSmoothAllocation, match="t7 at t_min; t8 at t_min"):
        allocation(allocator, z[:12], z[12:])


@pytest.mark.parametrize("options, field", [(dict(t_max=np.inf), "t_max = inf"),
                                            (dict(t_min=-1.0), "t_min")])
def test_bad_options_name_the_field(options, field):
    with pytest.raises(InputError, match=field):
        get_method("puncture", **options)


def test_a_lost_cable_is_the_puncture_of_the_other_eleven():
    """J with t5's column zeroed (how the allocator system sees a lost cable) gives, on the
    other cables, the puncture method of the 11-cable J (column dropped) to 1e-9 relative,
    with the same status, t5 reported at its t_min — whatever t5's own bounds: here its t_min
    is 600 N. On the circle in [50, 700] N: ok at 18 of 36 poses. Before absent cables were
    skipped, t5's J⁺w = 0 bounded the segment (at s = 600 / 650) and the tensions differed at
    all 18."""
    t_min = np.full(12, 50.0)
    t_min[8] = 600.0
    full = get_method("puncture", t_min=t_min, t_max=700.0)
    eleven = get_method("puncture", t_min=50.0, t_max=700.0, num_cables=11)
    keep = np.arange(12) != 8
    ok = 0
    for J in JACOBIANS[:NUM_CIRCLE]:
        zeroed = J.copy()
        zeroed[:, 8] = 0.0
        result, reference = full.solve(zeroed, W), eleven.solve(J[:, keep], W)
        assert result.status == reference.status
        np.testing.assert_allclose(result.tensions[keep], reference.tensions, rtol=1e-9)
        assert result.tensions[8] == 600.0
        ok += result.ok
    assert ok == 18


def test_the_closed_loop_linearises_with_the_puncture_method():
    """diagrams/paper_circle.yaml with `allocator: {method: puncture, t_min: 10}`: Drake's
    Linearize runs through the allocator's AutoDiffXd path at (4, −3, 12) m, where the
    puncture piece is active, and the poles equal the QP allocator's to 1e-6. Every balanced
    allocation gives the rigid loop the same poles (T_p + s (T_cf − T_p) balances w for any
    s), so this checks the method in the loop, not its derivative: the central-difference
    test above does."""
    import copy
    import dataclasses
    from pathlib import Path

    from c4drake.scenario import load_scenario
    from c4drake.studies.linearization import closed_loop_poles

    scenario = load_scenario(Path(__file__).resolve().parent.parent / "diagrams" /
                             "paper_circle.yaml")
    poles = {}
    for name in ("puncture", "qp"):
        allocator = copy.copy(scenario.allocator)
        allocator.method, allocator.t_min = name, 10.0
        configured = dataclasses.replace(scenario, allocator=allocator)
        configured.validate()
        poles[name] = np.sort_complex(closed_loop_poles(configured, np.array([4.0, -3.0, 12.0])))
    np.testing.assert_allclose(poles["puncture"], poles["qp"], atol=1e-6)
    assert np.all(poles["puncture"].real < 0)
