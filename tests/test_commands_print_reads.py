"""Issue 29, item 4: `print` says what it read — a warning naming the lines where absolute E
decreases on moves of printing length, each move in the layer of its own height, printing and
travel reported apart."""

import json
from pathlib import Path

import pytest

from c4drake import cli
from c4drake.printing.gcode import parse_gcode
from c4drake.printing.planning import split_segments

SCENARIO = Path(__file__).resolve().parent.parent / "diagrams" / "house_print.yaml"
#: Two layers under G90 with E as per-move amounts (no M83): E goes 1500, 300, 1200, 80, …, so
#: the corner arcs (lines 5, 7, 9, 13) read as retractions; layer 1 ends on such an arc at its
#: own height, and the print ends with a lift to Z = 1 m.
TWO_LAYERS = """G21
G90
G0 X-500 Y-400 Z50
G1 X500 E1500 F15000
G3 X600 Y-300 I0 J100 E300
G1 Y300 E1200
G3 X500 Y400 I-100 J0 E80
G1 X-500 E1580
G3 X-600 Y300 I0 J-100 E200
G0 Z100
G0 X-500 Y-400
G1 X500 E1700
G3 X600 Y-300 I0 J100 E400
G1 Y300 E1000
G0 Z1000
"""


def test_decreasing_absolute_e_is_named_by_line():
    toolpath = parse_gcode(TWO_LAYERS, "two.gcode")
    assert [m.line for m in toolpath.e_decreases()] == [5, 7, 9, 13]
    text = toolpath.e_warning()
    assert text.startswith("two.gcode: E decreases on 4 moves of printing length (lines 5, 7, "
                           "9, 13;")
    assert text.endswith("retractions while moving; for per-move amounts use M83")
    # The same amounts under M83 are what the user meant: no warning, and every move prints.
    relative = parse_gcode(TWO_LAYERS.replace("G90\n", "G90\nM83\n").replace("E300", "E-300")
                           .replace("E80", "E-80").replace("E200", "E-200")
                           .replace("E400", "E-400"), "two.gcode")
    assert relative.e_decreases() == [] and relative.e_warning() == ""


def test_retractions_in_place_do_not_warn():
    text = ("G21\nG90\nG0 X0 Y0 Z50\nG1 X1000 E1000 F15000\nG1 E995\nG0 X0 Y500\n"
            "G1 E1000\nG1 X1000 E2000\n")
    assert parse_gcode(text).e_decreases() == []


def test_every_move_is_in_the_layer_of_its_own_height():
    segments = split_segments(parse_gcode(TWO_LAYERS, "two.gcode"))
    assert [round(z, 9) for z, _ in segments] == [0.05, 0.1]
    for z, moves in segments:
        for m in moves:
            if abs(m.start[2] - m.end[2]) < 1e-12 and m.start[2] in (0.05, 0.1):
                assert m.start[2] == pytest.approx(z, abs=1e-12), m.line
    # The arc that ends layer 1 (line 9, not printed) stays in layer 1; the lift to layer 2 and
    # the travel at its height lead layer 2; the final lift (line 15) ends the last layer.
    assert [m.line for m in segments[0][1]] == [4, 5, 6, 7, 8, 9]
    assert [m.line for m in segments[1][1]] == [10, 11, 12, 13, 14, 15]


@pytest.fixture(scope="module")
def printed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two")
    path = folder / "two.gcode"
    path.write_text(TWO_LAYERS)
    out = folder / "out"
    return cli.main(["print", str(SCENARIO), str(path), "--out", str(out), "--rate", "5",
                     "--no-progress"]), out


def test_the_print_warns_and_reports_printing_and_travel_apart(printed, capsys):
    status, out = printed
    assert status == 0
    report = json.loads((out / "report.json").read_text())
    assert report["e_decreases_lines"] == [5, 7, 9, 13]
    assert report["warnings"] and "use M83" in report["warnings"][0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["warnings"] == report["warnings"]
    assert summary["units"]["peak_tension_travel"] == "N"
    for row in report["layers"]:
        # The segment's time is its printing plus its travel (the arcs that do not print
        # counted as travel), to the time-scaling's round-off.
        assert row["printing_time"] + row["travel_time"] == pytest.approx(row["print_time"],
                                                                          rel=1e-9)
        assert row["travel_time"] > 0.0 and row["printing_time"] > 0.0
        assert row["peak_tension"] == pytest.approx(max(row["peak_tension_printing"],
                                                        row["peak_tension_travel"]))
    # The final lift's tension is travel, not printing: layer 2's printing peak is below it.
    last = report["layers"][-1]
    assert last["peak_tension_printing"] < last["peak_tension_travel"]
    assert report["printing_time"] + report["travel_time"] == pytest.approx(
        report["print_time"], rel=1e-9)
