"""The quasi-static catenary plant (`plant.model: catenary`, `CatenaryWinchCable` in
`CablePlant`): its limits, its reels, its linearisation through the catenary solve, and its
agreement with the lumped-mass plant."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.primitives import Linearize

from c4drake.build import build_closed_loop, set_start_state
from c4drake.model.cables import (CatenaryWinchCable, ElasticCatenary, ElasticWinchCable,
                                  LumpedMassCable, cable_damping, sagging_end_forces)
from c4drake.model.geometry import C4Geometry
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.scenario import load_scenario
from c4drake.studies.cable_dynamics import closed_loop_eigenvalues, compare_plants
from c4drake.studies.comparison import run_case

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
from c4drake.systems.cable_plant import CablePlant
from c4drake.systems.lumped_mass_plant import LumpedMassPlant
from c4drake.systems.sagging_allocator import SaggingAllocator

W, EA = 2.45, 2.92e6
GEOMETRY = C4Geometry(lower_pulley_heights=[3.0] * 4)
PAPER_POSE = np.array([15.0, 0.0, 5.0])
INERTIA = np.full(3, PAPER_MASS / 6.0)
MOVING = np.r_[0.1, -0.2, 0.05, 0.01, 0.02, -0.01]        # v, ω of a state off rest


def catenary_plant(weight=W, p=PAPER_POSE, tensions=300.0):
    lengths = GEOMETRY.cable_lengths(p)
    cable = CatenaryWinchCable(lengths, weight, EA, cable_damping(EA, lengths, PAPER_MASS, 0.02))
    plant = CablePlant(GEOMETRY, PAPER_MASS, INERTIA, cable)
    context = plant.CreateDefaultContext()
    plant.SetStaticEquilibrium(context, p, np.full(12, tensions))
    plant.get_command_input_port().FixValue(
        context, 0.1 * plant.GetOutputPort("applied_tensions").Eval(context))
    return plant, context


def moving_state(context):
    x = context.get_continuous_state_vector().CopyToVector()
    x[6:12] = MOVING
    x[24:] = 0.01
    return x


def derivatives(plant, context, x):
    context.SetContinuousState(x)
    return plant.EvalTimeDerivatives(context).CopyToVector()


def test_reels_at_rest_see_the_tension_at_the_pulley():
    plant, context = catenary_plant()
    np.testing.assert_allclose(plant.GetOutputPort("applied_tensions").Eval(context), 300.0,
                               rtol=1e-9)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    assert np.abs(xdot[24:]).max() < 1e-9
    # the cables' force on the end-effector is the catenaries' force_on_start, not T L̂
    x = context.get_continuous_state_vector().CopyToVector()
    free = plant.cable.unstretched_lengths - 0.1 * x[12:24]
    s = plant.cable.rope.solve(GEOMETRY.attachment_points(PAPER_POSE), GEOMETRY.anchor_points(),
                               free)
    expected = s.force_on_start.sum(axis=0) / PAPER_MASS + [0, 0, -9.81]
    np.testing.assert_allclose(xdot[6:9], expected, rtol=1e-9, atol=1e-9)
    along_chords = GEOMETRY.unit_vectors(PAPER_POSE).T @ np.full(12, 300.0) / PAPER_MASS
    assert np.abs(xdot[6:9] - along_chords - [0, 0, -9.81]).max() > 0.5       # m/s²


def test_weightless_catenary_plant_is_the_elastic_plant():
    plant, context = catenary_plant(weight=1e-9)
    lengths = GEOMETRY.cable_lengths(PAPER_POSE)
    elastic = CablePlant(GEOMETRY, PAPER_MASS, INERTIA, ElasticWinchCable(
        lengths, EA, cable_damping(EA, lengths, PAPER_MASS, 0.02)))
    elastic_context = elastic.CreateDefaultContext()
    elastic.get_command_input_port().FixValue(
        elastic_context, plant.get_command_input_port().Eval(context))
    x = moving_state(context)
    a, b = derivatives(plant, context, x), derivatives(elastic, elastic_context, x)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * np.abs(b).max())


def independent_sagging_forces(plant, x):
    """The catenary plant's cable forces at the state x (level end-effector) computed apart from
    the plant: L̇_k = (a_k − A_k) · ȧ_k / |a_k − A_k| with ȧ_k = v + ω × b_k, the dashpots
    d_k = c_k (L̇_k + r θ̇_k), a cold catenary solve, its tangent at the attachment
    t̂_k = (H e_h + V e_z) / √(H² + V²). Returns (catenary, d, t̂, L̇)."""
    cable, r = plant.cable, plant.reel_radius
    attachments = GEOMETRY.attachment_points(x[:3])
    anchors = GEOMETRY.anchor_points()
    velocities = x[6:9] + np.cross(x[9:12], GEOMETRY.body_points())
    chords = attachments - anchors
    rates = (chords * velocities).sum(axis=1) / np.linalg.norm(chords, axis=1)
    d = cable.damping * (rates + r * x[24:36])
    s = ElasticCatenary(W, EA).solve(attachments, anchors,
                                     cable.unstretched_lengths - r * x[12:24])
    e_h = -chords * [1.0, 1.0, 0.0] / np.hypot(chords[:, 0], chords[:, 1])[:, None]
    H, V = s.horizontal_tension, s.vertical_force
    tangent = (H[:, None] * e_h + V[:, None] * [0.0, 0.0, 1.0]) / np.hypot(H, V)[:, None]
    return s, d, tangent, rates


def test_sagging_cable_dashpot_acts_along_its_end_tangent():
    """The Kelvin–Voigt dashpot d_k = c_k (L̇_k + r θ̇_k) of a taut sagging cable adds d_k t̂_k
    to the catenary's force on the attachment (t̂_k its tangent there, not the chord: ≈ 0.1 rad
    apart at 300 N) and d_k to the tension the reel sees; checked on the model (parallel and
    equal to 1e-12) and on the plant's accelerations (to 1e-9 m/s², rad/s²)."""
    plant, context = catenary_plant()
    x = moving_state(context)
    s, d, tangent, rates = independent_sagging_forces(plant, x)
    assert np.abs(d).min() > 1.0 and np.all(s.tension_at_start + d > 0.0)
    chords = GEOMETRY.unit_vectors(PAPER_POSE)
    assert np.arccos((chords * tangent).sum(axis=1)).max() > 0.05          # rad
    cable = CatenaryWinchCable(plant.cable.unstretched_lengths, W, EA, plant.cable.damping)
    unit, lengths = GEOMETRY.unit_vectors(PAPER_POSE), GEOMETRY.cable_lengths(PAPER_POSE)
    force, winch = cable.forces(GEOMETRY.attachment_points(PAPER_POSE), GEOMETRY.anchor_points(),
                                unit, lengths, rates, x[12:], None)
    dashpot = force - s.force_on_start
    size = np.linalg.norm(dashpot, axis=1)
    assert np.abs(np.cross(dashpot, tangent)).max() <= 1e-12 * size.max()
    np.testing.assert_allclose((dashpot * tangent).sum(axis=1), d, rtol=1e-12,
                               atol=1e-12 * 300.0)
    np.testing.assert_allclose(winch - s.tension_at_end, d, rtol=1e-12, atol=1e-12 * 300.0)
    # the plant: a = Σ F_k / m − g, α = Σ b_k × F_k / I (CG at P, isotropic inertia, level)
    xdot = derivatives(plant, context, x)
    F = s.force_on_start + d[:, None] * tangent
    np.testing.assert_allclose(xdot[6:9], F.sum(axis=0) / PAPER_MASS + [0.0, 0.0, -9.81],
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(xdot[9:12], np.cross(GEOMETRY.body_points(), F).sum(axis=0)
                               / INERTIA[0], rtol=0, atol=1e-9)
    torque = plant.get_command_input_port().Eval(context)
    np.testing.assert_allclose(xdot[24:36], (torque - 0.1 * (s.tension_at_end + d)) / 0.2,
                               rtol=0, atol=1e-9)


def test_a_slack_sagging_end_pulls_nothing_without_nan():
    """`sagging_end_forces` where the dashpot takes more than the catenary's tension, and where
    the catenary's end force is itself zero: 0 N and zero vectors, no NaN, no warning, in
    floats and in AutoDiffXd (zero derivatives)."""
    force = np.array([[30.0, 40.0, 0.0], [0.0, 0.0, 0.0]])
    with np.errstate(all="raise"):
        F, T = sagging_end_forces(force, np.array([50.0, 0.0]), np.array([80.0, 0.0]),
                                  np.array([-60.0, -1.0]))
    np.testing.assert_array_equal(F, np.zeros((2, 3)))
    np.testing.assert_array_equal(T, [20.0, 0.0])
    ad = InitializeAutoDiff(np.r_[force.reshape(-1), 50.0, 0.0, 80.0, 0.0, -60.0, -1.0])[:, 0]
    with np.errstate(all="raise"):
        F, T = sagging_end_forces(ad[:6].reshape(2, 3), ad[6:8], ad[8:10], ad[10:])
    values = ExtractValue(np.r_[F.reshape(-1), T])[:, 0]
    gradients = ExtractGradient(np.r_[F.reshape(-1), T])
    np.testing.assert_array_equal(values, [0.0] * 6 + [20.0, 0.0])
    assert np.all(np.isfinite(gradients)) and np.abs(gradients[:6]).max() == 0.0
    assert not np.any(np.signbit(values))


def test_the_diverging_composite_run_on_sag_never_pushes():
    """`c4drake compare diagrams/realistic_circle_z3.yaml --controllers composite --plants
    catenary --duration 0.3`: the run diverges (its error passes 0.1 m at t ≈ 0.21 s) with the
    winches at up to ≈ 13 kN; every applied tension stays ≥ 0 (it reached −684 N while the
    catenary's dashpot could push)."""
    row = run_case(DIAGRAMS / "realistic_circle_z3.yaml", "composite", "catenary", duration=0.3)
    assert row["min_applied_tension"] >= 0.0 and not np.signbit(row["min_applied_tension"])
    assert row["max_applied_tension"] > 1000.0


def test_linearisation_matches_central_differences():
    """Drake's Linearize (AutoDiffXd through the catenary solve, by the implicit-function
    theorem) against central differences of the float plant, 1e-5 relative."""
    plant, context = catenary_plant()
    x0 = moving_state(context)
    context.SetContinuousState(x0)
    A = Linearize(plant, context, equilibrium_check_tolerance=np.inf).A()
    h = 1e-6
    A_fd = np.column_stack([(derivatives(plant, context, x0 + h * e)
                             - derivatives(plant, context, x0 - h * e)) / (2 * h)
                            for e in np.eye(x0.size)])
    assert np.abs(A - A_fd).max() <= 1e-5 * np.abs(A).max()
    column = np.abs(A - A_fd).max(axis=0) / np.maximum(np.abs(A).max(axis=0), 1e-300)
    assert np.median(column) < 1e-6


def test_lumped_mass_plant_at_rest_converges_to_the_catenary_plant():
    """Chains of N segments in static equilibrium with the catenaries' unstretched lengths: the
    pulley tensions and the end-effector's accelerations approach the catenary plant's as 1/N²
    (measured: 4.8e-3 relative and 0.078 m/s² at N = 10, a quarter of that at N = 20)."""
    plant, context = catenary_plant()
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    x = context.get_continuous_state_vector().CopyToVector()
    lengths = GEOMETRY.cable_lengths(PAPER_POSE)
    free = plant.cable.unstretched_lengths - 0.1 * x[12:24]
    errors = []
    for N in (10, 20):
        lumped = LumpedMassPlant(GEOMETRY, PAPER_MASS, INERTIA,
                                 LumpedMassCable.like(lengths, N, W, EA, PAPER_MASS))
        lumped_context = lumped.CreateDefaultContext()
        lumped.SetStaticEquilibrium(lumped_context, PAPER_POSE, unstretched_lengths=free)
        tensions = lumped.GetOutputPort("applied_tensions").Eval(lumped_context)
        lumped.get_command_input_port().FixValue(lumped_context,
                                                 plant.get_command_input_port().Eval(context))
        ydot = lumped.EvalTimeDerivatives(lumped_context).CopyToVector()
        errors.append((np.abs(tensions / 300.0 - 1.0).max(), np.abs(ydot[6:12] - xdot[6:12]).max()))
    (t10, a10), (t20, a20) = errors
    assert t10 / t20 == pytest.approx(4.0, rel=0.1) and a10 / a20 == pytest.approx(4.0, rel=0.1)
    assert t20 < 1.5e-3 and a20 < 0.025


HOLD = """
geometry: {lower_pulley_heights: [3.0, 3.0, 3.0, 3.0]}
plant: {model: catenary}
trajectory: !WaypointTrajectory {times: [0.0, 10.0], positions: [[15.0, 0.0, 5.0], [15.0, 0.0, 5.0]]}
controller: {omega_n: 5.0, zeta: 1.0, period: 0.05}
allocator: {t_min: 200.0, t_max: 10000.0, cables: catenary}
simulator: {integration_scheme: runge_kutta3, accuracy: 1.0e-6, max_step_size: 0.5,
            use_error_control: true}
duration: 10.0
log_period: 0.5
"""


def test_catenary_plant_holds_the_sagging_equilibrium(tmp_path):
    """The catenary plant (`plant.model: catenary`) at rest in `sagging_equilibrium`'s state at
    the paper's pose (15, 0, 5) m, in the closed loop with the sagging allocator
    (`allocator.cables: catenary`, sampled at 20 Hz, asking for that equilibrium's pulley
    tensions), ω_n = 5 rad/s, t_min = 200 N: the end-effector drifts less than 1e-9 m and
    1e-9 rad in 10 s (measured 2e-12 m). (Open loop, reels on constant torques, the
    equilibrium is unstable, eigenvalues up to +2.3 /s. With t_min = 100 N four cables sit on
    their taut limits, which sagging_equilibrium computes to ≈ 3e-4 N between warm and cold
    starts: the allocation's steps then move the end-effector ≈ 1e-7 m.)"""
    path = tmp_path / "hold.yaml"
    path.write_text(HOLD)
    scenario = load_scenario(path)
    loop = build_closed_loop(scenario)
    assert isinstance(loop.allocator, SaggingAllocator)
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    context = simulator.get_mutable_context()
    set_start_state(loop, scenario, context)
    plant = loop.plant
    plant_context = plant.GetMyContextFromRoot(context)
    equilibrium = sagging_equilibrium(GEOMETRY, PAPER_POSE, scenario.plant.cable.catenary(),
                                      required_wrench(scenario.plant.mass), 200.0, 10_000.0)
    assert equilibrium.ok and np.abs(equilibrium.residual).max() < 1e-6
    np.testing.assert_allclose(plant.GetOutputPort("applied_tensions").Eval(plant_context),
                               equilibrium.pulley_tensions, rtol=1e-9)
    simulator.AdvanceTo(10.0)
    x = plant.GetOutputPort("ee_state").Eval(plant_context)
    assert np.abs(x[:3] - PAPER_POSE).max() < 1e-9 and np.abs(x[3:6]).max() < 1e-9


SLOW_MOVE = """
geometry: {lower_pulley_heights: [3.0, 3.0, 3.0, 3.0]}
plant: {model: catenary, num_segments: 4}
trajectory: !WaypointTrajectory {times: [0.0, 3.0], positions: [[15.0, 0.0, 5.0], [14.9, 0.0, 5.1]]}
controller: {omega_n: 5.0, zeta: 1.0, period: 0.05}
allocator: {t_min: 200.0, t_max: 10000.0, cables: catenary}
simulator: {integration_scheme: runge_kutta3, accuracy: 1.0e-5, max_step_size: 0.05,
            use_error_control: true}
duration: 3.0
log_period: 0.05
"""


def test_quasi_static_and_lumped_mass_plants_agree_on_a_slow_move(tmp_path):
    """The same closed loop (computed torque at ω_n = 5 rad/s, the sagging allocator sampled at
    20 Hz) moves the end-effector 0.14 m in 3 s from (15, 0, 5) m, on the catenary plant and on
    the lumped-mass plant (N = 4, fixed steps of 1.5 ms), each from its own rest state: the two
    paths stay within 1 cm (measured 8.0 mm at N = 4, 4.0 mm at N = 8, largest at the end of the
    move: the chains' pulley tensions are O(1/N²) off the catenaries', which the allocator asks
    for, the cables' inertia, and the lumped plant's growing cable modes)."""
    path = tmp_path / "slow_move.yaml"
    path.write_text(SLOW_MOVE)
    scenario = load_scenario(path)
    fixed = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=0.0015,
                            use_error_control=False)
    comparison = compare_plants(scenario, lumped_simulator=fixed)
    assert not any(r.partial for r in comparison.results)
    assert comparison.t[-1] == pytest.approx(3.0)
    assert 1e-4 < comparison.gap() < 0.01
    moved = np.linalg.norm(comparison.catenary[-1] - PAPER_POSE)
    assert moved == pytest.approx(np.hypot(0.1, 0.1), abs=0.005)


