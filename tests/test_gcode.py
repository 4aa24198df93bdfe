"""The G-code reader: the shipped toolpaths recomputed independently, round trips, the modal
words, and bad lines rejected with their line number (exit status 2 from the command line)."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from c4drake import cli
from c4drake.errors import InputError
from c4drake.printing.gcode import format_gcode, parse_gcode, read_gcode

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
SHIPPED = ["house.gcode", "paper_circle.gcode"]


def independent_totals(text):
    """Path and extrusion length of a G21/G90/M83 file of G0/G1 lines and G2/G3 arcs by I J,
    read with nothing from c4drake: (path length m, E m)."""
    position = np.zeros(3)
    path = extrusion = 0.0
    for line in text.splitlines():
        code = line.split(";")[0].strip()
        if not code or code.split()[0] in ("G21", "G90", "M83"):
            continue
        words = dict((w[0], float(w[1:])) for w in code.split()[1:])
        target = position.copy()
        for i, axis in enumerate("XYZ"):
            if axis in words:
                target[i] = words[axis] / 1000.0
        if code.startswith(("G2 ", "G3 ")):
            centre = position[:2] + np.array([words.get("I", 0.0), words.get("J", 0.0)]) / 1e3
            radius = np.linalg.norm(position[:2] - centre)
            a0 = math.atan2(*(position[:2] - centre)[::-1])
            a1 = math.atan2(*(target[:2] - centre)[::-1])
            turn = (a1 - a0) % (2 * math.pi) if code.startswith("G3") else (a0 - a1) % (
                2 * math.pi)
            turn = turn or 2 * math.pi
            path += math.hypot(radius * turn, target[2] - position[2])
        else:
            path += float(np.linalg.norm(target - position))
        extrusion += words.get("E", 0.0) / 1000.0
        position = target
    return path, extrusion


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_toolpaths_recomputed_independently(name):
    text = (DIAGRAMS / name).read_text()
    toolpath = read_gcode(DIAGRAMS / name)
    path, extrusion = independent_totals(text)
    assert toolpath.path_length() == pytest.approx(path, abs=1e-9)
    assert toolpath.extrusion_length() == pytest.approx(extrusion, abs=1e-9)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_toolpaths_round_trip(name):
    toolpath = read_gcode(DIAGRAMS / name)
    again = parse_gcode(format_gcode(toolpath))
    assert len(again.moves) == len(toolpath.moves)
    for a, b in zip(toolpath.moves, again.moves):
        assert (a.kind, a.rapid) == (b.kind, b.rapid)
        np.testing.assert_allclose(a.start, b.start, atol=1e-9)
        np.testing.assert_allclose(a.end, b.end, atol=1e-9)
        assert a.extrusion == pytest.approx(b.extrusion, abs=1e-9)
        assert a.sweep == pytest.approx(b.sweep, abs=1e-9)
        assert (a.feed is None) == (b.feed is None)
        if a.feed is not None:
            assert a.feed == pytest.approx(b.feed, rel=1e-12)
    assert again.path_length() == pytest.approx(toolpath.path_length(), abs=1e-9)
    assert again.extrusion_length() == pytest.approx(toolpath.extrusion_length(), abs=1e-9)


def test_house_has_a_door_an_inner_wall_and_four_layers():
    toolpath = read_gcode(DIAGRAMS / "house.gcode")
    prints = [m for m in toolpath.moves if m.prints]
    assert sorted({round(m.start[2], 6) for m in prints}) == [0.05, 0.1, 0.15, 0.2]
    front = [m for m in prints if m.start[1] == m.end[1] == -3.0]
    covered = sum(m.length for m in front) / 4
    assert covered == pytest.approx(8.0 - 1.0)          # 1 m door in the 8 m front wall
    assert sum(m.start[0] == m.end[0] == 1.0 for m in prints) == 4   # the inner wall


def test_modal_words_units_and_relative_moves():
    toolpath = parse_gcode("\n".join([
        "G20 (inches) ; a comment",
        "G91",
        "G1 X1 E0.5 F60",          # relative, 1 in at 60 in/min
        "Y1 E0.5",                 # modal G1
        "G90 M82",
        "G92 E0",
        "G1 X0 Y0 E2",             # absolute E: 2 in more
        "G21",
        "N10 G3 X0 Y0 I10 J0 E5",  # full circle, r = 10 mm
        "G2 X20 Y0 R10 E1",        # half circle clockwise through (10, 10)
    ]), "modal.gcode")
    m = toolpath.moves
    inch = 0.0254
    np.testing.assert_allclose(m[0].end, [inch, 0, 0])
    np.testing.assert_allclose(m[1].end, [inch, inch, 0])
    assert m[0].feed == pytest.approx(inch)               # 60 in/min = 1 in/s
    assert m[2].extrusion == pytest.approx(2 * inch)
    assert m[3].sweep == pytest.approx(2 * math.pi)
    assert m[3].length == pytest.approx(2 * math.pi * 0.01)
    assert m[3].extrusion == pytest.approx(0.005 - 2 * inch - 0.0)
    assert m[4].sweep == pytest.approx(-math.pi)
    np.testing.assert_allclose(m[4].centre, [0.01, 0.0], atol=1e-15)
    assert [x.line for x in m] == [3, 4, 7, 9, 10]


@pytest.mark.parametrize("text, line, what", [
    ("G21\nG1 X1 F100\nG28\n", 3, "G28: not supported"),
    ("G21\nG1 X1 F100\nG1 X2 Q4\n", 3, "word Q: not supported"),
    ("G21\nG1 X1 F100\n\nG1 X2 Y%\n", 4, "cannot read"),
    ("G21\nG1 X1\n", 2, "no feed rate"),
    ("G21\nG1 X1 F100\nG2 X4 Y0 I1 J1\n", 3, "not on one circle"),
    ("G21\nG1 X1 F100\nG3 X9 Y0 R1\n", 3, "radius R = 1 cannot join"),
    ("G21\nX1 Y2\n", 2, "without a motion command"),
    ("G21\nG1 X1 F100\nG1 X2 (open comment\n", 3, "unbalanced parentheses"),
    ("G21\nG0 G1 X1 F100\n", 2, "two motion commands"),
    ("G21\nG1 X1 F-5\n", 2, "must be positive"),
    ("G18\n", 1, "G18: not supported"),
])
def test_bad_lines_are_named(text, line, what):
    with pytest.raises(InputError, match=rf"^bad\.gcode:{line}: .*{re.escape(what)}"):
        parse_gcode(text, "bad.gcode")


def test_command_line_rejects_a_bad_line_with_status_2(tmp_path, capsys):
    bad = tmp_path / "bad.gcode"
    bad.write_text("G21\nG90\nG1 X0 Y0 Z50 F1000\nG1 X100 E5\nM104 S200\n")
    status = cli.main(["print", str(DIAGRAMS / "house_print.yaml"), str(bad),
                       "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(err) == 1 and f"{bad}:5: 'M104 S200': M104: not supported" in err[0]
    assert not (tmp_path / "out").exists()


# --- issue 26, item 4: a file that is not text says what it must be ------------------------------

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe"


def test_a_binary_gcode_file_must_be_gcode_text(tmp_path):
    path = tmp_path / "part.gcode"
    path.write_bytes(BINARY)
    with pytest.raises(InputError) as error:
        read_gcode(path)
    assert str(error.value) == (f"G-code file {str(path)!r}: not a text file (byte 0x89 at "
                                "offset 0 is not UTF-8); must be G-code text")
    with pytest.raises(InputError, match=r": is a directory, must be a G-code file$"):
        read_gcode(tmp_path)


def test_the_print_command_says_a_binary_toolpath_must_be_gcode_text(tmp_path, capsys):
    path = tmp_path / "part.gcode"
    path.write_bytes(BINARY)
    status = cli.main(["print", str(DIAGRAMS / "house_print.yaml"), str(path),
                       "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert err[0].endswith("is not UTF-8); must be G-code text") and "YAML" not in err[0]
    assert not (tmp_path / "out").exists()


def test_a_binary_scenario_still_must_be_yaml_text(tmp_path, capsys):
    path = tmp_path / "scenario.yaml"
    path.write_bytes(BINARY)
    part = tmp_path / "part.gcode"
    part.write_text("G21\nG90\nM83\nG0 X0 Y0 Z50\nG1 X100 E5 F1000\n")
    status = cli.main(["print", str(path), str(part), "--out",
                       str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert err.endswith(f"scenario file {str(path)!r}: not a text file (byte 0x89 at offset 0 "
                        "is not UTF-8); must be YAML text")


def test_a_binary_caspr_file_must_be_xml_text(tmp_path):
    from c4drake.model.robots import from_caspr

    bodies, cables = tmp_path / "bodies.xml", tmp_path / "cables.xml"
    bodies.write_bytes(BINARY)
    cables.write_text("<cables/>")
    with pytest.raises(InputError, match=r"^CASPR bodies file .*: not a text file \(byte 0x89 at "
                                         r"offset 0 is not UTF-8\); must be XML text$"):
        from_caspr(bodies, cables)
