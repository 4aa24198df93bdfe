"""The compiled plant derivative (`c4drake.model.cable_kernels.plant_derivatives`, which
`CablePlant` takes on floats) against the numpy reference (the same plant built and evaluated with
the kernels switched off), for ideal, elastic and sagging cables: random states and commands, with
and without an external wrench and a CG offset, the pulley-heights port; the states and inputs
recorded along 0.05 s of realistic_circle_z3 (sagging cables, and the same states on elastic ones)
and of paper_circle (ideal cables); the refusals (non-finite input, gimbal lock, a failed
catenary), the catenaries' warm start and memory, and the tension ports.

Tolerances: ideal and elastic cables to round-off, RTOL = 1e-12 of each block of ẋ's own
scale (`assert_same_derivatives`: the accelerations' scale is that of the cables' forces, which
nearly cancel the weight); sagging cables as far as their Newton tolerance allows: a warm solve
that the first-order prediction already puts within the span tolerance (1e-13 of the length)
stops there, so the two paths' tensions may differ by up to 2e-13 EA (0.6 µN for EA = 2.9 MN,
`catenary_tolerance`), and ẋ by what that gives."""

import contextlib
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import EventStatus

from c4drake.build import build_closed_loop, set_start_state
from c4drake.design import design_controller
from c4drake.errors import InputError
from c4drake.model import cable_kernels, cables, catenary, catenary_kernels
from c4drake.model.cables import (CatenaryError, CatenaryWinchCable, ElasticWinchCable,
                                  IdealCable, cable_damping)
from c4drake.model.geometry import C4Geometry
from c4drake.model.jit import ENABLED
from c4drake.model.wrench import GRAVITY, PAPER_MASS
from c4drake.scenario import load_scenario
from c4drake.systems import cable_plant
from c4drake.systems.cable_plant import CablePlant

pytestmark = pytest.mark.skipif(not ENABLED, reason="the compiled kernels are switched off")

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
RTOL = 1e-12
EA, W = 2.92e6, 2.45
GEOMETRY = C4Geometry(lower_pulley_heights=[1.0, 1.5, 0.5, 2.0])
REFERENCE_POSE = np.array([2.0, -3.0, 6.0])
INERTIA = np.array([[18.0, 0.4, -0.2], [0.4, 20.0, 0.3], [-0.2, 0.3, 22.0]])


@contextlib.contextmanager
def numpy_path():
    """Plants built and evaluated inside run the numpy reference."""
    modules = (cable_plant, cables, catenary)
    saved = [module.JIT for module in modules]
    try:
        for module in modules:
            module.JIT = False
        yield
    finally:
        for module, value in zip(modules, saved):
            module.JIT = value


class Pair:
    """A plant on the compiled path and its twin on the reference path, fed the same inputs."""

    def __init__(self, cable, geometry=GEOMETRY, mass=PAPER_MASS, inertia=INERTIA,
                 cg_offset=(0.0, 0.0, 0.0), pulley_heights_port=False):
        args = (geometry, mass, inertia, cable, cg_offset, pulley_heights_port)
        self.kernel = CablePlant(*args)
        with numpy_path():
            self.numpy = CablePlant(*args)
        assert self.kernel._kernel is not None and self.numpy._kernel is None
        self.contexts = (self.kernel.CreateDefaultContext(), self.numpy.CreateDefaultContext())

    def set(self, x, command, wrench=None, heights=None):
        for plant, context in zip((self.kernel, self.numpy), self.contexts):
            context.SetContinuousState(x)
            plant.get_command_input_port().FixValue(context, command)
            if wrench is not None:
                plant.GetInputPort("external_wrench").FixValue(context, wrench)
            if heights is not None:
                plant.GetInputPort("lower_pulley_heights").FixValue(context, heights)

    def derivatives(self):
        kernel = self.kernel.EvalTimeDerivatives(self.contexts[0]).CopyToVector()
        with numpy_path():
            numpy = self.numpy.EvalTimeDerivatives(self.contexts[1]).CopyToVector()
        return kernel, numpy

    def port(self, name):
        kernel = self.kernel.GetOutputPort(name).Eval(self.contexts[0]).copy()
        with numpy_path():
            numpy = self.numpy.GetOutputPort(name).Eval(self.contexts[1]).copy()
        return kernel, numpy


