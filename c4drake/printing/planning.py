"""Planning a print: from a G-code toolpath to a time-scaled, tension-feasible, interference-free
trajectory with the lower-pulley height of each layer.

- **Frame.** G-code X Y Z are the nozzle tip; the tip is at `origin_offset` + (X, Y, Z) in the
  frame and the end-effector centre P at tip − `nozzle_offset` (the tip's offset from P, the
  end-effector level, orientation zero).
- **Layers.** A layer is a run of printing moves at one Z; the travel moves before a layer
  belong to it (a *segment* of the print). Printing moves must be horizontal.
- **The ground.** The build plate is the ground, the frame's z = 0 (the floor of the base frame,
  `diagrams/conventions.md`). From the first printing move on, no move may take the tip below
  it (frame z < 0, `origin_offset` included), and a printing move's tip is above it (z > 0: its
  bead rises from the ground or the layer below up to the tip); `check_above_ground`.
- **The part.** Each printing move deposits a bead `bead_width` wide from the layer below (or
  the floor) up to the tip: a box per line (capped by half the width at each end), per chord of
  an arc (widened by the chord's sagitta), so the boxes contain the bead.
- **Clearance.** The distance from every straight cable (attachment point to pulley) to every
  box of the part printed up to and including the current layer, at every sample of the
  segment (`cable_clearance`, exact segment–box distances): straight cables, or with `sag` the
  catenaries of each sample's sagging equilibrium (`catenary_clearance`).
- **Pulley heights.** Per segment, the lowest height h of the four lower pulleys (not below the
  previous layer's, within `pulley_height_range`, below the end-effector) at which every sample
  is wrench-feasible with `tension_margin` (the LP of `c4drake.model.feasibility`, the planned
  acceleration and the external wrench included) and every cable clears the part by at least
  `clearance`. A segment without one is reported (`PrintPlan.failure`) and the plan stops.
- **Time scaling.** `c4drake.printing.time_scaling`: print chains at the feed rate with blended corners,
  travel time-optimal under the tension limits.
"""

import dataclasses
import math
from typing import List, Optional

import numpy as np

from c4drake.errors import InputError
from c4drake.model.feasibility import FeasibilityLP
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import required_wrench
from c4drake.printing.time_scaling import (ACCELERATION_CAP, PrintTrajectory, TravelPiece,
                                           chain_piece, constant_speed_duration,
                                           reachability_profile, split_chains, travel_bounds)
from c4drake.validation import finite_number, positive_number, vector, vector3

#: Golden-section iterations of the segment–box distance: the minimiser to 0.618⁶⁰ ≈ 3e-13 of
#: the segment's length.
_GOLDEN_ITERATIONS = 60
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
#: Grid step of the travel's time-optimal profile (m): s̈ is constant per interval, so reaching
#: the speed cap within an interval costs at most step / (2 v) against the continuous optimum.
TRAVEL_GRID = 0.005


