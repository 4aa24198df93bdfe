"""Issue 31 in the statics and the commands: the workspace under wind (its steady drag on the
end-effector in the load, ½ ρ C_d A U² on the wrench's horizontal force; still air: today's maps
exactly) and the cable–cable and cable–frame distances `c4drake workspace` and `c4drake print`
report, against `c4drake.model.interference` on the same poses, with their units."""

import json
from pathlib import Path

import numpy as np
import pytest

from c4drake import cli
from c4drake.model.frame import FrameConfig
from c4drake.model.geometry import C4Geometry
from c4drake.model.interference import interference
from c4drake.model.wind import WindConfig
from c4drake.model.wrench import required_wrench
from c4drake.scenario import load_scenario
from c4drake.studies import workspace as ws
from c4drake.studies.interference import least_distances, path_interference

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
RHO, CD, AREA = 1.225, 1.2, 1.0
RIGID = FrameConfig(modulus=np.inf)
W = required_wrench(101.93679918450561)
SMALL_GCODE = ("G21\nG90\nM83\nG0 X-400 Y-250 Z50\nG1 X500 E1350 F15000\nG1 Y250 E750\n"
               "G0 X0 Y-220\nG1 Y220 E660\n")


@pytest.mark.parametrize("speed, direction", [(5.0, 0.0), (15.0, 60.0), (25.0, 200.0)])
def test_a_wind_of_u_adds_half_rho_cd_a_u_squared_to_the_horizontal_force(speed, direction):
    wind = WindConfig(mean_speed=speed, direction=direction, profile="uniform")
    positions = np.array([[0.0, 0.0, 3.0], [10.0, -5.0, 25.0], [-20.0, 20.0, 46.0]])
    loads = ws.wind_wrenches(W, positions, wind)
    drag = 0.5 * RHO * CD * AREA * speed ** 2
    e = np.array([np.cos(np.deg2rad(direction)), np.sin(np.deg2rad(direction))])
    np.testing.assert_allclose(W[:2] - loads[:, :2], np.tile(drag * e, (3, 1)), rtol=0,
                               atol=1e-9 * drag)
    assert np.all(loads[:, 2:] == W[2:])
    assert ws.wind_wrenches(W, positions, None) is None
    assert ws.wind_wrenches(W, positions, WindConfig()) is None


def test_still_air_gives_todays_maps_and_height_limits_exactly():
    g = C4Geometry()
    grid = ws.horizontal_grid(g, 5.0, 7)
    today = ws.feasible_map(g, grid, [3.0, 20.0], W, 100.0, 2000.0, capacity=True)
    calm = ws.feasible_map(g, grid, [3.0, 20.0], W, 100.0, 2000.0, capacity=True,
                           wind=WindConfig())
    assert np.array_equal(today.tension_margin, calm.tension_margin)
    assert np.array_equal(today.capacity_margin, calm.capacity_margin)
    a = ws.height_limit(g, (15.0, 0.0), W, 100.0, 2000.0)
    b = ws.height_limit(g, (15.0, 0.0), W, 100.0, 2000.0, wind=WindConfig())
    assert a.intervals == b.intervals


def test_the_wind_shrinks_the_map_by_its_load():
    g = C4Geometry()
    grid = ws.horizontal_grid(g, 5.0, 7)
    wind = WindConfig(mean_speed=25.0, profile="uniform")
    windy = ws.feasible_map(g, grid, [20.0], W, 100.0, 2000.0, wind=wind)
    # each point's margin is the LP's for the wrench with the drag taken up, point by point
    loads = ws.wind_wrenches(W, grid.positions.reshape(-1, 3), wind)
    expected = [ws.tension_margins(g.with_lower_pulley_heights(20.0), [p], w, 100.0, 2000.0)[0]
                for p, w in zip(grid.positions.reshape(-1, 3), loads)]
    np.testing.assert_array_equal(windy.tension_margin.reshape(-1), expected)
    today = ws.feasible_map(g, grid, [20.0], W, 100.0, 2000.0)
    assert windy.feasible_fraction()[0] < today.feasible_fraction()[0]


def _run(args, out):
    assert cli.main(args + ["--out", str(out), "--no-progress"]) == 0
    return json.loads((out / "summary.json").read_text())


