"""Print planning: the segment–box distance, the house's cable clearance checked by an
independent distance computation, and a toolpath made to collide reported, not printed."""

import dataclasses
import json
import types
from pathlib import Path

import numpy as np
import pytest

from c4drake import cli
from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import required_wrench
from c4drake.printing.gcode import parse_gcode, read_gcode
from c4drake.printing.planning import (Boxes, PrintConfig, catenary_clearance, clearance_segment,
                                       plan_print, point_box_distance, segment_box_distance)
from c4drake.run.print_simulation import print_clearances
from c4drake.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
SCENARIO = DIAGRAMS / "house_print.yaml"


def _plan(toolpath):
    s = load_scenario(SCENARIO, check_motion=False)
    return s, plan_print(toolpath, s.geometry, s.plant.mass, s.plant.cg_offset,
                         s.allocator.t_min, s.allocator.t_max, s.printing)


def test_segment_box_distance_equals_a_dense_scan():
    rng = np.random.default_rng(3)
    n = 80
    angle = rng.uniform(0, 2 * np.pi, n)
    boxes = Boxes(rng.uniform(-1, 1, (n, 3)), np.column_stack([np.cos(angle), np.sin(angle)]),
                  rng.uniform(0.05, 0.5, (n, 3)), np.zeros(n, int), np.zeros(n, int))
    p0, p1 = rng.uniform(-3, 3, (n, 3)), rng.uniform(-3, 3, (n, 3))
    d = segment_box_distance(p0, p1, boxes, np.arange(n))
    t = np.linspace(0.0, 1.0, 4001)
    points = p0[:, None] + t[None, :, None] * (p1 - p0)[:, None]
    rel = points - boxes.centres[:, None]
    e = boxes.axes[:, None]
    local = np.stack([rel[..., 0] * e[..., 0] + rel[..., 1] * e[..., 1],
                      rel[..., 1] * e[..., 0] - rel[..., 0] * e[..., 1], rel[..., 2]], -1)
    scan = np.linalg.norm(np.maximum(np.abs(local) - boxes.half[:, None], 0), axis=-1).min(1)
    step = np.linalg.norm(p1 - p0, axis=1) / 4000
    assert np.all(d <= scan + 1e-12)
    assert np.all(d >= scan - 0.5 * step - 1e-12)
    assert np.sum(d == 0) > 0 and np.sum(d > 0) > 0      # both cases occur


def test_the_clearance_link_joins_the_nearest_cable_to_the_part():
    rng = np.random.default_rng(5)
    n = 30
    angle = rng.uniform(0, 2 * np.pi, n)
    boxes = Boxes(rng.uniform(-1, 1, (n, 3)), np.column_stack([np.cos(angle), np.sin(angle)]),
                  rng.uniform(0.05, 0.3, (n, 3)), np.zeros(n, int), np.zeros(n, int))
    starts, ends = rng.uniform(-4, 4, (12, 3)) + [0, 0, 6], rng.uniform(-9, 9, (12, 3))
    d, cable, on_cable, on_part = clearance_segment(starts, ends, boxes)
    every = segment_box_distance(starts[:, None], ends[:, None], boxes, np.arange(n)[None])
    assert d == every.min() and cable == np.unravel_index(every.argmin(), every.shape)[0]
    assert d > 0.0
    assert np.linalg.norm(on_part - on_cable) == pytest.approx(d, abs=1e-12)
    # on the cable: between its ends, on its line
    u = (on_cable - starts[cable]) @ (ends[cable] - starts[cable]) / np.sum(
        (ends[cable] - starts[cable]) ** 2)
    assert 0.0 <= u <= 1.0
    np.testing.assert_allclose(on_cable, starts[cable] + u * (ends[cable] - starts[cable]),
                               atol=1e-12)
    # on the part: on (inside) one of the boxes
    local = on_part - boxes.centres
    e = boxes.axes
    q = np.column_stack([local[:, 0] * e[:, 0] + local[:, 1] * e[:, 1],
                         local[:, 1] * e[:, 0] - local[:, 0] * e[:, 1], local[:, 2]])
    assert point_box_distance(q, boxes.half).min() < 1e-12
    assert clearance_segment(starts, ends, boxes.select(np.zeros(n, bool)))[:2] == (np.inf, -1)