@dataclasses.dataclass
class PrintConfig:
    """How a toolpath is printed (`c4drake print`): see the module docstring.

    `nozzle_offset` the nozzle tip relative to P (m, end-effector frame; default a 0.3 m nozzle
    below the 1 m cube); `origin_offset` the G-code origin in the frame (m); `bead_width` (m);
    print moves: `max_acceleration` (m/s²), `max_jerk` (m/s³), `blend_radius` of the corner
    fillets (m; raised to feed²/a_max where needed); travel: `travel_speed` cap (m/s),
    `travel_acceleration` cap on |s̈| (m/s²; elastic cables follow less than the tensions allow);
    `tension_margin` kept from t_min and t_max on travel and in the planning (N); `clearance`
    required between cables and the part (m); `pulley_height_range` [low, high] and
    `pulley_height_step` of the lower pulleys (m); `sample_spacing` of the planning samples (m);
    `nozzle_reaction` the material's force on the nozzle tip at the nominal flow (N, frame;
    scaled by the flow), `hose_weight` (N, down) hung at `hose_attachment` (m, end-effector
    frame). `sag`: the clearance of sagging cables (the plant's cable as elastic catenaries at
    each sample's sagging equilibrium) instead of straight ones."""

    nozzle_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, -0.8])
    origin_offset: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    bead_width: float = 0.06
    max_acceleration: float = 1.0
    max_jerk: float = 5.0
    blend_radius: float = 0.05
    travel_speed: float = 2.0
    travel_acceleration: float = ACCELERATION_CAP
    tension_margin: float = 100.0
    clearance: float = 0.05
    pulley_height_range: List[float] = dataclasses.field(default_factory=lambda: [0.0, 10.0])
    pulley_height_step: float = 0.05
    sample_spacing: float = 0.25
    nozzle_reaction: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    hose_weight: float = 0.0
    hose_attachment: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.5])
    sag: bool = False

    def validate(self) -> None:
        for name in ("nozzle_offset", "origin_offset", "nozzle_reaction", "hose_attachment"):
            vector3(getattr(self, name), f"printing.{name}", "N" if "reaction" in name else "m")
        for name, unit in (("bead_width", "m"), ("max_acceleration", "m/s²"),
                           ("max_jerk", "m/s³"), ("blend_radius", "m"),
                           ("travel_speed", "m/s"), ("travel_acceleration", "m/s²"),
                           ("pulley_height_step", "m"),
                           ("sample_spacing", "m")):
            positive_number(getattr(self, name), f"printing.{name}", unit)
        if not isinstance(self.sag, bool):
            raise InputError(f"printing.sag = {self.sag!r}: must be true or false")
        for name, unit in (("tension_margin", "N"), ("clearance", "m"), ("hose_weight", "N")):
            finite_number(getattr(self, name), f"printing.{name}", unit, 0.0)
        lo, hi = vector(self.pulley_height_range, "printing.pulley_height_range", 2, "m",
                        broadcast=False, minimum=0.0)
        if hi < lo:
            raise InputError(f"printing.pulley_height_range = {self.pulley_height_range!r}: "
                             "must be [low, high] with low ≤ high (m)")

    def tip_to_centre(self) -> np.ndarray:
        """P − file coordinates of the tip: origin_offset − nozzle_offset."""
        return np.asarray(self.origin_offset, float) - np.asarray(self.nozzle_offset, float)

    def loads(self):
        return (np.asarray(self.nozzle_offset, float), np.asarray(self.nozzle_reaction, float),
                float(self.hose_weight), np.asarray(self.hose_attachment, float))


# ---------------------------------------------------------------------------------------------
# Layers and the part
# ---------------------------------------------------------------------------------------------

def split_segments(toolpath):
    """[(layer Z of the tip (file), [moves])]: each move in the layer of its own height — a
    travel move after a layer's printing and at its Z (e.g. an arc that does not print) stays
    in that layer; the other travel moves are joined to the layer they lead to (those after
    the last layer to it); the moves before the first printing move are left out (the print
    starts at its start)."""
    moves = [m for m in toolpath.moves if m.length > 0.0]
    first = next((i for i, m in enumerate(moves) if m.prints), None)
    if first is None:
        raise InputError(f"{toolpath.source}: no printing move (a G1–G3 move whose E "
                         "increases)")
    segments, pending = [], []
    for m in moves[first:]:
        if m.prints and abs(m.end[2] - m.start[2]) > 1e-9:
            raise InputError(f"{toolpath.source}:{m.line}: a printing move must be horizontal "
                             f"(Z from {m.start[2] * 1e3:g} to {m.end[2] * 1e3:g} mm); layers "
                             "are printed at one Z each")
        if m.prints and (not segments or abs(m.start[2] - segments[-1][0]) > 1e-9):
            segments.append((m.start[2], pending + [m]))
            pending = []
        elif m.prints:
            segments[-1][1].extend(pending + [m])
            pending = []
        elif not pending and segments and _at_height(m, segments[-1][0]):
            segments[-1][1].append(m)
        else:
            pending.append(m)
    segments[-1][1].extend(pending)
    return segments


def _at_height(move, z) -> bool:
    """Whether `move` starts and ends at the layer height `z` (file, m)."""
    return abs(move.start[2] - z) <= 1e-9 and abs(move.end[2] - z) <= 1e-9


#: Round-off allowed on the tip's frame height (m), origin_offset[2] + Z.
GROUND_TOLERANCE = 1e-9


