"""The statics report (`c4drake statics`): numbers from the study and the command's files."""

import numpy as np

from c4drake.cli import main
from c4drake.paper.statics_report import circle_study, height_study
from c4drake.tensions import min_uniform_null_vector


def test_circle_study_methods(geometry):
    study = circle_study(step_deg=5.0, t_min=10.0, t_max=10_000.0, lower_tension=100.0)
    assert set(study.tensions) == {"particular", "homogeneous", "nnls", "specified_values", "qp"}
    # The homogeneous vector is the tight one: the smallest tension on the circle is t_min.
    assert abs(study.tensions["homogeneous"].min() - 10.0) < 1e-9
    qp = study.tensions["qp"]
    assert qp.min() >= 10.0 - 1e-9 and qp.max() <= 10_000.0 + 1e-9
    for method in study.tensions:
        assert study.residual[method].max() < 1e-8
    assert study.negative_cables("particular", geometry.cable_names) == ["5", "6", "7", "8"]
    assert set(study.negative_cables("specified_values", geometry.cable_names)) == set(
        geometry.cable_names[:8])


def test_height_study_matches_direct_computation(geometry):
    hs = height_study(z=np.array([46.0]), step_deg=10.0, t_min=0.0, t_max=10_000.0)
    g40 = geometry.with_lower_pulley_heights(40.0)
    direct = min_uniform_null_vector(g40, [[0.0, 0.0, 46.0]], t_min=0.0, t_max=10_000.0)
    assert abs(hs.centre_c_min[0] - direct.c_min) < 1e-9
    assert hs.circle_c_min[0] >= hs.centre_c_min[0]


def test_statics_command_writes_figures(tmp_path, capsys):
    assert main(["statics", "--out", str(tmp_path), "--step", "10"]) == 0
    out = capsys.readouterr().out
    assert "negative cables" in out and "Uniform null-space vector" in out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == sorted(["tensions_particular.png", "tensions_homogeneous.png",
                           "tensions_nnls.png", "tensions_specified_values.png",
                           "tensions_qp.png", "null_vector_vs_height.png"])
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_statics_command_bad_input_is_one_line(tmp_path, capsys):
    assert main(["statics", "--out", str(tmp_path), "--t-min", "-5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--t-min" in err[0] and "-5" in err[0]