def test_print_clearances_check_the_leading_travel_against_the_layers_below():
    """As the planner: the travel to layer 2 against layer 1 only (layer 2 is not laid yet; it
    would be 0.05 m nearer), layer 2 itself against both."""
    scenario, plan = _plan(parse_gcode("G21\nG90\nM83\n" + _square(0, 0, 50) + _square(0, 0, 100),
                                       "two.gcode"))
    second = plan.layers[1]
    travel = plan.trajectory.pieces[second.first_piece]
    assert travel.kind == "travel"
    t = np.array([second.start_time + 0.01, second.start_time + travel.duration + 1.0])
    p = plan.trajectory.evaluate(t)[0]
    result = types.SimpleNamespace(t=t, position=p, orientation=np.zeros((2, 3)),
                                   scenario=scenario)
    d, links = print_clearances(result, plan, [0, 1])
    anchors = scenario.geometry.with_lower_pulley_heights(second.pulley_height).anchor_points()
    body = scenario.geometry.body_points()
    below = plan.boxes.select(plan.boxes.segment < 1)
    both = plan.boxes.select(plan.boxes.segment <= 1)
    assert d[0] == clearance_segment(p[0] + body, anchors, below)[0]
    assert d[1] == clearance_segment(p[1] + body, anchors, both)[0]
    assert clearance_segment(p[0] + body, anchors, both)[0] == pytest.approx(d[0] - 0.05,
                                                                             abs=1e-3)
    assert np.linalg.norm(links[0][1] - links[0][0]) == pytest.approx(d[0], abs=1e-12)


def _house_boxes(text, width=0.06, layer=0.05):
    """The beads of house.gcode as (centre, axis, half extents, top), read here from the file."""
    position, rows = np.zeros(3), []
    for line in text.splitlines():
        code = line.split(";")[0].split()
        if not code or code[0] not in ("G0", "G1"):
            continue
        words = {w[0]: float(w[1:]) / 1e3 for w in code[1:]}
        target = np.array([words.get(a, position[i]) for i, a in enumerate("XYZ")])
        if code[0] == "G1" and "E" in words:
            d = target[:2] - position[:2]
            length = np.linalg.norm(d)
            rows.append((np.append((target[:2] + position[:2]) / 2, target[2] - layer / 2),
                         d / length, [length / 2 + width / 2, width / 2, layer / 2], target[2]))
        position = target
    return rows