def check_above_ground(segments, origin_offset, source: str) -> None:
    """InputError naming the G-code line of the first move of `split_segments`' segments that
    takes the nozzle tip below the ground, the frame's z = 0 (a printing move: not above it),
    with the tip at origin_offset + (X, Y, Z) in the frame."""
    lift = float(origin_offset[2])
    for _, moves in segments:
        for m in moves:
            low = min(m.start[2], m.end[2])
            z = lift + low
            if z < -GROUND_TOLERANCE or (m.prints and z <= GROUND_TOLERANCE):
                what = "a printing move's tip must be above it" if m.prints else \
                    "the tip may not go below it"
                raise InputError(
                    f"{source}:{m.line}: the nozzle tip at Z = {low * 1e3:g} mm is at z = "
                    f"{z:.6g} m in the frame (printing.origin_offset z = {lift:g} m), "
                    f"{'below' if z < -GROUND_TOLERANCE else 'on'} the ground (the build "
                    f"plate, the frame's z = 0): {what}")


@dataclasses.dataclass
class Boxes:
    """Oriented boxes (B of them): centres (B, 3), horizontal unit axes (B, 2) along the bead,
    half extents (B, 3) [along, across, up], the segment (layer) and G-code line of each."""

    centres: np.ndarray
    axes: np.ndarray
    half: np.ndarray
    segment: np.ndarray
    line: np.ndarray

    def __len__(self):
        return len(self.centres)

    def select(self, mask) -> "Boxes":
        return Boxes(self.centres[mask], self.axes[mask], self.half[mask], self.segment[mask],
                     self.line[mask])


def bead_boxes(segments, origin_offset, bead_width, max_turn=0.1) -> Boxes:
    """The boxes of every bead of `split_segments`' segments in the frame: from the highest
    layer below (or the floor, z = 0) up to the tip; arcs cut in chords of at most `max_turn`
    rad."""
    origin = np.asarray(origin_offset, dtype=float)
    tops = sorted({z + origin[2] for z, _ in segments})
    rows = []
    for k, (z, moves) in enumerate(segments):
        top = z + origin[2]
        below = [t for t in tops if t < top - 1e-9]
        bottom = below[-1] if below else 0.0
        for m in moves:
            if not m.prints:
                continue
            n = 1 if m.kind == "line" else max(1, math.ceil(abs(m.sweep) / max_turn))
            points = m.points(n + 1)[:, :2] + origin[:2]
            sagitta = 0.0 if m.kind == "line" else m.radius * (1 - math.cos(0.5 * abs(m.sweep)
                                                                             / n))
            for a, b in zip(points[:-1], points[1:]):
                d = b - a
                length = float(np.hypot(*d))
                rows.append(((a + b) / 2, d / length, length, sagitta, bottom, top, k, m.line))
    centres = np.array([[c[0], c[1], 0.5 * (lo + hi)] for c, _, _, _, lo, hi, _, _ in rows])
    axes = np.array([e for _, e, _, _, _, _, _, _ in rows])
    half = np.array([[0.5 * (L + bead_width), 0.5 * bead_width + s, 0.5 * (hi - lo)]
                     for _, _, L, s, lo, hi, _, _ in rows])
    return Boxes(centres, axes, half, np.array([r[6] for r in rows]),
                 np.array([r[7] for r in rows]))


def _to_box_frame(points, boxes: Boxes, index):
    """Points (..., 3) in the frames of boxes[index] (broadcast)."""
    d = points - boxes.centres[index]
    e = boxes.axes[index]
    return np.stack([d[..., 0] * e[..., 0] + d[..., 1] * e[..., 1],
                     -d[..., 0] * e[..., 1] + d[..., 1] * e[..., 0], d[..., 2]], axis=-1)


def point_box_distance(q, half):
    """Distance from points q (box frame) to the box [−half, half] (0 inside)."""
    outside = np.maximum(np.abs(q) - half, 0.0)
    return np.sqrt((outside * outside).sum(axis=-1))


def segment_box_distance(p0, p1, boxes: Boxes, index):
    """Exact distance from the segments p0 → p1 (..., 3) to boxes[index] (broadcast): the
    distance to a convex set along a segment is convex in the segment's parameter, so golden-
    section search finds its minimum."""
    return segment_box_nearest(p0, p1, boxes, index)[0]


