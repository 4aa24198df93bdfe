"""Numeric parameters of the systems' Contexts: the end-effector's rigid body (mass, inertia about
the CG, CG offset) as one 13-vector, read for any scalar type, with a float cache built from it."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer

from c4drake.model.rigid_body import inertia_matrix
from c4drake.validation import positive_number, vector3


def rigid_body_vector(mass, inertia, cg_offset, prefix: str = "") -> np.ndarray:
    """[m, I (9, row-major, about the CG), c (3)], each checked (`prefix` names the owner)."""
    return np.concatenate([[positive_number(mass, f"{prefix}mass", "kg")],
                           inertia_matrix(inertia, f"{prefix}inertia").reshape(9),
                           vector3(cg_offset, f"{prefix}cg_offset")])


def rigid_body(vector):
    """(mass, inertia 3 × 3, cg_offset) of a `rigid_body_vector`."""
    return vector[0], vector[1:10].reshape(3, 3), vector[10:13]


def parameter_value(context, index, scalar):
    """The numeric parameter `index` of `context`: a view for float, a copy for AutoDiffXd."""
    parameter = context.get_numeric_parameter(index)
    return parameter.get_value() if scalar is float else parameter.CopyToVector()


def declare_parameter_cache(system, description, calc):
    """A cache entry holding `calc(context)` (any Python object), recomputed only when a
    parameter changes."""
    return system.DeclareCacheEntry(
        description, ValueProducer(allocate=lambda: AbstractValue.Make(None),
                                   calc=lambda context, value: value.set_value(calc(context))),
        prerequisites_of_calc={system.all_parameters_ticket()})


class PlantProperties:
    """The defaults a plant system was built with (`CablePlant`, `LumpedMassPlant`): its geometry,
    cable model and end-effector rigid body (mass, inertia about the CG, CG offset)."""

    @property
    def geometry(self):
        return self._geometry

    @property
    def cable(self):
        return self._cable

    @property
    def mass(self) -> float:
        """The default mass (the Context's may differ: `GetRigidBody`)."""
        return self._mass

    @property
    def inertia(self) -> np.ndarray:
        """3 × 3, about the CG, in the end-effector frame."""
        return self._inertia.copy()

    @property
    def cg_offset(self) -> np.ndarray:
        return self._cg_offset.copy()

    @property
    def reel_radius(self) -> float:
        return self._cable.reel_radius
