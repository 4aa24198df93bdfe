"""The sag study (`c4drake.studies.sag`): inverse and forward statics with sag are each other's
inverse, the massless model's errors at the paper's pose, and the height limit with sag."""

import numpy as np
import pytest

from c4drake.geometry import C4Geometry
from c4drake.ropes import ROPES
from c4drake.statics import sagging_equilibrium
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