def segment_box_nearest(p0, p1, boxes: Boxes, index):
    """(distance, u): `segment_box_distance` and the parameter u ∈ [0, 1] of the nearest point
    p0 + u (p1 − p0)."""
    q0 = _to_box_frame(p0, boxes, index)
    q1 = _to_box_frame(p1, boxes, index)
    h = boxes.half[index]
    dq = q1 - q0
    lo = np.zeros(q0.shape[:-1])
    hi = np.ones(q0.shape[:-1])

    def f(t):
        return point_box_distance(q0 + t[..., None] * dq, h)

    a = hi - _GOLDEN * (hi - lo)
    b = lo + _GOLDEN * (hi - lo)
    fa, fb = f(a), f(b)
    for _ in range(_GOLDEN_ITERATIONS):
        left = fa <= fb
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
        b_new = np.where(left, a, lo + _GOLDEN * (hi - lo))
        a_new = np.where(left, hi - _GOLDEN * (hi - lo), b)
        fb_new = np.where(left, fa, np.nan)
        fa_new = np.where(left, np.nan, fb)
        a, b = a_new, b_new
        need_a, need_b = np.isnan(fa_new), np.isnan(fb_new)
        fa = np.where(need_a, f(a), fa_new)
        fb = np.where(need_b, f(b), fb_new)
    candidates = np.stack([fa, fb, f(np.zeros_like(lo)), f(np.ones_like(lo))])
    u = np.stack([a, b, np.zeros_like(lo), np.ones_like(lo)])
    best = np.argmin(candidates, axis=0)
    return (np.take_along_axis(candidates, best[None], 0)[0],
            np.take_along_axis(u, best[None], 0)[0])


def clearance_segment(attachments, anchors, boxes: Boxes):
    """The shortest link between the straight cables attachments[k] → anchors[k] (m, 3) and
    the boxes: (clearance, cable, the nearest point of the cable, the nearest point of the
    boxes); (inf, -1, None, None) without boxes."""
    if len(boxes) == 0:
        return math.inf, -1, None, None
    start = np.asarray(attachments, dtype=float)[:, None, :]
    end = np.asarray(anchors, dtype=float)[:, None, :]
    index = np.arange(len(boxes))[None, :]
    d, u = segment_box_nearest(start, end, boxes, index)
    k, j = np.unravel_index(np.argmin(d), d.shape)
    point = start[k, 0] + u[k, j] * (end[k, 0] - start[k, 0])
    q = _to_box_frame(point, boxes, j)
    c = np.clip(q, -boxes.half[j], boxes.half[j])
    e = boxes.axes[j]
    on_box = boxes.centres[j] + np.array([c[0] * e[0] - c[1] * e[1],
                                          c[0] * e[1] + c[1] * e[0], c[2]])
    return float(d[k, j]), int(k), point, on_box


def cable_clearance(geometry, positions, boxes: Boxes, cables=None):
    """(S, c) clearance of the straight cables `cables` (indices, default all) to the boxes at
    the S end-effector positions (orientation zero), and (S, c) the nearest box of each."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    cables = np.arange(geometry.num_cables) if cables is None else np.asarray(cables)
    if len(boxes) == 0:
        shape = (len(positions), len(cables))
        return np.full(shape, np.inf), np.zeros(shape, dtype=int)
    start = positions[:, None, :] + geometry.body_points()[cables][None]
    end = np.broadcast_to(geometry.anchor_points()[cables][None], start.shape)
    index = np.arange(len(boxes))
    d = segment_box_distance(start[..., None, :], end[..., None, :], boxes,
                             index[None, None, :])
    return d.min(axis=-1), d.argmin(axis=-1)


#: Points per catenary for its clearance: pieces of ≤ 0.18 m on a 70 m cable, whose chords lie
#: above the cable by at most w Δ² / (8 H) (0.1 mm for 2.5 N/m at 100 N; that bound is subtracted
#: from each cable's clearance, so that the chords never make it look clearer than it is).
CATENARY_POINTS = 400


def _polyline_clearance(points, boxes: Boxes, reach):
    """(K,) clearance of K polylines (K, n, 3) to the boxes: exact segment–box distances for
    the pieces within `reach` of the boxes' bounding box (the others are at least that far)."""
    lo = (boxes.centres - np.abs(boxes.half).sum(axis=1, keepdims=True)).min(axis=0)
    hi = (boxes.centres + np.abs(boxes.half).sum(axis=1, keepdims=True)).max(axis=0)
    a, b = points[:, :-1], points[:, 1:]
    outside = np.maximum.reduce([lo - np.maximum(a, b), np.minimum(a, b) - hi,
                                 np.zeros_like(a)])
    near = np.linalg.norm(outside, axis=-1) < reach
    out = np.full(len(points), float(reach))
    k, j = np.nonzero(near)
    if len(k):
        index = np.arange(len(boxes))
        d = segment_box_distance(a[k, j][:, None], b[k, j][:, None], boxes, index[None, :])
        np.minimum.at(out, k, d.min(axis=1))
    return out


