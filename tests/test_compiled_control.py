"""The compiled per-period kernels of the control loop (`c4drake.model.jit`) against the numpy /
float reference they compile: the allocator's QP at a pose (`qp_at_pose` vs `TensionQP.solve`,
within 1e-6 N, active bounds included), computed torque, the scheduled LQR's feedback, a planned
print's q_d and load wrench (also as the piecewise polynomial Drake's `TrajectorySource`
evaluates), and whole short prints with the kernels on and off (positions within 1e-9 m,
tensions within 1e-6 N)."""

import bisect
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial.polynomial import polyval
from pydrake.systems.primitives import TrajectorySource

import c4drake.printing.time_scaling as time_scaling
import c4drake.systems.computed_torque as computed_torque_system
import c4drake.systems.external_wrench as external_wrench
import c4drake.systems.scheduled_lqr as scheduled_lqr
import c4drake.systems.tension_allocator as tension_allocator
from c4drake.control.computed_torque_compiled import computed_torque_kernel, pack_model
from c4drake.control.control_law import computed_torque_floats
from c4drake.control.lqr import GainSchedule, lqr_wrench
from c4drake.control.lqr_compiled import FEEDBACK_SCRATCH, lqr_feedback
from c4drake.control.lqr_compiled import lqr_update as scheduled_lqr_update
from c4drake.errors import InputError
from c4drake.model.cables import ElasticWinchCable, IdealCable
from c4drake.model.geometry import C4Geometry, cyclic_rows
from c4drake.model.rigid_body import RigidBodyModel, rotation_matrix
from c4drake.model.tensions import TensionQP, get_method
from c4drake.model.tensions.compiled import pack_parameters, qp_at_pose
from c4drake.printing.gcode import parse_gcode
from c4drake.printing.planning import plan_print
from c4drake.run.print_simulation import segment_scenario
from c4drake.run.simulation import simulate
from c4drake.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
GEOMETRY = C4Geometry(lower_pulley_heights=[3.0, 0.0, 7.0, 12.0])
#: One layer of a 2 m square and a travel up to a short second layer.
TOOLPATH = ("G21\nG90\nM83\n" + "".join(
    f"G0 X-1000 Y-1000 Z{z}\nG1 X1000 E3000 F15000\nG1 Y1000 E3000\nG1 X-1000 E3000\n"
    f"G1 Y-1000 E3000\n" for z in (50, 100)))


def _packed(qp, geometry=GEOMETRY):
    anchors = np.asarray(geometry.anchor_points(), dtype=float)
    body = np.asarray(geometry.body_points(), dtype=float)
    return pack_parameters(cyclic_rows(anchors), np.ascontiguousarray(body.T), qp.t_min,
                           qp.t_max, qp.t_ref, 1.0 / qp.weights)


def _pose(rng):
    return np.concatenate([[rng.uniform(-18, 18), rng.uniform(-18, 18), rng.uniform(2, 40)],
                           rng.uniform(-0.3, 0.3, 3), rng.normal(size=6)])


@pytest.mark.parametrize("t_min, t_max", [(100.0, 10_000.0), (100.0, 3_000.0)])
def test_qp_at_pose_is_the_qp_optimum_within_1e_6_n(rng, t_min, t_max):
    """Random poses and wrenches w = J T_rand (T_rand within the bounds, some at them), from a
    warm start (the previous answer) and cold: where the kernel answers its tensions are
    `TensionQP.solve`'s, active bounds at t_min and at t_max included; where it does not, the
    reference path decides (the allocator falls back)."""
    qp = TensionQP(t_min, t_max, 12)
    params = _packed(qp)
    out = np.zeros(13)
    answered, lower, upper, previous = 0, 0, 0, np.zeros(0)
    for _ in range(400):
        x = _pose(rng)
        J = GEOMETRY.jacobian(x[:3], rotation_matrix(x[3:6]))
        T = np.clip(rng.uniform(t_min - 0.3 * t_max, 1.3 * t_max, 12), t_min, t_max)
        w = J @ T
        guess = previous if rng.uniform() < 0.5 else np.zeros(0)
        reference = qp.solve(J, w, None if guess.size == 0 else qp.warm_start_from(guess))
        if qp_at_pose(params, x, w, guess, 8, out):
            answered += 1
            np.testing.assert_allclose(out[:12], reference.tensions, rtol=0, atol=1e-6)
            assert out[12] == 0.0 and reference.status == "ok"
            lower += np.count_nonzero(out[:12] <= t_min + 1e-9)
            upper += np.count_nonzero(out[:12] >= t_max - 1e-9)
        previous = reference.tensions
    assert answered >= 100 and lower > 0 and (upper > 0 or t_max > 5_000.0)


