import numpy as np
import pytest

import c4drake
from c4drake.model.wrench import PAPER_MASS, required_wrench


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def geometry():
    return c4drake.C4Geometry()


@pytest.fixture
def paper_wrench():
    return required_wrench(PAPER_MASS)


def circle_positions(radius=15.0, z=5.0, step_deg=1.0, centre=(0.0, 0.0)):
    """The paper's circle (figure 4), one pose per `step_deg`."""
    th = np.deg2rad(np.arange(0.0, 360.0, step_deg))
    return th, np.column_stack([centre[0] + radius * np.cos(th), centre[1] + radius * np.sin(th),
                                np.full_like(th, z)])


def random_positions(rng, n, geometry, margin=3.0):
    """Random centre positions inside the frame, above the lower pulleys and below the top."""
    half = 0.5 * geometry.frame_side - margin
    z_lo = max(geometry.lower_pulley_heights) + 1.0
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                            rng.uniform(z_lo, geometry.frame_height - margin, n)])


def random_rotation(rng, max_angle=0.3):
    """A rotation matrix about a random axis by at most `max_angle` rad (Rodrigues' formula)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(-max_angle, max_angle)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def allocation(allocator, x, w):
    """The `cable_tensions` of a `TensionAllocator` (any scalar type) for ee_state x, wrench w."""
    context = allocator.CreateDefaultContext()
    allocator.GetInputPort("ee_state").FixValue(context, x)
    allocator.GetInputPort("desired_wrench").FixValue(context, w)
    return allocator.GetOutputPort("cable_tensions").Eval(context)


def check_allocator_derivative(allocator, w):
    """At x = (4, −3, 12) m with a small rotation: the float allocation balances w to 1e-6 N,
    the AutoDiffXd allocation has its values to 1e-9 N, and its derivative with respect to
    [x ; w] matches central differences (steps 1e-5 m and rad, 1e-2 N and N·m) of the float
    allocation to 1e-6 relative to the largest derivative."""
    from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

    x = np.r_[4.0, -3.0, 12.0, 0.02, -0.015, 0.03, np.zeros(6)]
    T = allocation(allocator, x, w)
    assert np.linalg.norm(allocator.jacobian(x) @ T - w) < 1e-6
    z = np.r_[x, w]
    z_ad = InitializeAutoDiff(z)[:, 0]
    out = allocation(allocator.ToAutoDiffXd(), z_ad[:12], z_ad[12:])
    np.testing.assert_allclose(ExtractValue(out)[:, 0], T, atol=1e-9)
    D = ExtractGradient(out)
    fd = np.empty_like(D)
    for i in range(len(z)):
        e = np.zeros(len(z))
        e[i] = 1e-2 if i >= 12 else 1e-5
        plus, minus = z + e, z - e
        fd[:, i] = (allocation(allocator, plus[:12], plus[12:])
                    - allocation(allocator, minus[:12], minus[12:])) / (2 * e[i])
    errors = np.abs(D - fd).max(axis=0)
    assert errors[12:].max() <= 1e-6 * np.abs(D[:, 12:]).max()
    assert errors[:12].max() <= 1e-6 * np.abs(D[:, :6]).max()