def catenary_clearance(geometry, positions, wrenches, rope, boxes: Boxes, t_min, t_max,
                       reach=5.0):
    """(S, m) clearance of the sagging cables to the boxes at the S end-effector positions
    (orientation zero): each sample's sagging equilibrium against its wrench
    (`c4drake.model.sagging.sagging_equilibrium`, warm-started along the samples) and its catenaries
    (`CATENARY_POINTS` points each); distances of `reach` (m) or more are reported as `reach`.
    Also (S,) whether each equilibrium was found ("ok")."""
    out = np.full((len(positions), geometry.num_cables), float(reach))
    ok = np.zeros(len(positions), dtype=bool)
    warm = None
    for i, (p, w) in enumerate(zip(positions, wrenches)):
        eq = sagging_equilibrium(geometry, p, rope, w, t_min, t_max, warm_start=warm)
        ok[i] = eq.ok
        warm = eq if eq.ok else None
        if len(boxes):
            c = eq.catenary
            piece = c.unstretched_length * (1.0 + c.tension_at_end * c.compliance) / (
                CATENARY_POINTS - 1)
            chord_gap = c.weight_per_length * piece**2 / (8.0 * c.horizontal_tension)
            out[i] = np.minimum(_polyline_clearance(c.points(CATENARY_POINTS), boxes, reach)
                                - chord_gap, reach)
    return out, ok


# ---------------------------------------------------------------------------------------------
# The plan
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass
class LayerPlan:
    """One segment of the print (the travel to a layer and the layer) as planned."""

    layer: int
    z: float                  # the tip's height in the frame (m)
    pulley_height: float      # all four lower pulleys (m)
    first_piece: int
    last_piece: int           # one past
    start_time: float
    print_time: float         # the segment's duration (s)
    travel_time: float        # of it, on the pieces that do not print (s)
    constant_speed_travel_time: float
    clearance: float          # smallest over cables and samples (m)
    clearance_cable: str
    clearance_position: list
    tension_margin: float     # smallest LP margin over the samples (N)
    corner_deviation: float   # largest corner cut by a fillet (m)


@dataclasses.dataclass
class PrintPlan:
    trajectory: Optional[PrintTrajectory]
    layers: List[LayerPlan]
    boxes: Boxes
    segments: list
    failure: Optional[str] = None

    def pulley_heights(self, t):
        """The lower pulleys' height at time(s) t (the segment's)."""
        starts = np.array([lp.start_time for lp in self.layers])
        k = np.clip(np.searchsorted(starts, np.asarray(t, float), side="right") - 1, 0,
                    len(self.layers) - 1)
        return np.array([lp.pulley_height for lp in self.layers])[k]


def _sample_times(pieces, spacing):
    out = []
    for p in pieces:
        n = max(2, int(math.ceil(p.length / spacing)) + 1)
        out.append(np.linspace(0.0, p.duration, n))
    return out


def _wrenches(trajectory, t, a, mass, cg):
    """w of J T = w at the planned accelerations a (N, 3) and times t: eq. 3 with m a."""
    force = mass * a
    inertial = np.hstack([force, np.cross(cg, force)])
    return np.array([required_wrench(mass, cg, trajectory.external_wrench(x)) for x in t]) \
        + inertial


def _travel_piece(move, offset, geometry, mass, cg, base, config, t_min, t_max, layer):
    a = np.asarray(move.start) + offset
    b = np.asarray(move.end) + offset
    length = float(np.linalg.norm(b - a))
    e = (b - a) / length
    n = max(8, int(math.ceil(length / TRAVEL_GRID)))
    points = a + np.linspace(0.0, length, n + 1)[:, None] * e
    lo, hi = travel_bounds(geometry, points, e, mass, cg, base, t_min, t_max,
                           config.tension_margin, config.travel_acceleration)
    profile = reachability_profile(length, lo, hi, config.travel_speed)
    if profile is None:
        return None
    return TravelPiece(a, e, length, *profile, layer=layer, line=move.line,
                       constant_speed_duration=constant_speed_duration(
                           length, lo, hi, config.travel_speed))