def assert_same_derivatives(pair, dT=0.0):
    """ẋ of the pair equal block by block: velocities, angle rates and reel rates within RTOL
    of their largest magnitude; the accelerations within RTOL of their scale (Σ T_k / m + g,
    Σ T_k |r| / I_min, (|τ| + r T) / J_r: the cables' forces nearly cancel the weight, a reel's
    torque its cable's pull) plus what a difference dT in each tension gives."""
    kernel, numpy = pair.derivatives()
    plant, context = pair.numpy, pair.contexts[1]
    with numpy_path():
        tensions = plant.GetOutputPort("applied_tensions").Eval(context)
    command = plant.get_command_input_port().Eval(context)
    mass, inertia, cg_offset = plant.GetRigidBody(context)
    m = tensions.size
    arm = np.linalg.norm(plant.geometry.body_points(), axis=1).max() + np.linalg.norm(cg_offset)
    moment = arm / np.linalg.eigvalsh(inertia)[0]
    force = tensions.sum() / mass + GRAVITY
    blocks = {"v": (slice(0, 3), 0.0), "rpy rates": (slice(3, 6), 0.0),
              "a": (slice(6, 9), RTOL * force + m * dT / mass),
              "alpha": (slice(9, 12), RTOL * force * mass * moment + m * dT * moment)}
    if kernel.size > 12:
        r, J = plant.cable.reel_radius, plant.cable.reel_inertia
        blocks["reel rates"] = (slice(12, 12 + m), 0.0)
        blocks["reel accelerations"] = (slice(12 + m, 12 + 2 * m), RTOL * (
            np.abs(command).max() + r * tensions.max()) / J + r * dT / J)
    for name, (block, tol) in blocks.items():
        np.testing.assert_allclose(kernel[block], numpy[block], rtol=0.0,
                                   atol=tol + RTOL * np.abs(numpy[block]).max(), err_msg=name)


def assert_same_tensions(pair, dT=0.0):
    kernel, numpy = pair.port("applied_tensions")
    np.testing.assert_allclose(kernel, numpy, rtol=0.0, atol=RTOL * numpy.max() + dT)


def catenary_tolerance(cable):
    """What the catenaries' Newton tolerance leaves open in a tension: a span residual of up to
    1e-13 of the length L on either path, times the cable's axial stiffness EA / L."""
    return 2.0 * catenary_kernels.RELATIVE_TOLERANCE * cable.axial_stiffness


def winch_cables(kind, pose=REFERENCE_POSE, damping_ratio=0.02):
    lengths = GEOMETRY.cable_lengths(pose)
    damping = cable_damping(EA, lengths, PAPER_MASS, damping_ratio)
    if kind == "elastic":
        return ElasticWinchCable(lengths, EA, damping, 0.1, 0.2)
    return CatenaryWinchCable(lengths, W, EA, damping, 0.1, 0.2)


def random_pose(rng):
    return (np.r_[rng.uniform(-8.0, 8.0, 2), rng.uniform(3.0, 9.0)],
            rng.uniform(-0.2, 0.2, 3))


def random_winch_state(rng, plant, context, p, rpy):
    """At rest at (p, 0) carrying 200–3000 N, then turned to rpy, the reels moved by −20 … +5 mm
    of cable and every rate random, three reels paying out at 4 m/s (their dashpots make even
    a sagging cable slack)."""
    plant.SetStaticEquilibrium(context, p, rng.uniform(200.0, 3000.0, 12))
    x = context.get_continuous_state_vector().CopyToVector()
    x[3:6] = rpy
    x[6:12] = rng.normal(0.0, [0.3, 0.3, 0.3, 0.05, 0.05, 0.05])
    x[12:24] += rng.uniform(-0.2, 0.05, 12)
    x[24:] = rng.normal(0.0, 1.0, 12)
    x[24 + rng.choice(12, 3, replace=False)] = -40.0
    return x


