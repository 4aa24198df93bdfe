"""A frame that bends: its towers as steel cantilevers fixed at the ground, loaded by the cables
at their pulleys (`FrameConfig`, a scenario-style section).

- **Towers.** The C4's pulleys sit on four corner towers (`diagrams/conventions.md`): pulleys ia,
  ib on crossbar i at the top of corner i, lower pulley 4 + i on post i. Each pulley belongs to
  the tower nearest to it in plan, which gives exactly that assignment; a robot of another
  geometry has its towers at `tower_positions` or, by default, at the corners of its pulleys'
  plan bounding box, again each pulley on the nearest.
- **Statics.** A force P at height a on a cantilever of flexural rigidity EI moves the point at
  height x by P x² (3a − x) / (6 EI) for x ≤ a and P a² (3x − a) / (6 EI) for x ≥ a, in each
  horizontal direction (Euler–Bernoulli; Roark's *Formulas for Stress and Strain*, 7th ed.,
  Table 8.1 case 1a): F L³ / (3 EI) at the load's own height L. Vertically the tower shortens by
  P min(x, a) / (EA). The displacements of all the pulleys on one tower add (superposition).
- **Modes.** The first bending mode of a uniform cantilever of mass μ per metre, with a mass M
  at its top: f₁ = λ² / (2π L²) √(EI / μ), λ the first root of the frequency equation
  1 + cos λ cosh λ + (M / μL) λ (cos λ sinh λ − sin λ cosh λ) = 0 (the tip's shear balancing
  the mass's inertia, EI y''' = −M ω² y); λ = 1.87510 without it (Blevins, *Formulas for Natural
  Frequency and Mode Shape*, 1979, ch. 8).

Neglected: the members joining the tower tops and the crossbars (the real frame is stiffer: a
tower tied at its top deflects less), the towers' torsion and shear deformation, the moment of a
pulley's offset from the tower axis (an upper pulley sits 0.7 m off it: its vertical pull F_z's
moment adds 2 % × F_z / F_h to the top's deflection), second-order (P–Δ) effects (the default
tower's Euler load π² EI / (4 L²) ≈ 2.6 MN is far above the cables' kilonewtons) and the
foundation's compliance.
"""

import dataclasses
from typing import Optional

import numpy as np

from c4drake.errors import InputError
from c4drake.model.geometry import C4Geometry, CableRobotGeometry
from c4drake.validation import finite_number, one_of, positive_number

#: The towers' cross-sections: a hollow square (side `outer_size`) or a tube (diameter).
SECTIONS = ("hollow_square", "hollow_circle")
#: Structural steel, EN 1993-1-1 §3.2.6: E = 210 GPa; density 7850 kg/m³ (EN 1991-1-1 Table A.4).
STEEL_MODULUS, STEEL_DENSITY = 210.0e9, 7850.0
#: λ₁ of a uniform cantilever, the first root of 1 + cos λ cosh λ = 0 (Blevins 1979, ch. 8).
CANTILEVER_ROOT = 1.8751040687119611


@dataclasses.dataclass
class FrameConfig:
    """The towers: steel tubes of `section` ("hollow_square" or "hollow_circle") with outer
    size `outer_size` (side or diameter, m) and wall `wall` (m), Young's `modulus` (Pa; `inf`:
    a rigid frame, today's), `density` (kg/m³), a `tip_mass` at each tower's top (kg, the
    crossbar, pulleys and bearings), and for a robot other than the C4 the towers'
    `tower_positions` ([x, y] each, m) and `tower_height` (m; None: the highest pulley).
    Defaults (an assumption to vary, not a design): a 1 m square tube of 20 mm wall, 31 t of
    steel per 50 m tower, 16 mm of deflection per kN at its top, first mode 0.46 Hz."""

    section: str = "hollow_square"
    outer_size: float = 1.0
    wall: float = 0.02
    modulus: float = STEEL_MODULUS
    density: float = STEEL_DENSITY
    tip_mass: float = 0.0
    tower_positions: Optional[list[list[float]]] = None
    tower_height: Optional[float] = None

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """InputError naming the first field out of range."""
        one_of(self.section, "frame.section", SECTIONS)
        positive_number(self.outer_size, "frame.outer_size", "m")
        wall = positive_number(self.wall, "frame.wall", "m")
        if 2.0 * wall > self.outer_size:
            raise InputError(f"frame.wall = {self.wall!r}: must be at most half of outer_size = "
                             f"{self.outer_size!r} (m)")
        if self.modulus != np.inf and not (
                np.isfinite(_number(self.modulus)) and _number(self.modulus) > 0.0):
            raise InputError(f"frame.modulus = {self.modulus!r}: must be a positive number (Pa), "
                             "or inf for a rigid frame")
        positive_number(self.density, "frame.density", "kg/m³")
        finite_number(self.tip_mass, "frame.tip_mass", "kg", 0.0)
        if self.tower_positions is not None:
            try:
                xy = np.array(self.tower_positions, dtype=float)
            except (TypeError, ValueError):
                xy = np.empty(0)
            if xy.ndim != 2 or xy.shape[1] != 2 or xy.shape[0] < 1 \
                    or not np.all(np.isfinite(xy)):
                raise InputError(f"frame.tower_positions = {self.tower_positions!r}: must be a "
                                 "list of [x, y] points (m), finite")
        if self.tower_height is not None:
            positive_number(self.tower_height, "frame.tower_height", "m")

    @property
    def rigid(self) -> bool:
        """True for `modulus = inf`: the pulleys never move."""
        return self.modulus == np.inf

    @property
    def area(self) -> float:
        """The section's steel area A, m²."""
        b, inner = self.outer_size, self.outer_size - 2.0 * self.wall
        if self.section == "hollow_square":
            return b * b - inner * inner
        return 0.25 * np.pi * (b * b - inner * inner)

    @property
    def second_moment(self) -> float:
        """I about any horizontal axis through the centroid, m⁴: (b⁴ − b_i⁴)/12 for the square
        (the same about every axis, I_x = I_y, I_xy = 0), π (D⁴ − D_i⁴)/64 for the tube."""
        b, inner = self.outer_size, self.outer_size - 2.0 * self.wall
        if self.section == "hollow_square":
            return (b ** 4 - inner ** 4) / 12.0
        return np.pi * (b ** 4 - inner ** 4) / 64.0

    @property
    def bending_stiffness(self) -> float:
        """EI, N·m²."""
        return self.modulus * self.second_moment

    @property
    def mass_per_length(self) -> float:
        """μ = ρ A, kg/m."""
        return self.density * self.area


