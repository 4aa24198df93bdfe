"""The toolchain on two robots we did not design (issue 20): the generic plant against Drake's
MultibodyPlant, computed torque's analytic error, the commands from the shipped scenario files,
and the orientation workspace."""

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from c4drake.build import make_plant
from c4drake.commands import gains as gains_command
from c4drake.commands import linearize as linearize_command
from c4drake.commands import statics as statics_command
from c4drake.commands import workspace as workspace_command
from c4drake.scenario import load_scenario
from c4drake.run.simulation import simulate
from c4drake.studies import robot_workspace as rw
from c4drake.studies.linearization import linearize_closed_loop

ROBOTS = Path(__file__).resolve().parent.parent / "diagrams" / "robots"
NAMES = ["cogiro", "ipanema3", "ipanema3_design"]
E0 = np.array([-0.004, 0.003, -0.002])          # start error e = q_d − q (m)


@pytest.fixture(scope="module", params=NAMES)
def scenario(request):
    return load_scenario(ROBOTS / f"{request.param}.yaml")


def multibody_accelerations(robot, x, tensions):
    """(a_P, α) of a free MultibodyPlant body (the robot's mass, CoM and full inertia) with the
    cable forces T_k L̂_k applied at the attachment points."""
    mbp = MultibodyPlant(0.0)
    I = robot.inertia
    inertia = RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    body = mbp.AddRigidBody("platform", SpatialInertia.MakeFromCentralInertia(
        robot.mass, robot.com, inertia))
    mbp.Finalize()
    context = mbp.CreateDefaultContext()
    p, R = x[:3], RollPitchYaw(x[3:6]).ToRotationMatrix()
    mbp.SetFreeBodyPose(context, body, RigidTransform(R, p))
    mbp.SetFreeBodySpatialVelocity(context, body, SpatialVelocity(w=x[9:12], v=x[6:9]))
    forces = []
    for anchor, b, t in zip(robot.geometry.anchor_points(), robot.geometry.body_points(),
                            tensions):
        cable = anchor - (p + R.matrix() @ b)
        force = ExternallyAppliedSpatialForce()
        force.body_index = body.index()
        force.p_BoBq_B = b
        force.F_Bq_W = SpatialForce(tau=np.zeros(3), f=max(t, 0.0) * cable / np.linalg.norm(cable))
        forces.append(force)
    mbp.get_applied_spatial_force_input_port().FixValue(context, forces)
    A = mbp.EvalBodySpatialAccelerationInWorld(context, body)
    return A.translational(), A.rotational()


def test_generic_plant_matches_multibody_plant(scenario):
    """The scenario's plant (full inertia, CoM off the reference point) against MultibodyPlant at
    random states, to 1e-9 m/s² and rad/s²."""
    rng = np.random.default_rng(20)
    s = dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant,
                                                                actuation="tensions"))
    plant = make_plant(s)
    robot = s.geometry.robot()
    low, high = s.geometry.workspace_box()
    for _ in range(5):
        x = np.concatenate([rng.uniform(low + 0.3 * (high - low), high - 0.3 * (high - low)),
                            rng.uniform(-0.4, 0.4, 3), rng.uniform(-1, 1, 3),
                            rng.uniform(-1, 1, 3)])
        tensions = rng.uniform(-100.0, 3000.0, 8)
        context = plant.CreateDefaultContext()
        context.SetContinuousState(x)
        plant.get_input_port(0).FixValue(context, tensions)
        xdot = plant.EvalTimeDerivatives(context).CopyToVector()
        a, alpha = multibody_accelerations(robot, x, tensions)
        np.testing.assert_allclose(xdot[6:9], a, rtol=0, atol=1e-9)
        np.testing.assert_allclose(xdot[9:12], alpha, rtol=0, atol=1e-9)