def test_qp_at_pose_refuses_non_finite_inputs_and_a_held_start():
    qp = TensionQP(100.0, 10_000.0, 12)
    params = _packed(qp)
    x = np.array([1.0, 2.0, 5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0])
    w = GEOMETRY.jacobian(x[:3]) @ np.full(12, 2000.0)
    out = np.zeros(13)
    assert qp_at_pose(params, x, w, np.zeros(0), 8, out)
    for bad in (x.copy(), w.copy()):
        bad[-1] = np.nan
        assert not qp_at_pose(params, bad if bad.size == 12 else x,
                              bad if bad.size == 6 else w, np.zeros(0), 8, out)
    # every cable held at t_min (the allocator's zero initial state): no regular system
    assert not qp_at_pose(params, x, w, np.zeros(13), 8, out)


def test_computed_torque_kernel_equals_the_float_law(rng):
    """The wrench to round-off, and whether it is finite (False for a NaN or ∞ input)."""
    A = rng.normal(size=(3, 3))
    inertia = A @ A.T + 20.0 * np.eye(3)
    for cg in ([0.0, 0.0, 0.0], [0.05, -0.1, -0.2]):
        model = RigidBodyModel(101.9, inertia, cg)
        for _ in range(100):
            kp, kv = rng.uniform(0, 400, 6).tolist(), rng.uniform(0, 40, 6).tolist()
            pd, vd, ad = rng.normal(size=(3, 3)) * 5.0
            x = _pose(rng)
            expected = computed_torque_floats(model, kp, kv, pd.tolist(), vd.tolist(),
                                              ad.tolist(), x.tolist())
            out = np.zeros(6)
            assert computed_torque_kernel(pack_model(model, kp, kv), pd, vd, ad, x, out)
            np.testing.assert_allclose(out, expected, rtol=1e-14, atol=1e-9)
            for bad in (np.nan, np.inf):
                x_bad = x.copy()
                x_bad[rng.integers(12)] = bad
                assert not computed_torque_kernel(pack_model(model, kp, kv), pd, vd, ad, x_bad,
                                                  out)


@pytest.mark.parametrize("shape", [(4, 3, 1), (3, 1, 2), (1, 1, 1)])
def test_lqr_feedback_equals_the_interpolated_schedule(rng, shape):
    """Inside the grid, outside it (the nearest edge) and on axes of one value."""
    axes = [np.sort(rng.uniform(-20, 20, n)) if n > 1 else np.array([5.0]) for n in shape]
    n = 36
    schedule = GainSchedule(axes, rng.normal(size=shape + (6, n)) * 100.0)
    out, scratch = np.zeros(6), np.zeros(FEEDBACK_SCRATCH * n)
    for _ in range(100):
        p = rng.uniform(-25, 25, 3)
        state, desired, ff = rng.normal(size=n), rng.normal(size=n), rng.normal(size=6) * 1e3
        lqr_feedback(np.ascontiguousarray(schedule.gains), *schedule.axes, p, state, desired,
                     ff, scratch, out)
        np.testing.assert_allclose(out, lqr_wrench(ff, schedule.gain(p), state, desired),
                                   rtol=1e-12, atol=1e-9)


def _controllers(monkeypatch, cable, method):
    """The scheduled LQR built with the compiled path and with the numpy reference, each with
    its context."""
    n = 12 + cable.num_states(12)
    schedule = GainSchedule([[-4.0, 0.0, 4.0], [-3.0, 3.0], [6.0]],
                            np.random.default_rng(7).normal(size=(3, 2, 1, 6, n)) * 1e3)
    pair = []
    for enabled in (True, False):
        monkeypatch.setattr(scheduled_lqr, "JIT_ENABLED", enabled)
        system = scheduled_lqr.ScheduledLqrController(
            GEOMETRY, schedule, cable, method, "scale", 101.9, [20.0, 25.0, 30.0],
            [0.0, 0.0, -0.2])
        assert system._compiled == enabled
        pair.append((system, system.CreateDefaultContext()))
    return pair


def _wrench(system, context, inputs):
    for port, value in zip(system._inputs, inputs):
        port.FixValue(context, value)
    return system.get_output_port().Eval(context)


@pytest.mark.parametrize("cable, method", [
    ("elastic", TensionQP(100.0, 10_000.0, 12)), ("elastic", TensionQP(100.0, 1_500.0, 12)),
    ("elastic", "particular"), ("rigid", TensionQP(100.0, 10_000.0, 12))])