@pytest.mark.parametrize("cg_offset", [(0.0, 0.0, 0.0), (0.02, -0.03, 0.1)])
@pytest.mark.parametrize("with_wrench", [False, True])
@pytest.mark.parametrize("actuation", ["torques", "tensions"])
def test_ideal_cables_random(rng, actuation, with_wrench, cg_offset):
    pair = Pair(IdealCable(0.1, actuation), cg_offset=cg_offset)
    scale = 0.1 if actuation == "torques" else 1.0
    for _ in range(40):
        p, rpy = random_pose(rng)
        x = np.r_[p, rpy, rng.normal(0.0, 0.5, 6)]
        command = scale * rng.uniform(-500.0, 5000.0, 12)
        pair.set(x, command, rng.normal(0.0, 200.0, 6) if with_wrench else None)
        assert_same_derivatives(pair)


def test_ideal_cables_with_the_pulley_heights_port(rng):
    pair = Pair(IdealCable(0.1, "tensions"), geometry=C4Geometry(),
                pulley_heights_port=True)
    for _ in range(40):
        p, rpy = random_pose(rng)
        x = np.r_[p, rpy, rng.normal(0.0, 0.5, 6)]
        pair.set(x, rng.uniform(0.0, 5000.0, 12), rng.normal(0.0, 200.0, 6),
                 heights=rng.uniform(0.0, 2.5, 4))
        assert_same_derivatives(pair)
        np.testing.assert_array_equal(*pair.port("cable_lengths"))


@pytest.mark.parametrize("with_wrench", [False, True])
@pytest.mark.parametrize("kind", ["elastic", "catenary"])
def test_winch_cables_random(rng, kind, with_wrench):
    """A random state after another (each catenary warm-started far from its last solution)."""
    cable = winch_cables(kind)
    pair = Pair(cable, cg_offset=(0.01, 0.02, -0.05))
    dT = catenary_tolerance(cable) if kind == "catenary" else 0.0
    slack = 0
    for _ in range(30):
        p, rpy = random_pose(rng)
        x = random_winch_state(rng, pair.kernel, pair.contexts[0], p, rpy)
        pair.set(x, rng.uniform(-100.0, 400.0, 12),
                 rng.normal(0.0, 200.0, 6) if with_wrench else None)
        assert_same_derivatives(pair, dT)
        assert_same_tensions(pair, dT)
        slack += int(pair.port("slack")[0].sum())
    assert slack >= 10       # the slack branch is exercised


def test_tension_ports_agree_with_the_derivative(rng):
    """A reel's acceleration is (τ − r T) / J_r with T the `applied_tensions` port's, whether
    the port or the derivative is evaluated first."""
    for kind in ("elastic", "catenary"):
        cable = winch_cables(kind)
        plant = CablePlant(GEOMETRY, PAPER_MASS, INERTIA, cable)
        context = plant.CreateDefaultContext()
        for k in range(20):
            p, rpy = random_pose(rng)
            context.SetContinuousState(random_winch_state(rng, plant, context, p, rpy))
            command = rng.uniform(-100.0, 400.0, 12)
            plant.get_command_input_port().FixValue(context, command)
            if k % 2:
                T = plant.GetOutputPort("applied_tensions").Eval(context).copy()
                xdot = plant.EvalTimeDerivatives(context).CopyToVector()
            else:
                xdot = plant.EvalTimeDerivatives(context).CopyToVector()
                T = plant.GetOutputPort("applied_tensions").Eval(context).copy()
            winch = (command - 0.2 * xdot[24:]) / 0.1
            np.testing.assert_allclose(winch, T, rtol=0.0, atol=1e-9 * T.max())
            np.testing.assert_array_equal(plant.GetOutputPort("slack").Eval(context),
                                          (T <= 0.0).astype(float))


