"""Property-based tests (hypothesis): random valid geometries, poses, wrenches and bounds.

Together these generate 2 000 cases (4 properties × 500 examples, derandomised so CI is repeatable).
"""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import c4drake
from c4drake.model.feasibility import FeasibilityLP
from c4drake.model.tensions import TensionQP

CASES = settings(max_examples=500, deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow])
finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def robots(draw):
    """A valid C4 geometry and a centre position inside its frame, above the lower pulleys."""
    side = draw(st.floats(10.0, 80.0, **finite))
    height = draw(st.floats(10.0, 80.0, **finite))
    ee = draw(st.floats(0.2, 2.0, **finite))
    bar = draw(st.floats(0.2, 2.0, **finite))
    heights = draw(st.lists(st.floats(0.0, 0.6 * height, **finite), min_size=4, max_size=4))
    g = c4drake.C4Geometry(frame_side=side, frame_height=height, crossbar_width=bar, ee_side=ee,
                           lower_pulley_heights=heights)
    half = 0.5 * side - ee - 0.5
    x = draw(st.floats(-half, half, **finite))
    y = draw(st.floats(-half, half, **finite))
    z = draw(st.floats(max(heights) + ee, height - ee, **finite))
    return g, np.array([x, y, z])


@st.composite
def loads(draw):
    """The wrench the cables must supply (J T = w): a load of 10–300 kg with a disturbance."""
    mass = draw(st.floats(10.0, 300.0, **finite))
    cg = draw(st.lists(st.floats(-0.2, 0.2, **finite), min_size=3, max_size=3))
    ext = draw(st.lists(st.floats(-500.0, 500.0, **finite), min_size=6, max_size=6))
    return c4drake.required_wrench(mass, cg_offset=cg, external_wrench=ext)


bounds = st.tuples(st.floats(0.0, 200.0, **finite), st.floats(300.0, 20_000.0, **finite))


@CASES
@given(robots(), st.floats(-0.3, 0.3, **finite), st.floats(-0.3, 0.3, **finite))
def test_structure_matrix_columns(robot, yaw, pitch):
    g, p = robot
    cz, sz, cy, sy = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    R = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[cy, 0, sy], [0, 1, 0],
                                                                     [-sy, 0, cy]])
    J = g.jacobian(p, R)
    assert J.shape == (6, 12) and np.all(np.isfinite(J))
    L = J[:3].T
    np.testing.assert_allclose(np.linalg.norm(L, axis=1), 1.0, atol=1e-12)
    r = g.attachment_points(p, R) - p
    np.testing.assert_allclose(J[3:].T, np.cross(r, L), atol=1e-12)
    # L̂ points from the attachment point to the pulley.
    d = g.anchor_points() - g.attachment_points(p, R)
    np.testing.assert_allclose(L, d / np.linalg.norm(d, axis=1)[:, None], atol=1e-12)


@CASES
@given(robots(), loads(), bounds)
def test_qp_meets_the_wrench_within_bounds_or_says_infeasible(robot, w, limits):
    g, p = robot
    t_min, t_max = limits
    J = g.jacobian(p)
    r = TensionQP(t_min=t_min, t_max=t_max).solve(J, w)
    assert np.all(np.isfinite(r.tensions)) and np.isfinite(r.residual)
    assert np.all(r.tensions >= t_min - 1e-9) and np.all(r.tensions <= t_max + 1e-9)
    assert r.status in ("ok", "infeasible")
    if r.status == "ok":
        assert np.linalg.norm(J @ r.tensions - w) < 1e-6 * max(1.0, np.linalg.norm(w))
    else:
        assert r.residual > 0


@CASES
@given(robots(), loads(), bounds)
def test_qp_status_agrees_with_the_workspace_lp(robot, w, limits):
    g, p = robot
    t_min, t_max = limits
    J = g.jacobian(p)
    qp = TensionQP(t_min=t_min, t_max=t_max).solve(J, w)
    lp = FeasibilityLP(12, t_min, t_max).solve(J, w)
    if abs(lp.margin) < 1e-6 * max(1.0, np.linalg.norm(w)):
        return  # on the boundary of the feasible set: either verdict is right to round-off
    assert (qp.status == "ok") == (lp.margin >= 0.0), (qp.status, lp.margin)


@CASES
@given(robots(), loads())
def test_particular_solution_balances_the_wrench(robot, w):
    from c4drake.model.tensions import particular_solution

    g, p = robot
    J = g.jacobian(p)
    r = particular_solution(J, w)
    assert np.all(np.isfinite(r.tensions))
    assert r.residual < 1e-8 * max(1.0, np.linalg.norm(w))
    assert r.status == ("ok" if r.tensions.min() >= -1e-9 else "negative")