def plan_print(toolpath, geometry, mass, cg_offset, t_min, t_max, config: PrintConfig,
               name: str = "", rope=None) -> PrintPlan:
    """The `PrintPlan` of `toolpath` on the C4 `geometry` (its lower-pulley heights are
    replaced per layer) for an end-effector of `mass` (kg) with its CG at `cg_offset`, within
    the tension limits [t_min, t_max] (one value each or one per cable; see the module
    docstring); with `config.sag`, the
    clearance of the cables as `rope` (an `ElasticCatenary`) sagging. A toolpath that takes
    the tip below the ground (frame z < 0, `check_above_ground`) is an InputError naming the
    line."""
    if config.sag and rope is None:
        raise InputError("printing.sag = true: needs the cable's rope (an ElasticCatenary)")
    config.validate()
    cg = np.asarray(cg_offset, dtype=float)
    offset = config.tip_to_centre()
    segments = split_segments(toolpath)
    check_above_ground(segments, config.origin_offset, toolpath.source)
    boxes = bead_boxes(segments, config.origin_offset, config.bead_width)
    lp = FeasibilityLP(geometry.num_cables, t_min, t_max)
    lower = np.arange(8, geometry.num_cables)
    upper = np.arange(8)
    names = geometry.cable_names
    loads = config.loads()
    rest = required_wrench(mass, cg, np.concatenate([[0.0, 0.0, -config.hose_weight],
                                                      np.cross(loads[3],
                                                               [0.0, 0.0,
                                                                -config.hose_weight])]))
    h_lo, h_hi = map(float, config.pulley_height_range)
    h_prev = h_lo
    pieces, layers = [], []
    failure = None
    for k, (z, moves) in enumerate(segments):
        groups = []
        for m in moves:
            if m.prints and groups and groups[-1][0] == "print":
                groups[-1][1].append(m)
            else:
                groups.append(("print" if m.prints else "travel", [m]))
        chains = []
        for kind, ms in groups:
            if kind == "print":
                for chain in split_chains(ms, lambda m: max(
                        config.blend_radius, m.feed ** 2 / config.max_acceleration)):
                    radius = max(config.blend_radius,
                                 chain[0].feed ** 2 / config.max_acceleration)
                    chains.append(chain_piece(chain, offset, radius, config.max_acceleration,
                                              config.max_jerk, k))
            else:   # straight travel: time-optimal below; a travel arc: a chain at its feed
                chains.extend(("travel", m) if m.kind == "line" else chain_piece(
                    [m], offset, config.blend_radius, config.max_acceleration,
                    config.max_jerk, k) for m in ms)
        printing = [c for c in chains if not isinstance(c, tuple)]
        # The travel that leads to the layer passes the part without it, the layer with it.
        lead = next(i for i, c in enumerate(chains) if not isinstance(c, tuple))
        parts = (boxes.select(boxes.segment < k), boxes.select(boxes.segment <= k))
        # Samples: the chains (times, with their accelerations) and the travel lines (points).
        chain_traj = PrintTrajectory.from_pieces(printing, toolpath.source, loads)
        t_chain = np.concatenate([t + chain_traj.piece_start(j) for j, t in
                                  enumerate(_sample_times(printing, config.sample_spacing))])
        p_chain, _, a_chain = chain_traj.evaluate(t_chain)
        w_chain = _wrenches(chain_traj, t_chain, a_chain, mass, cg)
        travel_points = [np.asarray(m.start) + offset + np.linspace(0, 1, max(
            2, int(math.ceil(m.length / config.sample_spacing)) + 1))[:, None]
            * (np.asarray(m.end) - np.asarray(m.start)) for m in
            (c[1] for c in chains if isinstance(c, tuple))]
        p_travel = np.vstack(travel_points) if travel_points else np.zeros((0, 3))
        positions = np.vstack([p_chain, p_travel])
        leading = np.zeros(len(positions), dtype=bool)
        leading[len(p_chain):len(p_chain) + sum(len(p) for p in travel_points[:lead])] = True
        wrench = np.vstack([w_chain, np.tile(rest, (len(p_travel), 1))])

        def clearance_of(g, cables):
            out = np.empty((len(positions), len(cables)))
            for mask, part in zip((leading, ~leading), parts):
                if mask.any():
                    out[mask] = cable_clearance(g, positions[mask], part, cables)[0]
            return out

        def sagging_clearance(g):
            out = np.empty((len(positions), g.num_cables))
            found = np.empty(len(positions), dtype=bool)
            for mask, part in zip((leading, ~leading), parts):
                if mask.any():
                    out[mask], found[mask] = catenary_clearance(g, positions[mask],
                                                                wrench[mask], rope, part,
                                                                t_min, t_max)
            return out, found
        if np.any(positions[:, 2] < 0.5 * geometry.ee_side) or np.any(
                np.abs(positions[:, :2]) >= 0.5 * (geometry.frame_side - geometry.ee_side)):
            bad = positions[np.argmax((positions[:, 2] < 0.5 * geometry.ee_side)
                                      | np.any(np.abs(positions[:, :2]) >= 0.5 * (
                                          geometry.frame_side - geometry.ee_side), axis=1))]
            raise InputError(f"{toolpath.source}: layer {k + 1} (Z = {z * 1e3:g} mm) puts the "
                             f"end-effector centre at {np.round(bad, 3).tolist()}, outside the "
                             "frame (check printing.origin_offset and nozzle_offset)")
        c_upper = None if config.sag else clearance_of(geometry, upper)
        z_min = positions[:, 2].min()
        top = min(h_hi, z_min - 1e-3)
        candidates = np.arange(h_prev, top + 1e-12, config.pulley_height_step)
        chosen, best, why = None, None, "no lower-pulley height in the range below the " \
            f"end-effector (z ≥ {z_min:.3f} m, range {h_lo:g}–{h_hi:g} m)"
        for h in candidates:
            g = geometry.with_lower_pulley_heights(h)
            margins = np.array([lp.solve(J, w).margin for J, w in
                                zip(g.jacobians(positions), wrench)])
            if margins.min() < config.tension_margin:
                if best is None:
                    why = (f"not wrench-feasible with a tension margin of "
                           f"{config.tension_margin:g} N at any height tried (at h = {h:.3f} m "
                           f"the margin falls to {margins.min():.4g} N at "
                           f"{np.round(positions[margins.argmin()], 3).tolist()})")
                continue
            if config.sag:
                clearance, found = sagging_clearance(g)
                if not found.all():
                    if best is None:
                        why = ("no sagging equilibrium within the tension limits at "
                               f"{np.round(positions[np.argmin(found)], 3).tolist()} "
                               f"(h = {h:.3f} m)")
                    continue
            else:
                clearance = np.hstack([c_upper, clearance_of(g, lower)])
            worst = np.unravel_index(np.argmin(clearance), clearance.shape)
            if best is None or clearance.min() > best[0]:
                best = (clearance.min(), h, worst, margins.min())
            if clearance.min() >= config.clearance:
                chosen = (h, clearance, worst, margins.min())
                break
        if chosen is None:
            if best is not None:
                c, h, (i, j), _ = best
                p = positions[i]
                cable = names[j]
                part = parts[0 if leading[i] else 1]
                box = part.select(np.arange(len(part)) == _nearest_box(
                    geometry.with_lower_pulley_heights(h), p, part, j))
                what = " (straight)" if not config.sag else " (sagging; nearest bead of the chord)"
                why = (f"no lower-pulley height gives the clearance {config.clearance:g} m: "
                       f"the best, h = {h:.3f} m, leaves {c:.4g} m between cable {cable}{what} "
                       f"and the bead of line {int(box.line[0])} (layer "
                       f"{int(box.segment[0]) + 1}) with the end-effector at "
                       f"{np.round(p, 3).tolist()}")
            failure = (f"{toolpath.source}: layer {k + 1} (Z = {z * 1e3:g} mm, from line "
                       f"{moves[0].line}) cannot be printed interference-free: {why}")
            break
        h, clearance, (i, j), margin = chosen
        g = geometry.with_lower_pulley_heights(h)
        first = len(pieces)
        travel_time = constant_time = 0.0
        for c in chains:
            if not isinstance(c, tuple):
                pieces.append(c)
                if not c.prints:     # a travel arc: at its feed in either plan
                    travel_time += c.duration
                    constant_time += c.duration
                continue
            piece = _travel_piece(c[1], offset, g, mass, cg, rest, config, t_min, t_max, k)
            if piece is None:
                failure = (f"{toolpath.source}:{c[1].line}: the travel move cannot be made "
                           f"within the tension limits with the margin {config.tension_margin:g}"
                           f" N at h = {h:.3f} m")
                break
            pieces.append(piece)
            travel_time += piece.duration
            constant_time += piece.constant_speed_duration
        if failure:
            break
        start = sum(p.duration for p in pieces[:first])
        deviation = max([getattr(p, "deviation", 0.0) for p in pieces[first:]], default=0.0)
        layers.append(LayerPlan(k, float(z + config.origin_offset[2]), float(h), first,
                                len(pieces), float(start),
                                float(sum(p.duration for p in pieces[first:])),
                                float(travel_time), float(constant_time),
                                float(clearance.min()), names[j], positions[i].tolist(),
                                float(margin), float(deviation)))
        h_prev = h
    trajectory = (PrintTrajectory.from_pieces(pieces, name or toolpath.source, loads)
                  if pieces else None)
    return PrintPlan(trajectory, layers, boxes, segments, failure)