def test_workspace_reports_the_cables_least_distances_over_each_map(tmp_path):
    summary = _run(["workspace", str(DIAGRAMS / "paper_circle.yaml"), "--n", "5", "--z", "5",
                    "--azimuth", "0", "--heights", "3", "20", "--xy", "0,0",
                    "--outline-samples", "5", "--cable-clearance", "0.4", "--set",
                    "{wind: {mean_speed: 12}}"], tmp_path / "out")
    scenario = load_scenario(DIAGRAMS / "paper_circle.yaml", "{wind: {mean_speed: 12}}")
    g = scenario.geometry
    grid = ws.horizontal_grid(g, 5.0, 5)
    windy = ws.feasible_map(g, grid, [3.0, 20.0], W, 0.0, 10_000.0, wind=scenario.wind)
    assert summary["maps"][0]["feasible_fraction"] == windy.feasible_fraction().tolist()
    entry = summary["maps"][0]["interference"][1]                    # z = 5 m, h = 20 m
    h20 = g.with_lower_pulley_heights(20.0)
    result = interference(h20, RIGID, grid.positions)
    assert entry["min_cable_cable_distance_m"] == result.least_cable_distance.min()
    assert entry["min_cable_frame_distance_m"] == result.least_tower_distance.min()
    k = np.unravel_index(np.argmin(result.least_cable_distance), grid.positions.shape[:2])
    assert entry["cable_cable_ee_position_m"] == grid.positions[k].tolist()
    i, j = result.closest_cables[k]
    assert entry["cable_cable_pair"] == [g.cable_names[i], g.cable_names[j]]
    assert entry["free_fraction"] == result.clear(0.4).mean()
    overall = summary["interference"]
    assert overall["clearance_m"] == 0.4
    assert overall["min_cable_cable_distance_m"] == min(
        e["min_cable_cable_distance_m"] for m in summary["maps"] for e in m["interference"])
    units = summary["units"]
    for key in ("min_cable_cable_distance_m", "min_cable_frame_distance_m", "clearance_m",
                "cable_cable_point_m", "cable_frame_ee_position_m"):
        assert units[key] == "m"
    assert units["mean_speed"] == "m/s" and summary["wind"]["mean_speed"] == 12.0
    assert "slice_z5_interference.png" in summary["files"]
    # the straight cables' distances do not see the wind
    calm = _run(["workspace", str(DIAGRAMS / "paper_circle.yaml"), "--n", "5", "--z", "5",
                 "--azimuth", "0", "--heights", "3", "20", "--xy", "0,0", "--outline-samples",
                 "5", "--cable-clearance", "0.4", "--no-plots"], tmp_path / "calm")
    assert calm["wind"]["mean_speed"] == 0.0
    assert calm["maps"][0]["interference"] == summary["maps"][0]["interference"]


def test_print_reports_the_cables_least_distances_along_its_path(tmp_path):
    gcode = tmp_path / "small.gcode"
    gcode.write_text(SMALL_GCODE)
    out = tmp_path / "out"
    summary = _run(["print", str(DIAGRAMS / "house_print.yaml"), str(gcode), "--no-simulate"],
                   out)
    found = summary["interference"]
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    t, p = rows[:, 0], rows[:, [header.index(c) for c in ("x", "y", "z")]]
    h = rows[:, header.index("pulley_height")]
    # pose by pose with the model (the CSV's 10 digits: 1e-9 m)
    g = load_scenario(DIAGRAMS / "house_print.yaml").geometry
    cable = [interference(g.with_lower_pulley_heights(hk), RIGID, pk) for pk, hk in zip(p, h)]
    least = [c.least_cable_distance for c in cable]
    assert found["poses"] == len(t)
    assert abs(found["min_cable_cable_distance_m"] - min(least)) < 1e-9
    assert abs(found["min_cable_frame_distance_m"]
               - min(c.least_tower_distance for c in cable)) < 1e-9
    k = int(np.argmin(least))
    assert abs(found["cable_cable_time_s"] - t[k]) < 1e-9
    i, j = cable[k].closest_cables
    assert found["cable_cable_pair"] == [g.cable_names[i], g.cable_names[j]]
    units = summary["units"]
    assert units["min_cable_cable_distance_m"] == "m" and units["cable_cable_time_s"] == "s"
    assert units["min_cable_frame_distance_m"] == "m"
    report = json.loads((out / "report.json").read_text())
    assert report["interference"] == found


def test_path_interference_equals_the_model_pose_by_pose():
    g = C4Geometry()
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-20, 20, 9), rng.uniform(-20, 20, 9),
                         rng.uniform(2, 30, 9)])
    h = np.array([0.0, 3.0, 3.0, 0.0, 10.0, 3.0, 10.0, 0.0, 0.0])
    result = path_interference(g, RIGID, p, h)
    for k in range(9):
        one = interference(g.with_lower_pulley_heights(h[k]), RIGID, p[k])
        assert np.array_equal(result.cable_distance[k], one.cable_distance)
        assert np.array_equal(result.tower_distance[k], one.tower_distance)
    entry = least_distances(result, g, p, np.arange(9.0))
    k = int(np.argmin(result.least_tower_distance))
    assert entry["min_cable_frame_distance_m"] == result.least_tower_distance[k]
    assert entry["cable_frame_time_s"] == float(k)
    cable, tower = np.unravel_index(np.argmin(result.tower_distance[k]), (12, 4))
    assert entry["cable_frame_pair"] == [g.cable_names[cable], f"tower {tower + 1}"]
    np.testing.assert_array_equal(entry["cable_frame_point_m"],
                                  result.tower_points[k, cable, tower])