def test_house_cables_clear_the_part_checked_independently():
    text = (DIAGRAMS / "house.gcode").read_text()
    scenario, plan = _plan(read_gcode(DIAGRAMS / "house.gcode"))
    assert plan.failure is None and len(plan.layers) == 4
    assert all(layer.clearance > scenario.printing.clearance for layer in plan.layers)
    beads = _house_boxes(text)
    tops = np.array([b[3] for b in beads])
    centres = np.array([b[0] for b in beads])
    axes = np.array([b[1] for b in beads])
    half = np.array([b[2] for b in beads])
    corners_lo = (centres - np.abs(half[:, :1]) - half[:, 1:2])[:, :2].min(0)
    corners_hi = (centres + np.abs(half[:, :1]) + half[:, 1:2])[:, :2].max(0)
    trajectory = plan.trajectory
    ends = np.cumsum([p.duration for p in trajectory.pieces])
    t = np.unique(np.concatenate([np.arange(0.0, trajectory.duration(), 1.0), ends - 1e-9]))
    positions = trajectory.evaluate(t)[0]
    starts = [layer.start_time for layer in plan.layers]
    segment = np.searchsorted(starts, t, side="right") - 1
    reach, spacing = 1.0, 0.01
    worst = np.inf
    for i in range(len(t)):
        k = segment[i]
        layer_top = plan.layers[k].z
        first = plan.layers[k].first_piece
        leading = trajectory.pieces[first].kind == "travel" and t[i] < ends[first]
        # The layers printed up to this one; on the travel that leads to it, those below it.
        inside = tops < layer_top - 1e-9 if leading else tops <= layer_top + 1e-9
        geometry = C4Geometry(lower_pulley_heights=[plan.layers[k].pulley_height] * 4)
        a = positions[i] + geometry.body_points()
        b = geometry.anchor_points()
        # Only the part of each cable within `reach` of the part's bounding box can come closer
        # than `reach`: clip the cable to that box (slabs), sample the rest densely.
        lo = np.append(corners_lo - reach, -np.inf)
        hi = np.append(corners_hi + reach, tops[inside].max(initial=0.0) + reach)
        d = b - a
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = np.where(d != 0, (lo - a) / d, np.where((a >= lo) & (a <= hi), -np.inf, np.inf))
            t1 = np.where(d != 0, (hi - a) / d, np.where((a >= lo) & (a <= hi), np.inf, -np.inf))
        enter = np.clip(np.minimum(t0, t1).max(1), 0, 1)
        leave = np.clip(np.maximum(t0, t1).min(1), 0, 1)
        for c in np.flatnonzero(leave > enter):
            length = (leave[c] - enter[c]) * np.linalg.norm(d[c])
            u = np.linspace(enter[c], leave[c], max(2, int(length / spacing) + 2))
            points = a[c] + u[:, None] * d[c]
            rel = points[:, None] - centres[inside][None]
            e = axes[inside][None]
            local = np.stack([rel[..., 0] * e[..., 0] + rel[..., 1] * e[..., 1],
                              rel[..., 1] * e[..., 0] - rel[..., 0] * e[..., 1], rel[..., 2]],
                             -1)
            dist = np.linalg.norm(np.maximum(np.abs(local) - half[inside][None], 0),
                                  axis=-1).min(axis=1)
            step = length / (len(u) - 1)
            # The distance to the part changes by at most the step between two samples.
            worst = min(worst, (0.5 * (dist[:-1] + dist[1:] - step)).min())
    assert worst > 0.0
    # `worst` is a lower bound at most half a step (5 mm) below the distance (1.1 mm here):
    # the planner's clearance (exact, at its own samples) agrees to 2 mm.
    assert worst == pytest.approx(min(layer.clearance for layer in plan.layers), abs=2e-3)


def _square(cx, cy, z, half=500):
    return (f"G0 X{cx - half} Y{cy - half} Z{z}\nG1 X{cx + half} E1000 F15000\n"
            f"G1 Y{cy + half} E1000\nG1 X{cx - half} E1000\nG1 Y{cy - half} E1000\n")


#: A 1.2 m tower printed first by the post of corner 3, then a layer at the floor elsewhere
#: (a slicer's "one object after the other"): cable 7 must cross the tower.
TOWERS = ("G21\nG90\nM83\n" + "".join(_square(-15000, -15000, z) for z in (400, 800, 1200))
          + _square(5000, 5000, 50))


def test_a_layer_is_refused_below_the_clearance_and_accepted_above_it():
    """One square layer: its best clearance is the 0.3 m between the bead and the upper cables'
    attachment, the end-effector's bottom vertex ee_side / 2 above P and the nozzle tip 0.8 m
    below P, whatever the lower-pulley height. Asked for 1 mm more, the layer is refused; for
    1 mm less, accepted with that clearance."""
    scenario = load_scenario(SCENARIO, check_motion=False)
    best = -scenario.printing.nozzle_offset[2] - 0.5 * scenario.geometry.ee_side
    assert best == pytest.approx(0.3, abs=1e-12)
    toolpath = parse_gcode("G21\nG90\nM83\n" + _square(0, 0, 50), "square.gcode")

    def plan(clearance):
        config = dataclasses.replace(scenario.printing, clearance=clearance)
        return plan_print(toolpath, scenario.geometry, scenario.plant.mass,
                          scenario.plant.cg_offset, scenario.allocator.t_min,
                          scenario.allocator.t_max, config)
    refused = plan(best + 1e-3)
    assert refused.layers == [] and refused.trajectory is None
    assert refused.failure.startswith("square.gcode: layer 1 (Z = 50 mm, from line 5) cannot be "
                                      "printed interference-free: no lower-pulley height gives "
                                      "the clearance 0.301 m: the best")
    # (Several upper cables and every height tie at 0.3 m: which one is named is not asserted.)
    assert " leaves 0.3 m between cable " in refused.failure
    accepted = plan(best - 1e-3)
    assert accepted.failure is None and len(accepted.layers) == 1
    assert accepted.layers[0].clearance == pytest.approx(best, abs=1e-9)


