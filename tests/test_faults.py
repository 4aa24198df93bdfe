"""Single-cable loss: the LP verdict with m − 1 cables against an independent QP check."""

import numpy as np

import c4drake
from c4drake.faults import single_cable_loss
from c4drake.tensions import TensionQP
from c4drake.workspace import FeasibilityLP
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
