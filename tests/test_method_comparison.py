"""The comparison of the tension methods (`compare_methods`, `c4drake statics`): its counts
against independent computations (numpy, scipy's HiGHS), its smoothness figures against the
tensions it returns, and the jumps it finds where they are known to be."""

import numpy as np
import pytest

from c4drake.commands.statics import format_method_comparison
from c4drake.model.geometry import C4Geometry
from c4drake.model.tensions import METHODS
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.paper.statics_report import (circle_poses, compare_methods, method_variants,
                                          random_poses)

optimize = pytest.importorskip("scipy.optimize")

W = required_wrench(PAPER_MASS)
GEOMETRY = C4Geometry()


@pytest.fixture(scope="module")
def comparison():
    return compare_methods(step_deg=10.0, num_random=20)


def _highs_feasible(J, t_min=10.0, t_max=10_000.0):
    return optimize.linprog(np.zeros(J.shape[1]), A_eq=J, b_eq=W,
                            bounds=[(t_min, t_max)] * J.shape[1], method="highs").status == 0


def _ok(J, T, t_min=10.0, t_max=10_000.0):
    return (np.linalg.norm(J @ T - W) <= 1e-6 and T.min() >= t_min - 1e-9 * t_max
            and T.max() <= t_max + 1e-9 * t_max)


def test_every_method_has_a_row(comparison):
    labels = [r.label for r in comparison.rows]
    expected = [n for n in METHODS if n != "p_norm"]
    assert set(labels) == set(expected) | {"p_norm (p = 1)", "p_norm (p = 2)", "p_norm (p = 4)"}
    assert len(labels) == len(METHODS) + 2
    assert labels == [label for label, _ in method_variants(null_vector=100.0)]


def test_counts_against_highs_and_the_tensions(comparison):
    """The feasibility references equal HiGHS's verdicts (circle, random poses, each lost
    cable); each circle count is that of the tensions returned, judged here; a method that
    enforces its bounds succeeds exactly where tensions exist (36/36 on the circle, 20/20 at
    random, 36 and 34 of 36 with t1a or t5 lost)."""
    _, P = circle_poses(step_deg=10.0)
    Js = GEOMETRY.jacobians(P)
    Jr = GEOMETRY.jacobians(random_poses(GEOMETRY, 20))
    assert comparison.feasible_circle == sum(_highs_feasible(J) for J in Js) == 36
    assert comparison.feasible_random == sum(_highs_feasible(J) for J in Jr) == 20
    for name, k in (("1a", 0), ("5", 8)):
        reduced = np.delete(Js, k, axis=2)
        assert comparison.feasible_loss[name] == sum(_highs_feasible(J) for J in reduced)
    assert comparison.feasible_loss == {"1a": 36, "5": 34}
    for row in comparison.rows:
        T = comparison.tensions[row.label]
        ok = [_ok(J, t) for J, t in zip(Js, T)]
        assert row.circle_ok == sum(ok), row.label
        if any(ok):
            assert row.peak == pytest.approx(T[ok].max(), rel=1e-12)
        else:
            assert np.isnan(row.peak)
    for label in ("qp", "min_max", "max_margin", "p_norm (p = 1)", "p_norm (p = 4)",
                  "analytic_centre", "dykstra"):
        row = comparison.row(label)
        assert (row.circle_ok, row.random_ok, row.cable_loss) == (36, 20, {"1a": 36, "5": 34})