def _nearest_box(geometry, position, boxes, cable) -> int:
    _, nearest = cable_clearance(geometry, position, boxes, [cable])
    return int(nearest[0, 0])


# ---------------------------------------------------------------------------------------------
# Joint space
# ---------------------------------------------------------------------------------------------

#: Axis letters of the 12 winches in joint-space G-code, in cable order (RepRapFirmware's order
#: of axis letters: X Y Z U V W A B C D, then lower case).
JOINT_AXES = ("X", "Y", "Z", "U", "V", "W", "A", "B", "C", "D", "a", "b")


def cable_lengths(plan: PrintPlan, geometry, t) -> np.ndarray:
    """(N, m) straight cable lengths ‖a_k − P − b_k‖ along the plan at times t, each segment
    with its lower-pulley height (rigid cables: the unstretched lengths)."""
    t = np.asarray(t, dtype=float)
    p = plan.trajectory.evaluate(t)[0]
    h = plan.pulley_heights(t)
    out = np.empty((len(t), geometry.num_cables))
    for value in np.unique(h):
        mask = h == value
        g = geometry.with_lower_pulley_heights(value)
        v = g.anchor_points()[None] - (p[mask][:, None, :] + g.body_points()[None])
        out[mask] = np.sqrt((v * v).sum(axis=-1))
    return out


