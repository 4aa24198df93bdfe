"""A catalogue of ropes for the C4's cables, by name: weight per metre, axial stiffness and breaking
load, each with its source (scenario `plant.cable.rope`, `ElasticCatenary` via `catenary`).

Steel wire ropes, 6×19 class with steel core (IWRC), grade 1770, from the calculation factors of
EN 12385-4 (as tabulated e.g. in vornbäumen's technical notes, "calculation variables"): mass
m = W d² (W = 0.400 kg / (100 m · mm²)), metallic area A = C d² (C = 0.449), minimum breaking force
F_min = K d² R_r / 1000 (K = 0.356, R_r = 1770 N/mm²). EA = E A with E = 100 GPa, the rope modulus
usual in manufacturers' data for bedded-in 6-strand IWRC ropes (an assumption: 90–110 GPa; the
tensions and sag below scale with EA only through the stretch, ≈ 0.1 % of length at 3 kN).

Synthetic fibre ropes, 12-strand braided HMPE (Dyneema SK78), what large cable robots use because
they are light. From DSM's fibre fact sheet (SK78: density 975 kg/m³, tensile strength
3.3–3.9 N/tex ≈ 3.2–3.8 GPa, modulus 109–132 GPa): fibre fill 0.55 of the nominal section, a
braid strength efficiency of 0.5 and a rope modulus of 0.3 of the fibre's (the braid's helix
angle and bedding-in) — these three are assumptions, typical of 12-strand single braids,
not a datasheet. Weight enters the sag linearly (sag ≈ w l² / 8 H); the fill factor's ±10 % moves
the HMPE sag by ±10 %, the modulus factor's ±50 % changes the stretch, not the sag.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.errors import InputError
from c4drake.model.catenary import ElasticCatenary

GRAVITY = 9.81

#: EN 12385-4 factors for 6×19 IWRC (kg/100 m/mm², 1, 1) and grade 1770 (N/mm²).
STEEL_MASS_FACTOR, STEEL_AREA_FACTOR, STEEL_BREAKING_FACTOR = 0.400, 0.449, 0.356
STEEL_GRADE = 1770.0
#: The rope modulus of a bedded-in 6-strand IWRC steel rope (Pa, assumption, 90–110 GPa).
STEEL_MODULUS = 100.0e9
#: Dyneema SK78 fibre (DSM fact sheet): density (kg/m³), strength and modulus (Pa, mid-range).
HMPE_DENSITY, HMPE_STRENGTH, HMPE_MODULUS = 975.0, 3.5e9, 120.0e9
#: 12-strand HMPE braid: fibre fill, strength efficiency, modulus factor (assumptions).
HMPE_FILL, HMPE_EFFICIENCY, HMPE_MODULUS_FACTOR = 0.55, 0.5, 0.3


@dataclasses.dataclass(frozen=True)
class Rope:
    """A rope: nominal `diameter` (m), `weight_per_length` w (N/m), `axial_stiffness` EA (N),
    `breaking_load` (N), `kind` and where each number comes from (`source`)."""

    name: str
    kind: str
    diameter: float
    weight_per_length: float
    axial_stiffness: float
    breaking_load: float
    source: str

    def catenary(self) -> ElasticCatenary:
        return ElasticCatenary(self.weight_per_length, self.axial_stiffness)

    @property
    def mass_per_length(self) -> float:
        return self.weight_per_length / GRAVITY


def steel_wire_rope(diameter_mm: float) -> Rope:
    """A 6×19 IWRC grade-1770 steel wire rope of `diameter_mm` (EN 12385-4 factors)."""
    d2 = float(diameter_mm) ** 2
    return Rope(
        name=f"steel_6x19_iwrc_{diameter_mm:g}mm", kind="steel wire rope, 6×19 IWRC, 1770",
        diameter=diameter_mm / 1000.0,
        weight_per_length=STEEL_MASS_FACTOR * d2 / 100.0 * GRAVITY,
        axial_stiffness=STEEL_MODULUS * STEEL_AREA_FACTOR * d2 * 1e-6,
        breaking_load=STEEL_BREAKING_FACTOR * d2 * STEEL_GRADE,
        source="EN 12385-4 factors W = 0.400, C = 0.449, K = 0.356 (weight, area, MBF); "
               "E = 100 GPa assumed (rope modulus, bedded-in)")


def hmpe_rope(diameter_mm: float) -> Rope:
    """A 12-strand braided HMPE (Dyneema SK78) rope of `diameter_mm` (module docstring)."""
    fibre_area = HMPE_FILL * np.pi * (diameter_mm / 1000.0) ** 2 / 4.0
    return Rope(
        name=f"hmpe_12strand_{diameter_mm:g}mm", kind="synthetic fibre rope, 12-strand HMPE",
        diameter=diameter_mm / 1000.0,
        weight_per_length=HMPE_DENSITY * fibre_area * GRAVITY,
        axial_stiffness=HMPE_MODULUS_FACTOR * HMPE_MODULUS * fibre_area,
        breaking_load=HMPE_EFFICIENCY * HMPE_STRENGTH * fibre_area,
        source="DSM Dyneema SK78 fact sheet (density, strength, modulus); fill 0.55, strength "
               "efficiency 0.5, modulus factor 0.3 assumed (12-strand braid)")


#: The catalogue, by name.
ROPES: dict[str, Rope] = {r.name: r for r in (
    [steel_wire_rope(d) for d in (6, 8, 10, 12)] + [hmpe_rope(d) for d in (6, 8, 10, 12)])}


def rope(name: str, field: str = "rope") -> Rope:
    """The catalogue's rope `name`, or one clear error naming `field` and listing the names."""
    if not isinstance(name, str) or name not in ROPES:
        raise InputError(f"{field} = {name!r}: must be one of {', '.join(ROPES)}")
    return ROPES[name]
