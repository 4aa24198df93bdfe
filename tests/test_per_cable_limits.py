"""Per-cable tension limits (issue 20): `allocator.t_min`, `t_max` one value or one per cable; a
generic robot's own limits reach the allocator, the workspace LP and maps and the statics
report. Checked against an independent QP (every active set enumerated) and scipy's linprog."""

import argparse
import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from c4drake.build import make_allocator
from c4drake.commands import workspace as workspace_command
from c4drake.commands.statics import format_path_report
from c4drake.errors import InputError
from c4drake.model.tensions import method_class
from c4drake.paper.statics_report import path_study
from c4drake.scenario import load_scenario
from c4drake.studies import robot_workspace as rw

from test_robots import _numbers_text

#: The fixture robot's lower cables (5 … 8) pretensioned to 40 N on 150 N winches, the upper
#: ones 10 … 300 N; the scalar case is 10 … 300 N for all.
T_MIN = [10.0] * 4 + [40.0] * 4
T_MAX = [300.0] * 4 + [150.0] * 4


def _scenario(tmp_path, t_min=T_MIN, t_max=T_MAX, name="robot.yaml"):
    path = tmp_path / name
    path.write_text(_numbers_text(t_min=t_min, t_max=t_max))
    return load_scenario(path)


def brute_force_qp(J, w, lower, upper):
    """min Σ (T − t_min)² s.t. J T = w, lower ≤ T ≤ upper by enumeration: each cable at its
    lower bound, its upper bound or free (3⁸ active sets), the free ones the least-squares step
    from t_min onto J T = w; the cheapest candidate within the bounds (None if none is)."""
    m = J.shape[1]
    best, best_cost = None, np.inf
    for sides in itertools.product((-1, 0, 1), repeat=m):
        sides = np.array(sides)
        T = np.where(sides < 0, lower, np.where(sides > 0, upper, lower)).astype(float)
        free = sides == 0
        if free.any():
            residual = w - J[:, ~free] @ T[~free] - J[:, free] @ lower[free]
            T[free] = lower[free] + np.linalg.lstsq(J[:, free], residual, rcond=None)[0]
        if (np.linalg.norm(J @ T - w) > 1e-9 or np.any(T < lower - 1e-9)
                or np.any(T > upper + 1e-9)):
            continue
        cost = np.sum((T - lower) ** 2)
        if cost < best_cost:
            best, best_cost = T, cost
    return best


def linprog_margin(J, w, lower, upper, cap=10_000.0):
    """max s s.t. J T = w, lower + s ≤ T ≤ upper − s, s ≤ cap (scipy's HiGHS)."""
    m = J.shape[1]
    A_ub = np.block([[-np.eye(m), np.ones((m, 1))], [np.eye(m), np.ones((m, 1))]])
    result = linprog(np.r_[np.zeros(m), -1.0], A_ub=A_ub, b_ub=np.concatenate([-lower, upper]),
                     A_eq=np.hstack([J, np.zeros((6, 1))]), b_eq=w,
                     bounds=[(None, None)] * m + [(None, cap)], method="highs")
    assert result.status == 0
    return -result.fun


def test_a_generic_robots_per_cable_limits_fill_the_allocator(tmp_path):
    s = _scenario(tmp_path)
    assert s.allocator.t_min == T_MIN and s.allocator.t_max == T_MAX
    t_min, t_max = s.allocator.bounds(8)
    np.testing.assert_array_equal(t_min, s.geometry.robot().t_min)
    np.testing.assert_array_equal(t_max, s.geometry.robot().t_max)
    uniform = _scenario(tmp_path, [10.0], [300.0], "uniform.yaml")
    assert (uniform.allocator.t_min, uniform.allocator.t_max) == (10.0, 300.0)


def test_allocator_system_holds_each_cables_limits(tmp_path):
    """The scenario's allocator (the QP in its `TensionAllocator`) at level poses around the
    circle and off it: the enumerated QP's tensions with the per-cable limits to 1e-6 N, and at
    least 25 N away from the scalar case's (the lower cables' 40 N pretension)."""
    s = _scenario(tmp_path)
    allocator = make_allocator(s, period=0.0)
    context = allocator.CreateDefaultContext()
    allocator.GetInputPort("cable_available").FixValue(context, np.ones(8))
    w = s.geometry.robot().gravity_wrench()
    allocator.GetInputPort("desired_wrench").FixValue(context, w)
    lower, upper = np.array(T_MIN), np.array(T_MAX)
    for p in ([0.5, 0.0, 1.5], [0.0, 0.5, 1.5], [-0.35, -0.35, 1.5], [0.0, 0.0, 1.0]):
        allocator.GetInputPort("ee_state").FixValue(context, np.r_[p, np.zeros(9)])
        T = allocator.GetOutputPort("cable_tensions").Eval(context)
        assert allocator.GetOutputPort("allocation_status").Eval(context)[0] == 0
        J = s.geometry.jacobian(np.array(p), np.eye(3))
        expected = brute_force_qp(J, w, lower, upper)
        np.testing.assert_allclose(T, expected, rtol=0, atol=1e-6)
        scalar = brute_force_qp(J, w, np.full(8, 10.0), np.full(8, 300.0))
        assert np.abs(T - scalar).max() > 25.0


def _fractions(robot, grid):
    """(the workspace LP's feasible fraction over `grid`, linprog's)."""
    P = grid.positions.reshape(-1, 3)
    ours = rw.tension_margins(robot, P)
    w = robot.gravity_wrench()
    theirs = np.array([linprog_margin(robot.geometry.jacobian(p, np.eye(3)), w, robot.t_min,
                                      robot.t_max) for p in P])
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
    return float((ours >= 0).mean())


def test_workspace_verdict_with_per_cable_limits(tmp_path):
    """`c4drake workspace` on the per-cable scenario: its map's feasible fraction is linprog's
    verdict with the per-cable limits, smaller than with the scalar ones (0.47 → 0.23 of an
    8 × 8 grid at z = 1.5 m); the report names each cable's limits."""
    s = _scenario(tmp_path)
    uniform = _scenario(tmp_path, [10.0], [300.0], "uniform.yaml")
    box = s.geometry.workspace_box()
    grid = rw.box_grid(box, 8, z=1.5)
    per_cable = _fractions(s.geometry.robot(), grid)
    scalar = _fractions(uniform.geometry.robot(), grid)
    assert per_cable == pytest.approx(15 / 64) and scalar == pytest.approx(30 / 64)
    parser = argparse.ArgumentParser()
    workspace_command.add_arguments(parser)
    args = parser.parse_args([str(tmp_path / "robot.yaml"), "--n", "8", "--z", "1.5",
                              "--tilt", "2", "--max-tilt", "4", "--out", str(tmp_path / "ws")])
    assert workspace_command.run(args) == 0
    summary = json.loads((tmp_path / "ws" / "workspace.json").read_text())
    assert summary["t_min"] == T_MIN and summary["t_max"] == T_MAX
    assert summary["maps"][0]["level_fraction"] == pytest.approx(per_cable)


def test_statics_report_with_per_cable_limits(tmp_path):
    """Every bounded method along the circle succeeds (the closed form somewhere) within each
    cable's own limits; the QP's
    tensions are the enumerated QP's; the report prints the limits' rows."""
    s = _scenario(tmp_path)
    theta = np.linspace(0.0, 2.0 * np.pi, 6, endpoint=False)
    P = np.column_stack([0.5 * np.cos(theta), 0.5 * np.sin(theta), np.full(6, 1.5)])
    w = s.geometry.robot().gravity_wrench()
    lower, upper = s.allocator.bounds(8)
    study = path_study(s.geometry, P, w, lower, upper, 50.0, num_upper=6)
    bounded = [name for name in study.tensions if method_class(name).uses_bounds]
    assert len(bounded) == 9
    for method in bounded:
        T, ok = study.tensions[method], study.status[method] == "ok"
        assert ok.sum() >= 1 if method == "closed_form" else ok.all(), method
        assert np.all(T[ok] >= lower - 1e-6) and np.all(T[ok] <= upper + 1e-6), method
    for p, T in zip(P, study.tensions["qp"]):
        expected = brute_force_qp(s.geometry.jacobian(p, np.eye(3)), w, lower, upper)
        np.testing.assert_allclose(T, expected, rtol=0, atol=1e-6)
    text = format_path_report(study, s.geometry.cable_names, "robot.yaml")
    assert "bounded methods: 10…40 ≤ T ≤ 150…300 N per cable" in text
    assert re.search(r"t_min\s+10\.0\s+10\.0\s+10\.0\s+10\.0\s+40\.0", text)
    assert re.search(r"t_max\s+300\.0(\s+300\.0){3}(\s+150\.0){4}", text)


