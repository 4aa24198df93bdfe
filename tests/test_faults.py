"""Single-cable loss: the LP verdict with m − 1 cables against an independent QP check."""

import numpy as np

import c4drake
from c4drake.model.feasibility import FeasibilityLP
from c4drake.model.tensions import TensionQP
from c4drake.studies.cable_loss import single_cable_loss
from conftest import circle_positions


def test_single_cable_loss_along_the_paper_circle(paper_wrench):
    g = c4drake.C4Geometry(lower_pulley_heights=[0.0] * 4)
    _, P = circle_positions(z=3.0, step_deg=10.0)
    study = single_cable_loss(g, P, paper_wrench, t_min=50.0)
    assert study.margins.shape == (13, len(P))
    full = FeasibilityLP(12, 50.0, 10_000.0)
    np.testing.assert_allclose(study.margins[12], [full.solve(J, paper_wrench).margin
                                                   for J in g.jacobians(P)], atol=1e-9)
    # Independent check: a QP whose lost cable is held in [0, 1e-9] N decides each pose the same.
    for k in range(12):
        t_max = np.full(12, 10_000.0)
        t_max[k] = 1e-9
        t_min = np.full(12, 50.0)
        t_min[k] = 0.0
        qp = TensionQP(t_min=t_min, t_max=t_max)
        for J, margin in zip(g.jacobians(P), study.margins[k]):
            if abs(margin) > 1e-6:
                assert (qp.solve(J, paper_wrench).status == "ok") == (margin > 0), (k, margin)
    # The upper cables are redundant at every pose; a lower one is not when cables must stay taut.
    assert np.all(study.survives[:8])
    assert not np.any(study.survives[8:])
    assert 0.0 < study.feasible_fraction[8] < 1.0
    # The four-fold symmetry of the C4: each lower cable's loss costs the same fraction.
    np.testing.assert_allclose(study.feasible_fraction[8:12], study.feasible_fraction[8])
    assert "lost cable" in study.table()


# --- Injected faults in the closed loop (c4drake.systems.cable_faults) ---------------------------

import pytest  # noqa: E402

from c4drake.model.trajectories import WaypointTrajectory  # noqa: E402
from c4drake.scenario import AllocatorConfig, FaultConfig, Scenario  # noqa: E402
from c4drake.run.simulation import simulate  # noqa: E402
from c4drake.systems.cable_faults import cable_lengths_and_rates  # noqa: E402

HOLD = [5.0, 0.0, 10.0]


def hold(faults, end=HOLD, duration=2.0):
    """Hold (or move to `end` over 1.5 s) with 100 N pretension; default geometry (h = 3 m)."""
    return Scenario(trajectory=WaypointTrajectory(times=[0.0, 1.5], positions=[HOLD, end]),
                    allocator=AllocatorConfig(t_min=100.0, saturation="closest"),
                    duration=duration, faults=faults, log_period=0.01)


def test_broken_upper_cable_is_redistributed_over_the_other_eleven():
    r = simulate(hold([FaultConfig("cable_break", "1a", 0.5)]))
    after = r.t > 0.5          # the sample logged at 0.5 s precedes the fault's update there
    assert np.all(r.applied_tensions[after, 0] == 0.0) and np.all(r.tensions[after, 0] == 0.0)
    assert r.applied_tensions[~after, 0].min() >= 100.0
    assert np.all(r.allocation_status == 0)
    J = r.scenario.geometry.jacobians(r.position)
    residual = np.einsum("nij,nj->ni", J, r.applied_tensions) - r.desired_wrench
    assert np.abs(residual).max() < 1e-6                      # J T = w with eleven cables
    assert np.abs(r.position_error()).max() < 1e-9             # the robot does not notice
    assert [(e.kind, e.cable, e.time) for e in r.events if e.kind == "fault"] == [
        ("fault", "1a", 0.5)]
    assert any(e.kind == "slack" and e.cable == "1a" and e.time == pytest.approx(0.51)
               for e in r.events)


def test_broken_lower_cable_where_eleven_cannot_hold_is_reported():
    """At (5, 0, 10) with t_min = 100 N, losing cable 5 leaves margin −27 N (the LP study):
    the allocator reports infeasible from the break on, with the shortfall in the event."""
    study = single_cable_loss(c4drake.C4Geometry(), np.array([HOLD]), t_min=100.0)
    assert study.margins[8, 0] < 0 and study.margins[9, 0] > 0
    r = simulate(hold([FaultConfig("cable_break", 5, 0.5)], duration=1.0))
    infeasible = r.allocation_status == 3
    assert not infeasible[r.t <= 0.5].any() and infeasible[r.t > 0.5].all()
    event = next(e for e in r.events if e.kind == "infeasible_command")
    assert event.time == pytest.approx(0.51)                   # log-period resolution
    shortfall = float(event.detail.split("=")[-1].split()[0])
    assert shortfall > 1.0                                     # N, ‖J T − w‖ > 0
    seven = simulate(hold([FaultConfig("cable_break", 7, 0.5)], duration=1.0))
    assert np.all(seven.allocation_status == 0)                # cable 7 is redundant there


