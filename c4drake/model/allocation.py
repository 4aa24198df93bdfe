"""Allocation: a tension method (`c4drake.model.tensions`) and what it does with a wrench that no
tensions within its bounds supply (saturation), for J T = w (eq. 3).

A method that enforces its bounds (`TensionMethod.enforces_bounds`, e.g. the QP) reports such a
wrench as "infeasible" with tensions within the bounds; `saturation` chooses which: "closest",
the method's own answer (for the QP the least-squares closest wrench), or "scale", those of the
largest feasible step from the static wrench w_0 towards w (`WrenchScaling`). The paper's
methods do not enforce bounds, so saturation does not apply to them.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram

from c4drake.model.rigid_body import cross3
from c4drake.model.tensions import TensionMethod, TensionResult
from c4drake.model.wrench import gravity_vector
from c4drake.validation import one_of, positive_number, vector3

#: What a bounded method does with a wrench it cannot supply within its bounds.
SATURATIONS = ("scale", "closest")
#: The saturation unless one is chosen (the scenario's and the allocator system's).
DEFAULT_SATURATION = "scale"


class WrenchScaling:
    """Direction-preserving saturation: the largest s ∈ [0, 1] for which w_0 + s (w − w_0) is
    feasible, J T = w_0 + s (w − w_0) with t_min ≤ T ≤ t_max (a linear program built once).

    w_0 is the static wrench that holds the end-effector still (the right-hand side of eq. 3
    with W_R = 0); scaling the controller's correction w − w_0 towards it keeps gravity
    compensated and the commanded force-to-moment ratio, where the least-squares closest wrench
    trades the moments (N·m) against the forces (N) and can tumble the end-effector.
    """

    def __init__(self, t_min, t_max, num_cables=12):
        m = num_cables
        self._prog = MathematicalProgram()
        self._x = self._prog.NewContinuousVariables(m + 1, "T_s")
        self._prog.AddLinearCost(np.r_[np.zeros(m), -1.0], 0.0, self._x)
        self._eq = self._prog.AddLinearEqualityConstraint(np.zeros((6, m + 1)), np.zeros(6),
                                                          self._x)
        self._prog.AddBoundingBoxConstraint(np.r_[np.full(m, t_min), 0.0],
                                            np.r_[np.full(m, t_max), 1.0], self._x)
        self._A = np.zeros((6, m + 1))
        self._solver = ClpSolver()

    def scale(self, J, w0, w):
        """s* (None when even w_0 is infeasible)."""
        d = w - w0
        self._A[:, :-1] = J
        self._A[:, -1] = -d
        self._eq.evaluator().UpdateCoefficients(self._A, w0)
        answer = self._solver.Solve(self._prog)
        return float(answer.GetSolution(self._x)[-1]) if answer.is_success() else None


class Allocator:
    """J T = w by one `TensionMethod`, with `saturation` ("scale" or "closest", module
    docstring) for a method that enforces its bounds; "scale" needs the end-effector `mass`
    (kg) and its centre of gravity `cg_offset` (m, in its frame) for the static wrench w_0."""

    def __init__(self, method: TensionMethod, saturation=DEFAULT_SATURATION, mass=None,
                 cg_offset=(0.0, 0.0, 0.0)):
        self.method = method
        self.saturation = one_of(saturation, "saturation", SATURATIONS)
        self._scaling = None
        if saturation == "scale" and method.enforces_bounds:
            mass = positive_number(mass, "mass", "kg, of the end-effector: saturation 'scale' "
                                   "scales towards its static wrench")
            self._weight = mass * gravity_vector()
            self._cg_offset = vector3(cg_offset, "cg_offset")
            self._scaling = WrenchScaling(method.t_min, method.t_max, method.num_cables)

    def static_wrench(self, R):
        """w_0 = −[m g ; (R c) × m g], the wrench that holds the end-effector still (eq. 3)."""
        c = R @ self._cg_offset
        return -np.concatenate([self._weight, cross3(c, self._weight)])

    def allocate(self, J, w, warm_start=None, R=None, infeasible_before=False) -> TensionResult:
        """The method's `TensionResult` for J T = w, saturated.

        Under "scale" an infeasible w gets the tensions for the feasible w_0 + s* (w − w_0)
        (`WrenchScaling`, R the orientation for w_0), status "infeasible"; where w_0 itself is
        infeasible, or the scaled wrench is found infeasible after all, the method's own answer
        to w. `warm_start` and `infeasible_before` are the warm start: the previous result's
        active set and whether it was infeasible (then the scaling is tried first).
        """
        method, scaling = self.method, self._scaling
        if scaling is None or not infeasible_before:
            result = method.solve(J, w, warm_start)
            if result.status != "infeasible" or scaling is None:
                return result
        w0 = self.static_wrench(np.eye(3) if R is None else R)
        s = scaling.scale(J, w0, w)
        if s is None or s >= 1.0 - 1e-6:  # w_0 infeasible, or w (nearly) feasible
            return method.solve(J, w, warm_start)
        scaled = method.solve(J, w0 + (1.0 - 1e-9) * s * (w - w0), warm_start)
        if scaled.status == "infeasible":
            return method.solve(J, w, warm_start)
        T = scaled.tensions
        return TensionResult(T, float(np.linalg.norm(J @ T - w)), "infeasible",
                             scaled.active_set)
