"""Wrench-feasible workspace: LP verdicts against certificates, facet enumeration and symmetry."""

import argparse
import itertools
import json

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model import feasibility as fe
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.studies import workspace as ws

SUBSETS = np.array(list(itertools.combinations(range(12), 5)))


def support(c, lo, hi):
    """Σ_k max(c_k lo, c_k hi) for c (…, m), written out case by case (inf when hi = ∞, c_k > 0)."""
    c = np.asarray(c, dtype=float)
    with np.errstate(invalid="ignore"):
        upper = np.where(c > 0, c * hi, 0.0)
    return (upper + np.where(c < 0, c * lo, 0.0)).sum(axis=-1)


def facet_normals_by_svd(J):
    """Unit normals ±n of every 5 independent columns of J, from the SVD (not from minors)."""
    U, S, _ = np.linalg.svd(np.swapaxes(J[:, SUBSETS], 0, 1), full_matrices=True)
    n = U[S[:, -1] > 1e-8, :, 5]
    return np.vstack([n, -n])


def facet_check(J, w, lo, hi, cap):
    """(max facet violation, margin s* from the facet formula) for {J T = w, lo ≤ T ≤ hi}.

    w is feasible iff nᵀw ≤ h(Jᵀn) on every facet; the Phase-I margin is
    s* = min over facets of (h(Jᵀn) − nᵀw)/‖Jᵀn‖₁ (the dual LP attains its optimum on a facet ray).
    """
    n = facet_normals_by_svd(J)
    c = n @ J
    c[np.abs(c) < 1e-9] = 0.0
    gap = support(c, lo, hi) - n @ w
    return float(np.max(-gap)), min(cap, float(np.min(gap / np.abs(c).sum(axis=1))))


def random_poses(rng, n):
    """Positions anywhere in the reachable box, four independent pulley heights, mixed limits."""
    p = np.column_stack([rng.uniform(-24, 24, n), rng.uniform(-24, 24, n),
                         rng.uniform(0.5, 49.5, n)])
    h = rng.uniform(0.0, 50.0, (n, 4))
    t_max = rng.choice([10_000.0, 3_000.0, np.inf], n)
    t_min = rng.choice([0.0, 50.0], n)
    return p, h, t_min, t_max


def test_verdicts_are_backed_by_tensions_or_certificates_and_agree_with_facets(rng, geometry):
    w = required_wrench(PAPER_MASS, (0.1, -0.2, 0.3))
    counts = {True: 0, False: 0}
    for p, h, lo, hi in zip(*random_poses(rng, 200)):
        g = geometry.with_lower_pulley_heights(h)
        r = fe.wrench_feasible(g, p, w, lo, hi)
        J = g.jacobian(p)
        violation, s_facets = facet_check(J, w, lo, hi, fe.DEFAULT_MARGIN_CAP)
        counts[r.feasible] += 1
        assert r.feasible == (violation <= 0.0), (p, h, lo, hi, violation)
        assert r.tension_margin == pytest.approx(s_facets, rel=1e-6, abs=1e-6)
        if r.feasible:
            T = r.tensions
            assert np.max(np.abs(J @ T - w)) < 1e-6
            assert r.residual < 1e-6
            assert np.all(T >= lo + r.tension_margin - 1e-9)
            assert np.all(T <= hi - r.tension_margin + 1e-9)
            assert r.certificate is None
        else:
            y = r.certificate
            assert r.tensions is None
            assert np.abs(J.T @ y).sum() == pytest.approx(1.0, rel=1e-9)
            c = J.T @ y
            if np.isinf(hi):   # yᵀJ_k ≤ 0 for every cable, to round-off
                assert c.max() <= 1e-12
                c[c > 0] = 0.0
            gap = y @ w - support(c, lo, hi)   # yᵀJT ≤ h(Jᵀy) < yᵀw for every T in the box
            assert gap > 0.0
            assert gap == pytest.approx(-r.tension_margin, rel=1e-6, abs=1e-9)
            assert r.capacity_margin < 0.0
    assert counts[True] >= 40 and counts[False] >= 20, counts


def _largest_scale(g, p, w, direction, lo=0.0, hi=10_000.0, rel=1e-7):
    """Largest α with w − α·direction still feasible, by bisection on the LP verdict."""
    def feasible(a):
        return ws.tension_margins(g, [p], w - a * direction, lo, hi)[0] >= 0.0

    top = 1.0
    while feasible(top):
        top *= 2.0
    bottom = 0.0
    while top - bottom > rel * top:
        mid = 0.5 * (top + bottom)
        bottom, top = (mid, top) if feasible(mid) else (bottom, mid)
    return bottom