C4 = Path(__file__).resolve().parent.parent / "diagrams" / "paper_circle_ramp_in.yaml"


@pytest.mark.parametrize("text, message", [
    ("{allocator: {t_min: [10.0, 20.0]}}",
     r"allocator.t_min = \[10.0, 20.0\]: must be 1 or 12 finite numbers ≥ 0"),
    ("{allocator: {t_min: 100.0, t_max: [5000, 5000, 50, 5000, 5000, 5000, 5000, 5000, 5000, "
     "5000, 5000, 5000]}}",
     r"allocator.t_min = 100.0, allocator.t_max = \[5000.0, 5000.0, 50.0, .*\]: must have "
     r"t_min < t_max for every cable \(cable 3 of 12: 100 ≥ 50 N\)"),
    ("{allocator: {t_max: [5000, .inf]}}", r"allocator.t_max = \[5000.0, inf\]: must be 1 or 12"),
    ("{allocator: {t_min: low}}", r"allocator.t_min = 'low': must be a list of numbers or a "
                                  r"number$"),
    ("{allocator: {cables: catenary, t_min: [0, 0, 0, 0, 0, 0, 0, 0, 10, 10, 10, 10]}}",
     r"allocator.t_min = .*: the catenary allocator \(allocator.cables: catenary\) takes one "
     r"t_min for every cable"),
])
def test_bad_per_cable_limits_are_one_line(text, message):
    with pytest.raises(InputError) as error:
        load_scenario(C4, text)
    assert "\n" not in str(error.value)
    assert re.search(message, str(error.value)), str(error.value)


def test_c4_limits_as_one_value_or_a_list_of_one_allocate_alike():
    """The C4 with `t_min: 100` (scalar, as its files have it) and `t_min: [100.0]`: the same
    QP tensions, bit for bit."""
    a = load_scenario(C4, "{allocator: {t_min: 100.0}}")
    b = load_scenario(C4, "{allocator: {t_min: [100.0], t_max: [10000.0]}}")
    J = a.geometry.jacobian(np.array([5.0, -3.0, 8.0]), np.eye(3))
    w = np.array([0.0, 0.0, 1000.0, 0.0, 0.0, 0.0])
    Ta = a.allocator.make_method(12).solve(J, w).tensions
    Tb = b.allocator.make_method(12).solve(J, w).tensions
    np.testing.assert_array_equal(Ta, Tb)
    assert Ta.min() == pytest.approx(100.0)


def test_at_t_max_events_name_each_cables_own_limit():
    """A command at each cable's own t_max (300 N upper, 150 N lower) is an at_t_max event for
    all eight, each naming its limit; 149 N on a 150 N cable is not."""
    from c4drake.run.results import log_events

    t = np.array([0.0, 0.1, 0.2])
    T = np.tile(np.array(T_MAX), (3, 1))
    T[0] = 100.0
    T[:, 7] = 149.0
    names = [str(k) for k in range(1, 9)]
    events = [e for e in log_events(t, T, T, np.zeros(3), np.zeros(3), T_MAX, names)
              if e.kind == "at_t_max"]
    assert [e.cable for e in events] == names[:7]
    assert all(e.time == 0.1 for e in events)
    assert [e.detail.split(" until")[0] for e in events] == (
        ["commanded tension at t_max = 300 N"] * 4 + ["commanded tension at t_max = 150 N"] * 3)


def test_tension_limit_warning_uses_each_cables_limits(tmp_path):
    """A circle of radius 1.4 m at z = 2.2 m: feasible within 10 … 300 N for every cable, not
    with the lower cables at 40 … 150 N — the warning says so, naming the per-cable limits."""
    import warnings

    from c4drake.scenario import TensionLimitWarning

    def warned(t_min, t_max):
        path = tmp_path / "wide.yaml"
        path.write_text(_numbers_text(t_min=t_min, t_max=t_max).replace(
            "center: [0.0, 0.0, 1.5], radius: 0.5", "center: [0.0, 0.0, 2.2], radius: 1.4"))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            load_scenario(path, for_simulation=True)
        return [str(w.message) for w in caught if w.category is TensionLimitWarning]

    assert warned([10.0], [300.0]) == []
    (message,) = warned(T_MIN, T_MAX)
    assert re.search(r"exceeds the tension limits \[10…40, 150…300\] N per cable by up to "
                     r"\d+\.\d+ N", message), message


@pytest.mark.parametrize("command", [["workspace", "SCENARIO", "--n", "2"],
                                     ["print", "SCENARIO", "nowhere.gcode"]])
