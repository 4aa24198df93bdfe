"""G-code toolpaths: the subset printers and CAM tools write, read into a list of moves.

Supported: G0 (travel), G1 (move; printing when E increases), G2/G3 (clockwise and
counter-clockwise arcs in the XY plane, centre by I J — offsets from the start — or radius R,
helical when Z changes), G17 (the XY plane), G20/G21 (inch/mm), G90/G91 (absolute/relative X Y Z,
and E as Marlin does), M82/M83 (absolute/relative E), G92 (set the position), F (feed, units per
minute, modal), N (line numbers), comments after `;` and in parentheses, and a line of axis words
alone repeating the last motion command. Anything else is one `InputError` naming the file and the
line: `house.gcode:12: G28: not supported (...)`.

The coordinates are those of the file (the nozzle tip); `c4drake.printing.planning` places them in the
frame. Every length is converted to m, feeds to m/s; E is a length in the file's unit (→ m).
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Optional

import numpy as np

from c4drake.errors import InputError
from c4drake.validation import read_text

#: The length of one file unit, m.
UNITS = {"G20": 0.0254, "G21": 1e-3}
SUPPORTED = "G0 G1 G2 G3 G17 G20 G21 G90 G91 G92 M82 M83, words N X Y Z I J R E F"
_WORD = re.compile(r"\s*([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")
_MOTIONS = {0: "G0", 1: "G1", 2: "G2", 3: "G3"}
_SETTINGS = ("G17", "G20", "G21", "G90", "G91", "G92", "M82", "M83")
#: Arcs: the end's distance from the centre may differ from the start's by this much (m) plus
#: 1e-6 of the radius (LinuxCNC allows 0.002 mm).
ARC_TOLERANCE = 2e-6
#: A move of "printing length" (`Toolpath.e_decreases`): at least this fraction of the median
#: printing move's length (a corner arc of a wall is one, a retraction in place is not).
PRINTING_LENGTH = 0.1


@dataclasses.dataclass(frozen=True)
class Move:
    """One motion of the nozzle tip, from `start` to `end` (m, file coordinates).

    `kind` "line" or "arc"; an arc turns by `sweep` rad (+ counter-clockwise) about `centre`
    (x, y) in the XY plane, z changing linearly (a helix). `extrusion` ΔE (m of the file's E
    axis), `feed` (m/s; None for G0, which runs at the machine's travel speed), `line` the
    1-based line of the file.
    """

    line: int
    kind: str
    start: tuple
    end: tuple
    extrusion: float
    feed: Optional[float]
    rapid: bool = False
    centre: Optional[tuple] = None
    sweep: float = 0.0

    @property
    def prints(self) -> bool:
        """Whether material is laid: E increases and the nozzle moves."""
        return self.extrusion > 0.0 and self.length > 0.0

    @property
    def radius(self) -> float:
        return math.hypot(self.start[0] - self.centre[0], self.start[1] - self.centre[1])

    @property
    def length(self) -> float:
        """Path length, m: the chord for a line, √((r θ)² + Δz²) for an arc."""
        dz = self.end[2] - self.start[2]
        if self.kind == "arc":
            return math.hypot(self.radius * self.sweep, dz)
        return math.dist(self.start, self.end)

    def points(self, n: int) -> np.ndarray:
        """(n, 3) points evenly spaced in the path parameter, start and end included."""
        u = np.linspace(0.0, 1.0, n)[:, None]
        a, b = np.asarray(self.start), np.asarray(self.end)
        if self.kind == "line":
            return a + u * (b - a)
        c = np.asarray(self.centre)
        phi0 = math.atan2(a[1] - c[1], a[0] - c[0])
        phi = phi0 + u[:, 0] * self.sweep
        r = self.radius
        return np.column_stack([c[0] + r * np.cos(phi), c[1] + r * np.sin(phi),
                                a[2] + u[:, 0] * (b[2] - a[2])])


@dataclasses.dataclass(frozen=True)
class Toolpath:
    """The moves of a G-code file, in order, and the file's name (for messages);
    `absolute_e`: the lines of the moves whose E was absolute (G90 or M82, not M83)."""

    moves: tuple
    source: str = "<gcode>"
    absolute_e: frozenset = dataclasses.field(default=frozenset(), compare=False)

    def e_decreases(self) -> list:
        """The moves of printing length whose absolute E decreases: retractions while moving,
        not printed — as a file of per-move amounts written without M83 reads. Printing
        length: at least `PRINTING_LENGTH` of the median length of the printing moves (any
        length when none prints); a retraction in place or on a short wipe is not one."""
        lengths = [m.length for m in self.moves if m.prints]
        shortest = PRINTING_LENGTH * float(np.median(lengths)) if lengths else 0.0
        return [m for m in self.moves if m.extrusion < 0.0 and m.line in self.absolute_e
                and m.length > 0.0 and m.length >= shortest]

    def e_warning(self, shown: int = 8) -> str:
        """What `e_decreases` means for the print, naming the lines ("" when none): "E
        decreases on 8 moves (lines 12, 15, …) — retractions while moving; for per-move
        amounts use M83"."""
        moves = self.e_decreases()
        if not moves:
            return ""
        lines = ", ".join(str(m.line) for m in moves[:shown]) + (", …" if len(moves) > shown
                                                                  else "")
        length = sum(m.length for m in moves)
        return (f"{self.source}: E decreases on {len(moves)} move{'s' * (len(moves) != 1)} "
                f"of printing length (line{'s' * (len(moves) != 1)} {lines}; {length:.3g} m "
                "not printed) — retractions while moving; for per-move amounts use M83")

    def path_length(self) -> float:
        """Σ of the move lengths, m (travel included)."""
        return float(sum(m.length for m in self.moves))

    def print_length(self) -> float:
        """Σ of the printing moves' lengths, m."""
        return float(sum(m.length for m in self.moves if m.prints))

    def extrusion_length(self) -> float:
        """Net E over the file, Σ ΔE (m of E axis; retractions subtract)."""
        return float(sum(m.extrusion for m in self.moves))


class _State:
    def __init__(self):
        self.position = [0.0, 0.0, 0.0]
        self.e = 0.0
        self.unit = UNITS["G21"]
        self.relative = False
        self.relative_e = False
        self.feed = None
        self.motion = None


def _fail(source, number, text, why):
    raise InputError(f"{source}:{number}: {text.strip()!r}: {why}")


def _words(code: str, source, number, text):
    """[(letter, value)] of one line without comments; InputError for anything unreadable."""
    words, pos = [], 0
    while pos < len(code):
        match = _WORD.match(code, pos)
        if match is None:
            rest = code[pos:].strip()
            if not rest:
                break
            _fail(source, number, text, f"cannot read {rest.split()[0]!r} (a G-code word is a "
                  "letter and a number, e.g. X1.5)")
        words.append((match.group(1).upper(), float(match.group(2))))
        pos = match.end()
    return words


def _strip_comments(text: str, source, number) -> str:
    code = text.split(";", 1)[0]
    if code.count("(") != code.count(")"):
        _fail(source, number, text, "unbalanced parentheses (a comment is ( … ) or after ;)")
    return re.sub(r"\([^)]*\)", " ", code)


def _arc(state, words, target, clockwise, source, number, text):
    """(centre (x, y), sweep) of a G2/G3 move from the current position to `target`."""
    start = state.position
    if "R" in words and ("I" in words or "J" in words):
        _fail(source, number, text, "an arc takes either R or I/J, not both")
    dx, dy = target[0] - start[0], target[1] - start[1]
    chord = math.hypot(dx, dy)
    if "R" in words:
        r = words["R"] * state.unit
        if chord == 0.0 or abs(r) < 0.5 * chord * (1.0 - 1e-9):
            _fail(source, number, text, f"radius R = {words['R']:g} cannot join the start to "
                  "the end (a full circle needs I/J; |R| must be at least half the chord)")
        h = math.sqrt(max(r * r - 0.25 * chord * chord, 0.0))
        # The centre lies left of the chord for a counter-clockwise arc of less than 180°.
        side = (1.0 if not clockwise else -1.0) * (1.0 if r > 0 else -1.0)
        cx = start[0] + 0.5 * dx - side * h * dy / chord
        cy = start[1] + 0.5 * dy + side * h * dx / chord
    elif "I" in words or "J" in words:
        cx = start[0] + words.get("I", 0.0) * state.unit
        cy = start[1] + words.get("J", 0.0) * state.unit
    else:
        _fail(source, number, text, "an arc needs I/J (centre offset) or R (radius)")
    r0 = math.hypot(start[0] - cx, start[1] - cy)
    r1 = math.hypot(target[0] - cx, target[1] - cy)
    if r0 == 0.0:
        _fail(source, number, text, "the arc's centre is its start point (radius 0)")
    if abs(r1 - r0) > ARC_TOLERANCE + 1e-6 * r0:
        _fail(source, number, text, f"the end is {r1 / state.unit:.6g} from the centre, the "
              f"start {r0 / state.unit:.6g}: not on one circle")
    a0 = math.atan2(start[1] - cy, start[0] - cx)
    a1 = math.atan2(target[1] - cy, target[0] - cx)
    if clockwise:
        sweep = -((a0 - a1) % (2.0 * math.pi))
    else:
        sweep = (a1 - a0) % (2.0 * math.pi)
    if abs(sweep) * r0 < 1e-12 or chord <= 1e-12:
        sweep = -2.0 * math.pi if clockwise else 2.0 * math.pi
    return (cx, cy), sweep


def parse_gcode(text: str, source: str = "<gcode>") -> Toolpath:
    """The `Toolpath` of G-code `text`; `source` names it in messages (`FILE:LINE: …`)."""
    state = _State()
    moves, absolute_e = [], set()
    for number, line in enumerate(text.splitlines(), start=1):
        code = _strip_comments(line, source, number)
        words = _words(code, source, number, line)
        if not words:
            continue
        commands = [(k, v) for k, v in words if k in "GM"]
        for k, v in commands:
            name = f"{k}{v:g}"
            if not (k == "G" and v in _MOTIONS) and name not in _SETTINGS:
                _fail(source, number, line, f"{name}: not supported ({SUPPORTED})")
        values = {}
        for k, v in words:
            if k in "GM":
                continue
            if k not in "NXYZIJREF":
                _fail(source, number, line, f"word {k}: not supported ({SUPPORTED})")
            if k in values:
                _fail(source, number, line, f"word {k} given twice")
            values[k] = v
        values.pop("N", None)
        motion = None
        setting = False
        for k, v in commands:
            name = f"{k}{v:g}"
            if k == "G" and v in _MOTIONS:
                if motion is not None:
                    _fail(source, number, line, "two motion commands on one line")
                motion = int(v)
            elif name in UNITS:
                state.unit = UNITS[name]
            elif name in ("G90", "G91"):
                state.relative = state.relative_e = name == "G91"
            elif name in ("M82", "M83"):
                state.relative_e = name == "M83"
            elif name == "G92":
                setting = True
        if "F" in values:
            if not values["F"] > 0.0:
                _fail(source, number, line, f"feed F = {values['F']:g}: must be positive")
            state.feed = values["F"] * state.unit / 60.0
        axes = [k for k in "XYZE" if k in values]
        if setting:
            if motion is not None or any(k in values for k in "IJR"):
                _fail(source, number, line, "G92 sets the position; no motion on its line")
            for i, k in enumerate("XYZ"):
                if k in values:
                    state.position[i] = values[k] * state.unit
            if "E" in values:
                state.e = values["E"] * state.unit
            continue
        if motion is None:
            if not axes and not any(k in values for k in "IJR"):
                continue
            if state.motion is None:
                _fail(source, number, line, "axis words without a motion command (G0–G3)")
            motion = state.motion
        state.motion = motion
        if motion in (0, 1) and any(k in values for k in "IJR"):
            _fail(source, number, line, f"G{motion} takes no I, J or R (those are for G2/G3)")
        target = list(state.position)
        for i, k in enumerate("XYZ"):
            if k in values:
                v = values[k] * state.unit
                target[i] = target[i] + v if state.relative else v
        extrusion = 0.0
        if "E" in values:
            v = values["E"] * state.unit
            extrusion = v if state.relative_e else v - state.e
            state.e = state.e + v if state.relative_e else v
        if motion != 0 and state.feed is None:
            _fail(source, number, line, "no feed rate: set F (units per minute) before the "
                  "first G1–G3 move")
        centre, sweep = None, 0.0
        if motion in (2, 3):
            centre, sweep = _arc(state, values, target, motion == 2, source, number, line)
        if target == state.position and motion in (0, 1) and extrusion == 0.0:
            continue
        if "E" in values and not state.relative_e:
            absolute_e.add(number)
        moves.append(Move(number, "arc" if motion in (2, 3) else "line",
                          tuple(state.position), tuple(target), extrusion,
                          None if motion == 0 else state.feed, motion == 0, centre, sweep))
        state.position = target
    return Toolpath(tuple(moves), source, frozenset(absolute_e))


def read_gcode(path) -> Toolpath:
    """`parse_gcode` of a file (InputError naming it when it cannot be read)."""
    path = Path(path)
    return parse_gcode(read_text(path, "G-code file", "G-code"), str(path))


def format_gcode(toolpath: Toolpath, comment: str = "") -> str:
    """G-code of `toolpath` (mm, absolute X Y Z, relative E, arcs by I J) that `parse_gcode`
    reads back to the same moves (to the printed digits, 1e-9 mm)."""
    mm = 1e3
    lines = [f"; {c}" for c in comment.splitlines()] + ["G21", "G90", "M83"]
    position = None
    for m in toolpath.moves:
        if position != m.start:
            x, y, z = (mm * c for c in m.start)
            lines.append(f"G92 X{x:.9f} Y{y:.9f} Z{z:.9f}" if position is None
                         else f"G0 X{x:.9f} Y{y:.9f} Z{z:.9f}")
        x, y, z = (mm * c for c in m.end)
        words = [f"X{x:.9f}", f"Y{y:.9f}", f"Z{z:.9f}"]
        if m.kind == "arc":
            words += [f"I{mm * (m.centre[0] - m.start[0]):.9f}",
                      f"J{mm * (m.centre[1] - m.start[1]):.9f}"]
        if m.extrusion:
            words.append(f"E{mm * m.extrusion:.9f}")
        if m.feed is not None:
            words.append(f"F{mm * 60.0 * m.feed:.9f}")
        code = "G0" if m.rapid else ("G1" if m.kind == "line" else ("G3" if m.sweep > 0 else "G2"))
        lines.append(" ".join([code] + words))
        position = m.end
    return "\n".join(lines) + "\n"
