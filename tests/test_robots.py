"""Generic robots (issue 20): the CASPR reader against its fixture's numbers, J at any pose
against an independent computation, the gravity wrench's CoM offset by moments, the scenario
schema's generic robot and its one-line errors."""

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from c4drake.errors import InputError
from c4drake.model.robots import GenericRobot, from_caspr
from c4drake.model.tensions import TensionQP
from c4drake.scenario import Scenario, apply_robot, load_scenario

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "caspr"
BODIES, CABLES = FIXTURES / "box8_bodies.xml", FIXTURES / "box8_cables.xml"
ROBOTS = Path(__file__).resolve().parent.parent / "diagrams" / "robots"

#: The fixture's numbers, as written in its two files.
ANCHORS = [[-2.5, 1.5, 3.0], [2.5, 1.5, 3.0], [2.5, -1.5, 3.0], [-2.5, -1.5, 3.0],
           [-2.5, 1.5, 0.0], [2.5, 1.5, 0.0], [2.5, -1.5, 0.0], [-2.5, -1.5, 0.0]]
UPPER = [[-0.2, 0.15, 0.1], [0.2, 0.15, 0.1], [0.2, -0.15, 0.1], [-0.2, -0.15, 0.1]]
LOWER = [[-0.25, 0.1, -0.1], [0.25, 0.1, -0.1], [0.25, -0.1, -0.1], [-0.25, -0.1, -0.1]]
MASS, COM = 12.5, np.array([0.02, -0.03, 0.05])
INERTIA = [[0.9, -0.04, 0.06], [-0.04, 1.1, -0.02], [0.06, -0.02, 0.7]]


def test_caspr_reader_gives_the_fixtures_numbers():
    robot = from_caspr(BODIES, CABLES)
    np.testing.assert_array_equal(robot.geometry.anchor_points(), ANCHORS)
    np.testing.assert_array_equal(robot.geometry.body_points(), LOWER + UPPER)
    assert robot.mass == MASS and robot.name == "box8 fixture"
    np.testing.assert_array_equal(robot.com, COM)
    np.testing.assert_array_equal(robot.inertia, INERTIA)
    np.testing.assert_array_equal(robot.t_min, [10.0] * 8)
    np.testing.assert_array_equal(robot.t_max, [400.0] * 4 + [300.0] * 4)
    assert robot.geometry.cable_names == tuple(f"cable {k}" for k in range(1, 9))