def test_a_colliding_toolpath_is_reported(tmp_path):
    _, plan = _plan(parse_gcode(TOWERS, "towers.gcode"))
    assert len(plan.layers) == 3
    assert plan.failure.startswith("towers.gcode: layer 4 (Z = 50 mm, from line 19) cannot be "
                                   "printed interference-free")
    assert "leaves 0 m between cable 7 (straight) and the bead of line" in plan.failure


def test_the_command_reports_a_collision_and_prints_nothing(tmp_path, capsys):
    path = tmp_path / "towers.gcode"
    path.write_text(TOWERS)
    out = tmp_path / "out"
    status = cli.main(["print", str(SCENARIO), str(path), "--out", str(out),
                       "--no-progress"])
    assert status == 1
    assert "cannot be printed interference-free" in capsys.readouterr().err
    report = json.loads((out / "report.json").read_text())
    assert "cable 7" in report["failure"] and not report["simulated"]
    assert sorted(p.name for p in out.iterdir()) == ["report.json", "summary.json"]


def test_printing_moves_must_be_horizontal():
    with pytest.raises(InputError, match=r"^slope\.gcode:3: a printing move must be horizontal"):
        _plan(parse_gcode("G21\nG1 X0 Y0 Z100 F1000\nG1 X500 Z150 E10\n", "slope.gcode"))


def test_a_bad_printing_field_is_named():
    with pytest.raises(InputError, match=r"printing\.bead_width = -1.0: must be a positive"):
        load_scenario(SCENARIO, "{printing: {bead_width: -1.0}}", check_motion=False)
    with pytest.raises(InputError, match=r"printing\.pulley_height_range"):
        PrintConfig(pulley_height_range=[3.0, 1.0]).validate()


def test_sagging_cables_are_checked_on_their_catenaries():
    scenario = load_scenario(SCENARIO, check_motion=False)
    rope = scenario.plant.cable.catenary()
    toolpath = parse_gcode("G21\nG90\nM83\nG0 X-1000 Y-1000 Z50\nG1 X1000 E3000 F15000\n"
                           "G1 Y1000 E3000\nG1 X-1000 E3000\nG1 Y-1000 E3000\n", "square.gcode")
    plans = {}
    for sag in (False, True):
        config = dataclasses.replace(scenario.printing, sag=sag)
        plans[sag] = plan_print(toolpath, scenario.geometry, scenario.plant.mass,
                                scenario.plant.cg_offset, scenario.allocator.t_min,
                                scenario.allocator.t_max, config, rope=rope)
    straight, sagging = plans[False].layers[0], plans[True].layers[0]
    # The upper cables hang below their chords near the end-effector: less clearance, still > 0.
    assert 0.05 < sagging.clearance < straight.clearance
    # Independently: at points of the print, each sagging equilibrium's catenaries densely
    # sampled against the boxes, point by point.
    trajectory, boxes = plans[True].trajectory, plans[True].boxes
    t = np.linspace(0.0, trajectory.duration(), 7)[1:-1]
    p, _, a = trajectory.evaluate(t)
    mass, cg = scenario.plant.mass, np.asarray(scenario.plant.cg_offset)
    w = np.array([required_wrench(mass, cg, trajectory.external_wrench(x)) for x in t]) \
        + np.hstack([mass * a, np.cross(cg, mass * a)])
    limits = scenario.allocator.t_min, scenario.allocator.t_max
    clearance, ok = catenary_clearance(scenario.geometry, p, w, rope, boxes, *limits)
    assert ok.all()
    for i in range(len(t)):
        eq = sagging_equilibrium(scenario.geometry, p[i], rope, w[i], *limits)
        points = eq.catenary.points(4001)
        rel = points[..., None, :] - boxes.centres
        e = boxes.axes
        local = np.stack([rel[..., 0] * e[:, 0] + rel[..., 1] * e[:, 1],
                          rel[..., 1] * e[:, 0] - rel[..., 0] * e[:, 1], rel[..., 2]], -1)
        dense = np.linalg.norm(np.maximum(np.abs(local) - boxes.half, 0), axis=-1).min(
            axis=(1, 2))
        near = dense < 5.0
        np.testing.assert_allclose(clearance[i][near], dense[near], atol=2e-3)