def test_the_lqr_period_in_one_call_equals_the_reference(monkeypatch, rng, cable, method):
    """`ScheduledLqrController`'s compiled period (`lqr_update`: x_d with its allocation warm
    started from the last period, w_ff, the interpolated gains and the feedback) against the
    numpy reference along a random walk of desired states with jumps, for elastic cables on
    winches and for cables without state; the QP answered in the kernel and, where it does not
    (tight bounds saturate, a method other than the QP), by the reference allocation: wrench
    within 1e-12 of its largest entry, the same error for a non-finite input."""
    lengths = GEOMETRY.cable_lengths(np.array([0.0, 0.0, 6.0]))
    model = (ElasticWinchCable(lengths * 0.999, 1.45e6, 0.0, 0.1, 0.2) if cable == "elastic"
             else IdealCable(0.1))
    if isinstance(method, str):
        method = get_method(method, t_min=100.0, t_max=10_000.0, num_cables=12)
    codes = []
    monkeypatch.setattr(scheduled_lqr, "lqr_update",
                        lambda *a: codes.append(scheduled_lqr_update(*a)) or codes[-1])
    (fast, fast_context), (reference, reference_context) = _controllers(monkeypatch, model,
                                                                        method)
    p = np.array([0.0, 0.0, 6.0])
    for k in range(300):
        p = p + rng.normal(size=3) * 0.002 if k % 50 else rng.uniform([-5, -4, 3], [5, 4, 9])
        v, a = rng.normal(size=3) * 0.5, rng.normal(size=3) * 2.0
        x = np.concatenate([p + rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.01,
                            v + rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.05])
        inputs = [p, v, a, x]
        if model.state_names:
            inputs.append(rng.normal(size=24) * 0.01)
        expected = _wrench(reference, reference_context, inputs)
        np.testing.assert_allclose(_wrench(fast, fast_context, inputs), expected, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(expected).max()))
    fallbacks = codes.count(2)
    assert codes.count(0) == 300
    if not model.state_names:
        assert fallbacks == 0
    elif method.name != "qp":
        assert fallbacks == 300
    else:
        assert 0 < fallbacks < 100 if method.t_max.max() < 5_000.0 else fallbacks < 100
    bad = [p, v, a, x.copy()] + inputs[4:]
    bad[3][4] = np.nan
    for system, context in ((fast, fast_context), (reference, reference_context)):
        with pytest.raises(InputError, match=r"ee_state = \[.*nan.*\]: must be finite"):
            _wrench(system, context, bad)


@pytest.fixture(scope="module")
def planned():
    scenario = load_scenario(DIAGRAMS / "house_print.yaml", check_motion=False)
    plan = plan_print(parse_gcode(TOOLPATH, "square.gcode"), scenario.geometry,
                      scenario.plant.mass, scenario.plant.cg_offset, scenario.allocator.t_min,
                      scenario.allocator.t_max, scenario.printing)
    assert plan.failure is None
    return scenario, plan


def test_compiled_print_trajectory_equals_the_scalar_pieces(planned, rng):
    """q_d, q̇_d, q̈_d and W_R at random times, at the pieces' starts and just before them,
    before the start and after the end: the scalar code's to round-off (the same operations;
    numba's sin, cos and squares may differ from CPython's by an ulp)."""
    trajectory = planned[1].trajectory
    starts = np.array([trajectory.piece_start(k) for k in range(len(trajectory.pieces) + 1)])
    times = np.concatenate([rng.uniform(-1.0, trajectory.duration() + 1.0, 3000), starts,
                            np.nextafter(starts, -np.inf)])
    nozzle, hose = trajectory._load_wrenches()
    assert np.any(nozzle)
    out = np.zeros((3, 3))
    for t in times.tolist():
        trajectory.evaluate_into(t, out)
        np.testing.assert_allclose(out, np.array(trajectory.evaluate_rows(t)), rtol=0,
                                   atol=1e-12)
        j = trajectory._piece(t)
        piece = trajectory.pieces[j]
        flow = (piece.progress_scalar(t - trajectory.piece_start(j))[1] / piece.rate
                if piece.prints else 0.0)
        np.testing.assert_allclose(trajectory.external_wrench(t), flow * nozzle + hose, rtol=0,
                                   atol=1e-9)


def _flow(pieces, tau):
    """φ at τ of `flow_polynomials`' pieces (0 before the first)."""
    starts = [start for start, _ in pieces]
    k = bisect.bisect_right(starts, tau) - 1
    return 0.0 if k < 0 else float(polyval(tau - starts[k], pieces[k][1]))


