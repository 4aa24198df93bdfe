"""`c4drake print`: a small print planned, simulated in the closed loop with the nozzle's
reaction and the hose's weight, and written (joint-space files, results, report)."""

import json
from pathlib import Path

import numpy as np
import pytest

from c4drake import cli
from c4drake.printing.planning import JOINT_AXES
from test_visualizer import page_tracks

SCENARIO = Path(__file__).resolve().parent.parent / "diagrams" / "house_print.yaml"
#: One layer: an open 1 m × 0.5 m outline, a travel, a 0.5 m inner wall.
SMALL = ("G21\nG90\nM83\nG0 X-400 Y-250 Z50\nG1 X500 E1350 F15000\nG1 Y250 E750\n"
         "G1 X-500 E1500\nG1 Y-250 E750\nG0 X0 Y-220\nG1 Y220 E660\n")


@pytest.fixture(scope="module")
def printed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("print")
    path = folder / "small.gcode"
    path.write_text(SMALL)
    out = folder / "out"
    status = cli.main(["print", str(SCENARIO), str(path), "--out", str(out),
                       "--rate", "20", "--html", str(folder / "print.html"), "--no-progress"])
    return status, out


def test_the_print_is_simulated_and_written(printed):
    status, out = printed
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["files"]) == sorted(p.name for p in out.iterdir())
    assert {"trajectory.csv", "cable_lengths.csv", "joint.gcode", "result.npz", "report.json",
            "timing.json"} <= set(summary["files"])
    report = json.loads((out / "report.json").read_text())
    assert report["simulated"] and not report["partial"] and report["failure"] is None
    (layer,) = report["layers"]
    # The controller does not know the hose (200 N down) nor the nozzle's reaction (150 N up
    # while printing): the computed-torque loop holds them with e = ΔF / (m ω_n²) ≈ 1.2–4.9 mm.
    assert 1e-3 < layer["rms_nozzle_error"] <= layer["peak_nozzle_error"] < 6e-3
    assert 100.0 - 1e-6 <= layer["min_tension"] and layer["peak_tension"] <= 10_000.0 + 1e-6
    assert layer["clearance"] > 0.05 and layer["pulley_height"] == 0.0
    result = np.load(out / "result.npz")
    assert result["t"][-1] == pytest.approx(report["print_time"], abs=0.06)


def test_the_joint_space_files_agree(printed):
    _, out = printed
    table = np.genfromtxt(out / "cable_lengths.csv", delimiter=",", names=True)
    t = table["t"]
    assert np.allclose(np.diff(t)[:-1], 0.05)
    lines = [line for line in (out / "joint.gcode").read_text().splitlines()
             if line.startswith(("G1 ", "G92 "))]
    assert len(lines) == len(t)
    first = dict((w[0], float(w[1:])) for w in lines[1].split()[1:])
    for axis, name in zip(JOINT_AXES, ("1a", "1b", "2a", "2b", "3a", "3b", "4a", "4b", "5",
                                       "6", "7", "8")):
        assert first[axis] == pytest.approx(1e3 * table[f"L_{name}"][1], abs=1e-4)
    assert first["F"] == pytest.approx(60.0 / (t[1] - t[0]), rel=1e-5)
    trajectory = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    np.testing.assert_allclose(trajectory["tip_z"][trajectory["E_rate"] > 0], 0.05, atol=1e-12)


def test_the_page_shows_the_part_growing(printed):
    _, out = printed
    tracks, _ = page_tracks((out.parent / "print.html").read_text())
    beads = [t for p, t in tracks.items() if p.startswith("/c4/deposited_path/")]
    laid = sum(next(iter(bead["scale"].values()))[2] for bead in beads)
    # The outline (2.9 m, its three corners cut by the fillets: 0.08 m less) and the inner wall
    # (0.44 m), to the log period; the travel between them (0.5 m) lays nothing.
    assert 0.95 * (2.9 + 0.44) < laid < 2.9 + 0.44
    shown = sorted(min(k for k, v in bead["visible"].items() if v) for bead in beads)
    assert shown[0] < shown[-1]                      # laid one after the other: the part grows


def test_the_page_shows_the_cables_clearance(printed):
    _, out = printed
    tracks, _ = page_tracks((out.parent / "print.html").read_text())
    link = tracks["/c4/clearance"]
    assert any(link["visible"].values())
    lengths = np.array([v[2] for v in link["scale"].values()])
    report = json.loads((out / "report.json").read_text())
    # The link at the simulated poses: the planned clearance (at the desired poses) to the
    # tracking error, never less than the plan's required clearance.
    assert lengths.min() == pytest.approx(report["min_clearance"], abs=0.01)
    assert lengths.min() > 0.05
