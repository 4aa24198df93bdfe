"""The true robot's geometry when it differs from the drawing: each frame anchor a_k (c4drake's
anchor is its pulley, as a point: `diagrams/conventions.md`) moved by Δa_k and each attachment
point b_k on the end-effector by Δb_k (end-effector frame), as a geometry of the same kind
(`deviated_geometry`), so that the plants, their cable models and the faults take it unchanged.
What the plant side of a scenario does with it: `c4drake.scenario.deviations`."""

from __future__ import annotations

import dataclasses
from typing import List, Optional

import numpy as np

from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry
from c4drake.model.robots import GenericRobot


class _Moved:
    """Anchor and body points moved by the fields `anchor_offsets` and `attachment_offsets`
    ((m, 3) or None), each kept while the nominal points are the same array."""

    def anchor_points(self) -> np.ndarray:
        return self._moved("anchor_offsets", super().anchor_points())

    def body_points(self) -> np.ndarray:
        return self._moved("attachment_offsets", super().body_points())

    def _moved(self, name: str, nominal: np.ndarray) -> np.ndarray:
        kept = self.__dict__.get("_kept_" + name)
        if kept is None or kept[0] is not nominal:
            offsets = getattr(self, name)
            moved = nominal
            if offsets is not None:
                moved = nominal + np.asarray(offsets, dtype=float).reshape(nominal.shape)
                moved.flags.writeable = False
            kept = (nominal, moved)
            self.__dict__["_kept_" + name] = kept
        return kept[1]


@dataclasses.dataclass
class DeviatedC4Geometry(_Moved, C4Geometry):
    """A `C4Geometry` with its anchors moved by `anchor_offsets` Δa_k (m, base frame) and its
    attachment points by `attachment_offsets` Δb_k (m, end-effector frame), (12, 3) each."""

    anchor_offsets: Optional[List[List[float]]] = None
    attachment_offsets: Optional[List[List[float]]] = None


@dataclasses.dataclass
class DeviatedGenericRobot(_Moved, GenericRobot):
    """A `GenericRobot` with its anchors and attachment points moved (as `DeviatedC4Geometry`)."""

    anchor_offsets: Optional[List[List[float]]] = None
    attachment_offsets: Optional[List[List[float]]] = None


_DEVIATED = {C4Geometry: DeviatedC4Geometry, GenericRobot: DeviatedGenericRobot,
             DeviatedC4Geometry: DeviatedC4Geometry, DeviatedGenericRobot: DeviatedGenericRobot}


def deviated_geometry(geometry, anchor_offsets=None, attachment_offsets=None):
    """`geometry` (a `C4Geometry` or `GenericRobot`) with a_k + Δa_k and b_k + Δb_k
    (`anchor_offsets`, `attachment_offsets`: (m, 3) m, or None for none); `geometry` itself
    when both are None. The offsets add to those of an already deviated geometry."""
    if anchor_offsets is None and attachment_offsets is None:
        return geometry
    kind = _DEVIATED.get(type(geometry))
    if kind is None:
        raise InputError(f"geometry = {type(geometry).__name__}: deviations take a C4Geometry "
                         "or a GenericRobot")
    m = geometry.num_cables
    fields = {f.name: getattr(geometry, f.name) for f in dataclasses.fields(geometry)}
    for name, given in (("anchor_offsets", anchor_offsets),
                        ("attachment_offsets", attachment_offsets)):
        total = np.zeros((m, 3)) if fields.get(name) is None else np.asarray(fields[name])
        if given is not None:
            total = total + np.asarray(given, dtype=float).reshape(m, 3)
        fields[name] = None if not total.any() else total.tolist()
    return kind(**fields)