def test_the_flow_polynomials_are_the_ramps_flow(planned):
    """`flow_polynomials` against ṡ / v of the ramps (`ChainPiece.progress_scalar`) over a
    chain and around it: as planned, with ramps longer than the constant-rate part (they
    overlap) and with no ramps (a step); within 1e-12."""
    chain = next(p for p in planned[1].trajectory.pieces if p.kind == "chain" and p.prints)
    delay = chain.length / chain.rate
    for piece in (chain, dataclasses.replace(chain, ramp=1.7 * delay),
                  dataclasses.replace(chain, ramp=0.0)):
        pieces = time_scaling.flow_polynomials(piece)
        for tau in np.linspace(-0.5, piece.duration + 0.5, 4001).tolist() + [
                0.0, piece.ramp, delay, piece.duration]:
            assert _flow(pieces, tau) == pytest.approx(
                piece.progress_scalar(tau)[1] / piece.rate, abs=1e-12), tau


def test_the_load_wrench_polynomial_is_the_load_wrench(planned, rng):
    """W_R of Drake's `TrajectorySource` (`external_wrench_polynomial`, what the loop uses with
    the compiled paths on) against `external_wrench(t)` at random times, at the pieces' starts
    and the ends of their ramps and just before them, before the start and after the end:
    within 1e-10 N (the two round t − t_k apart, ~1e-16 s · |Ẇ_R|). Without loads it is 0."""
    trajectory = planned[1].trajectory
    starts = [trajectory.piece_start(k) for k in range(len(trajectory.pieces) + 1)]
    marks = np.array(starts + [start + t for start, p in zip(starts, trajectory.pieces)
                               if p.kind == "chain" for t in (p.ramp, p.length / p.rate)])
    times = np.concatenate([rng.uniform(-1.0, trajectory.duration() + 1.0, 3000), marks,
                            np.nextafter(marks, -np.inf), [-5.0, trajectory.duration() + 5.0]])
    polynomial = trajectory.external_wrench_polynomial()
    for t in times.tolist():
        np.testing.assert_allclose(polynomial.value(t)[:, 0], trajectory.external_wrench(t),
                                   rtol=0, atol=1e-10)
    unloaded = time_scaling.PrintTrajectory.from_pieces(trajectory.pieces)
    assert not np.any(unloaded.external_wrench_polynomial().value(3.0))


@pytest.mark.parametrize("enabled, kind", [(True, TrajectorySource),
                                           (False, external_wrench.ExternalWrenchSource)])
def test_the_load_wrench_source(monkeypatch, planned, enabled, kind):
    """With the compiled paths Drake's `TrajectorySource` on the polynomial, else the reference
    `ExternalWrenchSource`; either outputs W_R(t) (within 1e-10 N)."""
    monkeypatch.setattr(external_wrench, "JIT_ENABLED", enabled)
    trajectory = planned[1].trajectory
    source = external_wrench.make_external_wrench_source(trajectory)
    assert isinstance(source, kind)
    context = source.CreateDefaultContext()
    for t in np.linspace(0.0, trajectory.duration(), 57).tolist():
        context.SetTime(t)
        np.testing.assert_allclose(source.get_output_port(0).Eval(context),
                                   trajectory.external_wrench(t), rtol=0, atol=1e-10)


def _run(monkeypatch, scenario, enabled):
    for module in (time_scaling, computed_torque_system, scheduled_lqr, tension_allocator,
                   external_wrench):
        monkeypatch.setattr(module, "JIT_ENABLED", enabled)
    return simulate(scenario)


@pytest.mark.parametrize("name, duration, overrides", [
    ("house_print.yaml", 2.0, None),
    ("house_print_realistic.yaml", 0.5, "{controller: {schedule: {grid: 2}}}")])
def test_a_print_with_the_kernels_follows_the_reference(monkeypatch, planned, name, duration,
                                                        overrides):
    """The first layer's start with the compiled kernels on and off in one process: positions
    within 1e-9 m, tensions within 1e-6 N."""
    scenario = load_scenario(DIAGRAMS / name, overrides, check_motion=False)
    plan = planned[1]
    if overrides is not None:
        model = scenario.controller_view().plant
        plan = plan_print(parse_gcode(TOOLPATH, "square.gcode"), scenario.geometry, model.mass,
                          model.cg_offset, scenario.allocator.t_min, scenario.allocator.t_max,
                          scenario.printing)
    segment = dataclasses.replace(segment_scenario(scenario, plan, 0), duration=duration)
    fast, reference = _run(monkeypatch, segment, True), _run(monkeypatch, segment, False)
    assert not fast.partial and len(fast.t) == len(reference.t)
    np.testing.assert_allclose(fast.position, reference.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.tensions, reference.tensions, rtol=0, atol=1e-6)
