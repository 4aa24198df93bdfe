"""The peers the workloads measure c4drake against, in the same run: quadprog, a
MathematicalProgram built per call, OSQP built once, scipy's solve_ivp on the closed loop as an
ODE, HiGHS (linprog), fsolve on the catenary and least_squares on the forward kinematics."""

from __future__ import annotations

import math
import time

import numpy as np

from c4drake.control.control_law import computed_torque
from c4drake.model.geometry import structure_matrix, unit_vectors
from c4drake.model.rigid_body import rigid_body_acceleration, rotation_matrix
from c4drake.model.tensions import check_bounds
from c4drake.systems.tension_allocator import TensionAllocator


class QuadprogAllocation:
    """quadprog's min ½ xᵀG x − aᵀx s.t. Cᵀx ≥ b (first meq rows equalities) for
    min Σ (T − t_min)² s.t. J T = w, t_min ≤ T ≤ t_max: G = 2 I, a = 2 t_min, C = [Jᵀ, I, −I],
    b = [w, t_min, −t_max] (`t_min`, `t_max` one value each or one per cable). C and b are
    allocated once and J, w copied in per call."""

    def __init__(self, t_min, t_max, m=12):
        import quadprog


        t_min, t_max = check_bounds(t_min, t_max, m)
        self._solve = quadprog.solve_qp
        self._G = 2.0 * np.eye(m)
        self._a = 2.0 * t_min
        self._C = np.hstack([np.zeros((m, 6)), np.eye(m), -np.eye(m)])
        self._b = np.concatenate([np.zeros(6), t_min, -t_max])

    def __call__(self, J, w):
        self._C[:, :6] = J.T
        self._b[:6] = w
        return self._solve(self._G, self._a, self._C, self._b, 6)[0]


def _program_per_call(t_min, t_max):
    """A new MathematicalProgram and Solve() per call: what a straightforward pydrake user
    writes."""
    from pydrake.solvers import MathematicalProgram, Solve

    def solve(J, w):
        prog = MathematicalProgram()
        T = prog.NewContinuousVariables(J.shape[1], "T")
        prog.AddQuadraticCost(2 * np.eye(J.shape[1]), np.full(J.shape[1], -2 * t_min), T,
                              is_convex=True)
        prog.AddLinearEqualityConstraint(J, w, T)
        prog.AddBoundingBoxConstraint(t_min, t_max, T)
        result = Solve(prog)
        return result.GetSolution(T) if result.is_success() else np.full(J.shape[1], np.nan)
    return solve


def _osqp_built_once(t_min, t_max, m=12):
    """One MathematicalProgram, its coefficients updated per call, solved with OSQP."""
    from pydrake.solvers import MathematicalProgram, OsqpSolver

    prog = MathematicalProgram()
    T = prog.NewContinuousVariables(m, "T")
    prog.AddQuadraticCost(2 * np.eye(m), np.full(m, -2 * t_min), T, is_convex=True)
    eq = prog.AddLinearEqualityConstraint(np.zeros((6, m)), np.zeros(6), T)
    prog.AddBoundingBoxConstraint(t_min, t_max, T)
    solver = OsqpSolver()

    def solve(J, w):
        eq.evaluator().UpdateCoefficients(J, w)
        result = solver.Solve(prog)
        return result.GetSolution(T) if result.is_success() else np.full(m, np.nan)
    return solve


class ClosedLoopODE:
    """The closed loop of `build_closed_loop` as one Python right-hand side, for scipy.

    The same computations as the Drake systems: the trajectory's (p_d, v_d, a_d), computed
    torque (eq. 18–24, `computed_torque`), the same `TensionAllocator`'s `allocate` (eq. 3–8 or
    the QP, warm-started with the previous active set, saturation included) and the rigid
    plant (eq. 9 / 12, `rigid_body_acceleration` with the cables' J max(T, 0)).
    """

    def __init__(self, scenario):
        geometry, plant = scenario.geometry, scenario.plant
        allocation = scenario.allocator
        self.trajectory = scenario.trajectory
        self.mass = plant.mass
        self.inertia = np.diag(plant.inertia_moments(geometry.ee_side))
        self.inertia_inverse = np.linalg.inv(self.inertia)
        self.cg_offset = np.asarray(plant.cg_offset, dtype=float)
        self.kp, self.kv = scenario.controller.gains().diagonals()
        self.allocator = TensionAllocator(
            geometry, allocation.method, allocation.t_min, allocation.t_max, plant.reel_radius,
            0.0, t_ref=allocation.vector("t_ref", 12), weights=allocation.vector("weights", 12),
            null_vector=allocation.vector("null_vector", 12),
            lower_tensions=allocation.vector("lower_tensions", 4),
            saturation=allocation.saturation, mass=plant.mass, cg_offset=plant.cg_offset)
        self.anchors = np.array(geometry.anchor_points(), dtype=float)
        self.body = np.array(geometry.body_points(), dtype=float)
        self._active_set, self._infeasible = None, False
        self.evaluations = 0

    def tensions(self, t, x):
        """The controller and the allocator at (t, x): the commanded tensions T."""

        p_d, v_d, a_d = self.trajectory.evaluate(t)
        w = computed_torque(x, p_d, v_d, a_d, self.kp, self.kv, self.mass, self.inertia,
                            self.cg_offset)
        R = rotation_matrix(x[3:6])
        result = self.allocator.allocate(self.allocator.jacobian(x, R), w, self._active_set, R,
                                         self._infeasible)
        self._active_set, self._infeasible = result.active_set, result.status == "infeasible"
        return result.tensions

    def plant(self, x, T):
        """ẋ of the rigid plant (eq. 9) pulled with max(T, 0)."""
        from pydrake.math import RollPitchYaw


        rpy = RollPitchYaw(x[3:6])
        R = rpy.ToRotationMatrix().matrix()
        arms = self.body @ R.T
        unit, _ = unit_vectors(self.anchors, x[:3][None, :] + arms)
        wrench = structure_matrix(unit, arms) @ np.maximum(T, 0.0)
        a, alpha = rigid_body_acceleration(R, x[9:12], wrench, self.mass, self.inertia,
                                           self.cg_offset, inertia_inverse=self.inertia_inverse)
        return np.concatenate([x[6:9], rpy.CalcRpyDtFromAngularVelocityInParent(x[9:12]), a,
                               alpha])

    def __call__(self, t, x):
        self.evaluations += 1
        return self.plant(x, self.tensions(t, x))