def sagging_cable_lengths(plan: PrintPlan, geometry, t, rope, mass, cg_offset, t_min,
                          t_max) -> np.ndarray:
    """(N, m) unstretched cable lengths L0 the winches pay out along the plan with sagging
    cables: the sagging equilibrium (`c4drake.model.sagging.sagging_equilibrium`) at each time against
    the planned wrench (eq. 3 with m a and the external wrench), warm-started along the path;
    NaN rows where none is found within [t_min, t_max]."""
    t = np.asarray(t, dtype=float)
    p, _, a = plan.trajectory.evaluate(t)
    w = _wrenches(plan.trajectory, t, a, mass, np.asarray(cg_offset, dtype=float))
    h = plan.pulley_heights(t)
    out = np.full((len(t), geometry.num_cables), np.nan)
    warm = None
    for i in range(len(t)):
        g = geometry.with_lower_pulley_heights(h[i])
        eq = sagging_equilibrium(g, p[i], rope, w[i], t_min, t_max, warm_start=warm)
        warm = eq if eq.ok else None
        if eq.ok:
            out[i] = eq.unstretched_lengths
    return out


def joint_gcode(t, lengths, names, comment: str = "") -> str:
    """12-axis joint-space G-code: one G1 per sample with every cable's length (mm, absolute),
    in inverse-time feed (G93: F = 1 / the move's minutes), so each line takes its Δt."""
    lines = [f"; {c}" for c in comment.splitlines()]
    lines += ["; axes: " + " ".join(f"{a}={n}" for a, n in zip(JOINT_AXES, names)),
              "G21", "G90", "G93"]
    mm = 1e3 * np.asarray(lengths)
    lines.append("G92 " + " ".join(f"{a}{v:.4f}" for a, v in zip(JOINT_AXES, mm[0])))
    for i in range(1, len(t)):
        dt = t[i] - t[i - 1]
        lines.append("G1 " + " ".join(f"{a}{v:.4f}" for a, v in zip(JOINT_AXES, mm[i]))
                     + f" F{60.0 / dt:.6g}")
    return "\n".join(lines) + "\n"

