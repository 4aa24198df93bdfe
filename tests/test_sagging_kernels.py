"""The compiled sagging equilibrium (`c4drake.model.sagging_kernels`) against the numpy reference
in `c4drake.model.sagging` (with the catenary kernels off too, as under C4DRAKE_JIT=0): the
same statuses, iterations and active sets, and unstretched lengths and pulley tensions within
1e-10 relative (both take the same Newton–SQP steps; they differ by round-off and by where each
catenary solve stops, 1e-13 of the length, measured ≤ 2e-13), along the bench's circle, on a
warm path out to the workspace's edges and from cold starts across it (bounds active,
infeasible requests, iterations cut short); its parts (taut limits, active-set QP) on their
own; and the taut limits reused by `limits_from` and by the set-points' second pass."""

import numpy as np
import pytest

from c4drake.control import cascade
from c4drake.errors import InputError
from c4drake.model import catenary, sagging
from c4drake.model import sagging_kernels as kernels
from c4drake.model.cables import ElasticCatenary
from c4drake.model.geometry import C4Geometry
from c4drake.model.jit import ENABLED
from c4drake.model.robots import make_robot

#: On the tests that compare the kernels with the reference.
compiled = pytest.mark.skipif(not ENABLED, reason="compiled kernels off (C4DRAKE_JIT=0)")

GEOMETRY = C4Geometry()
#: An 8 mm steel wire rope: 0.25 kg/m, EA ≈ 2.9 MN.
ROPE = ElasticCatenary(weight_per_length=2.45, axial_stiffness=2.92e6)
RTOL = 1e-10


def reference(monkeypatch, *args, **kwargs):
    """`sagging_equilibrium(*args, **kwargs)` on the numpy path."""
    with monkeypatch.context() as patch:
        patch.setattr(sagging, "ENABLED", False)
        patch.setattr(catenary, "JIT", False)
        return sagging.sagging_equilibrium(*args, **kwargs)


def kernel(monkeypatch, *args, **kwargs):
    """`sagging_equilibrium(*args, **kwargs)` by the kernels (the reference's loop not run)."""
    def unused(*_):
        raise AssertionError("the numpy reference ran")

    with monkeypatch.context() as patch:
        patch.setattr(sagging, "family_derivatives", unused)
        return sagging.sagging_equilibrium(*args, **kwargs)


def both(monkeypatch, *args, **kwargs):
    """`sagging_equilibrium(*args, **kwargs)` by the kernels and by the numpy reference."""
    return kernel(monkeypatch, *args, **kwargs), reference(monkeypatch, *args, **kwargs)


def assert_same(compiled, reference):
    assert compiled.status == reference.status
    assert compiled.iterations == reference.iterations
    np.testing.assert_array_equal(compiled.active_set, reference.active_set)
    scale = max(1.0, float(np.abs(reference.pulley_tensions).max()))
    for name in ("unstretched_lengths", "pulley_tensions", "attachment_tensions",
                 "horizontal_tensions", "taut_limits", "floor_tensions", "slope_limits",
                 "least_tensions"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(reference, name),
                                   rtol=RTOL, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(compiled.forces, reference.forces, rtol=0, atol=RTOL * scale)
    np.testing.assert_allclose(compiled.residual, reference.residual, rtol=0,
                               atol=RTOL * scale)
    np.testing.assert_allclose(compiled.sag, reference.sag, rtol=0, atol=1e-10)
    np.testing.assert_allclose(compiled.multipliers, reference.multipliers, rtol=1e-6,
                               atol=1e-9)


@compiled
def test_along_the_circle_warm_matches_the_reference(monkeypatch):
    """The bench's path (the paper's circle at z = 5 m, 1° steps), each point warm-started
    from the previous (each path's own)."""
    theta = np.radians(np.arange(12.0))
    poses = np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(theta.size, 5.0)], 1)
    compiled = expected = None
    for p in poses:
        compiled = kernel(monkeypatch, GEOMETRY, p, ROPE, warm_start=compiled)
        expected = reference(monkeypatch, GEOMETRY, p, ROPE, warm_start=expected)
        assert_same(compiled, expected)
        assert compiled.ok