# --- issue 26, item 3: a toolpath below the ground ----------------------------------------------
# The ground (the build plate) is the frame's z = 0; the tip is at origin_offset + (X, Y, Z).

def _layer(z_mm, travel_z_mm=None):
    """A travel to a 1 m line at Z = z_mm (line 5), a travel to Z = travel_z_mm (line 6,
    default the layer's Z) and back, and a second line (line 8)."""
    travel = z_mm if travel_z_mm is None else travel_z_mm
    return (f"G21\nG90\nM83\nG0 X-500 Y-500 Z{z_mm}\nG1 X500 E1000 F15000\n"
            f"G0 X500 Y0 Z{travel}\nG0 Z{z_mm}\nG1 X-500 E1000\n")


def _plan_with_origin(text, origin_z):
    s = load_scenario(SCENARIO, check_motion=False)
    printing = dataclasses.replace(s.printing, origin_offset=[0.0, 0.0, origin_z])
    return plan_print(parse_gcode(text, "low.gcode"), s.geometry, s.plant.mass,
                      s.plant.cg_offset, s.allocator.t_min, s.allocator.t_max, printing)


@pytest.mark.parametrize("text, origin_z, message", [
    (_layer(-5), 0.0, r"^low\.gcode:5: the nozzle tip at Z = -5 mm is at z = -0\.005 m in the "
                      r"frame \(printing\.origin_offset z = 0 m\), below the ground \(the build "
                      r"plate, the frame's z = 0\): a printing move's tip must be above it$"),
    (_layer(5), -0.01, r"^low\.gcode:5: the nozzle tip at Z = 5 mm is at z = -0\.005 m in the "
                       r"frame \(printing\.origin_offset z = -0\.01 m\), below the ground"),
    (_layer(50, -20), 0.0, r"^low\.gcode:6: the nozzle tip at Z = -20 mm is at z = -0\.02 m .*"
                           r"below the ground .*: the tip may not go below it$"),
    (_layer(0), 0.0, r"^low\.gcode:5: the nozzle tip at Z = 0 mm is at z = 0 m .*, on the "
                     r"ground .*: a printing move's tip must be above it$"),
], ids=["layer at -5 mm", "below after origin_offset", "travel below", "layer on the ground"])
def test_a_toolpath_below_the_ground_is_refused_naming_the_line(text, origin_z, message):
    with pytest.raises(InputError, match=message) as error:
        _plan_with_origin(text, origin_z)
    assert "\n" not in str(error.value)


def test_the_ground_is_in_the_frame_not_the_file():
    """Z = −5 mm with the G-code origin 10 mm above the ground: the tip 5 mm up, planned."""
    plan = _plan_with_origin(_layer(-5), 0.01)
    assert plan.failure is None and len(plan.layers) == 1
    assert plan.layers[0].z == pytest.approx(0.005, abs=1e-12)
    # moves before the first printing move are not made: below the ground, they are no error
    plan = _plan_with_origin("G21\nG90\nM83\nG0 X0 Y0 Z-30\n" + _layer(50).split("\n", 3)[3],
                             0.0)
    assert plan.failure is None


def test_the_command_refuses_a_layer_below_the_ground(tmp_path, capsys):
    path = tmp_path / "low.gcode"
    path.write_text(_layer(-5))
    out = tmp_path / "out"
    status = cli.main(["print", str(SCENARIO), str(path), "--out", str(out),
                       "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert err[0].startswith(f"c4drake print: error: {path}:5: the nozzle tip at Z = -5 mm is at "
                             "z = -0.005 m in the frame")
    assert "below the ground" in err[0] and "Traceback" not in err[0]
    assert not out.exists()
