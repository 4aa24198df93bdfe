"""The lumped-mass cables (`c4drake.model.lumped_mass`) and `LumpedMassPlant`: the static chain
against the closed-form catenary, the chain's modes against the discrete string and rod, the
plant at rest, its AutoDiffXd derivatives and its convergence in the number of segments."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.systems.primitives import Linearize

from c4drake.errors import InputError
from c4drake.model.cables import LumpedMassCable
from c4drake.model.geometry import C4Geometry
from c4drake.model.lumped_mass import (chain_accelerations, chain_modes, chain_points,
                                       chain_stiffness, static_chain, static_chain_length)
from c4drake.model.wrench import GRAVITY, PAPER_MASS
from c4drake.systems.cable_plant import CablePlant
from c4drake.systems.lumped_mass_plant import LumpedMassPlant

W, EA = 2.45, 2.92e6          # the 8 mm steel rope: N/m, N
PAPER_POSE = np.array([15.0, 0.0, 5.0])


def catenary_span(a, span):
    """Unstretched length 2 a sinh(l / 2a) of the inextensible catenary y = a cosh(x / a)
    between level supports l apart."""
    return 2.0 * a * np.sinh(span / (2.0 * a))


def test_static_chain_converges_to_the_closed_form_catenary():
    """Level supports 50 m apart, L0 = 2 a sinh(25 / a) with a = 25 m, EA → ∞: H = w a,
    V = w L0 / 2 at each end, sag a (cosh(25/a) − 1); the chain's error falls as 1/N²."""
    a, span = 25.0, 50.0
    L0 = catenary_span(a, span)
    start, end = np.zeros((1, 3)), np.array([[span, 0.0, 0.0]])
    errors = []
    for N in (40, 80, 160):
        nodes, on_start, on_end = static_chain(start, end, [L0], N, W, 1e15)
        np.testing.assert_allclose(on_start[0, 2], -W * L0 / 2, rtol=1e-12)
        np.testing.assert_allclose(on_end[0], on_start[0] * [-1, 1, 1], rtol=1e-12)
        errors.append(abs(on_start[0, 0] - W * a) / (W * a))
        sag = -nodes[0, N // 2 - 1, 2]
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.02)
    assert errors[1] / errors[2] == pytest.approx(4.0, rel=0.02)
    assert errors[2] < 2e-5
    assert sag == pytest.approx(a * (np.cosh(span / (2 * a)) - 1.0), rel=1e-4)


def test_static_chain_length_carries_the_pulley_tension():
    start = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    end = np.array([[40.0, 0.0, 30.0], [0.0, 40.0, -30.0], [50.0, 0.0, 0.1]])
    L0 = static_chain_length(start, end, [200.0, 300.0, 150.0], 20, W, EA)
    _, on_start, on_end = static_chain(start, end, L0, 20, W, EA)
    np.testing.assert_allclose(np.linalg.norm(on_end, axis=1), [200.0, 300.0, 150.0], rtol=1e-9)
    np.testing.assert_allclose((on_start + on_end)[:, 2], -W * L0, rtol=1e-9)  # the weight
    with pytest.raises(InputError, match="half the weight"):
        static_chain_length(start[:1], end[:1], [50.0], 20, W, EA)


def test_chain_stiffness_is_the_linearised_node_dynamics():
    start, end = np.zeros((1, 3)), np.array([[30.0, 10.0, 35.0]])
    N = 8
    L0 = static_chain_length(start, end, [400.0], N, W, EA)
    nodes = static_chain(start, end, L0, N, W, EA)[0]
    K = chain_stiffness(chain_points(start, nodes, end)[0], L0[0], EA)

    def accel(q):
        a = chain_accelerations(q.reshape(1, N - 1, 3), np.zeros((1, N - 1, 3)), start,
                                np.zeros((1, 3)), end, L0, np.zeros(1), N, W, EA, np.zeros(1))
        return a[0].reshape(-1)

    q0 = nodes.reshape(-1)
    assert np.abs(accel(q0)).max() < 1e-7            # the static chain is at rest
    h = 1e-5
    A = np.column_stack([(accel(q0 + h * e) - accel(q0 - h * e)) / (2 * h)
                         for e in np.eye(q0.size)])
    node_mass = W * L0[0] / N / GRAVITY
    np.testing.assert_allclose(-A * node_mass, K, atol=1e-6 * np.abs(K).max())