def test_caspr_cable_set_with_attachments_relative_to_the_com():
    robot = from_caspr(BODIES, CABLES, cable_set="straight")
    np.testing.assert_array_equal(robot.geometry.anchor_points(), ANCHORS)
    # attachment_reference="com": the file holds b_k − c, the reader gives b_k.
    np.testing.assert_allclose(robot.geometry.body_points(), UPPER + LOWER, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(robot.t_min, [5.0] * 8)


def independent_jacobian(anchors, body, p, rpy):
    """J = [L̂_k ; r_k × L̂_k] (eq. 4) with Drake's rotation and numpy's cross, per cable."""
    R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
    columns = []
    for a, b in zip(np.asarray(anchors), np.asarray(body)):
        r = R @ b
        L = a - p - r
        L = L / np.linalg.norm(L)
        columns.append(np.concatenate([L, np.cross(r, L)]))
    return np.array(columns).T


def test_jacobian_at_random_poses_and_orientations(rng):
    robot = from_caspr(BODIES, CABLES)
    from c4drake.studies.robot_workspace import pose_jacobians

    for _ in range(20):
        p = rng.uniform([-1.5, -1.0, 0.8], [1.5, 1.0, 2.2])
        rpy = rng.uniform(-0.5, 0.5, 3)
        R = RollPitchYaw(rpy).ToRotationMatrix().matrix()
        expected = independent_jacobian(ANCHORS, LOWER + UPPER, p, rpy)
        np.testing.assert_allclose(robot.geometry.jacobian(p, R), expected, rtol=0, atol=1e-14)
        np.testing.assert_allclose(pose_jacobians(robot.geometry, [p], R)[0], expected,
                                   rtol=0, atol=1e-14)


def test_gravity_wrench_holds_the_platform_about_its_com(rng):
    """Balanced by moments: tensions with J T = w(R) leave no moment about the CoM R c, and the
    wrench's moment about P is that of the weight at R c, not zero."""
    robot = from_caspr(BODIES, CABLES)
    qp = TensionQP(t_min=robot.t_min, t_max=robot.t_max, num_cables=8)
    weight = np.array([0.0, 0.0, -9.81 * MASS])
    for _ in range(5):
        R = RollPitchYaw(rng.uniform(-0.08, 0.08, 3)).ToRotationMatrix().matrix()
        p = rng.uniform([-0.5, -0.3, 1.2], [0.5, 0.3, 1.8])
        w = robot.gravity_wrench(R)
        np.testing.assert_allclose(w[:3], -weight, rtol=0, atol=1e-12)
        np.testing.assert_allclose(w[3:], -np.cross(R @ COM, weight), rtol=0, atol=1e-12)
        assert np.linalg.norm(w[3:]) > 1.0
        result = qp.solve(robot.geometry.jacobian(p, R), w)
        assert result.status == "ok"
        T = result.tensions
        r = robot.geometry.body_points() @ R.T
        L = robot.geometry.unit_vectors(p, R)
        forces = T[:, None] * L
        np.testing.assert_allclose(forces.sum(axis=0), -weight, rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.cross(r - R @ COM, forces).sum(axis=0), 0.0, rtol=0,
                                   atol=1e-6)


def _variant(tmp_path, path, old, new, name):
    text = path.read_text()
    assert old in text
    out = tmp_path / name
    out.write_text(text.replace(old, new, 1))
    return out


@pytest.mark.parametrize("which, old, new, message", [
    ("bodies", '<link_rigid num="1" name="box8 fixture">',
     '<link_rigid num="2" name="extra"><joint type="SPATIAL_EULER_XYZ"/></link_rigid>'
     '<link_rigid num="1" name="box8 fixture">',
     r"<links> has 2 links; only single-body models"),
    ("bodies", 'type="SPATIAL_EULER_XYZ"', 'type="REVOLUTE_Z"',
     r"<link_rigid num='1'>: <joint type='REVOLUTE_Z'>: unsupported; only a spatial joint"),
    ("bodies", '<inertia ref="com">', '<inertia ref="joint">',
     r"<inertia ref='joint'>: must be given about the CoM"),
    ("bodies", "<mass>12.5</mass>", "<mass>heavy</mass>", r"<mass> = 'heavy': must be 1 finite"),
    ("bodies", "<Izz>0.7</Izz>", "<Izz>7.0</Izz>", r"triangle inequality"),
    ("cables", "  </cable_set>", '<cable_vsd name="cable 9"/></cable_set>',
     r"<cable_vsd name='cable 9'>: unsupported cable type; only <cable_ideal>"),
    ("cables", "<link>1</link>", "<link>2</link>",
     r"<cable_ideal name='cable 1'>: attachments on links \['0', '2'\]"),
    ("cables", "<force_max>400</force_max>", "<force_max>5</force_max>", r"t_max = "),
    ("cables", "</cables>", "", r":\d+:\d+: not well-formed XML"),
])
def test_unsupported_or_bad_caspr_elements_are_named(tmp_path, which, old, new, message):
    bodies, cables = BODIES, CABLES
    if which == "bodies":
        bodies = _variant(tmp_path, BODIES, old, new, "bodies.xml")
    else:
        cables = _variant(tmp_path, CABLES, old, new, "cables.xml")
    with pytest.raises(InputError) as error:
        from_caspr(bodies, cables)
    assert "\n" not in str(error.value)
    assert re.search(message, str(error.value)), str(error.value)


def test_unknown_cable_set_lists_the_files_sets():
    with pytest.raises(InputError, match=r"cable_set = 'other': .* has the cable sets "
                                         r"'crossed', 'straight'"):
        from_caspr(BODIES, CABLES, cable_set="other")


def _numbers_text(**changes):
    fields = {"anchors": ANCHORS, "attachments": LOWER + UPPER, "mass": MASS,
              "com": COM.tolist(), "inertia": INERTIA, "t_min": [10.0], "t_max": [300.0]}
    fields.update(changes)
    lines = "".join(f"  {k}: {v}\n" for k, v in fields.items() if v is not None)
    return ("geometry: !GenericRobot\n" + lines
            + "trajectory: !CircleTrajectory {center: [0.0, 0.0, 1.5], radius: 0.5, "
              "period: 10.0, ramp_time: 2.0}\nduration: 1.0\n")


def test_a_scenario_names_the_caspr_files_or_gives_the_numbers(tmp_path):
    numbers = tmp_path / "numbers.yaml"
    numbers.write_text(_numbers_text())
    files = tmp_path / "sub" / "files.yaml"
    files.parent.mkdir()
    (files.parent / "b.xml").write_text(BODIES.read_text())
    (files.parent / "c.xml").write_text(CABLES.read_text().replace(
        "<force_max>400</force_max>", "<force_max>300</force_max>"))
    files.write_text("geometry: !GenericRobot {caspr_bodies: b.xml, caspr_cables: c.xml}\n"
                     + _numbers_text().split("\n", 8)[-1])
    a, b = load_scenario(numbers), load_scenario(files)
    for s in (a, b):
        np.testing.assert_array_equal(s.geometry.anchor_points(), ANCHORS)
        np.testing.assert_array_equal(s.geometry.body_points(), LOWER + UPPER)
        assert s.plant.mass == MASS and s.plant.cg_offset == COM.tolist()
        np.testing.assert_array_equal(s.plant.inertia, INERTIA)
        assert (s.allocator.t_min, s.allocator.t_max) == (10.0, 300.0)
    assert b.geometry.cable_names[0] == "cable 1" and a.geometry.cable_names[0] == "1"


@pytest.mark.parametrize("changes, extra, message", [
    ({"mass": None}, "", r"geometry.mass: a generic robot needs anchors, attachments, mass"),
    ({"inertia": [[1.0, 0.0], [0.0, 1.0]]}, "", r"geometry.inertia = .*: must be 3 principal"),
    ({"attachments": LOWER}, "", r"geometry.attachments: 4 points for 8 anchors"),
    ({"anchors": [[0.0, 1.0]] * 8}, "", r"geometry.anchors = .*: must be a list of \[x, y, z\]"),
    ({"t_max": [300.0] * 4 + [5.0] * 4}, "",
     r"geometry.t_max = \[300.0, .*, 5.0\]: must be 1 or 8 numbers greater than t_min"),
    ({"t_max": [5.0]}, "", r"geometry.t_max = "),
    ({}, "plant: {mass: 3.0}\n", r"plant.mass = 3.0: a generic robot gives it \(geometry.mass"),
    ({}, "allocator: {t_max: 900.0}\n", r"allocator.t_max = 900.0: a generic robot gives it"),
    ({"box": [[-1.0, -1.0, 1.6], [1.0, 1.0, 3.0]]}, "",
     r"trajectory.center/radius: the path at t = 0 s, .* must lie inside the robot's box"),
    ({"box": [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]}, "", r"geometry.box = .*: must be"),
    ({"caspr_bodies": "'b.xml'"}, "", r"geometry.caspr_bodies/caspr_cables: give both"),
    ({"caspr_bodies": "'b.xml'", "caspr_cables": "'c.xml'", "anchors": None,
      "attachments": None, "mass": None, "com": None, "inertia": None, "t_min": None},
     "", r"geometry.t_max: the CASPR files give the robot; leave t_max out"),
])
def test_generic_robot_mistakes_are_one_line(tmp_path, changes, extra, message):
    path = tmp_path / "bad.yaml"
    path.write_text(_numbers_text(**changes) + extra)
    with pytest.raises(InputError) as error:
        load_scenario(path)
    text = str(error.value)
    assert "\n" not in text and text.startswith(f"{path}: ")
    assert re.search(message, text), text


def test_bad_generic_robot_on_the_command_line_exits_2_without_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(_numbers_text(mass=-1.0))
    run = subprocess.run([sys.executable, "-m", "c4drake.cli", "linearize", str(path), "--at",
                          "0", "0", "1.5"], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parent.parent)
    assert run.returncode == 2
    assert run.stderr.strip().count("\n") == 0 and "Traceback" not in run.stderr
    assert "geometry.mass = -1.0: must be a positive number (kg)" in run.stderr


def test_python_scenario_with_a_generic_robot_needs_its_values():
    robot = GenericRobot(anchors=ANCHORS, attachments=LOWER + UPPER, mass=MASS, com=COM.tolist(),
                         inertia=INERTIA, t_min=[10.0], t_max=[300.0])
    scenario = Scenario(geometry=robot)
    with pytest.raises(InputError, match=r"plant.mass = .*: a generic robot gives it"):
        scenario.validate()
    filled = apply_robot(scenario)
    filled.validate()
    assert filled.plant.mass == MASS and filled.allocator.t_max == 300.0
    c4 = Scenario()
    assert apply_robot(c4) is c4                            # the C4 unchanged


@pytest.mark.parametrize("name", ["cogiro", "ipanema3", "ipanema3_design"])
def test_shipped_robots_load_with_their_published_numbers(name):
    s = load_scenario(ROBOTS / f"{name}.yaml", for_simulation=True)
    robot = s.geometry.robot()
    assert robot.geometry.num_cables == 8
    text = (ROBOTS / f"{name}.yaml").read_text()
    assert ("Gouttefarde" in text) if name == "cogiro" else ("Pott" in text)
    expected = {"cogiro": (91.058, 100.0, 5000.0), "ipanema3": (25.0, 100.0, 3000.0),
                "ipanema3_design": (25.0, 100.0, 3000.0)}[name]
    assert (robot.mass, s.allocator.t_min, s.allocator.t_max) == expected


def test_ipanema3_design_is_wirex_parameter_set():
    """The 11 parameters of WireX's IPAnema3Design (Kraus and Pott, 11.11.2013) give the file's
    anchors and platform points: corner k of the frame's (platform's) upper (lower) rectangle
    inset along x, of its lower (upper) rectangle inset along y, numbered −+, ++, +−, −−."""
    Lf, Wf, Hf, H0, dLf, dWf = 8.0, 3.5, 3.25, 0.25, 0.2, 0.25
    L, W, H, dL, dW = 1.5, 0.5, 0.5, 0.2, 0.1
    signs = np.array([[-1, 1], [1, 1], [1, -1], [-1, -1]])

    def points(length, width, inset_length, inset_width, z_first, z_second):
        first = [[sx * (length / 2 - inset_length), sy * width / 2, z_first] for sx, sy in signs]
        second = [[sx * length / 2, sy * (width / 2 - inset_width), z_second]
                  for sx, sy in signs]
        return first + second

    s = load_scenario(ROBOTS / "ipanema3_design.yaml")
    robot = s.geometry.robot()
    np.testing.assert_allclose(robot.geometry.anchor_points(),
                               points(Lf, Wf, dLf, dWf, Hf, H0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.geometry.body_points(), points(L, W, dL, dW, 0.0, H),
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(robot.com, [0.0, 0.0, H / 2])   # the platform's centre
    # crossed: the upper anchors hold the lower points, the lower anchors the upper points
    assert np.all(robot.geometry.anchor_points()[:4, 2] > robot.geometry.anchor_points()[4:, 2])
    assert np.all(robot.geometry.body_points()[:4, 2] < robot.geometry.body_points()[4:, 2])


def test_per_cable_limits_in_the_workspace_lp(rng):
    """The fixture's per-cable force limits (400 N upper, 300 N lower cables): s* of the
    workspace LP equals scipy's HiGHS on max s s.t. J T = w, t_min,k + s ≤ T_k ≤ t_max,k − s."""
    from scipy.optimize import linprog

    from c4drake.studies.robot_workspace import tension_margins

    robot = from_caspr(BODIES, CABLES)
    for _ in range(6):
        p = rng.uniform([-1.5, -0.8, 0.6], [1.5, 0.8, 2.4])
        R = RollPitchYaw(rng.uniform(-0.1, 0.1, 3)).ToRotationMatrix().matrix()
        J, w = robot.geometry.jacobian(p, R), robot.gravity_wrench(R)
        m = 8
        A_ub = np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]])
        b_ub = np.concatenate([-robot.t_min, robot.t_max])
        ref = linprog(np.r_[np.zeros(m), -1.0], A_ub=A_ub, b_ub=b_ub,
                      A_eq=np.hstack([J, np.zeros((6, 1))]), b_eq=w,
                      bounds=[(None, None)] * m + [(None, 10_000.0)], method="highs")
        assert ref.status == 0
        assert tension_margins(robot, [p], R)[0] == pytest.approx(-ref.fun, abs=1e-7)