def test_stuck_winch_makes_its_cable_an_elastic_rope_of_fixed_length():
    s = hold([FaultConfig("winch_stick", "1a", 0.5)], end=[7.0, 0.0, 10.0])
    r = simulate(s)
    g = s.geometry
    i0 = np.searchsorted(r.t, 0.5 - 1e-9)                      # the sample at the stick
    states = np.hstack([r.position, r.orientation, r.velocity, r.angular_velocity])
    anchors, body = np.array(g.anchor_points()), np.array(g.body_points())
    lengths, rates = np.array([cable_lengths_and_rates(anchors, body, x) for x in states]
                              ).transpose(1, 0, 2)
    # Independent: Hooke's law on the logged pose, k = EA / ℓ_f, c = 2 ζ √(k m).
    EA = s.plant.cable.axial_stiffness()
    l_f, T_f = lengths[i0, 0], r.tensions[i0, 0]
    k = EA / l_f
    c = 2 * s.plant.cable.damping_ratio * np.sqrt(k * s.plant.mass)
    expected = np.maximum(0.0, T_f + k * (lengths[i0 + 1:, 0] - l_f) + c * rates[i0 + 1:, 0])
    np.testing.assert_allclose(r.applied_tensions[i0 + 1:, 0], expected, rtol=1e-9, atol=1e-6)
    assert np.abs(r.position_error()).max() > 1e-3              # and the robot cannot follow


def test_drifting_load_cell_takes_its_drift_off_the_applied_tension():
    """The winch's tension loop makes the reading (applied + d) equal the command: the cable
    carries d = 300 N less and the PD loop settles at m k_p e ≈ d L̂ (eq. 24, force rows: the missing pull d L̂ is made up by
    the PD term)."""
    s = hold([FaultConfig("sensor_drift", "1a", 0.5, offset=300.0)], duration=1.5)
    r = simulate(s)
    after = r.t > 0.5
    np.testing.assert_allclose(r.measured_tensions[after, 0], r.tensions[after, 0], rtol=1e-12)
    np.testing.assert_allclose(r.applied_tensions[after, 0], r.tensions[after, 0] - 300.0,
                               rtol=1e-12)
    unit = s.geometry.unit_vectors(r.position[-1])[0]
    kp = s.controller.gains().kp[0]
    np.testing.assert_allclose(s.plant.mass * kp * r.position_error()[-1], 300.0 * unit,
                               rtol=1e-3, atol=0.5)          # N; e = q_d − q, towards the pulley


# ---------------------------------------------------------------------------------------------
# Linearising a loop with faults (the fault injector on AutoDiffXd, its discrete state held)
# ---------------------------------------------------------------------------------------------

from pathlib import Path  # noqa: E402

from c4drake.scenario import load_scenario  # noqa: E402
from c4drake.studies import linearization as an  # noqa: E402

_DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
_POINT = (10.0, 0.0, 3.0)


def test_a_loop_with_a_broken_cable_linearises_to_the_designed_poles():
    """Before the break the loop is the fault-free one; after it the allocator spreads the
    wrench over eleven cables and computed torque is still exact: ω_n = 50, ζ = 1 on every
    axis. The broken cable's tension row is zero."""
    broken = load_scenario(_DIAGRAMS / "cable_break.yaml")              # cable 5 at 15 s
    intact = load_scenario(_DIAGRAMS / "paper_circle_ramp_in.yaml")
    before = an.linearize_closed_loop(broken, _POINT, time=10.0)
    reference = an.linearize_closed_loop(intact, _POINT)
    np.testing.assert_allclose(before.A(), reference.A(), rtol=1e-9, atol=1e-9)
    after = an.linearize_closed_loop(broken, _POINT, time=20.0)
    poles = np.linalg.eigvals(after.A())
    assert np.abs(poles + 50.0).max() < 1e-4 * 50.0
    k = broken.geometry.cable_names.index("5")
    assert np.abs(after.C()[3 + k]).max() == 0.0 and np.abs(after.D()[3 + k]).max() == 0.0


def test_a_stuck_winch_linearises_as_its_finite_differences():
    """A winch stuck at 1 s (the allocator does not know): A of `linearize_closed_loop` at 2 s
    against central differences of the nonlinear loop's ẋ with the fault's state held."""
    stuck = load_scenario(_DIAGRAMS / "paper_circle_ramp_in.yaml",
                          "{faults: [{kind: winch_stick, cable: '5', time: 1.0}]}")
    A = an.linearize_closed_loop(stuck, _POINT, time=2.0).A()
    regulator = an.build_regulator(stuck, _POINT, an.gains_for(stuck), time=2.0)
    context = an.equilibrium(regulator)
    x0 = context.get_continuous_state_vector().CopyToVector()
    columns = []
    for j in range(len(x0)):
        h = 1e-6 * max(1.0, abs(x0[j]))
        f = []
        for sign in (1.0, -1.0):
            context.SetContinuousState(x0 + sign * h * np.eye(len(x0))[j])
            f.append(regulator.diagram.EvalTimeDerivatives(context).CopyToVector())
        columns.append((f[0] - f[1]) / (2 * h))
    np.testing.assert_allclose(A, np.array(columns).T, rtol=1e-5, atol=1e-5 * np.abs(A).max())
    assert np.linalg.eigvals(A).real.max() < -1.0      # stable, but no longer the designed loop
    assert np.abs(np.linalg.eigvals(A) + 50.0).max() > 1.0
