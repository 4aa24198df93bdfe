"""Wrenches on the end-effector (paper eq. 1–3 and 5).

Sign convention (`diagrams/conventions.md`): J T is the wrench the cables exert on the end-effector
about its centre P, so static equilibrium (eq. 3) reads J T = w with
w = −[F_R + m g ; M_R + r_CG × m g].
"""

from __future__ import annotations

import numpy as np

from c4drake.validation import positive_number, vector, vector3

GRAVITY = 9.81
#: The paper's end-effector: weight 1000 N.
PAPER_MASS = 1000.0 / GRAVITY


def gravity_vector(g: float = GRAVITY) -> np.ndarray:
    """g = (0, 0, −g) (paper, after eq. 2)."""
    return np.array([0.0, 0.0, -g])


def gravity_wrench(mass: float, cg_offset=(0.0, 0.0, 0.0), g: float = GRAVITY) -> np.ndarray:
    """The wrench of gravity about P, [m g ; r_CG × m g] (the weight terms of eq. 1–2)."""
    force = positive_number(mass, "mass", "kg") * gravity_vector(g)
    return np.concatenate([force, np.cross(vector3(cg_offset, "cg_offset"), force)])


def required_wrench(mass: float, cg_offset=(0.0, 0.0, 0.0), external_wrench=None,
                    g: float = GRAVITY) -> np.ndarray:
    """The right-hand side of eq. 3: w = −[F_R + m g ; M_R + r_CG × m g], so that J T = w.

    `external_wrench` is W_R = [F_R ; M_R], the environment's wrench on the end-effector about P.
    """
    w = -gravity_wrench(mass, cg_offset, g)
    if external_wrench is not None:
        w = w - vector(external_wrench, "external_wrench", 6, "[F_R; M_R], N and N·m",
                       broadcast=False)
    return w