@compiled
def test_a_warm_path_to_the_edges_matches_the_reference(monkeypatch):
    """A jittered path from the middle up to a top corner, down to a bottom corner and back,
    0.4 t within [100, 3000] N, each point warm-started from the previous (each path's own):
    cables at t_min and at t_max, and a stretch that no tensions within them can hold."""
    way = np.array([[0.0, 0.0, 10.0], [21.0, 21.0, 30.0], [21.0, -21.0, 2.0], [-5.0, -20.0, 8.0]])
    path = np.concatenate([np.linspace(a, b, 10, endpoint=False)
                           for a, b in zip(way[:-1], way[1:])])
    path += np.random.default_rng(3).uniform(-0.3, 0.3, path.shape)
    w = np.array([0.0, 0.0, 4000.0, 0.0, 0.0, 0.0])
    compiled = expected = None
    seen = set()
    for p in path:
        compiled = kernel(monkeypatch, GEOMETRY, p, ROPE, w, 100.0, 3000.0,
                          warm_start=compiled)
        expected = reference(monkeypatch, GEOMETRY, p, ROPE, w, 100.0, 3000.0,
                             warm_start=expected)
        assert_same(compiled, expected)
        seen |= {compiled.status} | set(compiled.active_set.tolist())
    assert seen == {"ok", "infeasible", -1, 0, 1}


@pytest.mark.parametrize("limits", [dict(), dict(t_min=500.0, t_max=8000.0),
                                    dict(t_min=200.0, t_max=3000.0, t_ref=900.0),
                                    dict(t_min=1500.0, t_max=2500.0), dict(floor=None)])
@compiled
def test_cold_starts_across_the_workspace_match_the_reference(monkeypatch, limits):
    """Cold starts out to the corners and up to the pulleys; with a band of tensions too
    narrow for much of the workspace."""
    rng = np.random.default_rng(30)
    statuses = []
    for _ in range(6):
        p = np.array([rng.uniform(-22, 22), rng.uniform(-22, 22), rng.uniform(0.5, 45)])
        compiled, expected = both(monkeypatch, GEOMETRY, p, ROPE, **limits)
        assert_same(compiled, expected)
        statuses.append(compiled.status)
    if limits.get("t_max") == 2500.0:
        assert "infeasible" in statuses


@compiled
def test_an_eight_cable_robot_matches_the_reference(monkeypatch):
    """8 cables from the corners of a 20 × 20 × 10 m box to a platform's corners, the top ones
    turned by 0.4 rad about z and the bottom ones back (so that they hold a moment about z)."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    c, s = np.cos(0.4), np.sin(0.4)
    turn = np.where(corners[:, 2:] > 0, 1.0, -1.0) * s
    attachments = np.column_stack([c * corners[:, 0] - turn[:, 0] * corners[:, 1],
                                   turn[:, 0] * corners[:, 0] + c * corners[:, 1],
                                   corners[:, 2]])
    geometry = make_robot(corners * [10, 10, 5] + [0, 0, 5], 0.25 * attachments, 100.0,
                          [0, 0, 0], [1, 1, 1], [10.0], [5000.0]).geometry
    w = np.array([0.0, 0.0, 981.0, 0.0, 0.0, 0.0])
    for p in ([-5.87, 1.5, 4.01], [6.2, 2.32, 2.07]):
        compiled, expected = both(monkeypatch, geometry, p, ROPE, w, 10.0, 5000.0)
        assert compiled.ok
        assert_same(compiled, expected)


@compiled
def test_an_infeasible_request_has_the_references_answer(monkeypatch):
    """t_max too low for the load: the active-set iterations fail, each step's QP is the
    reference's (Clarabel, then the closest tensions): the same infeasible answer."""
    steps = []
    original = sagging._qp_step
    monkeypatch.setattr(sagging, "_qp_step", lambda *a: steps.append(1) or original(*a))
    compiled = kernel(monkeypatch, GEOMETRY, [0.0, 0.0, 20.0], ROPE, t_max=60.0)
    kernel_steps = len(steps)
    expected = reference(monkeypatch, GEOMETRY, [0.0, 0.0, 20.0], ROPE, t_max=60.0)
    assert compiled.status == expected.status == "infeasible"
    assert kernel_steps > 0
    assert_same(compiled, expected)