def _record(name, duration=0.05):
    """(plant, rigid body, [(x, command, wrench or None)] at every step of `name`'s first
    `duration` seconds)."""
    scenario = load_scenario(DIAGRAMS / f"{name}.yaml")
    scenario = dataclasses.replace(scenario, duration=0.2)
    loop = build_closed_loop(scenario, schedule=design_controller(scenario))
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    root = simulator.get_mutable_context()
    set_start_state(loop, scenario, root)
    plant = loop.plant
    context = plant.GetMyContextFromRoot(root)
    wrench_port = plant.GetInputPort("external_wrench")
    samples = []

    def monitor(_):
        samples.append((context.get_continuous_state_vector().CopyToVector(),
                        plant.get_command_input_port().Eval(context).copy(),
                        wrench_port.Eval(context).copy() if wrench_port.HasValue(context)
                        else None))
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.Initialize()
    simulator.AdvanceTo(scenario.simulator.start_time + duration)
    assert len(samples) >= 10
    return plant, plant.GetRigidBody(context), samples


def _replay(plant, body, samples, cable):
    mass, inertia, cg_offset = body
    pair = Pair(cable, plant.geometry, mass, inertia, cg_offset)
    dT = catenary_tolerance(cable) if isinstance(cable, CatenaryWinchCable) else 0.0
    for x, command, wrench in samples:
        pair.set(x, command, wrench)
        assert_same_derivatives(pair, dT)
        assert_same_tensions(pair, dT)
    return pair


def test_recorded_realistic_circle_sagging_and_elastic():
    plant, body, samples = _record("realistic_circle_z3")
    cable = plant.cable
    assert isinstance(cable, CatenaryWinchCable)
    pair = _replay(plant, body, samples, cable)
    # each sample twice in a row: the second is the stored solution, the same numbers
    x, command, wrench = samples[-1]
    first = pair.derivatives()[0]
    np.testing.assert_array_equal(pair.derivatives()[0], first)
    elastic = ElasticWinchCable(cable.unstretched_lengths, cable.axial_stiffness, cable.damping,
                                cable.reel_radius, cable.reel_inertia)
    _replay(plant, body, samples, elastic)


def test_recorded_paper_circle_ideal():
    plant, body, samples = _record("paper_circle")
    assert type(plant.cable) is IdealCable
    _replay(plant, body, samples, plant.cable)


def _catenary_pair():
    pair = Pair(winch_cables("catenary"))
    pair.kernel.SetStaticEquilibrium(pair.contexts[0], REFERENCE_POSE, np.full(12, 500.0))
    x = pair.contexts[0].get_continuous_state_vector().CopyToVector()
    return pair, x


def _errors(pair):
    """The exception each plant raises (type and message), or its derivatives."""
    outcomes = []
    for plant, context in zip((pair.kernel, pair.numpy), pair.contexts):
        try:
            with numpy_path() if plant is pair.numpy else contextlib.nullcontext():
                outcomes.append(plant.EvalTimeDerivatives(context).CopyToVector())
        except (InputError, CatenaryError, RuntimeError) as e:
            outcomes.append((type(e), str(e)))
    return outcomes


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")   # the coincident ends
def test_bad_inputs_are_refused_with_the_reference_error():
    pair, x = _catenary_pair()
    command = np.full(12, 50.0)
    bad_command = command.copy()
    bad_command[3] = np.nan
    gimbal = x.copy()
    gimbal[4] = 0.5 * math.pi
    at_pulley = x.copy()        # cable 0's attachment on its pulley: coincident ends
    at_pulley[:3] += GEOMETRY.anchor_points()[0] - GEOMETRY.attachment_points(x[:3])[0]
    nan_state = x.copy()
    nan_state[13] = np.nan
    zero = np.zeros(6)
    cases = [(x, bad_command, zero, InputError, "actuator_torques"),
             (x, command, np.r_[0.0, np.inf, 0.0, 0.0, 0.0, 0.0], InputError, "external_wrench"),
             (gimbal, command, zero, RuntimeError, "gimbal"),
             (at_pulley, command, zero, InputError, "coincident"),
             (nan_state, command, zero, InputError, "unstretched_length")]
    for state, u, wrench, error, text in cases:
        pair.set(state, u, wrench)
        kernel, numpy = _errors(pair)
        assert isinstance(numpy, tuple) and numpy[0] is error and text in numpy[1].lower(), numpy
        assert kernel == numpy
    status = cable_kernels.plant_derivatives(
        at_pulley, command, np.zeros(6), GEOMETRY.anchor_points(), GEOMETRY.body_points(),
        pair.kernel._kernel_winches, pair.kernel._kernel_parameters.Eval(pair.contexts[0]),
        *pair.kernel._kernel_memory, pair.kernel._kernel_scratch, pair.kernel._kernel_out)
    assert status == catenary_kernels.COINCIDENT


