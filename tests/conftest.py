import numpy as np
import pytest

import c4drake
from c4drake.statics import PAPER_MASS, required_wrench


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
