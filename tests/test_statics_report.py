"""The statics report (`c4drake statics`): numbers from the study and the command's files."""

import re

import numpy as np
import pytest

from c4drake.cli import main
from c4drake.commands.statics import cable_set, format_circle_report, format_height_report
from c4drake.model.tensions import METHODS, method_class
from c4drake.paper.statics_report import circle_study, height_study


def test_circle_study_methods(geometry):
    study = circle_study(step_deg=5.0, t_min=10.0, t_max=10_000.0, lower_tension=100.0)
    assert set(study.tensions) == set(METHODS)  # every registered method, the paper's among them
    assert {"particular", "homogeneous", "nnls", "specified_values", "qp"} <= set(METHODS)
    # The homogeneous vector is the tight one: the smallest tension on the circle is t_min.
    assert abs(study.tensions["homogeneous"].min() - 10.0) < 1e-9
    for method in METHODS:  # the bounded ones (the QP, the norms) keep [t_min, t_max]
        if method_class(method).enforces_bounds:
            T = study.tensions[method]
            assert T.min() >= 10.0 - 1e-9 and T.max() <= 10_000.0 + 1e-9, method
    for method in study.tensions:
        assert study.residual[method].max() < 1e-8
    # The closed form is judged on the report's [t_min, t_max]: about T_m = 5005 N it leaves
    # them below t_min at some poses of the circle.
    assert "negative" in set(study.status["closed_form"])
    assert study.negative_cables("particular", geometry.cable_names) == ["5", "6", "7", "8"]
    assert set(study.negative_cables("specified_values", geometry.cable_names)) == set(
        geometry.cable_names[:8])


def _uniform_interval(geometry, poses, w, t_min, t_max):
    """[c_min, c_max] of T = J⁺w + c (I − J⁺J) 1 within [t_min, t_max], cable by cable (pinv)."""
    lo, hi = -np.inf, np.inf
    for p in poses:
        J = geometry.jacobian(p)
        pinv = np.linalg.pinv(J)
        Tp, n = pinv @ w, (np.eye(12) - pinv @ J) @ np.ones(12)
        for t, nk in zip(Tp, n):
            for limit, below in ((t_min, True), (t_max, False)):
                bound = (limit - t) / nk
                if (nk > 0) == below:
                    lo = max(lo, bound)
                else:
                    hi = min(hi, bound)
    return lo, hi


def test_height_study_against_an_independent_computation(geometry, paper_wrench):
    z = np.array([44.0, 46.0])
    hs = height_study(z=z, step_deg=10.0, t_min=0.0, t_max=10_000.0)
    g40 = geometry.with_lower_pulley_heights(40.0)
    theta = np.deg2rad(np.arange(0.0, 360.0, 10.0))
    for k, zk in enumerate(z):
        circle = np.column_stack([15 * np.cos(theta), 15 * np.sin(theta), np.full_like(theta, zk)])
        for (c_min, c_max), poses in (((hs.centre_c_min[k], hs.centre_c_max[k]), [(0, 0, zk)]),
                                      ((hs.circle_c_min[k], hs.circle_c_max[k]), circle)):
            lo, hi = _uniform_interval(g40, np.asarray(poses, dtype=float), paper_wrench, 0.0,
                                       10_000.0)
            np.testing.assert_allclose([c_min, c_max], [lo, hi], rtol=1e-9)
    assert np.all(hs.circle_c_min >= hs.centre_c_min)
    # Section 2.2.1: about 500 N at the centre at z = 46 m (c4drake: 563 N, notebook 01's figure).
    assert 500.0 < hs.centre_c_min[1] < 600.0


def test_statics_command_writes_figures(tmp_path, capsys):
    assert main(["statics", "--out", str(tmp_path), "--step", "10"]) == 0
    out = capsys.readouterr().out
    assert "(negative)" in out and "Uniform null-space vector" in out
    assert "Tension methods compared" in out and "puncture" in out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == sorted([f"tensions_{method}.png" for method in METHODS]
                          + ["null_vector_vs_height.png"])
    assert {"tensions_particular.png", "tensions_qp.png", "tensions_min_max.png"} <= set(pngs)
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_statics_command_bad_input_is_one_line(tmp_path, capsys):
    assert main(["statics", "--out", str(tmp_path), "--t-min", "-5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--t-min" in err[0] and "-5" in err[0]


def _cells(line):
    """(start, end) of each cell: runs of text with single spaces inside, two or more between."""
    return [m.span() for m in re.finditer(r"\S+(?: \S+)*", line)]


def _assert_aligned(table):
    """Every cell of every line starts or ends where a cell of the fullest line does, in order:
    a cell that overflows its column (merging with the next, or pushing it) breaks this."""
    reference = max((_cells(line) for line in table), key=len)
    for line in table:
        k = 0
        for start, end in _cells(line):
            while k < len(reference) and start != reference[k][0] and end != reference[k][1]:
                k += 1
            assert k < len(reference), f"misaligned cell {line[start:end]!r} in\n" + "\n".join(table)
            k += 1


def _tables(text):
    """The report's tables: runs of lines of two or more cells."""
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if len(_cells(line)) >= 3:
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    return tables


@pytest.mark.parametrize("step", [10.0, 1.0])
def test_report_columns_are_aligned_and_nothing_sticks_out(step):
    circle = circle_study(step_deg=step)
    text = format_circle_report(circle)
    tables = _tables(text)
    assert [len(t) for t in tables] == [1 + 2 * len(circle.tensions), 1 + len(circle.tensions)]
    for table in tables:
        _assert_aligned(table)
    widest = max(len(line) for table in tables for line in table)
    assert all(len(line) <= widest for line in text.splitlines())
    heights = format_height_report(height_study(z=np.array([41.0, 46.0, 49.5]), step_deg=10.0))
    (table,) = _tables(heights)
    _assert_aligned(table)


def test_cable_sets_are_named_compactly(geometry):
    names = geometry.cable_names
    assert cable_set([], names) == "none"
    assert cable_set(names, names) == "all"
    assert cable_set(names[:8], names) == "upper" and cable_set(names[8:], names) == "lower"
    assert cable_set(["1a", "5"], names) == "t1a t5"


def test_a_closed_pipe_ends_the_command_quietly(tmp_path):
    """`c4drake statics | head -1`: the reader goes away; no BrokenPipeError traceback, the
    status a shell gives a process ended by SIGPIPE (141)."""
    import subprocess
    import sys

    command = [sys.executable, "-m", "c4drake.cli", "statics", "--out", str(tmp_path / "s")]
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    run.stdout.readline()
    run.stdout.close()
    stderr = run.stderr.read().decode()
    assert run.wait(timeout=120) == 141 and "Traceback" not in stderr, stderr