@pytest.mark.parametrize("p, h", [((0.0, 0.0, 46.0), 40.0), ((15.0, 4.0, 5.0), 3.0),
                                  ((-20.0, 12.0, 30.0), 20.0)])
def test_force_capacity_margin_is_the_smallest_escaping_force(rng, geometry, paper_wrench, p, h):
    g = geometry.with_lower_pulley_heights(h)
    r = fe.wrench_feasible(g, p, paper_wrench)
    assert r.feasible and r.capacity_margin > 0
    J = g.jacobian(np.array(p))
    n = facet_normals_by_svd(J)
    c = n @ J
    c[np.abs(c) < 1e-9] = 0.0
    ratio = (support(c, 0.0, 10_000.0) - n @ paper_wrench) / np.linalg.norm(n[:, :3], axis=1)
    worst = n[np.argmin(ratio), :3]
    d = np.concatenate([-worst / np.linalg.norm(worst), np.zeros(3)])   # disturbance force F_R
    assert _largest_scale(g, p, paper_wrench, d) == pytest.approx(r.capacity_margin, rel=1e-5)
    for u in rng.normal(size=(15, 3)):
        d = np.concatenate([u / np.linalg.norm(u), np.zeros(3)])
        assert _largest_scale(g, p, paper_wrench, d) >= r.capacity_margin * (1 - 1e-6)


def test_capacity_margin_for_a_wrench_set(geometry, paper_wrench):
    g = geometry.with_lower_pulley_heights(3.0)
    p = (8.0, -5.0, 12.0)
    gusts = np.array([[300, 0, 0, 0, 0, 0], [-300, 0, 0, 0, 0, 0], [0, 0, -200, 0, 0, 0],
                      [0, 0, 0, 0, 0, 150.0], [100, 100, 0, 50, 0, 0]])
    lam = fe.wrench_feasible(g, p, paper_wrench, disturbances=gusts).capacity_margin
    by_bisection = min(_largest_scale(g, p, paper_wrench, d) for d in gusts)
    assert lam > 0
    assert lam == pytest.approx(by_bisection, rel=1e-5)


def test_negative_capacity_margin_bounds_the_force_needed(rng, geometry, paper_wrench):
    g = geometry.with_lower_pulley_heights(40.0)
    p = (23.0, 21.0, 3.0)
    r = fe.wrench_feasible(g, p, paper_wrench)
    assert not r.feasible and r.capacity_margin < 0
    for u in rng.normal(size=(20, 3)):
        f = 0.99 * -r.capacity_margin * u / np.linalg.norm(u)
        w = paper_wrench - np.concatenate([f, np.zeros(3)])
        assert ws.tension_margins(g, [p], w)[0] < 0


def _centre_limit(t_max, a=50.0, H=50.0, s=1.0, weight=1000.0):
    """The centre's height limit with the lower pulleys below the end-effector's top.

    By the robot's D4 symmetry a feasible pose has a symmetric solution; the lower cables then only
    add downward pull, so the best has them slack and each upper cable carrying weight / (8 sin α).
    The limit is 8 t_max sin α(z) = weight. Upper cables run horizontally from the bottom vertex
    P + (s/2)(d + u) to the pulley C − (b/2)(d − u): a/√2 − (b + s)/2 = a/√2 − 1 m for b = s = 1 m,
    and vertically H − z + s/2.
    """
    run = a / np.sqrt(2) - 1.0
    sin_a = weight / (8 * t_max)
    return H + 0.5 * s - run * sin_a / np.sqrt(1 - sin_a**2)


def test_height_limit_at_the_centre_to_a_millimetre_and_monotone_in_t_max(geometry, paper_wrench):
    g = geometry.with_lower_pulley_heights(40.0)
    t_maxes = [450.0, 500.0, 700.0, 1000.0, 2000.0, 5000.0, 10_000.0, np.inf]
    limits = [ws.height_limit(g, (0.0, 0.0), paper_wrench, 0.0, t, tol=1e-3) for t in t_maxes]
    highest = np.array([lim.highest for lim in limits])
    for t, lim in zip(t_maxes[:5], limits):
        z_star = _centre_limit(t)
        assert 40.0 < z_star < 49.5
        assert z_star - 1e-3 <= lim.highest <= z_star + 1e-9
        assert ws.tension_margins(g, [(0, 0, lim.highest)], paper_wrench, 0.0, t)[0] >= 0
        assert ws.tension_margins(g, [(0, 0, lim.highest + 1e-3)], paper_wrench, 0.0, t)[0] < 0
    assert np.all(np.diff(highest) >= 0)
    # Paper case: with 10 kN and without a limit the whole height is feasible at the centre.
    assert highest[-2] == highest[-1] == 49.5
    assert all(lim.lowest == 0.5 and len(lim.intervals) == 1 for lim in limits)


