"""The true robot's deviations from the nominal model (`plant.deviations`): the plant side of a
scenario is built with them (`true_scenario`, at resolve time), the controller's side and the
estimator keep the nominal model (`Scenario.controller_view` reads the plant's nominal values).
`draw_deviations` draws them within `DeviationSpread` from a seed, for a Monte-Carlo study.

(No `from __future__ import annotations`: see `c4drake.scenario.schema`.)
"""

import dataclasses
from typing import List, Optional

import numpy as np

from c4drake.errors import InputError
from c4drake.model.deviations import deviated_geometry
from c4drake.validation import finite_number, positive_number, vector

#: The largest offset of a point (m, per component) a deviation may give: a deviation, not
#: another robot (a millimetre figure given in metres would be refused rather than built).
MAX_OFFSET = 1.0


def _rows(value, field: str, m: int) -> np.ndarray:
    """(m, 3) offsets, each row three finite numbers within ±`MAX_OFFSET` m (InputError naming
    `field[k]` otherwise)."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != m:
        raise InputError(f"{field} = {value!r}: must be {m} 3-vectors (m), one per cable in "
                         "cable order")
    rows = np.zeros((m, 3))
    for k, row in enumerate(value):
        where = f"{field}[{k}]"
        try:
            v = np.asarray(row, dtype=float)
        except (TypeError, ValueError):
            v = np.empty(0)
        if isinstance(row, (bool, str)) or v.shape != (3,) or not np.all(np.isfinite(v)) \
                or np.any(np.abs(v) > MAX_OFFSET):
            raise InputError(f"{where} = {row!r}: must be a 3-vector of finite numbers within "
                             f"±{MAX_OFFSET:g} m (the point's offset from the nominal model)")
        rows[k] = v
    return rows


def _per_cable(value, field: str, m: int, unit: str, low: float, high: float) -> np.ndarray:
    """1 or m numbers, each finite in [low, high] (InputError naming `field[k]` otherwise)."""
    v = vector(value, field, m, unit)
    bad = np.flatnonzero((v < low) | (v > high))
    if bad.size:
        one = np.size(value) == 1
        k = int(bad[0])
        where, shown = (field, value) if one else (f"{field}[{k}]", list(value)[k])
        raise InputError(f"{where} = {shown!r}: must lie in [{low:g}, {high:g}] ({unit})")
    return v


@dataclasses.dataclass
class DeviationsConfig:
    """How the true robot differs from the nominal model (`plant`, `geometry`), per cable in
    cable order; absent, zero or one (scales) = the nominal robot.

    `anchor_offsets` Δa_k (m, base frame, m 3-vectors): where each pulley (the anchor, a point:
    the swivel axis's point with finite pulleys) really is; `attachment_offsets` Δb_k (m,
    end-effector frame): where each cable really holds the end-effector; `drum_radius_scales`
    r_k / r (1 or m values): the drums' true radii over `plant.reel_radius`, so that a drum
    turning by θ pays out r_k θ while its encoder reports r θ, and its torque τ pulls τ / r_k;
    `encoder_offsets` o_k (m, 1 or m values): what each encoder reads too long at its home (the
    homing's error); `axial_stiffness_scale`, `weight_scale`: the ropes' true EA and weight per
    length over the nominal ones; `mass_scale`: the end-effector's true mass over the nominal one
    (its inertia in proportion); `cg_error` (m, end-effector frame): its true CG minus the
    nominal `plant.cg_offset`; `pulley_radii` (m, 1 or m values): the true pulleys' radii —
    the plants still use point pulleys (`c4drake.model.pulleys` is in the geometry only), so
    only 0 is taken for now."""

    anchor_offsets: Optional[list[list[float]]] = None
    attachment_offsets: Optional[list[list[float]]] = None
    drum_radius_scales: Optional[list[float]] = None
    encoder_offsets: Optional[list[float]] = None
    axial_stiffness_scale: float = 1.0
    weight_scale: float = 1.0
    mass_scale: float = 1.0
    cg_error: List[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    pulley_radii: Optional[list[float]] = None

    def validate(self, num_cables: int) -> None:
        """InputError naming the first field (and entry) out of range, its value and what is
        allowed."""
        where, m = "plant.deviations", int(num_cables)
        for name in ("anchor_offsets", "attachment_offsets"):
            if getattr(self, name) is not None:
                _rows(getattr(self, name), f"{where}.{name}", m)
        if self.drum_radius_scales is not None:
            _per_cable(self.drum_radius_scales, f"{where}.drum_radius_scales", m,
                       "1, the true radius over plant.reel_radius", 0.5, 2.0)
        if self.encoder_offsets is not None:
            _per_cable(self.encoder_offsets, f"{where}.encoder_offsets", m, "m", -MAX_OFFSET,
                       MAX_OFFSET)
        for name in ("axial_stiffness_scale", "weight_scale", "mass_scale"):
            positive_number(getattr(self, name), f"{where}.{name}", "1, true over nominal")
        cg = vector(self.cg_error, f"{where}.cg_error", 3, "m", broadcast=False)
        if np.any(np.abs(cg) > MAX_OFFSET):
            raise InputError(f"{where}.cg_error = {self.cg_error!r}: must lie within "
                             f"±{MAX_OFFSET:g} m per axis")
        if self.pulley_radii is not None:
            radii = _per_cable(self.pulley_radii, f"{where}.pulley_radii", m, "m", 0.0, 1.0)
            if radii.any():
                raise InputError(f"{where}.pulley_radii = {self.pulley_radii!r}: the plants "
                                 "use point pulleys (c4drake.model.pulleys is not in them "
                                 "yet); must be 0")

    def is_nominal(self) -> bool:
        """True when every deviation is absent, zero or one: the nominal robot."""
        return (self.geometry_is_nominal() and self.drums_are_nominal()
                and self.encoder_offsets_are_nominal()
                and (self.axial_stiffness_scale, self.weight_scale, self.mass_scale) == (
                    1.0, 1.0, 1.0)
                and not np.any(np.asarray(self.cg_error, dtype=float))
                and not np.any(np.asarray(self.pulley_radii or 0.0, dtype=float)))

    def geometry_is_nominal(self) -> bool:
        return all(v is None or not np.any(np.asarray(v, dtype=float))
                   for v in (self.anchor_offsets, self.attachment_offsets))

    def drums_are_nominal(self) -> bool:
        return self.drum_radius_scales is None or np.all(
            np.asarray(self.drum_radius_scales, dtype=float) == 1.0)

    def encoder_offsets_are_nominal(self) -> bool:
        return self.encoder_offsets is None or not np.any(
            np.asarray(self.encoder_offsets, dtype=float))

    def drum_scales(self, num_cables: int) -> np.ndarray:
        """r_k / r per cable, (m,)."""
        return (np.ones(num_cables) if self.drum_radius_scales is None else
                vector(self.drum_radius_scales, "plant.deviations.drum_radius_scales",
                       num_cables, "1"))

    def encoder_offset_values(self, num_cables: int) -> np.ndarray:
        """o_k per cable (m), (m,)."""
        return (np.zeros(num_cables) if self.encoder_offsets is None else
                vector(self.encoder_offsets, "plant.deviations.encoder_offsets", num_cables,
                       "m"))

    def geometry(self, geometry):
        """The true geometry: `geometry` with the anchor and attachment offsets
        (`deviated_geometry`); `geometry` itself when they are nominal."""
        if self.geometry_is_nominal():
            return geometry
        return deviated_geometry(geometry, self.anchor_offsets, self.attachment_offsets)

    def plant(self, plant, ee_side):
        """The true `PlantConfig` of the nominal `plant`: mass × `mass_scale` (the principal
        moments in proportion), CG + `cg_error`, EA × `axial_stiffness_scale` and w ×
        `weight_scale` (given as `plant.cable.EA` and `weight_per_length`), no deviations of
        its own; `plant` itself when these are nominal."""
        if (self.axial_stiffness_scale, self.weight_scale, self.mass_scale) == (1.0, 1.0, 1.0) \
                and not np.any(np.asarray(self.cg_error, dtype=float)):
            return plant
        cable = plant.cable
        if (self.axial_stiffness_scale, self.weight_scale) != (1.0, 1.0):
            cable = dataclasses.replace(
                cable, EA=cable.axial_stiffness() * float(self.axial_stiffness_scale),
                weight_per_length=cable.weight() * float(self.weight_scale))
        scale = float(self.mass_scale)
        return dataclasses.replace(
            plant, mass=plant.mass * scale,
            inertia=(plant.inertia_moments(ee_side) * scale).tolist() if scale != 1.0
            else plant.inertia,
            cg_offset=(np.asarray(plant.cg_offset, dtype=float)
                       + np.asarray(self.cg_error, dtype=float)).tolist(),
            cable=cable, deviations=DeviationsConfig())


def true_scenario(scenario):
    """The scenario of the plant side (`c4drake.scenario.resolve`): its geometry and plant those
    of the true robot (`DeviationsConfig.geometry`, `.plant`); `scenario` itself for the nominal
    robot. The drums and encoders deviate in the build (`c4drake.build.make_encoders`,
    `add_drums`), which reads them from `scenario.plant.deviations`."""
    deviations = scenario.plant.deviations
    geometry = deviations.geometry(scenario.geometry)
    plant = deviations.plant(scenario.plant, scenario.geometry.ee_side)
    if geometry is scenario.geometry and plant is scenario.plant:
        return scenario
    return dataclasses.replace(scenario, geometry=geometry, plant=plant)


@dataclasses.dataclass
class DeviationSpread:
    """Half-widths of the uniform draws of `draw_deviations`, each component independent:
    `anchor` and `attachment` (m per axis; ±10 mm, the issue's figure for surveyed anchor and
    pulley positions), `drum_radius` (relative; ±0.2 %), `encoder_offset` (m; ±1 mm),
    `axial_stiffness`, `weight`, `mass` (relative) and `cg` (m per axis), 0 by default (the
    Monte-Carlo's own `ModelErrorSpread` draws those)."""

    anchor: float = 0.010
    attachment: float = 0.010
    drum_radius: float = 0.002
    encoder_offset: float = 0.001
    axial_stiffness: float = 0.0
    weight: float = 0.0
    mass: float = 0.0
    cg: float = 0.0

    def validate(self) -> None:
        for f in dataclasses.fields(self):
            value = finite_number(getattr(self, f.name), f"spread.{f.name}", "half-width", 0.0)
            if f.name in ("drum_radius", "axial_stiffness", "weight", "mass") and value >= 1.0:
                raise InputError(f"spread.{f.name} = {value!r}: a relative spread must be "
                                 "below 1")
            if f.name in ("anchor", "attachment", "encoder_offset", "cg") and value > MAX_OFFSET:
                raise InputError(f"spread.{f.name} = {value!r}: must be at most "
                                 f"{MAX_OFFSET:g} m")


def draw_deviations(num_cables: int, seed: int, spread: DeviationSpread = None
                    ) -> DeviationsConfig:
    """Deviations drawn uniformly within `spread` (default `DeviationSpread()`) from
    `numpy.random.default_rng(seed)`, in this order: anchor offsets (m × 3), attachment offsets
    (m × 3), drum radius scales (m), encoder offsets (m), EA, weight and mass scales, CG error
    (3) — the same seed gives the same robot."""
    spread = DeviationSpread() if spread is None else spread
    spread.validate()
    m = int(num_cables)
    u = np.random.default_rng(seed).uniform(-1.0, 1.0, size=8 * m + 6)
    anchors, attachments = u[:3 * m].reshape(m, 3), u[3 * m:6 * m].reshape(m, 3)
    drums, encoders, scales, cg = u[6 * m:7 * m], u[7 * m:8 * m], u[8 * m:8 * m + 3], u[-3:]
    return DeviationsConfig(
        anchor_offsets=(spread.anchor * anchors).tolist(),
        attachment_offsets=(spread.attachment * attachments).tolist(),
        drum_radius_scales=(1.0 + spread.drum_radius * drums).tolist(),
        encoder_offsets=(spread.encoder_offset * encoders).tolist(),
        axial_stiffness_scale=float(1.0 + spread.axial_stiffness * scales[0]),
        weight_scale=float(1.0 + spread.weight * scales[1]),
        mass_scale=float(1.0 + spread.mass * scales[2]),
        cg_error=(spread.cg * cg).tolist())
