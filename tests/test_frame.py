"""The towers as cantilevers (`c4drake.model.frame`): the pulleys' displacement against
F L³ / (3 EI) and against an Euler–Bernoulli finite-element model assembled here (Hermite
cubics: exact at the nodes for point loads), the first bending mode against the same model's
eigenvalues (scipy), and a rigid frame giving today's pulleys bit for bit."""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import eigh

from c4drake.errors import InputError
from c4drake.model.frame import (FrameConfig, displaced_geometry, first_bending_frequency,
                                 pulley_displacements, pulley_towers, straight_pulley_forces,
                                 tower_segments)
from c4drake.model.geometry import C4Geometry, CableRobotGeometry

FRAMES = {"square": FrameConfig(),
          "tube": FrameConfig(section="hollow_circle", outer_size=1.2, wall=0.016)}


def beam_model(EI, mu, nodes, tip_mass=0.0):
    """Stiffness and consistent mass of a cantilever of Hermite beam elements between `nodes`
    (heights from the clamped foot, 0, to the top), over the free nodes' (w, θ) pairs; a lumped
    `tip_mass` on the top's w."""
    nodes = np.asarray(nodes, dtype=float)
    n = 2 * nodes.size
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e, h in enumerate(np.diff(nodes)):
        k = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                    [-12, -6 * h, 12, -6 * h],
                                    [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        m = mu * h / 420 * np.array([[156, 22 * h, 54, -13 * h],
                                     [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                     [54, 13 * h, 156, -22 * h],
                                     [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
        K[2 * e:2 * e + 4, 2 * e:2 * e + 4] += k
        M[2 * e:2 * e + 4, 2 * e:2 * e + 4] += m
    M[-2, -2] += tip_mass
    return K[2:, 2:], M[2:, 2:]


@pytest.mark.parametrize("name", sorted(FRAMES))
def test_a_force_at_the_top_moves_its_pulleys_by_f_l3_over_3ei(name):
    frame, geometry = FRAMES[name], C4Geometry()
    F = np.zeros((12, 3))
    F[2] = [700.0, -1200.0, -900.0]          # pulley 2a, on tower 2's top (z = H = 50 m)
    moved = pulley_displacements(geometry, frame, F) - geometry.anchor_points()
    L, EI = geometry.frame_height, frame.bending_stiffness
    expected = F[2, :2] * L ** 3 / (3.0 * EI)
    for k in (2, 3):                         # 2a and 2b sit on the same top
        np.testing.assert_allclose(moved[k, :2], expected, rtol=1e-6)
        assert abs(moved[k, 2] - F[2, 2] * L / (frame.modulus * frame.area)) <= 1e-9 * abs(
            moved[k, 2])
    assert np.all(moved[[0, 1, 4, 5, 6, 7, 8, 10, 11]] == 0.0)   # other towers do not move
    # the lower pulley 6 on the same tower, at h = 3 m: P a² (3x − a) / (6 EI) with x = 3, a = 50
    a, x = 50.0, 3.0
    np.testing.assert_allclose(moved[9, :2], F[2, :2] * x ** 2 * (3 * a - x) / (6 * EI),
                               rtol=1e-6)


def test_displacements_equal_a_finite_element_cantilever():
    frame, geometry = FRAMES["square"], C4Geometry(lower_pulley_heights=[3.0, 7.5, 12.0, 3.0])
    rng = np.random.default_rng(11)
    F = rng.normal(size=(12, 3)) * 1500.0
    moved = pulley_displacements(geometry, frame, F) - geometry.anchor_points()
    z = geometry.anchor_points()[:, 2]
    towers = pulley_towers(geometry, frame)
    for tower in range(4):
        mine = np.flatnonzero(towers == tower)
        nodes = np.concatenate([[0.0], np.unique(z[mine])])    # a node at each pulley
        K, _ = beam_model(frame.bending_stiffness, frame.mass_per_length, nodes)
        rows = 2 * (np.searchsorted(nodes, z[mine]) - 1)       # w of the node at each height
        for axis in (0, 1):
            load = np.zeros(K.shape[0])
            np.add.at(load, rows, F[mine, axis])
            w = np.linalg.solve(K, load)
            np.testing.assert_allclose(moved[mine, axis], w[rows], rtol=1e-9)


def test_the_c4s_pulleys_sit_on_their_corner_towers():
    frame, geometry = FrameConfig(), C4Geometry()
    assert pulley_towers(geometry, frame).tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 0, 1, 2, 3]
    segments = tower_segments(geometry, frame)
    np.testing.assert_array_equal(segments[0], [[25.0, 25.0, 0.0], [25.0, 25.0, 50.0]])
    # another robot: each pulley on the nearest corner of its pulleys' plan bounding box
    anchors = np.array([[5.0, 4.0, 6.0], [-4.9, 4.0, 6.0], [-5.0, -4.0, 2.0], [4.8, -3.9, 6.0],
                        [5.0, 4.0, 1.0], [-5.0, 3.5, 1.0]])
    generic = CableRobotGeometry(anchors, np.zeros((6, 3)))
    assert pulley_towers(generic, frame).tolist() == [0, 1, 2, 3, 0, 1]
    assert tower_segments(generic, frame)[2, 1].tolist() == [-5.0, -4.0, 6.0]
    with pytest.raises(InputError, match=r"frame.tower_height = 5.0: the pulleys' heights"):
        pulley_displacements(generic, FrameConfig(tower_height=5.0), np.ones((6, 3)))


def test_a_rigid_frame_gives_todays_pulleys_bit_for_bit():
    geometry = C4Geometry()
    F = np.random.default_rng(0).normal(size=(12, 3)) * 1e4
    moved = pulley_displacements(geometry, FrameConfig(modulus=np.inf), F)
    assert moved is geometry.anchor_points()
    assert first_bending_frequency(FrameConfig(modulus=np.inf), 50.0) == np.inf
    # and a finite frame without load does not move them either
    np.testing.assert_array_equal(
        pulley_displacements(geometry, FrameConfig(), np.zeros((12, 3))), geometry.anchor_points())


@pytest.mark.parametrize("name", sorted(FRAMES))
@pytest.mark.parametrize("tip_mass", [0.0, 2000.0, 30000.0, 3.0e5])
def test_first_mode_equals_the_finite_element_eigenvalue(name, tip_mass):
    frame = FRAMES[name]
    L, EI, mu = 50.0, frame.bending_stiffness, frame.mass_per_length
    f1 = first_bending_frequency(frame, L, tip_mass)
    if tip_mass == 0.0:
        np.testing.assert_allclose(f1, 1.875104068711961 ** 2 / (2 * np.pi) * np.sqrt(
            EI / (mu * L ** 4)), rtol=1e-14)
    # 20 elements: the element's error falls as h⁴ (1.4e-5 at 5, 5e-8 at 20); finer meshes
    # are limited by round-off in K (condition ~ (L/h)⁴ · …)
    K, M = beam_model(EI, mu, np.linspace(0.0, L, 21), tip_mass)
    omega = np.sqrt(eigh(K, M, eigvals_only=True, subset_by_index=[0, 0])[0])
    np.testing.assert_allclose(f1, omega / (2 * np.pi), rtol=1e-7)
    # Rayleigh with the 33/140 effective mass (Blevins 1979): within 1 %
    rayleigh = np.sqrt(3 * EI / L ** 3 / (tip_mass + 33 / 140 * mu * L)) / (2 * np.pi)
    assert abs(rayleigh / f1 - 1.0) < 0.01 + (0.0 if tip_mass else 0.005)


def test_the_default_towers_magnitudes():
    frame = FrameConfig()
    assert abs(frame.mass_per_length * 50.0 - 30772.0) < 1.0                 # 31 t of steel
    assert abs(1e3 * 50.0 ** 3 / (3 * frame.bending_stiffness) - 0.0158) < 1e-4   # 16 mm/kN
    assert abs(first_bending_frequency(frame, 50.0) - 0.463) < 1e-3
    assert np.pi ** 2 * frame.bending_stiffness / (4 * 50.0 ** 2) > 2.5e6      # Euler load


@pytest.mark.parametrize("field, value, message", [
    ("section", "I_beam", "frame.section = 'I_beam': must be one of hollow_square, hollow_circle"),
    ("wall", 0.6, "frame.wall = 0.6: must be at most half of outer_size = 1.0 (m)"),
    ("modulus", -1.0, "frame.modulus = -1.0: must be a positive number (Pa), or inf"),
    ("tip_mass", -5.0, "frame.tip_mass = -5.0: must be a finite number ≥ 0 (kg)"),
    ("tower_positions", [[1.0, 2.0, 3.0]], "frame.tower_positions = [[1.0, 2.0, 3.0]]: must be"),
])
def test_bad_frame_is_one_input_error(field, value, message):
    with pytest.raises(InputError) as error:
        dataclasses.replace(FrameConfig(), **{field: value})
    assert str(error.value).startswith(message)
    with pytest.raises(InputError, match=r"cable_forces_at_pulleys: must be 12 finite"):
        pulley_displacements(C4Geometry(), FrameConfig(), np.ones((11, 3)))


def test_straight_cables_pull_their_pulleys_towards_the_robot_and_down_the_tower():
    g = C4Geometry()
    p = np.array([3.0, -2.0, 12.0])
    T = np.linspace(100.0, 1200.0, 12)
    F = straight_pulley_forces(g.anchor_points(), g.attachment_points(p), T)
    unit = g.unit_vectors(p)                                   # attachment → pulley
    np.testing.assert_allclose(F, -T[:, None] * unit - np.outer(T, [0.0, 0.0, 1.0]), rtol=1e-15,
                               atol=1e-12)


def test_displaced_geometry_is_the_fixed_point_of_the_forces():
    g = C4Geometry()
    p = np.array([5.0, 3.0, 10.0])
    T = np.full(12, 900.0)

    def forces(current):
        # tensions that follow the cables' directions, so that the fixed point is not one step
        return straight_pulley_forces(current.anchor_points(), current.attachment_points(p),
                                      T * current.cable_lengths(p) / g.cable_lengths(p))

    moved, steps = displaced_geometry(g, FrameConfig(), forces)
    assert isinstance(moved, CableRobotGeometry) and moved.cable_names == g.cable_names
    assert np.array_equal(moved.body_points(), g.body_points())
    np.testing.assert_allclose(moved.anchor_points(),
                               pulley_displacements(g, FrameConfig(), forces(moved)),
                               rtol=0, atol=1e-9)
    assert 2 <= steps <= 5
    shift = np.abs(moved.anchor_points() - g.anchor_points()).max()
    assert 1e-3 < shift < 0.1                                    # millimetres to centimetres
    rigid, none = displaced_geometry(g, FrameConfig(modulus=np.inf), forces)
    assert rigid is g and none == 0
    with pytest.raises(InputError, match=r"frame: the pulleys' displacement did not settle in 1 "):
        displaced_geometry(g, FrameConfig(), forces, max_iterations=1)
    with pytest.raises(InputError, match=r"frame.tower_height = 20.0: the pulleys' heights"):
        displaced_geometry(g, FrameConfig(tower_height=20.0), forces)