def test_map_50_by_50_is_symmetric_and_matches_pointwise_lp(rng, geometry, paper_wrench):
    grid = ws.horizontal_grid(geometry, 5.0, n=50)
    wmap = ws.feasible_map(geometry, grid, pulley_heights=[40.0], wrench=paper_wrench)
    s = wmap.tension_margin[0]
    assert s.shape == (50, 50)
    assert 0.2 < wmap.feasible_fraction()[0] < 0.95          # both kinds of cells present
    # D4 symmetry of the robot: mirror x → −x and swap x ↔ y.
    np.testing.assert_allclose(s, s[:, ::-1], atol=1e-6)
    np.testing.assert_allclose(s, s.T, atol=1e-6)
    g40 = geometry.with_lower_pulley_heights(40.0)
    for i, j in rng.integers(0, 50, (15, 2)):
        p = grid.positions[i, j]
        assert p[0] == grid.u[j] and p[1] == grid.v[i] and p[2] == 5.0
        r = fe.wrench_feasible(g40, p, paper_wrench)
        assert r.feasible == wmap.feasible[0, i, j]
        assert r.tension_margin == pytest.approx(s[i, j], abs=1e-6)


def test_vertical_map_per_pulley_height_with_capacity(geometry, paper_wrench):
    grid = ws.vertical_grid(geometry, n=6, azimuth_deg=30.0)
    P = grid.positions
    np.testing.assert_allclose(P[..., 1], np.tan(np.deg2rad(30.0)) * P[..., 0], atol=1e-12)
    wmap = ws.feasible_map(geometry, grid, pulley_heights=[3.0, [3.0, 10.0, 20.0, 40.0]],
                           wrench=paper_wrench, capacity=True)
    assert wmap.tension_margin.shape == wmap.capacity_margin.shape == (2, 6, 6)
    np.testing.assert_array_equal(wmap.capacity_margin >= 0, wmap.feasible)
    g = geometry.with_lower_pulley_heights([3.0, 10.0, 20.0, 40.0])
    r = fe.wrench_feasible(g, P[2, 4], paper_wrench)
    assert r.capacity_margin == pytest.approx(wmap.capacity_margin[1, 2, 4], rel=1e-12)


def test_uniform_null_vector_study_is_eq_6_with_the_smallest_c(geometry, paper_wrench):
    g = geometry.with_lower_pulley_heights(40.0)
    th = np.deg2rad(np.arange(0.0, 360.0, 10.0))
    circle = np.column_stack([15 * np.cos(th), 15 * np.sin(th)])
    study = ws.uniform_null_vector_study(g, [41.0, 46.0, 49.5], [[(0.0, 0.0)], circle],
                                         paper_wrench, 0.0, 10_000.0)
    for path, c_min, c_max in zip([[(0.0, 0.0)], circle], study.c_min, study.c_max):
        for z, lo, hi in zip(study.z, c_min, c_max):
            T = []
            for x, y in path:
                J = g.jacobian(np.array([x, y, z]))
                Jp = np.linalg.pinv(J)
                T.append(Jp @ paper_wrench + lo * (np.eye(12) - Jp @ J) @ np.ones(12))
            T = np.array(T)
            assert T.min() == pytest.approx(0.0, abs=1e-6)     # c_min makes the slackest cable 0
            assert T.max() <= 10_000.0 + 1e-6 and lo < hi
    assert study.exists.all()
    assert np.all(np.diff(study.c_min, axis=1) > 0)            # more null vector needed higher up


def test_pulley_height_range_keeps_the_outline_feasible(geometry, paper_wrench):
    th = np.deg2rad(np.arange(0.0, 360.0, 15.0))
    outline = np.column_stack([15 * np.cos(th), 15 * np.sin(th)])
    z, margin = 5.0, 100.0
    r = ws.pulley_height_range(geometry, outline, z, margin, wrench=paper_wrench)
    assert r.intervals and r.intervals[0][0] == 0.0
    pts = np.column_stack([outline, np.full(len(outline), z)])

    def worst(h):
        return ws.tension_margins(geometry.with_lower_pulley_heights(h), pts, paper_wrench).min()

    for lo, hi in r.intervals:
        for h in np.linspace(lo, hi, 5):
            assert worst(h) >= margin
        if hi < geometry.frame_height:
            assert worst(hi + 2e-3) < margin
    np.testing.assert_allclose(r.worst_margin, [worst(h) for h in r.heights], rtol=1e-9)


