"""The sag study (`c4drake.studies.sag`): inverse and forward statics with sag are each other's
inverse, the massless model's errors at the paper's pose, and the height limit with sag."""

import numpy as np
import pytest

from c4drake.model.geometry import C4Geometry
from c4drake.model.ropes import ROPES
from c4drake.model.sagging import sagging_equilibrium
from c4drake.studies import sag

GEOMETRY = C4Geometry()
STEEL = ROPES["steel_6x19_iwrc_8mm"].catenary()


@pytest.mark.parametrize("position", [(15.0, 0.0, 5.0), (-8.0, 6.0, 20.0)])
def test_static_pose_on_the_sagging_lengths_is_the_pose_they_were_computed_for(position):
    e = sagging_equilibrium(GEOMETRY, position, STEEL)
    start = np.asarray(position) + np.array([0.3, -0.2, 0.4])
    p = sag.static_pose(GEOMETRY, STEEL, e.unstretched_lengths, guess=start)
    np.testing.assert_allclose(p, position, atol=1e-9)


def test_massless_tensions_on_sagging_steel_cables_leave_hundreds_of_newtons():
    c, _ = sag.compare_at(GEOMETRY, [15.0, 0.0, 5.0], STEEL)
    assert c.status == "ok"
    assert 300.0 < c.force_imbalance < 2000.0
    assert c.sag.max() > 1.0 and c.direction_change.max() > 10.0
    # the twelve cables' weight against the 1000 N end-effector (0.2 … 2 for 8 mm steel)
    expected = STEEL.weight_per_length * sagging_equilibrium(
        GEOMETRY, [15.0, 0.0, 5.0], STEEL).unstretched_lengths.sum() / 1000.0
    assert c.cable_weight_share == pytest.approx(expected, rel=1e-12)


def test_massless_inverse_kinematics_misplaces_the_end_effector_by_centimetres():
    naive, modelled = sag.position_errors(GEOMETRY, STEEL, [15.0, 0.0, 5.0], weight_error=0.0)
    assert naive > 0.01
    assert modelled < 1e-9


def test_sag_lowers_the_height_limit():
    massless, sagging = sag.sag_height_limit(GEOMETRY, STEEL, tol=0.05, t_max=3_000.0)
    assert np.isfinite(massless) and np.isfinite(sagging)
    assert sagging < massless


def test_every_massless_method_leaves_the_sag_unbalanced():
    """The statics report's sag column: the QP's tensions on 8 mm steel catenaries leave the same
    imbalance as `tension_imbalance` computes for them, hundreds of newtons."""
    from c4drake.paper.statics_report import compare_methods
    from c4drake.model.wrench import PAPER_MASS, required_wrench
    from c4drake.model.tensions import TensionQP

    c = compare_methods(step_deg=30.0, num_random=0, lost=(), sag_step_deg=30.0)
    qp = next(r for r in c.rows if r.label == "qp")
    p = np.array([15.0, 0.0, 5.0])
    T = TensionQP(10.0, 10_000.0).solve(GEOMETRY.jacobian(p), required_wrench(PAPER_MASS)).tensions
    at_zero = np.linalg.norm(sag.tension_imbalance(GEOMETRY, p, STEEL, T)[:3])
    assert qp.sag_imbalance >= at_zero - 1e-6 and at_zero > 300.0


def test_the_sagging_workspace_lies_inside_the_massless_one_and_balances_where_feasible():
    from c4drake.studies import workspace

    g40 = GEOMETRY.with_lower_pulley_heights(40.0)
    grid = workspace.vertical_grid(g40, n=5)
    m = sag.feasible_map(g40, grid, STEEL, t_max=3_000.0)
    assert 0 < m.feasible.sum() < m.massless_feasible.sum()
    assert not np.any(m.feasible & ~m.massless_feasible)
    for p in grid.positions[m.feasible][:4]:
        e = sagging_equilibrium(g40, p, STEEL, t_max=3_000.0)
        assert np.abs(e.residual).max() < 1e-6 and e.pulley_tensions.max() <= 3_000.0 + 1e-9


@pytest.mark.parametrize("position", [(15.0, 0.0, 5.0), (-10.0, 8.0, 25.0)])
def test_sagging_inverse_and_forward_kinematics_are_each_others_inverse(position):
    from c4drake.model.kinematics import sagging_forward_kinematics, sagging_inverse_kinematics

    ik = sagging_inverse_kinematics(GEOMETRY, position, STEEL)
    assert ik.ok
    fk = sagging_forward_kinematics(GEOMETRY, ik.unstretched_lengths, STEEL,
                                    guess=np.asarray(position) + np.array([0.5, -0.3, 0.4]))
    np.testing.assert_allclose(fk.position, position, atol=1e-6)