def test_c4_studies_that_take_one_limit_say_so(command, tmp_path, capsys):
    """The C4's workspace study and printing take one t_min for every cable: exit status 2 and
    one line naming the field, not a traceback."""
    from c4drake import cli

    path = tmp_path / "c4.yaml"
    text = C4.read_text()
    assert "t_min: 0.0" in text
    path.write_text(text.replace("t_min: 0.0", "t_min: [0, 0, 0, 0, 0, 0, 0, 0, 50, 50, 50, 50]"))
    argv = [str(path) if a == "SCENARIO" else a for a in command]
    assert cli.main(argv + ["--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert re.search(r"allocator.t_min = \[0.0, .*, 50.0\]: (the C4's workspace study|printing) "
                     r"takes one t_min for every cable", err), err


# --- issue 26, item 2: one rule for tension limits in the whole package ----------------------
# Every public function and class that takes t_min or t_max accepts one value or one per cable.
# Each is called with per-cable limits: with all entries equal its answer is the one-value
# answer; with one cable's limit binding, an independent computation's (scipy's HiGHS, an
# enumerated QP, the catenaries re-solved from the lengths).

import dataclasses  # noqa: E402
import importlib  # noqa: E402
import inspect  # noqa: E402
import pkgutil  # noqa: E402

import c4drake  # noqa: E402
from c4drake.model.feasibility import wrench_feasible  # noqa: E402
from c4drake.model.geometry import C4Geometry  # noqa: E402
from c4drake.model.robots import make_robot  # noqa: E402
from c4drake.model.ropes import ROPES  # noqa: E402
from c4drake.model.tensions import METHODS  # noqa: E402
from c4drake.model.wrench import PAPER_MASS, required_wrench  # noqa: E402
from c4drake.printing.time_scaling import travel_bounds  # noqa: E402
from c4drake.studies import workspace as ws  # noqa: E402
from c4drake.studies.cable_loss import single_cable_loss  # noqa: E402

from test_robots import ANCHORS, COM, INERTIA, LOWER, MASS, UPPER  # noqa: E402

LO8, HI8 = np.array(T_MIN), np.array(T_MAX)
SCALAR8 = (10.0, 300.0)
EQUAL8 = ([10.0] * 8, [300.0] * 8)          # per cable, every entry the one value
ROBOT = make_robot(ANCHORS, LOWER + UPPER, MASS, COM, INERTIA, T_MIN, T_MAX)
G8, W8 = ROBOT.geometry, ROBOT.gravity_wrench()
#: The C4 (12 cables) with its lower cables 5 … 8 pretensioned to 1500 N; one value 100 … 10 kN.
C4G = C4Geometry()
C4_LO, C4_HI = np.array([100.0] * 8 + [1500.0] * 4), np.full(12, 10_000.0)
C4_SCALAR, C4_EQUAL = (100.0, 10_000.0), ([100.0] * 12, [10_000.0] * 12)
C4_W = required_wrench(PAPER_MASS)
ROPE = ROPES["steel_6x19_iwrc_8mm"].catenary()
#: Level poses of the 8-cable robot, 5 × 5 at z = 1.5 m (19 wrench-feasible with 10 … 300 N,
#: 11 with the per-cable limits).
POSES8 = np.array([[x, y, 1.5] for x in np.linspace(-2.0, 2.0, 5)
                   for y in np.linspace(-1.2, 1.2, 5)])
#: 1a held to 150 N at most on the C4.
C4_HI_1A = np.r_[150.0, np.full(11, 10_000.0)]


def _limit_takers() -> set:
    """The public functions, classes and methods of c4drake (not the command line) with a
    t_min or t_max parameter, by qualified name."""
    found = set()
    for info in pkgutil.walk_packages(c4drake.__path__, "c4drake."):
        if ".commands" in info.name or info.name == "c4drake.cli":
            continue
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if name.startswith("_") or getattr(value, "__module__", None) != info.name:
                continue
            members = [(name, value)]
            if inspect.isclass(value):
                members = [(name, value.__init__)] + [
                    (f"{name}.{k}", f) for k, f in vars(value).items()
                    if not k.startswith("_") and inspect.isfunction(f)]
            elif not inspect.isfunction(value):
                continue
            for label, function in members:
                try:
                    parameters = inspect.signature(function).parameters
                except (TypeError, ValueError):
                    continue
                if {"t_min", "t_max"} & set(parameters):
                    found.add(f"{info.name}.{label}")
    return found


def _margins(geometry, positions, w, lower, upper):
    return np.array([linprog_margin(geometry.jacobian(np.asarray(p, float), np.eye(3)), w,
                                    np.broadcast_to(lower, (geometry.num_cables,)),
                                    np.broadcast_to(upper, (geometry.num_cables,)))
                     for p in positions])


def _binding_poses():
    """POSES8 where the per-cable limits change the verdict of the one-value ones."""
    per, one = _margins(G8, POSES8, W8, LO8, HI8), _margins(G8, POSES8, W8, *SCALAR8)
    differ = (per >= 0) != (one >= 0)
    assert differ.sum() >= 3
    return POSES8[differ]


def _check_wrench_feasible():
    J = G8.jacobian(POSES8[7], np.eye(3))
    for p in POSES8:
        r = wrench_feasible(G8, p, W8, ROBOT.t_min, ROBOT.t_max)
        s = linprog_margin(G8.jacobian(p, np.eye(3)), W8, LO8, HI8)
        assert r.tension_margin == pytest.approx(s, abs=1e-6) and r.feasible == (s >= 0)
        if r.feasible:
            assert np.all(r.tensions >= LO8 + s - 1e-6) and np.all(r.tensions <= HI8 - s + 1e-6)
        one = wrench_feasible(G8, p, W8, *SCALAR8)
        equal = wrench_feasible(G8, p, W8, *EQUAL8)
        assert equal.tension_margin == pytest.approx(one.tension_margin, abs=1e-9)
        assert equal.capacity_margin == pytest.approx(one.capacity_margin, abs=1e-9)
    for p in _binding_poses():
        assert wrench_feasible(G8, p, W8, T_MIN, T_MAX).feasible != \
            wrench_feasible(G8, p, W8, *SCALAR8).feasible
    # the capacity margin: the largest force ball; each direction's own reach bounds it above,
    # and 400 directions come within 5 % of it
    rho = wrench_feasible(G8, POSES8[7], W8, T_MIN, T_MAX).capacity_margin
    rng = np.random.default_rng(3)
    d = rng.normal(size=(400, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    reach = [_reach(J, W8, np.r_[v, 0.0, 0.0, 0.0], LO8, HI8) for v in d]
    assert 0 < rho <= min(reach) + 1e-6 and rho >= 0.95 * min(reach)


def _reach(J, w, W, lower, upper, cap=1e6):
    """max λ ≤ cap with J T = w − λ W, lower ≤ T ≤ upper (scipy's HiGHS)."""
    m = J.shape[1]
    result = linprog(np.r_[np.zeros(m), -1.0], A_eq=np.hstack([J, W[:, None]]), b_eq=w,
                     bounds=[(lo, hi) for lo, hi in zip(lower, upper)] + [(None, cap)],
                     method="highs")
    assert result.status == 0
    return -result.fun


def _check_capacity_margin():
    from c4drake.model.feasibility import capacity_margin

    W = np.array([30.0, -10.0, 5.0, 0.0, 2.0, 0.0])
    for p in POSES8[::3]:
        J = G8.jacobian(p, np.eye(3))
        if linprog_margin(J, W8, LO8, HI8) < 0:
            continue
        ours = capacity_margin(J, W8, T_MIN, T_MAX, disturbances=[W])
        assert ours == pytest.approx(_reach(J, W8, W, LO8, HI8), rel=1e-7)
        assert capacity_margin(J, W8, *EQUAL8, [W]) == pytest.approx(
            capacity_margin(J, W8, *SCALAR8, [W]), rel=1e-12)
        assert ours != pytest.approx(capacity_margin(J, W8, *SCALAR8, [W]), rel=1e-3)


def _check_box_support():
    from c4drake.model.feasibility import box_support

    c = np.random.default_rng(5).normal(size=(4, 8))
    upper = np.r_[HI8[:7], np.inf]
    expected = [sum(max(ck * lo, ck * hi) if np.isfinite(hi) or ck <= 0 else np.inf
                    for ck, lo, hi in zip(row, LO8, upper)) for row in c]
    np.testing.assert_allclose(box_support(c, LO8, upper), expected, rtol=1e-14)
    np.testing.assert_allclose(box_support(c, *EQUAL8), box_support(c, *SCALAR8), rtol=1e-14)


def _check_feasibility_lp():
    from c4drake.model.feasibility import FeasibilityLP

    lp, equal, one = FeasibilityLP(8, T_MIN, T_MAX), FeasibilityLP(8, *EQUAL8), \
        FeasibilityLP(8, *SCALAR8)
    for p in POSES8[::2]:
        J = G8.jacobian(p, np.eye(3))
        assert lp.solve(J, W8).margin == pytest.approx(linprog_margin(J, W8, LO8, HI8),
                                                       abs=1e-6)
        assert equal.solve(J, W8).margin == pytest.approx(one.solve(J, W8).margin, abs=1e-9)


def _check_shared_lp():
    from c4drake.model.feasibility import shared_lp

    lp = shared_lp(8, LO8, HI8, 10_000.0)
    assert shared_lp(8, tuple(T_MIN), T_MAX, 10_000) is lp
    assert shared_lp(8, *EQUAL8, 10_000.0) is shared_lp(8, *SCALAR8, 10_000.0)
    J = G8.jacobian(POSES8[12], np.eye(3))
    assert lp.solve(J, W8).margin == pytest.approx(linprog_margin(J, W8, LO8, HI8), abs=1e-6)


def _check_tension_margins():

    ours = ws.tension_margins(G8, POSES8, W8, T_MIN, T_MAX)
    np.testing.assert_allclose(ours, _margins(G8, POSES8, W8, LO8, HI8), rtol=0, atol=1e-6)
    # one question, one answer: the robot's own limits through its robot object
    np.testing.assert_allclose(ours, rw.tension_margins(ROBOT, POSES8), rtol=0, atol=1e-9)
    np.testing.assert_allclose(ws.tension_margins(G8, POSES8, W8, *EQUAL8),
                               ws.tension_margins(G8, POSES8, W8, *SCALAR8), rtol=0, atol=1e-9)


def _check_workspace_feasible_map():
    from c4drake.model.feasibility import capacity_margin

    grid = ws.horizontal_grid(C4G, 5.0, n=4)
    ours = ws.feasible_map(C4G, grid, None, C4_W, C4_LO, C4_HI, capacity=True)
    P = grid.positions.reshape(-1, 3)
    np.testing.assert_allclose(ours.tension_margin.ravel(), _margins(C4G, P, C4_W, C4_LO, C4_HI),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours.capacity_margin.ravel(), [
        capacity_margin(C4G.jacobian(p), C4_W, C4_LO, C4_HI) for p in P], rtol=1e-12)
    one = ws.feasible_map(C4G, grid, None, C4_W, *C4_SCALAR)
    np.testing.assert_allclose(ws.feasible_map(C4G, grid, None, C4_W, *C4_EQUAL).tension_margin,
                               one.tension_margin, rtol=0, atol=1e-9)
    assert ours.feasible_fraction()[0] == pytest.approx(0.25) and one.feasible_fraction()[0] == 1


def _check_height_limit():

    ours = ws.height_limit(C4G, (0.0, 0.0), C4_W, C4_LO, C4_HI)
    one = ws.height_limit(C4G, (0.0, 0.0), C4_W, *C4_SCALAR)
    assert ws.height_limit(C4G, (0.0, 0.0), C4_W, *C4_EQUAL).intervals == one.intervals
    assert ours.highest < one.highest - 1.0        # the lower cables' pretension binds
    inside, outside = _margins(C4G, [[0, 0, ours.highest], [0, 0, ours.highest + 2e-3]],
                               C4_W, C4_LO, C4_HI)
    assert inside >= -1e-6 and outside < 0


def _check_pulley_height_range():

    outline, hi = [[-5, -5], [5, -5], [5, 5], [-5, 5]], np.r_[np.full(8, 1e4), np.full(4, 600.0)]
    ours = ws.pulley_height_range(C4G, outline, 10.0, 100.0, "tension", C4_W, 100.0, hi)
    one = ws.pulley_height_range(C4G, outline, 10.0, 100.0, "tension", C4_W, *C4_SCALAR)
    assert ws.pulley_height_range(C4G, outline, 10.0, 100.0, "tension", C4_W,
                                  *C4_EQUAL).intervals == one.intervals
    (low, high), = ours.intervals
    assert high < one.intervals[0][1] - 0.01

    def worst(h):
        g = C4G.with_lower_pulley_heights(h)
        return min(_margins(g, [[x, y, 10.0] for x, y in outline], C4_W, 100.0, hi))

    assert worst(high) >= 100.0 - 1e-6 and worst(high + 2e-3) < 100.0


def _null_vector_bounds(geometry, poses, w, lower, upper):
    """[c_min, c_max] of T = J⁺w + c (I − J⁺J) 1 within the bounds at every pose (linprog on
    c, J⁺ from numpy's pinv)."""
    A, b = [], []
    for p in poses:
        J = geometry.jacobian(np.asarray(p, float))
        pinv = np.linalg.pinv(J)
        n = (np.eye(J.shape[1]) - pinv @ J) @ np.ones(J.shape[1])
        Tp = pinv @ w
        A += [-n, n]
        b += [Tp - lower, upper - Tp]
    A, b = np.concatenate(A)[:, None], np.concatenate(b)
    ends = [linprog([s], A_ub=A, b_ub=b, bounds=[(None, None)], method="highs")
            for s in (1.0, -1.0)]
    return [e.x[0] if e.status == 0 else np.nan for e in ends]


#: The C4's upper cables allowed down to 0 N, the lower ones 100 N: a wider uniform vector.
NV_LO = np.r_[np.zeros(8), np.full(4, 100.0)]


def _check_min_uniform_null_vector():
    from c4drake.model.tensions import min_uniform_null_vector

    poses = [[15.0, 0.0, 5.0], [0.0, 15.0, 5.0], [-15.0, 0.0, 5.0]]
    ours = min_uniform_null_vector(C4G, poses, C4_W, NV_LO, C4_HI)
    assert ours.exists and [ours.c_min, ours.c_max] == pytest.approx(
        _null_vector_bounds(C4G, poses, C4_W, NV_LO, C4_HI), rel=1e-7)
    one = min_uniform_null_vector(C4G, poses, C4_W, *C4_SCALAR)
    equal = min_uniform_null_vector(C4G, poses, C4_W, *C4_EQUAL)
    assert (equal.c_min, equal.c_max) == pytest.approx((one.c_min, one.c_max), rel=1e-12)
    assert ours.c_max > one.c_max + 1000.0
    # the lower cables at 1500 N: no uniform vector, nor any c for linprog
    assert not min_uniform_null_vector(C4G, poses, C4_W, C4_LO, C4_HI).exists
    assert np.isnan(_null_vector_bounds(C4G, poses, C4_W, C4_LO, C4_HI)).all()


def _check_uniform_null_vector_study():

    path = [(15.0, 0.0), (0.0, 15.0), (-15.0, 0.0)]
    ours = ws.uniform_null_vector_study(C4G, [5.0, 20.0], [path], C4_W, NV_LO, C4_HI)
    assert ours.exists.all()
    for j, z in enumerate((5.0, 20.0)):
        expected = _null_vector_bounds(C4G, [[x, y, z] for x, y in path], C4_W, NV_LO, C4_HI)
        assert [ours.c_min[0, j], ours.c_max[0, j]] == pytest.approx(expected, rel=1e-7)
    one = ws.uniform_null_vector_study(C4G, [5.0, 20.0], [path], C4_W, *C4_SCALAR)
    np.testing.assert_allclose(
        ws.uniform_null_vector_study(C4G, [5.0, 20.0], [path], C4_W, *C4_EQUAL).c_max,
        one.c_max, rtol=1e-12)
    assert ours.c_max[0, 0] > one.c_max[0, 0] + 1000.0


def _check_single_cable_loss():
    from c4drake.studies.cable_loss import single_cable_loss

    ours = single_cable_loss(G8, POSES8[::4], W8, T_MIN, T_MAX)
    for k in range(8):
        keep = np.arange(8) != k
        expected = [linprog_margin(G8.jacobian(p, np.eye(3))[:, keep], W8, LO8[keep], HI8[keep])
                    for p in POSES8[::4]]
        np.testing.assert_allclose(ours.margins[k], expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours.margins[8], _margins(G8, POSES8[::4], W8, LO8, HI8),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(single_cable_loss(G8, POSES8[::4], W8, *EQUAL8).margins,
                               single_cable_loss(G8, POSES8[::4], W8, *SCALAR8).margins,
                               rtol=0, atol=1e-9)


def _acceleration_range(J, w0, b, lower, upper, a_max):
    """min and max s̈ with J T − s̈ b = w0, lower ≤ T ≤ upper, |s̈| ≤ a_max (HiGHS)."""
    m = J.shape[1]
    out = []
    for sign in (1.0, -1.0):
        r = linprog(np.r_[np.zeros(m), sign], A_eq=np.hstack([J, -b[:, None]]), b_eq=w0,
                    bounds=[(lo, hi) for lo, hi in zip(lower, upper)] + [(-a_max, a_max)],
                    method="highs")
        out.append(sign * r.fun if r.status == 0 else np.nan)
    return out


def _travel(function, limits):
    from c4drake.printing.time_scaling import TravelBoundsLP, travel_bounds

    points = np.array([[x, 0.0, 6.0] for x in np.linspace(-20.0, 20.0, 5)])
    e, cg, margin = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -0.2]), 50.0
    if function == "travel_bounds":
        return travel_bounds(C4G, points, e, PAPER_MASS, cg, C4_W, *limits, margin, 3.0)
    lp = TravelBoundsLP(12, *limits, 3.0, margin)
    b = PAPER_MASS * np.r_[e, np.cross(cg, e)]
    return np.array([lp.bounds(J, C4_W, b) for J in C4G.jacobians(points)]).T


def _check_travel(function):
    lo, hi = np.r_[np.full(8, 100.0), np.full(4, 1500.0)], np.r_[np.full(8, 1e4), np.full(4, 2500.)]
    a_low, a_high = _travel(function, (lo, hi))
    points = np.array([[x, 0.0, 6.0] for x in np.linspace(-20.0, 20.0, 5)])
    b = PAPER_MASS * np.r_[1.0, 0.0, 0.0, np.cross([0.0, 0.0, -0.2], [1.0, 0.0, 0.0])]
    expected = np.array([_acceleration_range(J, C4_W, b, lo + 50.0, hi - 50.0, 3.0)
                         for J in C4G.jacobians(points)]).T
    np.testing.assert_allclose(a_low, expected[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(a_high, expected[1], rtol=0, atol=1e-6)
    one = _travel(function, C4_SCALAR)
    np.testing.assert_allclose(_travel(function, C4_EQUAL), one, rtol=0, atol=1e-12)
    # the lower cables' 1500 … 2500 N: a slower travel, none at the ends (nan, as for HiGHS)
    assert np.isnan(a_high).sum() == 2 and np.nanmax(np.abs(a_high - one[1])) > 0.1


def _check_sagging(geometry, position, w, lengths, lower, upper, rope=ROPE, tol=1e-6):
    """The catenaries of `lengths` re-solved: they balance w at `position` (level) and every
    pulley tension is within its own bounds; returns those tensions."""
    attach = geometry.attachment_points(np.asarray(position, float))
    s = rope.solve(attach, geometry.anchor_points(), lengths)
    F = s.force_on_start
    balance = np.r_[F.sum(axis=0), np.cross(attach - position, F).sum(axis=0)]
    np.testing.assert_allclose(balance, w, rtol=0, atol=1e-5)
    T = s.tension_at_end
    assert np.all(T >= lower - tol) and np.all(T <= upper + tol)
    return T


P_SAG = np.array([5.0, -3.0, 8.0])
#: The lower cables at 500 N or more, the upper ones at 200 N; one value 200 … 10 kN.
SAG_LO = np.r_[np.full(8, 200.0), np.full(4, 500.0)]
SAG_SCALAR, SAG_EQUAL = (200.0, 10_000.0), ([200.0] * 12, [10_000.0] * 12)


def _sagging_lengths(name, lower, upper):
    """The unstretched lengths of `name` at P_SAG for the C4_W load."""
    from c4drake.control.cascade import sagging_setpoints
    from c4drake.model.kinematics import sagging_inverse_kinematics
    from c4drake.model.sagging import sagging_equilibrium
    from c4drake.studies import sag
    from c4drake.studies.sensing import sagging_lengths

    if name == "sagging_equilibrium":
        return sagging_equilibrium(C4G, P_SAG, ROPE, C4_W, lower, upper).unstretched_lengths
    if name == "sagging_inverse_kinematics":
        return sagging_inverse_kinematics(C4G, P_SAG, ROPE, C4_W, lower,
                                          upper).unstretched_lengths
    if name == "sagging_lengths":
        return sagging_lengths(C4G, ROPE, P_SAG, None, C4_W, lower, upper)[0]
    if name == "compare_at":
        comparison, e = sag.compare_at(C4G, P_SAG, ROPE, C4_W, lower, upper)
        np.testing.assert_array_equal(comparison.pulley_tensions, e.pulley_tensions)
        return e.unstretched_lengths
    return sagging_setpoints(C4G, ROPE, lower, upper)(P_SAG, C4_W, None)[0]


def _check_sagging_solver(name):
    """Each cable within its own bounds (the lower cables' 500 N binds: 230 N with one value),
    the same lengths for equal entries as for one value."""
    T = _check_sagging(C4G, P_SAG, C4_W, _sagging_lengths(name, SAG_LO, 1e4), SAG_LO, 1e4)
    one = _check_sagging(C4G, P_SAG, C4_W, _sagging_lengths(name, *SAG_SCALAR), 200.0, 1e4)
    np.testing.assert_allclose(_sagging_lengths(name, *SAG_EQUAL),
                               _sagging_lengths(name, *SAG_SCALAR), rtol=0, atol=1e-12)
    assert one[8:].min() < 450.0 and T[8:].min() >= 500.0 - 1e-6


def _check_set_sagging_rest_state():
    from c4drake.build import make_plant, set_sagging_rest_state
    from c4drake.model.catenary import ElasticCatenary

    plant = make_plant(load_scenario(C4, "{plant: {model: catenary}}"))
    rope = ElasticCatenary(plant.cable.weight_per_length, plant.cable.axial_stiffness)

    def rest(lower, upper):
        return set_sagging_rest_state(plant, plant.CreateDefaultContext(), P_SAG, C4_W, lower,
                                      upper).unstretched_lengths

    g = plant.geometry
    T = _check_sagging(g, P_SAG, C4_W, rest(SAG_LO, 1e4), SAG_LO, 1e4, rope)
    np.testing.assert_allclose(rest(*SAG_EQUAL), rest(*SAG_SCALAR), rtol=0, atol=1e-12)
    assert T[8:].min() >= 500.0 - 1e-6
    assert _check_sagging(g, P_SAG, C4_W, rest(*SAG_SCALAR), 200.0, 1e4, rope)[8:].min() < 450
    with pytest.raises(InputError, match=r"within \[200…500, 420…10000\] N per cable"):
        rest(SAG_LO, np.r_[np.full(8, 420.0), np.full(4, 1e4)])


def _check_sag_height_limit():
    from c4drake.model.sagging import sagging_equilibrium
    from c4drake.studies.sag import sag_height_limit

    def limit(lower, upper):
        return sag_height_limit(C4G, ROPE, (0.0, 0.0), C4_W, lower, upper, tol=1e-2)

    massless, sagging = limit(C4_LO, C4_HI)
    one = limit(*C4_SCALAR)
    assert limit(*C4_EQUAL) == one
    assert sagging < one[1] - 1.0 and massless < one[0] - 1.0
    inside, outside = _margins(C4G, [[0, 0, massless], [0, 0, massless + 2e-2]], C4_W, C4_LO,
                               C4_HI)
    assert inside >= -1e-6 and outside < 0
    top = [0.0, 0.0, sagging]
    e = sagging_equilibrium(C4G, top, ROPE, C4_W, C4_LO, C4_HI)
    _check_sagging(C4G, np.array(top), C4_W, e.unstretched_lengths, C4_LO, C4_HI)


def _check_position_errors():
    from c4drake.model.sagging import sagging_equilibrium
    from c4drake.studies.sag import position_errors, static_pose

    ours = position_errors(C4G, ROPE, P_SAG, SAG_LO, 1e4)
    one = position_errors(C4G, ROPE, P_SAG, *SAG_SCALAR)
    assert position_errors(C4G, ROPE, P_SAG, *SAG_EQUAL) == pytest.approx(one, rel=1e-9)
    # (b) from the sagging lengths with the per-cable limits (checked above) and a 1 % heavier
    # rope model
    wrong = type(ROPE)(ROPE.weight_per_length * 1.01, ROPE.axial_stiffness)
    e = sagging_equilibrium(C4G, P_SAG, wrong, C4_W, SAG_LO, 1e4)
    _check_sagging(C4G, P_SAG, C4_W, e.unstretched_lengths, SAG_LO, 1e4, wrong)
    modelled = static_pose(C4G, ROPE, e.unstretched_lengths, guess=P_SAG)
    assert ours[1] == pytest.approx(np.linalg.norm(modelled - P_SAG), rel=1e-9)
    assert ours != pytest.approx(one, rel=1e-3)


def _check_sag_feasible_map():
    from c4drake.studies import sag

    grid = ws.horizontal_grid(C4G, 5.0, n=2, extent=15.0)
    ours = sag.feasible_map(C4G, grid, ROPE, C4_W, 100.0, C4_HI_1A)
    P = grid.positions.reshape(-1, 3)
    np.testing.assert_array_equal(ours.massless_feasible.ravel(),
                                  _margins(C4G, P, C4_W, 100.0, C4_HI_1A) >= 0)
    assert ours.massless_feasible.mean() < 1.0
    one = sag.feasible_map(C4G, grid, ROPE, C4_W, *C4_SCALAR)
    equal = sag.feasible_map(C4G, grid, ROPE, C4_W, *C4_EQUAL)
    np.testing.assert_array_equal(equal.feasible, one.feasible)
    np.testing.assert_allclose(equal.peak_tension, one.peak_tension, rtol=1e-12)
    assert one.massless_feasible.all() and ours.feasible.sum() < one.feasible.sum()


def _check_sag_study():
    from c4drake.studies.sensing import sag_study, sagging_lengths

    positions = [P_SAG, [-4.0, 6.0, 12.0]]
    rows = sag_study(C4G, ROPE, positions, t_min=SAG_LO)
    for p, row in zip(positions, rows):
        L0, solution = sagging_lengths(C4G, ROPE, p, t_min=SAG_LO)
        T = _check_sagging(C4G, np.asarray(p, float), C4_W, L0, SAG_LO, 1e4)
        assert row.tension_range == pytest.approx((T.min(), T.max()), rel=1e-9)
    one = sag_study(C4G, ROPE, positions, t_min=200.0)
    equal = sag_study(C4G, ROPE, positions, t_min=[200.0] * 12)
    np.testing.assert_allclose([r.tension_range for r in equal],
                               [r.tension_range for r in one], rtol=1e-12)


def _house_boxes():
    from c4drake.printing.gcode import parse_gcode
    from c4drake.printing.planning import bead_boxes, split_segments

    toolpath = parse_gcode("G21\nG90\nM83\nG0 X3000 Y-4000 Z0\nG1 X6000 E3000 F15000\n"
                           "G1 Y-2000 E3000\n", "wall.gcode")
    return bead_boxes(split_segments(toolpath), (0.0, 0.0, 0.0), 0.06)


def _check_catenary_clearance():
    from c4drake.printing.planning import catenary_clearance

    boxes = _house_boxes()
    positions = np.array([P_SAG, [2.0, -1.0, 6.0]])
    wrenches = np.tile(C4_W, (2, 1))

    def clearance(lower, upper):
        return catenary_clearance(C4G, positions, wrenches, ROPE, boxes, lower, upper)

    ours, ok = clearance(SAG_LO, 1e4)
    one, one_ok = clearance(*SAG_SCALAR)
    equal, _ = clearance(*SAG_EQUAL)
    np.testing.assert_allclose(equal, one, rtol=0, atol=1e-12)
    # the lower cables' 500 N: less sag, other clearances (by 1e-5 m; equal entries: 1e-12)
    assert ok.all() and one_ok.all() and np.abs(ours - one).max() > 1e-6
    # the upper cables held to 420 N: no sagging equilibrium at P_SAG (as set_sagging_rest_state
    # finds), one at the other pose
    _, found = clearance(SAG_LO, np.r_[np.full(8, 420.0), np.full(4, 1e4)])
    assert found.tolist() == [False, True]


def _one_layer_plan(lower, upper, text=None):
    from c4drake.printing.gcode import parse_gcode
    from c4drake.printing.planning import plan_print

    s = load_scenario(DIAGRAMS_DIR / "house_print.yaml", check_motion=False)
    text = text or ("G21\nG90\nM83\nG0 X-500 Y-500 Z50\nG1 X500 E1000 F15000\nG1 Y500 E1000\n"
                    "G0 X-500 Y-500\nG1 Y500 E1000\n")
    return s, plan_print(parse_gcode(text, "one.gcode"), s.geometry, s.plant.mass,
                         s.plant.cg_offset, lower, upper, s.printing)


DIAGRAMS_DIR = Path(__file__).resolve().parent.parent / "diagrams"


def _check_plan_print():
    s, one = _one_layer_plan(100.0, 10_000.0)
    _, equal = _one_layer_plan([100.0] * 12, [10_000.0] * 12)
    assert one.failure is None and equal.failure is None
    for a, b in zip(equal.layers, one.layers):
        for field in dataclasses.fields(a):
            x, y = getattr(a, field.name), getattr(b, field.name)
            assert x == (y if isinstance(y, str) else pytest.approx(y, rel=1e-9)), field.name
    # cable 1a held to 100 … 150 N: no tension margin above (150 − 100) / 2 = 25 N anywhere, so
    # not the 100 N the printing asks for; linprog's margin where the plan says is 25 N
    assert s.printing.tension_margin == 100.0
    _, refused = _one_layer_plan(100.0, C4_HI_1A)
    found = re.search(r"not wrench-feasible .*at h = ([0-9.]+) m the margin falls to ([0-9.]+) "
                      r"N at \[(.*)\]\)$", refused.failure)
    assert found, refused.failure
    h, margin = float(found[1]), float(found[2])
    where = [float(v) for v in found[3].split(",")]
    g = s.geometry.with_lower_pulley_heights(h)
    w = required_wrench(s.plant.mass, s.plant.cg_offset)
    assert margin == pytest.approx(25.0, abs=1e-3)
    assert _margins(g, [where], w, 100.0, C4_HI_1A)[0] == pytest.approx(25.0, abs=1e-6)


def _check_sagging_cable_lengths():
    from c4drake.printing.planning import sagging_cable_lengths

    s, plan = _one_layer_plan(200.0, 10_000.0)
    t = np.array([0.0, 0.5 * plan.trajectory.duration()])
    rope = s.plant.cable.catenary()

    def lengths(lower, upper):
        return sagging_cable_lengths(plan, s.geometry, t, rope, s.plant.mass, s.plant.cg_offset,
                                     lower, upper)

    ours, one = lengths(SAG_LO, 1e4), lengths(*SAG_SCALAR)
    np.testing.assert_allclose(lengths(*SAG_EQUAL), one, rtol=0, atol=1e-12)
    p = plan.trajectory.evaluate(t)[0]
    h = plan.pulley_heights(t)
    for i in range(len(t)):
        g = s.geometry.with_lower_pulley_heights(h[i])
        attach = g.attachment_points(p[i])
        T = rope.solve(attach, g.anchor_points(), ours[i]).tension_at_end
        assert np.all(T >= SAG_LO - 1e-6)
    assert np.abs(ours - one).max() > 1e-5


def _qp_certified(J, w, T, lower, upper, tol=1e-6):
    """Whether T solves min Σ (T − t_min)² s.t. J T = w, lower ≤ T ≤ upper: feasible, and some
    multiplier λ of J T = w meets the KKT conditions (2 (T − t_min) − Jᵀλ = 0 on the free
    cables, ≥ 0 at the lower bound, ≤ 0 at the upper), found by linprog."""
    if np.linalg.norm(J @ T - w) > tol or np.any(T < lower - tol) or np.any(T > upper + tol):
        return False
    g = 2.0 * (T - lower)
    at_low, at_high = T <= lower + tol, T >= upper - tol
    free = ~(at_low | at_high)
    # λ with J_freeᵀ λ = g_free, (Jᵀλ)_k ≤ g_k at the lower bounds, ≥ g_k at the upper ones
    r = linprog(np.zeros(6), A_eq=J[:, free].T, b_eq=g[free],
                A_ub=np.vstack([J[:, at_low].T, -J[:, at_high].T]),
                b_ub=np.r_[g[at_low], -g[at_high]] + 1e-6, bounds=[(None, None)] * 6,
                method="highs")
    return r.status == 0


def _check_circle_study():
    from c4drake.paper.statics_report import circle_study

    ours = circle_study(C4G, step_deg=45.0, t_min=C4_LO, t_max=C4_HI)
    one = circle_study(C4G, step_deg=45.0, t_min=100.0, t_max=10_000.0)
    equal = circle_study(C4G, step_deg=45.0, t_min=C4_EQUAL[0], t_max=C4_EQUAL[1])
    for name in one.tensions:
        np.testing.assert_allclose(equal.tensions[name], one.tensions[name], rtol=0, atol=1e-9)
    for p, T in zip(ours.positions, ours.tensions["qp"]):
        assert _qp_certified(C4G.jacobian(p), C4_W, T, C4_LO, C4_HI)
        assert T[8:].min() >= 1500.0 - 1e-6
    assert one.tensions["qp"][:, 8:].min() < 1000.0


def _check_path_study():
    T_lo, T_hi = [float(v) for v in LO8], [float(v) for v in HI8]
    P = POSES8[[6, 12, 18]]
    ours = path_study(G8, P, W8, T_lo, T_hi, 50.0, num_upper=6)
    for p, T in zip(P, ours.tensions["qp"]):
        np.testing.assert_allclose(T, brute_force_qp(G8.jacobian(p, np.eye(3)), W8, LO8, HI8),
                                   rtol=0, atol=1e-6)
    one = path_study(G8, P, W8, *SCALAR8, 50.0, num_upper=6)
    equal = path_study(G8, P, W8, *EQUAL8, 50.0, num_upper=6)
    for name in one.tensions:
        np.testing.assert_allclose(equal.tensions[name], one.tensions[name], rtol=0, atol=1e-9)


def _check_height_study():
    from c4drake.paper.statics_report import height_study

    z = [41.0, 45.0]
    lo = np.r_[np.full(8, 0.0), np.full(4, 300.0)]
    ours = height_study(C4G, z=z, step_deg=60.0, t_min=lo, t_max=10_000.0)
    g = C4G.with_lower_pulley_heights(40.0)
    for k, zk in enumerate(z):
        expected = _null_vector_bounds(g, [[0.0, 0.0, zk]], C4_W, lo, np.full(12, 1e4))
        assert [ours.centre_c_min[k], ours.centre_c_max[k]] == pytest.approx(expected, rel=1e-7)
    one = height_study(C4G, z=z, step_deg=60.0, t_min=0.0, t_max=10_000.0)
    equal = height_study(C4G, z=z, step_deg=60.0, t_min=[0.0] * 12, t_max=[10_000.0] * 12)
    np.testing.assert_allclose(equal.circle_c_min, one.circle_c_min, rtol=1e-12)
    assert np.all(ours.centre_c_min > one.centre_c_min + 10.0)


def _check_method_variants():
    from c4drake.paper.statics_report import method_variants

    for (label, method), (_, same) in zip(method_variants(T_MIN, T_MAX, 8, 100.0, 50.0, 6),
                                          method_variants(*SCALAR8, 8, 100.0, 50.0, 6)):
        np.testing.assert_array_equal(method.t_min, LO8)
        np.testing.assert_array_equal(method.t_max, HI8)
        if label == "qp":
            J = G8.jacobian(POSES8[12], np.eye(3))
            np.testing.assert_allclose(method.solve(J, W8).tensions,
                                       brute_force_qp(J, W8, LO8, HI8), rtol=0, atol=1e-6)
        np.testing.assert_array_equal(same.t_min, np.full(8, 10.0))


def _check_compare_methods():
    from c4drake.paper.statics_report import compare_methods

    def compare(lower, upper):
        return compare_methods(C4G, step_deg=90.0, num_random=0, t_min=lower, t_max=upper,
                               lost=("5",), loss_step_deg=90.0, sag_step_deg=0.0)

    ours = compare(C4_LO, C4_HI)
    theta = np.deg2rad([0.0, 90.0, 180.0, 270.0])
    P = np.column_stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(4, 5.0)])
    assert ours.feasible_circle == int((_margins(C4G, P, C4_W, C4_LO, C4_HI) >= 0).sum())
    for p, T in zip(P, ours.tensions["qp"]):
        assert _qp_certified(C4G.jacobian(p), C4_W, T, C4_LO, C4_HI)
    keep = np.arange(12) != C4G.cable_names.index("5")
    lost = [linprog_margin(C4G.jacobian(p)[:, keep], C4_W, C4_LO[keep], C4_HI[keep])
            for p in P]
    assert ours.feasible_loss["5"] == int((np.array(lost) >= 0).sum())
    one = compare(*C4_SCALAR)
    equal = compare(*C4_EQUAL)
    assert [(r.label, r.circle_ok, r.cable_loss) for r in equal.rows] == \
        [(r.label, r.circle_ok, r.cable_loss) for r in one.rows]
    np.testing.assert_allclose(equal.tensions["qp"], one.tensions["qp"], rtol=0, atol=1e-9)
    assert one.tensions["qp"][:, 8:].max() < 1000.0 <= ours.tensions["qp"][:, 8:].min()


def _check_sagging_allocator():
    from c4drake.systems.sagging_allocator import SaggingAllocator

    def tensions(lower, upper):
        allocator = SaggingAllocator(C4G, ROPE, lower, upper)
        context = allocator.CreateDefaultContext()
        allocator.GetInputPort("desired_wrench").FixValue(context, C4_W)
        allocator.GetInputPort("ee_state").FixValue(context, np.r_[P_SAG, np.zeros(9)])
        assert allocator.GetOutputPort("allocation_status").Eval(context)[0] == 0
        return allocator, allocator.GetOutputPort("cable_tensions").Eval(context)

    allocator, T = tensions(SAG_LO, 1e4)
    assert allocator.tension_limits == (200.0, 1e4)
    e = allocator.equilibrium(np.r_[P_SAG, np.zeros(9)], C4_W)
    np.testing.assert_allclose(T, _check_sagging(C4G, P_SAG, C4_W, e.unstretched_lengths,
                                                 SAG_LO, 1e4), rtol=1e-9)
    np.testing.assert_allclose(tensions(*SAG_EQUAL)[1], tensions(*SAG_SCALAR)[1], rtol=0,
                               atol=1e-12)
    assert T[8:].min() >= 500.0 - 1e-6 > tensions(*SAG_SCALAR)[1][8:].min()


def _check_quadprog():
    pytest.importorskip("quadprog")
    from c4drake.bench.peers import QuadprogAllocation

    for p in POSES8[[6, 12, 18]]:
        J = G8.jacobian(p, np.eye(3))
        T = QuadprogAllocation(T_MIN, T_MAX, 8)(J, W8)
        np.testing.assert_allclose(T, brute_force_qp(J, W8, LO8, HI8), rtol=0, atol=1e-6)
        np.testing.assert_allclose(QuadprogAllocation(*EQUAL8, 8)(J, W8),
                                   QuadprogAllocation(*SCALAR8, 8)(J, W8), rtol=0, atol=1e-9)


def _check_wrench_scaling():
    from c4drake.model.allocation import WrenchScaling

    def scale_lp(J, w0, w, lower, upper):
        """max s ∈ [0, 1] with J T = w0 + s (w − w0), lower ≤ T ≤ upper (HiGHS)."""
        r = linprog(np.r_[np.zeros(8), -1.0], A_eq=np.hstack([J, -(w - w0)[:, None]]),
                    b_eq=w0, bounds=[(a, b) for a, b in zip(lower, upper)] + [(0.0, 1.0)],
                    method="highs")
        return -r.fun if r.status == 0 else None

    w = W8 + np.array([40.0, -25.0, 30.0, 2.0, -1.0, 0.5])
    ours, equal, one = WrenchScaling(T_MIN, T_MAX, 8), WrenchScaling(*EQUAL8, 8), \
        WrenchScaling(*SCALAR8, 8)
    seen = []
    for p in POSES8[::3]:
        J = G8.jacobian(p, np.eye(3))
        expected = scale_lp(J, W8, w, LO8, HI8)
        s = ours.scale(J, W8, w)
        assert (s is None) == (expected is None)
        if s is not None:
            assert s == pytest.approx(expected, abs=1e-7)
        assert equal.scale(J, W8, w) == pytest.approx(one.scale(J, W8, w), abs=1e-9)
        seen.append((s, one.scale(J, W8, w)))
    assert any(a != pytest.approx(b, abs=1e-3) for a, b in seen)


def _check_tension_method(cls):
    options = {"HomogeneousSolution": dict(null_vector=100.0),
               "SpecifiedValues": dict(lower_tensions=50.0, num_upper=6)}.get(cls.__name__, {})
    ours = cls(T_MIN, T_MAX, 8, **options)
    one, equal = cls(*SCALAR8, 8, **options), cls(*EQUAL8, 8, **options)
    np.testing.assert_array_equal(ours.t_min, LO8)
    np.testing.assert_array_equal(ours.t_max, HI8)
    for p in POSES8[::4]:
        J = G8.jacobian(p, np.eye(3))
        r = ours.solve(J, W8)
        if r.status == "ok" and cls.enforces_bounds:
            assert np.all(r.tensions >= LO8 - 1e-6) and np.all(r.tensions <= HI8 + 1e-6)
            assert np.linalg.norm(J @ r.tensions - W8) <= 1e-6
        if r.status in ("negative", "above_max"):
            assert np.any(r.tensions < LO8) or np.any(r.tensions > HI8)
        if cls.__name__ == "TensionQP" and linprog_margin(J, W8, LO8, HI8) >= 0:
            np.testing.assert_allclose(r.tensions, brute_force_qp(J, W8, LO8, HI8), rtol=0,
                                       atol=1e-6)
        a, b = equal.solve(J, W8), one.solve(J, W8)
        np.testing.assert_allclose(a.tensions, b.tensions, rtol=0, atol=1e-9)
        assert a.status == b.status


def _check_make_robot():
    robot = make_robot(ANCHORS, LOWER + UPPER, MASS, COM, INERTIA, T_MIN, T_MAX)
    np.testing.assert_array_equal(robot.t_min, LO8)
    np.testing.assert_array_equal(robot.t_max, HI8)
    one = make_robot(ANCHORS, LOWER + UPPER, MASS, COM, INERTIA, *SCALAR8)
    np.testing.assert_array_equal(one.t_min, np.full(8, 10.0))
    with pytest.raises(InputError, match=r"^robot: t_min = \[10.0, 40.0\]: must be 1 or 8 "):
        make_robot(ANCHORS, LOWER + UPPER, MASS, COM, INERTIA, [10.0, 40.0], 300.0,
                   where="robot: ")


def _check_log_events():
    from c4drake.run.results import log_events

    t = np.array([0.0, 0.1])
    T = np.tile(HI8 - 0.5, (2, 1))
    T[1] = HI8
    names = [str(k) for k in range(1, 9)]
    events = [e for e in log_events(t, T, T, np.zeros(2), np.zeros(2), T_MAX, names)
              if e.kind == "at_t_max"]
    assert sorted(e.cable for e in events) == names
    one = [e for e in log_events(t, T, T, np.zeros(2), np.zeros(2), 300.0, names)
           if e.kind == "at_t_max"]
    assert sorted(e.cable for e in one) == names[:4]      # the upper cables' 300 N


def _check_circle_scenario():
    from c4drake.paper.claims import circle_scenario

    upper = [10_000.0] * 8 + [2_000.0] * 4
    s = circle_scenario(3.0, 5.0, 1.0, t_max=upper, duration=1.0)
    np.testing.assert_array_equal(s.allocator.bounds(12)[1], upper)
    method = s.allocator.make_method(12)
    J = s.geometry.jacobian(np.array([15.0, 0.0, 5.0]))
    assert np.all(method.solve(J, C4_W).tensions <= np.array(upper) + 1e-6)
    one = circle_scenario(3.0, 5.0, 1.0, t_max=10_000.0, duration=1.0)
    assert one.allocator.t_max == 10_000.0


CHECKS = {
    "c4drake.model.feasibility.wrench_feasible": _check_wrench_feasible,
    "c4drake.model.feasibility.capacity_margin": _check_capacity_margin,
    "c4drake.model.feasibility.box_support": _check_box_support,
    "c4drake.model.feasibility.FeasibilityLP": _check_feasibility_lp,
    "c4drake.model.feasibility.shared_lp": _check_shared_lp,
    "c4drake.studies.workspace.tension_margins": _check_tension_margins,
    "c4drake.studies.workspace.feasible_map": _check_workspace_feasible_map,
    "c4drake.studies.workspace.height_limit": _check_height_limit,
    "c4drake.studies.workspace.pulley_height_range": _check_pulley_height_range,
    "c4drake.studies.workspace.uniform_null_vector_study": _check_uniform_null_vector_study,
    "c4drake.model.tensions.paper.min_uniform_null_vector": _check_min_uniform_null_vector,
    "c4drake.studies.cable_loss.single_cable_loss": _check_single_cable_loss,
    "c4drake.printing.time_scaling.travel_bounds": lambda: _check_travel("travel_bounds"),
    "c4drake.printing.time_scaling.TravelBoundsLP": lambda: _check_travel("TravelBoundsLP"),
    "c4drake.model.sagging.sagging_equilibrium": lambda: _check_sagging_solver("sagging_equilibrium"),
    "c4drake.model.kinematics.sagging_inverse_kinematics":
        lambda: _check_sagging_solver("sagging_inverse_kinematics"),
    "c4drake.studies.sensing.sagging_lengths": lambda: _check_sagging_solver("sagging_lengths"),
    "c4drake.studies.sag.compare_at": lambda: _check_sagging_solver("compare_at"),
    "c4drake.control.cascade.sagging_setpoints": lambda: _check_sagging_solver("sagging_setpoints"),
    "c4drake.build.closed_loop.set_sagging_rest_state": _check_set_sagging_rest_state,
    "c4drake.studies.sag.sag_height_limit": _check_sag_height_limit,
    "c4drake.studies.sag.position_errors": _check_position_errors,
    "c4drake.studies.sag.feasible_map": _check_sag_feasible_map,
    "c4drake.studies.sensing.sag_study": _check_sag_study,
    "c4drake.printing.planning.catenary_clearance": _check_catenary_clearance,
    "c4drake.printing.planning.plan_print": _check_plan_print,
    "c4drake.printing.planning.sagging_cable_lengths": _check_sagging_cable_lengths,
    "c4drake.paper.statics_report.circle_study": _check_circle_study,
    "c4drake.paper.statics_report.path_study": _check_path_study,
    "c4drake.paper.statics_report.height_study": _check_height_study,
    "c4drake.paper.statics_report.method_variants": _check_method_variants,
    "c4drake.paper.statics_report.compare_methods": _check_compare_methods,
    "c4drake.paper.claims.circle_scenario": _check_circle_scenario,
    "c4drake.systems.sagging_allocator.SaggingAllocator": _check_sagging_allocator,
    "c4drake.bench.peers.QuadprogAllocation": _check_quadprog,
    "c4drake.model.allocation.WrenchScaling": _check_wrench_scaling,
    "c4drake.model.robots.make_robot": _check_make_robot,
    "c4drake.run.results.log_events": _check_log_events,
}
CHECKS.update({f"{cls.__module__}.{cls.__name__}": (lambda cls=cls: _check_tension_method(cls))
               for cls in [method_class(name) for name in METHODS]})

#: What takes t_min or t_max and is not a function of them: why it has no check here.
NOT_CHECKED = {
    "c4drake.model.feasibility.check_tension_limits": "the checker (test_wrong_length_limits_...)",
    "c4drake.model.tensions.base.check_bounds": "the checker the others call",
    "c4drake.model.tensions.base.TensionMethod": "the base class; every registered method is checked",
    "c4drake.model.tensions.base.limits_text": "writes limits into a message",
    "c4drake.plots.workspace.plot_margin_panels": "writes limits into a figure's title",
    "c4drake.scenario.schema.AllocatorConfig": "the scenario's fields, checked by its bounds() "
                                        "(test_bad_per_cable_limits_are_one_line)",
    "c4drake.model.robots.GenericRobot": "the scenario's fields, checked by make_robot",
    "c4drake.model.robots.CableRobot": "a record (make_robot checks its limits)",
    "c4drake.model.deviations.DeviatedGenericRobot": "a GenericRobot's fields with the true "
                                                     "robot's deviations (make_robot checks them)",
    "c4drake.scenario.resolve.Resolved": "a record of AllocatorConfig.bounds()'s answer",
    "c4drake.studies.workspace.WorkspaceMap": "a record of feasible_map's answer",
    "c4drake.paper.statics_report.CircleStudy": "a record of path_study's answer",
    "c4drake.paper.statics_report.HeightStudy": "a record of height_study's answer",
    "c4drake.paper.statics_report.MethodComparison": "a record of compare_methods' answer",
    "c4drake.bench.workloads.allocation_sets": "W1's data sets: its t_max is not used",
    "c4drake.model.tensions.compiled.pack_parameters": "packs the allocator's checked bounds "
                                                       "for its kernel",
}


def test_every_function_that_takes_tension_limits_is_checked():
    """A new public function with t_min or t_max gets a check below (or a reason not to)."""
    assert _limit_takers() == set(CHECKS) | set(NOT_CHECKED)


@pytest.mark.parametrize("name", sorted(CHECKS))
def test_per_cable_limits_give_the_independent_answer(name):
    CHECKS[name]()


@pytest.mark.parametrize("call, message", [
    (lambda: wrench_feasible(G8, POSES8[12], W8, [10.0, 40.0], 300.0),
     r"^t_min = \[10.0, 40.0\]: must be 1 or 8 finite numbers ≥ 0"),
    (lambda: wrench_feasible(G8, POSES8[12], W8, 10.0, np.full(12, 300.0)),
     r"^t_max = \[300.0, .*\]: must be 1 or 8 numbers greater than t_min = 10.0"),
    (lambda: ws.tension_margins(G8, POSES8, W8, LO8[:5], HI8),
     r"^t_min = \[10.0, 10.0, 10.0, 10.0, 40.0\]: must be 1 or 8 finite numbers"),
    (lambda: travel_bounds(C4G, np.zeros((2, 3)) + 5, [1, 0, 0], 100.0, np.zeros(3), C4_W,
                           [0.0] * 8, 1e4, 0.0),
     r"^t_min = \[0.0, .*\]: must be 1 or 12 finite numbers"),
    (lambda: single_cable_loss(G8, POSES8[:2], W8, 10.0, [300.0] * 7),
     r"^t_max = \[300.0, .*\]: must be 1 or 8 numbers"),
])
def test_wrong_length_limits_name_the_field_the_value_and_the_count(call, message):
    with pytest.raises(InputError, match=message) as error:
        call()
    assert "\n" not in str(error.value)