def test_computed_torque_tracks_with_the_analytic_error(scenario):
    """Exact model, continuous control, within the limits, started E0 off the circle at rest:
    e(t) = (e0 + ω_n e0 t) exp(−ω_n t) (ζ = 1, eq. 25) to 1e-6 m, orientation level to 1e-9
    rad, J T = w along the run (QP in the loop)."""
    s = dataclasses.replace(scenario, duration=0.5, log_period=0.005,
                            initial_position=list(scenario.trajectory.start_position() - E0))
    r = simulate(s)
    assert np.all(r.allocation_status == 0)
    omega = s.controller.omega_n
    t = r.t[:, None]
    np.testing.assert_allclose(r.position_error(), (E0 + omega * E0 * t) * np.exp(-omega * t),
                               rtol=0, atol=1e-6)
    assert np.abs(r.orientation).max() < 1e-9
    J = np.array([s.geometry.jacobian(p, RollPitchYaw(rpy).ToRotationMatrix().matrix())
                  for p, rpy in zip(r.position, r.orientation)])
    residual = np.einsum("nij,nj->ni", J, r.tensions) - r.desired_wrench
    assert np.abs(residual).max() < 1e-6
    assert r.tensions.min() >= s.allocator.t_min - 1e-9
    assert r.tensions.max() <= s.allocator.t_max + 1e-9


def test_linearisation_of_the_exact_model_has_the_gains_poles(scenario):
    """Computed torque with the exact model: every pole of the regulator at −ω_n (ζ = 1)."""
    at = scenario.trajectory.start_position()
    poles = np.linalg.eigvals(linearize_closed_loop(scenario, at).A())
    assert len(poles) == 12
    np.testing.assert_allclose(poles, -scenario.controller.omega_n, rtol=1e-5)


def _parse(command, argv):
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    return parser.parse_args(argv)


@pytest.mark.parametrize("name", NAMES)
def test_commands_run_from_the_scenario_files(name, tmp_path, capsys):
    path = str(ROBOTS / f"{name}.yaml")
    assert linearize_command.run(_parse(linearize_command, [path, "--at", "0.2", "0.1",
                                                            "1.5"])) == 0
    assert "→ stable" in capsys.readouterr().out
    assert gains_command.run(_parse(gains_command, [
        path, "--grid", "2", "2", "--omega-n", "10", "--workers", "1", "--no-plots",
        "--out", str(tmp_path / "gains")])) == 0
    assert "3 points: 3 stable" in capsys.readouterr().out
    assert workspace_command.run(_parse(workspace_command, [
        path, "--n", "5", "--tilt", "5", "--max-tilt", "10", "--out",
        str(tmp_path / "ws")])) == 0
    summary = json.loads((tmp_path / "ws" / "workspace.json").read_text())
    for entry in summary["maps"]:
        assert 0.0 < entry["level_fraction"] <= 1.0
        assert entry.get("total_orientation_fraction", 0.0) <= entry["level_fraction"]
    assert statics_command.run(_parse(statics_command, [
        "--scenario", path, "--step", "30", "--out", str(tmp_path / "statics")])) == 0
    out = capsys.readouterr().out
    assert "qp                    ok 12" in out
    assert len(list((tmp_path / "statics").glob("tensions_*.png"))) >= 10


def test_orientation_margins_use_the_rotated_jacobian_and_com(scenario):
    """s* at orientation R is the LP's at J(p, R) for the gravity wrench of the rotated CoM; a
    position feasible for every orientation of a box is feasible level."""
    from c4drake.model.feasibility import FeasibilityLP

    robot = scenario.geometry.robot()
    p = scenario.trajectory.start_position()
    R = RollPitchYaw(0.1, -0.05, 0.2).ToRotationMatrix().matrix()
    lp = FeasibilityLP(8, scenario.allocator.t_min, scenario.allocator.t_max)
    expected = lp.solve(scenario.geometry.jacobian(p, R), robot.gravity_wrench(R)).margin
    assert rw.tension_margins(robot, [p], R)[0] == pytest.approx(expected, abs=1e-9)
    grid = rw.box_grid(scenario.geometry.workspace_box(), 6, z=p[2])
    result = rw.total_orientation_workspace(robot, grid, rw.orientation_box(0.1, 0.1, 0.1))
    assert np.all(result.worst_margin <= result.level_margin + 1e-9)
    assert result.feasible_fraction() <= float((result.level_margin >= 0).mean())