def test_pulley_height_range_with_capacity_margin(geometry, paper_wrench):
    outline = [(15.0, 0.0, 20.0), (0.0, 15.0, 20.0), (-10.6, -10.6, 20.0)]
    r = ws.pulley_height_range(geometry, outline, None, 300.0, "capacity", paper_wrench,
                               step=2.0, tol=1e-2)
    assert r.intervals
    for lo, hi in r.intervals:
        for h in (lo, 0.5 * (lo + hi), hi):
            g = geometry.with_lower_pulley_heights(h)
            assert min(fe.wrench_feasible(g, p, paper_wrench).capacity_margin
                       for p in outline) >= 300.0
        for h in (lo - 2e-2, hi + 2e-2):
            if 0.0 <= h <= geometry.frame_height:
                g = geometry.with_lower_pulley_heights(h)
                assert min(fe.wrench_feasible(g, p, paper_wrench).capacity_margin
                           for p in outline) < 300.0


@pytest.mark.parametrize("call, field", [
    (lambda g: fe.wrench_feasible(g, (0, 0, 10), t_min=100.0, t_max=50.0), "t_max"),
    (lambda g: fe.wrench_feasible(g, (0, 0, 10), t_min=-1.0), "t_min"),
    (lambda g: fe.wrench_feasible(g, (0, 0, 10), wrench=[1, 2, 3]), "wrench"),
    (lambda g: fe.wrench_feasible(g, (30, 0, 10)), "position"),
    (lambda g: fe.wrench_feasible(g, (0, 0, np.nan)), "position"),
    (lambda g: fe.wrench_feasible(g, (0, 0, 10), disturbances=[[0] * 6]), "disturbances"),
    (lambda g: ws.horizontal_grid(g, 10.0, n=1), "n"),
    (lambda g: ws.feasible_map(g, np.zeros((2, 2, 3))), "grid"),
    (lambda g: ws.feasible_map(g, ws.horizontal_grid(g, 10.0, 3), [60.0]), "lower_pulley_heights"),
    (lambda g: ws.height_limit(g, (0, 0, 1)), "xy"),
    (lambda g: ws.pulley_height_range(g, [(0, 0)], 5.0, kind="stiffness"), "kind"),
    (lambda g: ws.pulley_height_range(g, [(0, 0)], None), "outline"),
])
def test_bad_input_is_one_clear_error(geometry, call, field):
    with pytest.raises(InputError, match=field):
        call(geometry)


def test_write_report_and_command(tmp_path, geometry, paper_wrench, capsys):
    from c4drake.commands import workspace as command

    th = np.linspace(0.0, 2 * np.pi, 9)
    outline = np.column_stack([15 * np.cos(th), 15 * np.sin(th), np.full_like(th, 5.0)])
    summary = command.write_report(geometry, paper_wrench, 0.0, 10_000.0, tmp_path, outline, n=6,
                                   z_slices=[5.0], azimuths=[0.0], pulley_heights=[3.0, 40.0],
                                   xy_points=[(0.0, 0.0)])
    for name in summary["files"]:
        head = open(tmp_path / name, "rb").read(8)
        assert head == b"\x89PNG\r\n\x1a\n" or name.endswith(".json")
    saved = json.loads((tmp_path / "workspace.json").read_text())
    # Against an independent LP (scipy's HiGHS): is there 0 ≤ T ≤ 10 kN with J T = w?
    from scipy.optimize import linprog

    points = ws.horizontal_grid(geometry, 5.0, 6).positions.reshape(-1, 3)
    fractions = []
    for h in (3.0, 40.0):
        g = geometry.with_lower_pulley_heights(h)
        feasible = [linprog(np.zeros(12), A_eq=g.jacobian(p), b_eq=paper_wrench,
                            bounds=[(0.0, 10_000.0)] * 12, method="highs").status == 0
                    for p in points]
        fractions.append(np.mean(feasible))
    assert 0.0 < fractions[1] < 1.0                 # h = 40 m: feasible and infeasible points
    np.testing.assert_allclose(saved["maps"][0]["feasible_fraction"], fractions, atol=1e-12)
    assert saved["height_limits"][1]["t_max"] is None          # the t_max = ∞ companion

    # The command on a scenario file: the paper's circle (z = 5 m) with the pulleys at 40 m.
    path = tmp_path / "scenario.yaml"
    path.write_text("geometry:\n  lower_pulley_heights: [40.0, 40.0, 40.0, 40.0]\n"
                    "allocator:\n  t_max: 10000.0\n")
    out = tmp_path / "cli"
    args = [str(path), "--out", str(out), "--n", "4", "--z", "46", "--azimuth", "45",
            "--heights", "40", "--xy", "0,0", "--outline-samples", "7"]
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    assert command.run(parser.parse_args(args)) == 0
    printed = capsys.readouterr().out
    assert "highest feasible z at (0.0, 0.0)" in printed
    assert json.loads((out / "workspace.json").read_text())["pulley_height_range"]["intervals"]