def _scipy_lap(scenario, chunk=1.0, tolerance_scale=1.0):
    """The same closed loop integrated by scipy's solve_ivp (RK23, the Bogacki–Shampine 3(2)
    pair; Drake's runge_kutta3 is another 3(2) pair) with rtol = atol = the scenario's accuracy
    × `tolerance_scale` and its max step; sampled control holds T over each period and
    integrates the plant between samples.
    Returns (per-chunk seconds, total, steps, right-hand-side evaluations, final state)."""
    from scipy.integrate import solve_ivp

    ode = ClosedLoopODE(scenario)
    config = scenario.simulator
    tolerance = config.accuracy * tolerance_scale
    tol = dict(rtol=tolerance, atol=tolerance, max_step=config.max_step_size)
    period = scenario.controller.period
    x = np.zeros(12)
    x[:3] = scenario.start_position()
    t = config.start_time
    ends = t + np.arange(chunk, scenario.simulation_duration() + 1e-9, chunk)
    times = np.empty(len(ends))
    steps = evaluations = 0
    start = time.perf_counter()
    for k, end in enumerate(ends):
        t_start = time.perf_counter()
        if period > 0:
            samples = np.arange(t, end - 0.5 * period, period)
            for t_k in samples:
                T = ode.tensions(t_k, x)
                sol = solve_ivp(lambda _, y, T=T: ode.plant(y, T), (t_k, t_k + period), x,
                                method="RK23", **tol)
                x, steps, evaluations = sol.y[:, -1], steps + len(sol.t) - 1, \
                    evaluations + sol.nfev
        else:
            sol = solve_ivp(ode, (t, end), x, method="RK23", **tol)
            x, steps, evaluations = sol.y[:, -1], steps + len(sol.t) - 1, \
                evaluations + sol.nfev
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        t = end
        times[k] = time.perf_counter() - t_start
    return times, time.perf_counter() - start, steps, evaluations, x


def _highs_margin(t_min, t_max, cap):
    """The LP of `FeasibilityLP` for scipy's linprog (HiGHS): max s s.t. J T = w,
    t_min + s ≤ T ≤ t_max − s, s ≤ cap; variables [T, s]."""
    from scipy.optimize import linprog

    m = 12
    c = np.r_[np.zeros(m), -1.0]
    eye, ones = np.eye(m), np.ones((m, 1))
    A_ub = np.block([[-eye, ones], [eye, ones]])
    b_ub = np.r_[np.full(m, -t_min), np.full(m, t_max)]
    A_eq = np.zeros((6, m + 1))
    bounds = [(None, None)] * m + [(None, cap)]

    def margin(J, w):
        A_eq[:, :m] = J
        result = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=w, bounds=bounds,
                         method="highs")
        return -result.fun if result.status == 0 else -math.inf
    return margin


def _irvine_residual(x, l, h, L0, w, EA):
    """Irvine's two span equations for (H, V), written out plainly for the fsolve baseline."""
    H, V = x
    VB = V + w * L0
    return [H * L0 / EA + H / w * (np.arcsinh(VB / H) - np.arcsinh(V / H)) - l,
            (V * L0 + 0.5 * w * L0**2) / EA + (np.hypot(H, VB) - np.hypot(H, V)) / w - h]


def _scipy_forward_kinematics(geometry):
    """scipy's `least_squares` (Levenberg–Marquardt, finite-difference Jacobian, tolerances
    1e-15) on L(P, R) − ℓ over (P, roll-pitch-yaw), warm-started from the previous answer."""
    from pydrake.math import RollPitchYaw
    from scipy.optimize import least_squares

    def solve(lengths, x0):
        def residual(x):
            return geometry.cable_lengths(x[:3], RollPitchYaw(x[3:]).ToRotationMatrix().matrix()) \
                - lengths
        return least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    return solve
