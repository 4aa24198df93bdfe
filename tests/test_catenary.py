"""The elastic catenary (`c4drake.model.catenary`, Irvine 1981) against independent computations: the
straight elastic cable (w → 0), the inextensible catenary's closed form (EA → ∞), a static
lumped-mass chain solved here by shooting, and central finite differences for its derivatives."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from c4drake.errors import InputError
from c4drake.model.cables import ElasticCatenary
from c4drake.model.geometry import C4Geometry

EA = 2.92e6
W = 2.45

#: (start, end) pairs: rising, falling, nearly horizontal (all 40–50 m, like the C4's cables).
CASES = {
    "rising": (np.array([15.0, 0.0, 5.0]), np.array([-25.0, 25.0, 50.0])),
    "falling": (np.array([-10.0, 5.0, 33.0]), np.array([25.0, -25.0, 0.2])),
    "horizontal": (np.array([-20.0, 0.0, 10.0]), np.array([25.0, 1.0, 10.05])),
}


def chord(case):
    start, end = CASES[case]
    return float(np.linalg.norm(end - start))


def chain(start, end, L0, w, EA, segments):
    """A static chain of `segments` straight elastic links, each of unstretched length L0/N and
    weight w L0/N (half of it at each of its nodes), solved by shooting on the start force (H, V)
    with a finite-difference Newton iteration. Returns the forces on the start and the end."""
    d = end - start
    l, h = np.hypot(d[0], d[1]), d[2]
    dL = L0 / segments
    weights = w * dL * np.arange(segments)        # weight of the interior nodes passed so far

    def reach(H, V):
        Vs = V + weights
        T = np.hypot(H, Vs)
        stretch = dL * (1.0 + T / EA) / T
        return np.array([np.sum(H * stretch), np.sum(Vs * stretch)])

    # Start from the straight taut cable, then Newton with FD Jacobian and halving.
    T0 = max(EA * (np.hypot(l, h) / L0 - 1.0), w * L0)
    x = np.array([T0 * l / np.hypot(l, h), T0 * h / np.hypot(l, h) - 0.5 * w * L0])
    target = np.array([l, h])
    for _ in range(200):
        r = reach(*x) - target
        if np.max(np.abs(r)) < 1e-12 * L0:
            break
        J = np.empty((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1e-6 * max(abs(x[j]), 1.0)
            J[:, j] = (reach(*(x + e)) - reach(*(x - e))) / (2 * e[j])
        step = np.linalg.solve(J, r)
        t = 1.0
        while True:
            trial = x - t * step
            if trial[0] > 0 and np.max(np.abs(reach(*trial) - target)) < np.max(np.abs(r)):
                break
            t *= 0.5
        x = trial
    H, V = x
    e_h = np.array([d[0], d[1], 0.0]) / l
    on_start = H * e_h + (V - 0.5 * w * dL) * np.array([0.0, 0.0, 1.0])
    VB = V + weights[-1]
    on_end = -H * e_h - (VB + 0.5 * w * dL) * np.array([0.0, 0.0, 1.0])
    return on_start, on_end


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("slackness", [0.995, 1.0, 1.01, 1.2])
def test_agrees_with_a_static_lumped_mass_chain(case, slackness):
    start, end = CASES[case]
    L0 = slackness * chord(case)
    s = ElasticCatenary(W, EA).solve(start, end, np.array([L0]))
    on_start, on_end = chain(start, end, L0, W, EA, 400)
    scale = np.linalg.norm(on_start)
    # The chain converges as 1/N²: 3e-6 at N = 400 in the worst case here; the issue asks 1e-3.
    assert np.max(np.abs(s.force_on_start[0] - on_start)) < 1e-5 * scale
    assert np.max(np.abs(s.force_on_end[0] - on_end)) < 1e-5 * np.linalg.norm(on_end)
    np.testing.assert_allclose(s.force_on_start[0] + s.force_on_end[0], [0, 0, -W * L0],
                               atol=1e-9 * scale)


@pytest.mark.parametrize("case", sorted(CASES))
def test_reduces_to_the_straight_elastic_cable_without_weight(case):
    start, end = CASES[case]
    L0 = 0.998 * chord(case)
    s = ElasticCatenary(1e-9, EA).solve(start, end, np.array([L0]))
    unit = (end - start) / chord(case)
    tension = EA * (chord(case) / L0 - 1.0)
    np.testing.assert_allclose(s.force_on_start[0], tension * unit, rtol=1e-6, atol=1e-6 * tension)
    np.testing.assert_allclose(s.tension_at_end, [tension], rtol=1e-6)
    assert s.sag[0] < 1e-6


def inextensible_closed_form(start, end, L0, w):
    """H and V of the inextensible catenary y = a cosh((x − x0)/a) + c: a from
    L0² − h² = (2 a sinh(l / 2a))² by bisection on log a, x0 = l/2 − a asinh(h / (2 a sinh(l/2a)))."""
    d = end - start
    l, h = np.hypot(d[0], d[1]), d[2]
    target = np.sqrt(L0**2 - h**2)
    lo, hi = np.log(1e-6), np.log(1e9)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        a = np.exp(mid)
        if l / (2 * a) > 700 or 2 * a * np.sinh(l / (2 * a)) > target:
            lo = mid
        else:
            hi = mid
    a = np.exp(0.5 * (lo + hi))
    x0 = l / 2 - a * np.arcsinh(h / (2 * a * np.sinh(l / (2 * a))))
    H = w * a
    return H, H * np.sinh(-x0 / a)


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("slackness", [1.001, 1.05, 1.5])
def test_reduces_to_the_inextensible_catenary(case, slackness):
    start, end = CASES[case]
    L0 = slackness * chord(case)
    H, V = inextensible_closed_form(start, end, L0, W)
    for stiffness in (np.inf, 1e14):
        s = ElasticCatenary(W, stiffness).solve(start, end, np.array([L0]))
        np.testing.assert_allclose(s.horizontal_tension, [H], rtol=1e-6)
        np.testing.assert_allclose(s.vertical_force, [V], rtol=1e-6, atol=1e-6 * H)


def test_profile_ends_at_the_pulley_and_sag_is_its_largest_drop():
    g = C4Geometry()
    start, end = g.attachment_points(np.array([15.0, 0.0, 5.0])), g.anchor_points()
    L0 = 1.002 * np.linalg.norm(end - start, axis=1)
    s = ElasticCatenary(W, EA).solve(start, end, L0)
    points = s.points(4001)
    np.testing.assert_allclose(points[:, -1], end, atol=1e-9)
    np.testing.assert_allclose(points[:, 0], start, atol=1e-12)
    d = end - start
    l = np.hypot(d[:, 0], d[:, 1])
    horizontal = np.einsum("mni,mi->mn", points[..., :2] - start[:, None, :2], d[:, :2]) / l[:, None]
    drop = start[:, None, 2] + horizontal * (d[:, 2] / l)[:, None] - points[..., 2]
    np.testing.assert_allclose(s.sag, drop.max(axis=1), rtol=1e-6, atol=1e-9)
    # A taut, nearly level cable: the parabola's sag w l² / (8 H), exact to first order in w l / H.
    st, en = CASES["horizontal"]
    flat = ElasticCatenary(W, EA).solve(st, en, np.array([0.999 * chord("horizontal")]))
    span = np.hypot(*(en - st)[:2])
    ratio = W * span / flat.horizontal_tension[0]
    assert abs(flat.sag[0] / (W * span**2 / (8 * flat.horizontal_tension[0])) - 1) < ratio**2


def test_converges_from_hanging_slack_to_taut_and_stretched():
    rng = np.random.default_rng(3)
    rope = ElasticCatenary(W, EA)
    start = rng.uniform(-20, 20, (400, 3))
    end = rng.uniform(-25, 25, (400, 3))
    end[:, 2] = rng.uniform(0.0, 50.0, 400)
    length = np.linalg.norm(end - start, axis=1)
    L0 = length * np.exp(rng.uniform(np.log(0.99), np.log(20.0), 400))
    s = rope.solve(start, end, L0)
    np.testing.assert_allclose(s.points(2)[:, -1], end, atol=1e-8)
    assert np.all(np.isfinite(s.tension_at_end)) and np.all(s.horizontal_tension > 0)


def central(f, x, h):
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e.flat[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("case", sorted(CASES))
def test_derivatives_match_central_differences(case):
    start, end = CASES[case]
    L0 = np.array([1.003 * chord(case)])
    rope = ElasticCatenary(W, EA)
    s = rope.solve(start, end, L0)
    K = central(lambda p: rope.solve(p, end, L0).force_on_start[0], start, 1e-5)
    np.testing.assert_allclose(s.stiffness[0], -K, rtol=1e-5, atol=1e-5 * np.abs(K).max())
    dL = central(lambda L: rope.solve(start, end, L).force_on_start[0], L0, 1e-6)[:, 0]
    np.testing.assert_allclose(s.d_force_d_length[0], dL, rtol=1e-5, atol=1e-5 * np.abs(dL).max())
    dT = central(lambda p: rope.solve(p, end, L0).tension_at_end, start, 1e-5)[0]
    np.testing.assert_allclose(s.d_tension_at_end_d_start[0], dT, rtol=1e-5,
                               atol=1e-5 * np.abs(dT).max())
    dTL = central(lambda L: rope.solve(start, end, L).tension_at_end, L0, 1e-6)[0, 0]
    assert abs(s.d_tension_at_end_d_length[0] / dTL - 1) < 1e-5


def test_autodiff_through_the_solve_matches_central_differences():
    g = C4Geometry()
    rope = ElasticCatenary(W, EA)
    p = np.array([15.0, 0.0, 5.0])
    end = g.anchor_points()
    L0 = 1.001 * g.cable_lengths(p)
    x = np.concatenate([p, L0])

    def forces(x):
        return rope.solve(g.attachment_points(x[:3]), end, x[3:]).force_on_start.reshape(-1)

    ad = InitializeAutoDiff(x)[:, 0]
    s = rope.solve(ad[None, :3] + g.body_points(), end, ad[3:])
    F = s.force_on_start.reshape(-1, 1)
    np.testing.assert_allclose(ExtractValue(F)[:, 0], forces(x), rtol=1e-12)
    fd = central(forces, x, 1e-5)
    np.testing.assert_allclose(ExtractGradient(F), fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())
    T = ExtractGradient(s.tension_at_end.reshape(-1, 1))
    fdT = central(lambda y: rope.solve(g.attachment_points(y[:3]), end, y[3:]).tension_at_end,
                  x, 1e-5)
    np.testing.assert_allclose(T, fdT, rtol=1e-5, atol=1e-5 * np.abs(fdT).max())


@pytest.mark.parametrize("at", ["end", "start"])
def test_inverse_gives_the_wanted_tension_on_the_taut_branch(at):
    g = C4Geometry()
    rope = ElasticCatenary(W, EA)
    start, end = g.attachment_points(np.array([15.0, 0.0, 5.0])), g.anchor_points()
    wanted = np.linspace(150.0, 3000.0, 12)
    L0 = rope.unstretched_length(start, end, wanted, at=at)
    s = rope.solve(start, end, L0)
    got = s.tension_at_end if at == "end" else s.tension_at_start
    np.testing.assert_allclose(got, wanted, rtol=2e-9)
    # the taut branch: a longer cable pulls less at the pulley
    assert np.all(s.d_tension_at_end_d_length < 0)


def test_inverse_refuses_a_tension_below_the_least_one():
    start, end = CASES["horizontal"]
    with pytest.raises(InputError, match="below the least tension"):
        ElasticCatenary(W, EA).unstretched_length(start, end, 20.0)


@pytest.mark.parametrize("kwargs, field", [
    (dict(weight_per_length=0.0, axial_stiffness=EA), "weight_per_length"),
    (dict(weight_per_length=W, axial_stiffness=-1.0), "axial_stiffness"),
    (dict(weight_per_length=float("nan"), axial_stiffness=EA), "weight_per_length"),
])
def test_bad_rope_is_one_clear_error(kwargs, field):
    with pytest.raises(InputError, match=field):
        ElasticCatenary(**kwargs)


@pytest.mark.parametrize("L0, field", [(np.array([0.0]), "unstretched_length"),
                                       (np.array([np.nan]), "unstretched_length"),
                                       (np.array([-3.0]), "unstretched_length")])
def test_bad_length_is_one_clear_error(L0, field):
    start, end = CASES["rising"]
    with pytest.raises(InputError, match=field):
        ElasticCatenary(W, EA).solve(start, end, L0)


def test_inextensible_cable_shorter_than_its_chord_is_refused():
    start, end = CASES["rising"]
    with pytest.raises(InputError, match="longer than its chord"):
        ElasticCatenary(W).solve(start, end, np.array([0.99 * chord("rising")]))


def test_a_previous_solution_warm_starts_the_next_to_the_same_answer():
    g = C4Geometry()
    rope = ElasticCatenary(W, EA)
    end = g.anchor_points()
    previous = None
    for angle in np.radians([0.0, 1.0, 2.0, 30.0]):
        p = np.array([15 * np.cos(angle), 15 * np.sin(angle), 5.0])
        start, L0 = g.attachment_points(p), 1.002 * g.cable_lengths(p)
        warm = rope.solve(start, end, L0, previous)
        cold = rope.solve(start, end, L0)
        np.testing.assert_allclose(warm.force_on_start, cold.force_on_start, atol=1e-7)
        previous = warm