def _number(value) -> float:
    if isinstance(value, (bool, str)):
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return np.nan


def tower_positions(geometry, frame: FrameConfig) -> np.ndarray:
    """The towers' plan positions (T, 2): `frame.tower_positions`, else the C4's corners
    1 … 4 (±a/2, ±a/2) in the conventions' order, else the corners of the pulleys' plan
    bounding box (counter-clockwise from (+x, +y))."""
    if frame.tower_positions is not None:
        return np.array(frame.tower_positions, dtype=float)
    if isinstance(geometry, C4Geometry):
        half = 0.5 * geometry.frame_side
        return half * np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    xy = geometry.anchor_points()[:, :2]
    (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    return np.array([[x1, y1], [x0, y1], [x0, y0], [x1, y0]])


def tower_height(geometry, frame: FrameConfig) -> float:
    """The towers' height L (m): `frame.tower_height`, else the C4's frame height, else the
    highest pulley."""
    if frame.tower_height is not None:
        return float(frame.tower_height)
    if isinstance(geometry, C4Geometry):
        return float(geometry.frame_height)
    return float(geometry.anchor_points()[:, 2].max())


def pulley_towers(geometry, frame: FrameConfig) -> np.ndarray:
    """The tower holding each pulley (m,), the nearest in plan (module docstring)."""
    towers = tower_positions(geometry, frame)
    xy = geometry.anchor_points()[:, :2]
    return np.argmin(((xy[:, None, :] - towers[None, :, :]) ** 2).sum(axis=2), axis=1)


def tower_segments(geometry, frame: FrameConfig) -> np.ndarray:
    """Each tower's axis as a segment from its foot to its top, (T, 2, 3)."""
    towers = tower_positions(geometry, frame)
    zeros = np.zeros((towers.shape[0], 1))
    return np.stack([np.hstack([towers, zeros]),
                     np.hstack([towers, zeros + tower_height(geometry, frame)])], axis=1)


def cantilever_compliance(heights, bending_stiffness) -> np.ndarray:
    """C (n, n), m/N: the horizontal displacement at height heights[i] per unit horizontal force
    at heights[j] on one cantilever fixed at z = 0 (Roark Table 8.1 case 1a),
    C_ij = lo² (3 hi − lo) / (6 EI) with lo, hi the lower and higher of the two heights."""
    z = np.asarray(heights, dtype=float)
    lo = np.minimum(z[:, None], z[None, :])
    hi = np.maximum(z[:, None], z[None, :])
    return lo * lo * (3.0 * hi - lo) / (6.0 * bending_stiffness)


def pulley_displacements(geometry, frame: FrameConfig, cable_forces_at_pulleys) -> np.ndarray:
    """The pulleys' positions (m, 3) with each tower bent by the forces on its pulleys
    (`cable_forces_at_pulleys` (m, 3), N, what the cables exert on each pulley: the robot-side
    run's `force_on_end` plus the winch-side run's pull, if it leaves the pulley off the tower's
    axis). A rigid frame returns `geometry.anchor_points()` itself."""
    anchors = geometry.anchor_points()
    try:
        F = np.array(cable_forces_at_pulleys, dtype=float)
    except (TypeError, ValueError):
        F = np.empty(0)
    if F.shape != anchors.shape or not np.all(np.isfinite(F)):
        raise InputError(f"cable_forces_at_pulleys: must be {anchors.shape[0]} finite [Fx, Fy, "
                         f"Fz] forces (N), one per pulley; got shape {F.shape}")
    if frame.rigid:
        return anchors
    z = anchors[:, 2]
    top = tower_height(geometry, frame)
    if z.min() < 0.0 or z.max() > top:
        raise InputError(f"frame.tower_height = {top!r}: the pulleys' heights "
                         f"[{z.min():g}, {z.max():g}] m must lie on the towers, in [0, {top:g}]")
    same = pulley_towers(geometry, frame)[:, None] == pulley_towers(geometry, frame)[None, :]
    bending = np.where(same, cantilever_compliance(z, frame.bending_stiffness), 0.0)
    axial = np.where(same, np.minimum(z[:, None], z[None, :]), 0.0) / (frame.modulus * frame.area)
    return anchors + np.column_stack([bending @ F[:, 0], bending @ F[:, 1], axial @ F[:, 2]])


def straight_pulley_forces(anchors, attachments, tensions) -> np.ndarray:
    """What straight cables of `tensions` T (m,), N, exert on their pulleys at `anchors` (m, 3):
    the robot-side run's pull T (b − a) / |b − a| towards its attachment point b (`attachments`,
    m, 3) plus the winch-side run's (0, 0, −T), the run taken down the tower to a winch at its
    foot (vertical: it shortens the tower, it does not bend it)."""
    a, b = np.asarray(anchors, dtype=float), np.asarray(attachments, dtype=float)
    T = np.asarray(tensions, dtype=float)
    chord = b - a
    F = T[:, None] * chord / np.linalg.norm(chord, axis=1)[:, None]
    F[:, 2] -= T
    return F


def check_pulleys_on_towers(geometry, frame: FrameConfig) -> None:
    """InputError unless every pulley lies on a tower, 0 ≤ z ≤ the towers' height."""
    z = geometry.anchor_points()[:, 2]
    top = tower_height(geometry, frame)
    if z.min() < 0.0 or z.max() > top:
        raise InputError(f"frame.tower_height = {top!r}: the pulleys' heights "
                         f"[{z.min():g}, {z.max():g}] m must lie on the towers, in [0, {top:g}]")


def displaced_geometry(geometry, frame: FrameConfig, pulley_forces, tolerance: float = 1e-9,
                       max_iterations: int = 20):
    """The robot with its pulleys where the cables' forces bend the towers, and the iterations
    taken: the fixed point a = a₀ + δ(F(a)) of `pulley_displacements` (a₀ the nominal pulleys)
    and `pulley_forces(geometry)` (m, 3), the forces on the pulleys of a robot whose anchors are
    those of `geometry`, by successive substitution until no pulley moves by more than
    `tolerance` (m). A displacement of δ turns a cable of length L by δ / L, so each step
    shrinks the change by about |δ| / L (≈ 3e-4 for the default towers at 1 kN): 3 to 4 steps.
    A rigid frame returns `geometry` itself and 0. The result is a `CableRobotGeometry` with
    `geometry`'s attachment points and cable names (InputError if it does not converge)."""
    if frame.rigid:
        return geometry, 0
    check_pulleys_on_towers(geometry, frame)
    current, change = geometry, np.inf
    for k in range(1, max_iterations + 1):
        anchors = pulley_displacements(geometry, frame, pulley_forces(current))
        change = float(np.max(np.abs(anchors - current.anchor_points())))
        current = CableRobotGeometry(anchors, geometry.body_points(), geometry.cable_names)
        if change <= tolerance:
            return current, k
    raise InputError(f"frame: the pulleys' displacement did not settle in {max_iterations} "
                     f"iterations (last change {change:.3g} m > {tolerance:g} m); the towers "
                     "are too soft for the cables' forces")


def _frequency_equation(lam, ratio):
    return 1.0 + np.cos(lam) * np.cosh(lam) + ratio * lam * (
        np.cos(lam) * np.sinh(lam) - np.sin(lam) * np.cosh(lam))


def first_bending_frequency(frame: FrameConfig, height: float, tip_mass=None) -> float:
    """f₁ (Hz) of a tower of `height` L with `tip_mass` M (kg; default the frame's) at its top
    (module docstring): λ by bisection on (0, λ₁] (the equation is positive near 0 and ≤ 0 at
    λ₁ for any M ≥ 0), f₁ = λ² / (2π L²) √(EI / μ). `inf` for a rigid frame."""
    L = positive_number(height, "height", "m")
    M = frame.tip_mass if tip_mass is None else finite_number(tip_mass, "tip_mass", "kg", 0.0)
    if frame.rigid:
        return np.inf
    ratio = M / (frame.mass_per_length * L)
    lo, hi = 1e-9, CANTILEVER_ROOT
    if ratio > 0.0:
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if _frequency_equation(mid, ratio) > 0.0:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 4e-16 * hi:
                break
    return hi ** 2 / (2.0 * np.pi * L * L) * np.sqrt(frame.bending_stiffness
                                                     / frame.mass_per_length)