@compiled
def test_iterations_cut_short_match_the_reference(monkeypatch):
    for p in ([3.0, -4.0, 6.0], [18.0, 18.0, 2.0]):
        compiled, expected = both(monkeypatch, GEOMETRY, p, ROPE, max_iterations=2)
        assert compiled.status == "not converged"
        assert_same(compiled, expected)


@compiled
@pytest.mark.parametrize("floor", [0.0, None])
def test_taut_limits_kernel_matches_the_reference(monkeypatch, floor):
    """Along a path (each from the last one's limits) that reaches down to the floor."""
    rng = np.random.default_rng(31)
    pulleys = np.ascontiguousarray(GEOMETRY.anchor_points())
    guess = None
    monkeypatch.setattr(catenary, "JIT", False)
    for _ in range(5):
        p = np.array([rng.uniform(-14, 14), rng.uniform(-14, 14), rng.uniform(1.0, 20)])
        attach = np.ascontiguousarray(GEOMETRY.attachment_points(p))
        ref = sagging._taut_limits(ROPE, attach, pulleys, floor=floor,
                                   guess=None if guess is None else guess[2],
                                   floor_guess=None if guess is None else guess[0])
        code, *out = kernels.taut_limits(
            attach, pulleys, ROPE.weight_per_length, ROPE.compliance, sagging.TAUT_FRACTION,
            np.empty(0) if guess is None else guess[2], 1e-9, 30,
            np.nan if floor is None else floor, np.empty(0) if guess is None else guess[0])
        assert code == 0
        for a, b in zip(out, ref):
            np.testing.assert_allclose(a, b, rtol=1e-12)
        guess = ref


@compiled
def test_active_set_qp_matches_the_reference():
    rng = np.random.default_rng(32)
    box = sagging._BoxLeastSquares(12)
    found = 0
    for _ in range(40):
        A = rng.normal(size=(6, 12))
        x_true = rng.uniform(0.0, 10.0, 12)
        b = A @ x_true
        q, r = rng.uniform(0.5, 2.0, 12), rng.uniform(-2.0, 12.0, 12)
        lo, hi = np.zeros(12), np.full(12, 10.0)
        side = rng.integers(-1, 2, 12).astype(np.int8) * (rng.uniform(size=12) < 0.3)
        ref = box._pdas(A, b, q, r, lo, hi, side.astype(np.int8))
        ok, x, side_k, nu = kernels.box_least_squares(A, b, q, r, lo, hi, side.astype(float), 12)
        assert ok == (ref is not None)
        if ref is not None:
            found += 1
            np.testing.assert_allclose(x, ref[0], rtol=1e-9, atol=1e-9)
            np.testing.assert_array_equal(side_k, ref[1])
            free = side_k == 0
            np.testing.assert_allclose(A[:, free].T @ nu, q[free] * (x[free] - r[free]),
                                       atol=1e-8)
            expected = np.linalg.lstsq(A[:, free].T, q[free] * (x[free] - r[free]),
                                       rcond=None)[0]
            np.testing.assert_allclose(kernels.multipliers(A, side_k, q, x, r), expected,
                                       rtol=1e-10, atol=1e-12)
    assert found > 10
    # dependent columns: ν not unique, left to the reference (lstsq's minimum norm)
    A[:, 3] = A[:, 0]
    assert np.isnan(kernels.multipliers(A[:, :6], np.zeros(6), q[:6], x[:6], r[:6])).all()
    # a singular system (a zero pivot): not found, as numpy's LinAlgError makes it
    ones = np.ones(12)
    assert not kernels.box_least_squares(np.ones((6, 12)), np.ones(6), ones, ones, 0 * ones,
                                         ones, 0 * ones, 12)[0]
    assert box._pdas(np.ones((6, 12)), np.ones(6), ones, ones, 0 * ones, ones,
                     np.zeros(12, dtype=np.int8)) is None