def test_largest_tilt_is_the_edge_of_feasibility(scenario):
    """At a point near the edge of the box the largest tilt θ* < the search limit: every tilt up
    to θ* is feasible, some tilt just beyond is not."""
    robot = scenario.geometry.robot()
    low, high = scenario.geometry.workspace_box()
    p = np.array([low[0] + 0.12 * (high[0] - low[0]), 0.0, scenario.trajectory.center[2]])
    limit = np.deg2rad(45.0)
    theta = rw.largest_tilt(robot, p, max_tilt=limit, azimuths=4)
    assert 0.0 < theta < limit
    directions = np.linspace(0.0, np.pi, 4, endpoint=False)

    def worst(angle):
        return min(rw.tension_margins(robot, [p], rw.tilt_rotation(sign * angle, a))[0]
                   for a in directions for sign in (1.0, -1.0))

    assert worst(theta) >= 0.0
    assert worst(theta + np.deg2rad(0.1)) < 0.0


@pytest.mark.parametrize("name", NAMES)
def test_simulate_command_writes_every_figure_for_a_generic_robot(name, tmp_path, capsys):
    from c4drake.commands import simulate as simulate_command

    out = tmp_path / "out"
    args = _parse(simulate_command, [str(ROBOTS / f"{name}.yaml"), "--out", str(out),
                                     "--duration", "0.05", "--no-progress"])
    assert simulate_command.run(args) == 0
    assert {"path.png", "errors.png", "tensions.png"} <= {p.name for p in out.iterdir()}


def test_a_failed_figure_without_events_exits_1_not_index_error(tmp_path, monkeypatch, capsys):
    """A figure that fails on a run with no event: the partial set is reported (status 1)."""
    from c4drake.commands import simulate as simulate_command
    from c4drake.plots import simulation as plots

    def broken(result):
        raise RuntimeError("no figure today")

    monkeypatch.setitem(plots.FIGURES, "path", broken)
    args = _parse(simulate_command, [str(ROBOTS / "ipanema3.yaml"), "--out",
                                     str(tmp_path / "out"), "--duration", "0.05",
                                     "--no-progress"])
    assert simulate_command.run(args) == 1
    assert "writing path.png failed: RuntimeError: no figure today" in capsys.readouterr().err


def test_rpy_angular_kinematics_match_drake_and_differences(rng):
    from c4drake.model.trajectories import rpy_angular_kinematics

    for _ in range(10):
        rpy, rates, accelerations = rng.uniform(-1.0, 1.0, (3, 3))
        omega, alpha = rpy_angular_kinematics(rpy, rates, accelerations)
        expected = RollPitchYaw(rpy).CalcAngularVelocityInParentFromRpyDt(rates)
        np.testing.assert_allclose(omega, expected, rtol=0, atol=1e-14)
        h = 1e-6
        ahead = rpy_angular_kinematics(rpy + h * rates + 0.5 * h * h * accelerations,
                                       rates + h * accelerations, accelerations)[0]
        behind = rpy_angular_kinematics(rpy - h * rates + 0.5 * h * h * accelerations,
                                        rates - h * accelerations, accelerations)[0]
        np.testing.assert_allclose(alpha, (ahead - behind) / (2 * h), rtol=0, atol=1e-8)


def test_orientation_profile_is_tracked(tmp_path):
    """Waypoints with an orientation profile, started on it: position and orientation follow
    to 1e-6 (exact model, continuous control), the tensions within the limits."""
    s = load_scenario(ROBOTS / "ipanema3_tilting.yaml", for_simulation=True)
    r = simulate(dataclasses.replace(s, duration=3.0, log_period=0.02))
    assert np.all(r.allocation_status == 0)
    rpy_d = s.orientation.evaluate(r.t)[0]
    assert np.abs(rpy_d).max() > 0.25                      # it did turn
    np.testing.assert_allclose(r.orientation, rpy_d, rtol=0, atol=1e-6)
    assert np.abs(r.position_error()).max() < 1e-6
    assert r.tensions.min() >= s.allocator.t_min - 1e-9


def test_orientation_profile_must_start_level(tmp_path):
    from c4drake.errors import InputError

    path = tmp_path / "bad.yaml"
    path.write_text((ROBOTS / "ipanema3_tilting.yaml").read_text().replace(
        "rpy: [[0.0, 0.0, 0.0],", "rpy: [[0.1, 0.0, 0.0],"))
    with pytest.raises(InputError, match=r"orientation.rpy\[0\] = \[0.1, 0.0, 0.0\]: must be "
                                         r"\[0, 0, 0\] \(the platform starts level"):
        load_scenario(path)