def test_straight_chain_modes_are_the_discrete_string_and_rod():
    """A horizontal chain pulled at 5 kN with a near-zero weight: transverse
    ω_n = 2 √(T/(m ℓ_s)) sin(nπ/2N) (twice, two planes) and axial 2 √(EA/(ℓ_s m)) sin(nπ/2N)."""
    N, w, T = 12, 1e-6, 5000.0
    start, end = np.zeros((1, 3)), np.array([[50.0, 0.0, 0.0]])
    L0 = 50.0 * EA / (EA + T)
    nodes = static_chain(start, end, [L0], N, w, EA)[0]
    omega, axial = chain_modes(chain_points(start, nodes, end)[0], L0, w, EA)
    m, ls = w * L0 / N / GRAVITY, L0 / N
    n = np.arange(1, N)
    string = 2 * np.sqrt(T / (m * 50.0 / N)) * np.sin(n * np.pi / (2 * N))
    rod = 2 * np.sqrt(EA / (ls * m)) * np.sin(n * np.pi / (2 * N))
    np.testing.assert_allclose(omega[axial < 0.5], np.repeat(string, 2), rtol=1e-6)
    np.testing.assert_allclose(omega[axial > 0.5], rod, rtol=1e-6)


def plant_at(N, p=PAPER_POSE, tensions=300.0):
    geometry = C4Geometry(lower_pulley_heights=[3.0] * 4)
    cable = LumpedMassCable.like(geometry.cable_lengths(p), N, W, EA, PAPER_MASS)
    plant = LumpedMassPlant(geometry, PAPER_MASS, np.full(3, PAPER_MASS / 6.0), cable)
    context = plant.CreateDefaultContext()
    plant.SetStaticEquilibrium(context, p, tensions=np.full(12, tensions))
    T = plant.GetOutputPort("applied_tensions").Eval(context)
    plant.get_command_input_port().FixValue(context, cable.reel_radius * T)
    return plant, context


def test_plant_at_rest_carries_the_pulley_tensions():
    plant, context = plant_at(10)
    T = plant.GetOutputPort("applied_tensions").Eval(context)
    np.testing.assert_allclose(T, 300.0, rtol=1e-9)
    xdot = plant.EvalTimeDerivatives(context).CopyToVector()
    reels, rates, nodes, velocities = plant.state_slices()
    assert np.abs(xdot[rates]).max() < 1e-9 and np.abs(xdot[velocities]).max() < 1e-6
    assert np.all(plant.GetOutputPort("slack").Eval(context) == 0.0)
    x = context.get_continuous_state_vector().CopyToVector()
    np.testing.assert_allclose(plant.GetOutputPort("cable_lengths").Eval(context),
                               plant.geometry.cable_lengths(PAPER_POSE), rtol=1e-12)
    # a cable paid out by 1 m goes slack at the end-effector
    x[reels.start] -= 1.0 / plant.reel_radius
    context.SetContinuousState(x)
    assert plant.GetOutputPort("slack").Eval(context)[0] == 1.0


def test_autodiff_linearisation_matches_central_differences():
    plant, context = plant_at(3)
    x0 = context.get_continuous_state_vector().CopyToVector()
    x0 = x0 + 1e-3 * np.random.default_rng(1).standard_normal(x0.size)
    context.SetContinuousState(x0)
    A = Linearize(plant, context, equilibrium_check_tolerance=np.inf).A()

    def f(x):
        context.SetContinuousState(x)
        return plant.EvalTimeDerivatives(context).CopyToVector()

    h = 1e-6
    A_fd = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(x0.size)])
    assert np.abs(A - A_fd).max() <= 1e-7 * np.abs(A).max()


def test_bad_cable_input():
    with pytest.raises(InputError, match="num_segments"):
        LumpedMassCable([50.0] * 12, num_segments=1)
    with pytest.raises(InputError, match="weight_per_length"):
        LumpedMassCable([50.0] * 12, weight_per_length=0.0)


def test_both_plants_share_one_block_of_default_properties():
    """`CablePlant` and `LumpedMassPlant` take geometry, cable, mass, inertia, CG and reel radius
    from one base (`systems.parameters.PlantProperties`); the arrays are copies."""
    geometry = C4Geometry(lower_pulley_heights=[3.0] * 4)
    cable = LumpedMassCable.like(geometry.cable_lengths(PAPER_POSE), 2, W, EA, PAPER_MASS)
    lumped = LumpedMassPlant(geometry, PAPER_MASS, np.full(3, PAPER_MASS / 6.0), cable)
    rigid = CablePlant(geometry, PAPER_MASS, np.full(3, PAPER_MASS / 6.0))
    for name in ("geometry", "cable", "mass", "inertia", "cg_offset", "reel_radius"):
        assert getattr(type(lumped), name) is getattr(type(rigid), name), name
    lumped.inertia[0, 0] = 0.0
    assert lumped.mass == rigid.mass == PAPER_MASS and lumped.inertia[0, 0] == PAPER_MASS / 6.0
    assert lumped.geometry == geometry and lumped.reel_radius == cable.reel_radius