def test_refusals_of_ideal_and_elastic_plants():
    for cable in (IdealCable(0.1, "torques"), winch_cables("elastic")):
        pair = Pair(cable)
        n = 12 + cable.num_states(12)
        x = np.r_[REFERENCE_POSE, np.zeros(n - 3)]
        command = np.full(12, 50.0)
        command[0] = np.inf
        pair.set(x, command)
        kernel, numpy = _errors(pair)
        assert numpy[0] is InputError and kernel == numpy
        x[4] = -0.5 * math.pi
        pair.set(x, np.full(12, 50.0))
        kernel, numpy = _errors(pair)
        assert numpy[0] is RuntimeError and kernel == numpy


def test_warm_solve_predicts_from_the_last_solution_and_keeps_repeats(rng):
    cable = winch_cables("catenary")
    rope = cable.rope
    work, vectors, cache = cable.kernel_memory
    anchors = GEOMETRY.anchor_points()
    start = GEOMETRY.attachment_points(REFERENCE_POSE)
    L0 = cable.unstretched_lengths * 0.999
    w, c = rope.weight_per_length, rope.compliance
    n = catenary_kernels.NUM_ROWS
    assert catenary_kernels.warm_solve(start, anchors, L0, w, c, work, vectors, cache) == 0
    first = work[:n].copy()
    # the same inputs: the stored solution, nothing solved (the scratch half is left alone)
    work[n:] = np.nan
    assert catenary_kernels.warm_solve(start.copy(), anchors, L0.copy(), w, c, work, vectors,
                                       cache) == 0
    np.testing.assert_array_equal(work[:n], first)
    assert np.isnan(work[n:]).all()
    # moved: the warm solve from the last solution's first-order prediction, bit for bit
    moved = start + rng.normal(0.0, 1e-3, start.shape)
    rows, vec = np.empty((n, 12)), np.empty((3, 12, 3))
    assert catenary_kernels.solve_into(moved, anchors, L0, w, c, first, rows, vec) == 0
    assert catenary_kernels.warm_solve(moved, anchors, L0, w, c, work, vectors, cache) == 0
    np.testing.assert_array_equal(work[:n], rows)
    np.testing.assert_array_equal(vectors, vec)
    cold = rope.solve(moved, anchors, L0)
    np.testing.assert_allclose(work[catenary_kernels.ROW_TB], cold.tension_at_end, rtol=1e-10)
    # a failure keeps the last solution as the warm start and forgets the stored inputs
    bad = moved.copy()
    bad[0] = anchors[0]
    assert catenary_kernels.warm_solve(bad, anchors, L0, w, c, work, vectors, cache) == \
        catenary_kernels.COINCIDENT
    np.testing.assert_array_equal(work[:n], rows)
    assert cache[1] == 0.0
    # the cable's solve hands out copies of the memory
    solution = cable.solve(moved, anchors, L0)
    assert not np.shares_memory(solution.force_on_start, vectors)
    np.testing.assert_array_equal(solution.force_on_start, vec[1])