def test_smoothness_figures(comparison):
    """The largest change per degree is that of the circle tensions (wrapping from 350° to 0°);
    the QP, the 2-norm and the analytic centre are continuous; NNLS jumps (its vertex
    switching, the paper's non-smoothness: `test_the_nnls_jump_is_a_change_of_vertex`) and the
    puncture method jumps by about 7 kN where the closed form leaves [10, 10 000] N, the closed
    form being inside on one side of that angle and not on the other; the min-peak LP has the
    lowest peak (206.4 N), the closed-form family the highest (7382.0 N, about T_m = 5005 N)."""
    for row in comparison.rows:
        T = comparison.tensions[row.label]
        steps = np.abs(np.diff(np.vstack([T, T[:1]]), axis=0)).max()
        assert row.rate == pytest.approx(steps / 10.0, rel=1e-12)
        assert row.continuous == (row.jump <= 1e-3)
    for label in ("qp", "p_norm (p = 2)", "analytic_centre", "closed_form", "dykstra"):
        assert comparison.row(label).continuous, label
    nnls, puncture = comparison.row("nnls"), comparison.row("puncture")
    assert not nnls.continuous
    assert not puncture.continuous and 6000.0 < puncture.jump < 8000.0
    closed_form = dict(method_variants())["closed_form"]
    inside = []
    for delta in (-1e-6, 1e-6):
        th = np.deg2rad(puncture.jump_angle + delta)
        J = GEOMETRY.jacobian(np.array([15 * np.cos(th), 15 * np.sin(th), 5.0]), np.eye(3))
        inside.append(closed_form.solve(J, W).ok)
    assert sorted(inside) == [False, True]
    peaks = {r.label: r.peak for r in comparison.rows if np.isfinite(r.peak)}
    assert min(peaks, key=peaks.get) == "min_max" and peaks["min_max"] == pytest.approx(206.4,
                                                                                        abs=0.1)
    assert peaks["closed_form"] == pytest.approx(7382.0, abs=0.1) == peaks["dykstra"]
    assert all(r.time > 0 for r in comparison.rows)


def test_the_nnls_jump_is_a_change_of_vertex(comparison):
    """NNLS's largest jump is a change of vertex, whatever the rounding: ±1e-7° either side of
    `jump_angle` NNLS loads two different sets of at most six cables (vertices: J has rank 6),
    each balancing w to 1e-6 N, and the jump is the largest difference of their tensions to
    1e-3 N (the tensions change by less than 1e-4 N over 2e-7° at `rate` ≈ 47 N/deg). It lies
    on a mirror plane of the robot (θ a multiple of 90°, to 1e-6°), where the gradients of
    mirror-image cables cross and Lawson–Hanson's choice between them flips. Its size is a
    cable's share of the weight: more than W/6 (six loaded cables carry W = 1000 N) and at
    most the largest NNLS tension on the circle (T ≥ 0). Measured: 452.5 N at 90°, 180°, 270°
    and 360° alike."""
    nnls = comparison.row("nnls")
    method = dict(method_variants())["nnls"]
    sides = []
    for delta in (-1e-7, 1e-7):
        th = np.deg2rad(nnls.jump_angle + delta)
        J = GEOMETRY.jacobian(np.array([15 * np.cos(th), 15 * np.sin(th), 5.0]), np.eye(3))
        T = method.solve(J, W).tensions
        assert np.linalg.norm(J @ T - W) < 1e-6 and np.count_nonzero(T) <= 6
        sides.append(T)
    before, after = sides
    assert not np.array_equal(before > 0.0, after > 0.0)
    assert nnls.jump == pytest.approx(np.abs(after - before).max(), abs=1e-3)
    assert abs((nnls.jump_angle + 45.0) % 90.0 - 45.0) < 1e-6
    assert W[2] / 6 < nnls.jump <= comparison.tensions["nnls"].max()


def test_the_table_has_a_line_per_method(comparison):
    text = format_method_comparison(comparison)
    lines = text.splitlines()
    for row in comparison.rows:
        line = next(l for l in lines if l.split("  ")[1:2] == [row.label]
                    or l.strip().startswith(row.label + " "))
        assert f"{row.circle_ok}/36" in line and f"{row.random_ok}/20" in line
    assert "no (at " in text and "lost t5" in text
    assert max(len(l) for l in lines) <= 120


@pytest.mark.parametrize("args, field", [(["--random-poses", "-1"], "--random-poses = -1"),
                                         (["--t-max", "inf"], "--t-max = inf")])
def test_statics_command_rejects_bad_comparison_input(tmp_path, capsys, args, field):
    from c4drake.cli import main

    assert main(["statics", "--out", str(tmp_path / "s"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]
    assert not (tmp_path / "s").exists() or not list((tmp_path / "s").iterdir())