def test_limits_from_reuses_the_taut_limits(monkeypatch):
    """The limits of an earlier solve at the same point: not recomputed, the same answer
    (on either path)."""
    p = [3.0, -4.0, 6.0]
    first = sagging.sagging_equilibrium(GEOMETRY, p, ROPE)
    fresh = sagging.sagging_equilibrium(GEOMETRY, p, ROPE, t_min=100.0)
    calls = []
    with monkeypatch.context() as patch:
        patch.setattr(kernels, "taut_limits", lambda *a: calls.append(a))
        patch.setattr(sagging, "_taut_limits", lambda *a, **k: calls.append(a))
        again = sagging.sagging_equilibrium(GEOMETRY, p, ROPE, t_min=100.0, limits_from=first)
        assert_same(again, fresh)
        assert_same(reference(monkeypatch, GEOMETRY, p, ROPE, t_min=100.0,
                              limits_from=first.limits), fresh)
    assert calls == []


def test_limits_from_along_a_path_gives_the_fresh_answer():
    """A second pass along a path (another wrench, warm from the first pass's first point)
    with the first pass's limits, against one that recomputes them: the taut limits agree
    to their own tolerance (1e-9), the cables held at them to the same."""
    theta = np.radians(np.arange(0.0, 16.0, 2.0))
    poses = np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(theta.size, 5.0)], 1)
    first, warm = [], None
    for p in poses:
        warm = sagging.sagging_equilibrium(GEOMETRY, p, ROPE, warm_start=warm, tolerance=1e-8)
        first.append(warm)
    w = np.array([0.0, 0.0, 9810.0 * 1.001, 0.0, 0.0, 0.0])
    reused = fresh = first[0]
    for p, limits in zip(poses, first):
        reused = sagging.sagging_equilibrium(GEOMETRY, p, ROPE, w, warm_start=reused,
                                             tolerance=1e-8, limits_from=limits)
        fresh = sagging.sagging_equilibrium(GEOMETRY, p, ROPE, w, warm_start=fresh,
                                            tolerance=1e-8)
        assert reused.status == fresh.status == "ok"
        assert reused.iterations == fresh.iterations
        assert np.any(fresh.active_set)
        np.testing.assert_array_equal(reused.active_set, fresh.active_set)
        for name in ("taut_limits", "unstretched_lengths", "pulley_tensions"):
            np.testing.assert_allclose(getattr(reused, name), getattr(fresh, name), rtol=1e-8,
                                       err_msg=name)


def test_limits_from_of_the_wrong_shape_and_no_iterations_are_refused():
    with pytest.raises(InputError, match="limits_from"):
        sagging.sagging_equilibrium(GEOMETRY, [3.0, -4.0, 6.0], ROPE,
                                    limits_from=(np.ones(12), np.ones(12)))
    with pytest.raises(InputError, match="max_iterations = 0"):
        sagging.sagging_equilibrium(GEOMETRY, [3.0, -4.0, 6.0], ROPE, max_iterations=0)


def test_a_second_pass_of_the_setpoints_reuses_the_first_passes_limits(monkeypatch):
    solve = cascade.sagging_setpoints(GEOMETRY, ROPE, 500.0, 8000.0)
    given = []
    original = cascade.sagging_equilibrium

    def spy(*args, limits_from=None, **kwargs):
        given.append(limits_from)
        return original(*args, limits_from=limits_from, **kwargs)

    monkeypatch.setattr(cascade, "sagging_equilibrium", spy)
    points = [np.array([1.0, 2.0, 5.0]), np.array([1.2, 2.0, 5.0])]
    w = np.array([0.0, 0.0, 9810.0, 0.0, 0.0, 0.0])
    for _ in range(2):
        warm = None
        for p in points:
            *_, ok, warm = solve(p, w, warm)
            assert ok
    assert given[:2] == [None, None]
    assert all(isinstance(limits, tuple) for limits in given[2:]) and len(given) == 4