def test_orientation_tracking_controller_converts_to_autodiff(rng):
    """With track_orientation the controller still converts (Linearize, AutoDiffXd): its wrench
    on AutoDiffXd equals the float one, and the orientation inputs change it."""
    from pydrake.autodiffutils import ExtractValue
    from c4drake.control.control_law import ControllerGains
    from c4drake.systems.computed_torque import ComputedTorqueController

    controller = ComputedTorqueController(25.0, [5.2, 0.6, 4.7], [0.01, 0.0, -0.02],
                                          ControllerGains.from_natural_frequency(30.0), True)
    values = {"desired_position": [0.1, 0.2, 1.3], "desired_velocity": [0.0, 0.1, 0.0],
              "desired_acceleration": [0.2, 0.0, 0.0],
              "ee_state": np.r_[0.0, 0.2, 1.3, 0.05, -0.02, 0.1, rng.uniform(-0.1, 0.1, 6)],
              "desired_orientation": [0.1, 0.0, 0.2], "desired_angular_velocity": [0.0, 0.1, 0.0],
              "desired_angular_acceleration": [0.3, 0.0, 0.0]}

    def wrench(system, orientation=True):
        context = system.CreateDefaultContext()
        for name, value in values.items():
            if orientation or "angular" not in name and name != "desired_orientation":
                system.GetInputPort(name).FixValue(context, np.asarray(value, dtype=float))
        return system.GetOutputPort("desired_wrench").Eval(context)

    w = wrench(controller)
    w_ad = wrench(controller.ToAutoDiffXd())
    np.testing.assert_allclose(ExtractValue(w_ad)[:, 0], w, rtol=0, atol=1e-9)
    assert np.abs(wrench(controller, orientation=False) - w).max() > 1.0


def test_the_visualiser_is_refused_by_name_for_a_generic_robot(tmp_path):
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "c4drake.cli", "simulate",
                          str(ROBOTS / "ipanema3.yaml"), "--duration", "0.05", "--html",
                          str(tmp_path / "x.html"), "--out", str(tmp_path / "out")],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().endswith("--html: the Meshcat visualiser draws the C4 only; "
                                       f"{ROBOTS / 'ipanema3.yaml'} has a GenericRobot")
    assert not (tmp_path / "out").exists()


def test_evaluated_waypoints_and_orientation_profiles_pickle():
    """A process pool (the gains command's workers) pickles the scenario after its trajectory
    was evaluated: the cached Drake polynomials are left out and rebuilt."""
    import pickle

    s = load_scenario(ROBOTS / "ipanema3_tilting.yaml")
    t = np.linspace(0.0, 9.0, 7)
    for profile in (s.trajectory, s.orientation):
        before = profile.evaluate(t)
        copy = pickle.loads(pickle.dumps(profile))
        for a, b in zip(before, copy.evaluate(t)):
            np.testing.assert_array_equal(a, b)


def test_gains_on_waypoints_of_a_generic_robot_and_a_saturated_grid(tmp_path, capsys):
    """Without a circle the grid spans a quarter of the robot's box; a grid whose points the
    tensions cannot hold is one line naming the options (exit status 2), not a traceback."""
    import subprocess
    import sys

    path = str(ROBOTS / "ipanema3_tilting.yaml")
    assert gains_command.run(_parse(gains_command, [
        path, "--grid", "2", "2", "--omega-n", "10", "--workers", "1", "--no-plots",
        "--out", str(tmp_path / "gains")])) == 0
    assert "3 points: 3 stable" in capsys.readouterr().out
    run = subprocess.run([sys.executable, "-m", "c4drake.cli", "gains",
                          str(ROBOTS.parent / "paper_circle.yaml"), "--grid", "1", "1",
                          "--omega-n", "10", "--workers", "1", "--no-plots", "--no-progress",
                          "--set", "{allocator: {t_max: 20.0}}", "--out", str(tmp_path / "bad")],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().count("\n") == 0
    assert "--grid/--z: no point of the grid can be linearised (1 of 1 failed)" in run.stderr
    assert "SaturatedPoint: the allocation is saturated" in run.stderr