LOOP = """
geometry: {lower_pulley_heights: [3.0, 3.0, 3.0, 3.0]}
plant: {model: catenary, num_segments: 5}
trajectory: !WaypointTrajectory {times: [0.0, 1.0], positions: [[15.0, 0.0, 5.0], [15.0, 0.0, 5.0]]}
controller: {omega_n: 5.0, zeta: 1.0, period: 0.0}
allocator: {t_min: 200.0, t_max: 10000.0, cables: catenary}
"""


def test_closed_loop_stability_with_sag(tmp_path):
    """At rest at (15, 0, 5) m with the sagging allocator and a 200 N pre-tension: the catenary
    plant's loop is stable at ω_n = 5 rad/s (slowest −0.21 /s, the reels') and its reel modes
    (≈ 33 rad/s) unstable at 8 (+0.60 /s; the limit is ≈ 7.1); the lumped-mass plant's loop
    (N = 5) has growing reel–cable oscillations (1.4–5.5 rad/s, up to +0.15 /s) already at
    ω_n = 5, which the quasi-static plant cannot show."""
    path = tmp_path / "loop.yaml"
    path.write_text(LOOP)
    stable = closed_loop_eigenvalues(load_scenario(path))
    assert -0.25 < stable[0].real < -0.15
    unstable = closed_loop_eigenvalues(load_scenario(path, "{controller: {omega_n: 8.0}}"))
    assert unstable[0].real > 0.3 and 25.0 < abs(unstable[0].imag) < 40.0
    lumped = closed_loop_eigenvalues(load_scenario(path, "{plant: {model: lumped_mass}}"))
    growing = lumped[(lumped.real > 0.01) & (np.abs(lumped.imag) > 0.5)]
    assert len(growing) >= 6 and np.all(np.abs(growing.imag) < 6.0)
    assert growing.real.max() < 0.3


def test_shipped_sagging_circle_starts_on_its_path_and_tracks_the_ramp_in():
    """diagrams/sagging_circle.yaml: at rest in the sagging equilibrium on the path (zero error
    at t = 0), then within 1 cm over the first 3 s of the ramp-in (measured 5.6 mm), every
    allocation ok and within [200, 10 000] N."""
    import dataclasses

    from c4drake.run.simulation import simulate

    s = load_scenario(DIAGRAMS / "sagging_circle.yaml")
    r = simulate(dataclasses.replace(s, duration=3.0))
    error = np.linalg.norm(r.position_error(), axis=1)
    assert error[0] < 1e-9 and error.max() < 0.01
    assert np.all(r.allocation_status == 0)
    assert r.tensions.min() >= 200.0 - 1e-6 and r.tensions.max() <= 10_000.0
