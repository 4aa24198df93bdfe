"""Cable models: what a cable between a frame pulley and an end-effector point pulls with, and
what state it needs (what the paper's eq. 9 and 12 take as given).

A plant (`c4drake.systems.cable_plant.CablePlant`) is built from a geometry and one cable model,
which answers for all m cables at once:

- `command_port`: what the plant's command input carries (`cable_tensions` or
  `actuator_torques`, eq. 5);
- `state_names`: the state each cable adds to the end-effector's 12 (none for an ideal cable;
  reel angle and rate for a cable on a winch), stored as one block per name, m values each;
- `tensions(lengths, length_rates, cable_state, command)`: the tensions T ≥ 0 along the chords
  L̂_k, from the straight-line lengths L_k, their rates L̇_k, the cable state and the command;
- `forces(attachments, anchors, unit, lengths, length_rates, cable_state, command)`: the forces
  on the end-effector's attachment points (m, 3) and the tensions the winches see (m,); only
  models with `force_vectors` (a sagging cable does not pull along its chord) are asked for them,
  the others' forces are T_k L̂_k;
- `state_derivatives(cable_state, tensions, command)`;
- `rest_state(lengths, tensions)`: the cable state that carries `tensions` at rest;
- `tensions_from_state`: True when the tensions depend on the state only (no feedthrough
  from the command); `built_for_reference`: True when the model is built for one reference pose.

Every method works on float arrays and on object arrays of AutoDiffXd alike. Each model is
registered under the name a scenario's `plant.model` gives it (`register_cable_model`,
`CABLE_MODELS`) and builds itself from a scenario (`from_scenario`), so a new cable model (a cable
with mass and sag, say) is one new class here and its tests.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import ExtractValue

from c4drake.errors import InputError
from c4drake.model import catenary_kernels
from c4drake.model.catenary import (CatenaryError, CatenarySolution,  # noqa: F401 (the rope models)
                                    ElasticCatenary)
from c4drake.model.jit import ENABLED as JIT
from c4drake.validation import one_of, positive_number, vector

#: A cable carrying less than this (N) counts as slack, so that a cable allocated exactly 0 N is
#: slack whatever the round-off in its stretch.
SLACK_TENSION = 1e-6

#: What drives an ideal cable: its tension, or its reel's torque τ = r T (eq. 5, 12).
ACTUATIONS = ("tensions", "torques")
#: The default: reel torques, the paper's control variables (section 2.1).
DEFAULT_ACTUATION = "torques"
#: The faults a cable can suffer (`c4drake.systems.cable_faults`).
CABLE_BREAK, WINCH_STICK, SENSOR_DRIFT = "cable_break", "winch_stick", "sensor_drift"
FAULT_KINDS = (CABLE_BREAK, WINCH_STICK, SENSOR_DRIFT)


def wire_rope_axial_stiffness(diameter, modulus, fill_factor) -> float:
    """EA of a wire rope: the effective (rope) modulus E on the metallic area
    A = f π d² / 4 (d the nominal diameter, f the fill factor), in N."""
    return float(modulus) * float(fill_factor) * np.pi * float(diameter) ** 2 / 4.0


def cable_damping(axial_stiffness, lengths, mass, damping_ratio) -> np.ndarray:
    """Dashpots c_k = 2 ζ_c √(k_k m), k_k = EA / ℓ_k: ζ_c is the damping ratio of the
    end-effector mass m hanging on cable k alone (a mass on one spring-damper), N·s/m."""
    k = float(axial_stiffness) / np.asarray(lengths)
    return 2.0 * float(damping_ratio) * np.sqrt(k * float(mass))


def _values(x):
    return x if x.dtype != object else ExtractValue(x)[:, 0]


def unilateral(tension, taut=None):
    """(T)⁺: T where `taut` (default: where T exceeds `SLACK_TENSION`), else 0 — a cable pulls
    or is slack, it never pushes. The 0 is 0 T + 0 = +0.0 (a −0.0 would be reported as "−0 N";
    a NaN stays NaN). Float or AutoDiffXd arrays (the decision is taken on the values)."""
    if taut is None:
        taut = _values(tension) > SLACK_TENSION
    return np.where(taut, tension, 0.0 * tension + 0.0)


def sagging_end_forces(force_on_start, tension_at_start, tension_at_end, dashpot):
    """A sagging cable's end forces with its Kelvin–Voigt dashpot d_k lumped at the two ends
    (`CatenaryWinchCable`): each end's tension grows by d_k along the cable's tangent there,
    and is never below 0 (`unilateral`):

        on the attachment   F_k = (T_A,k + d_k)⁺ t̂_A,k,   t̂_A,k = force_on_start_k / T_A,k
        at the winch        T'_B,k = (T_B,k + d_k)⁺

    `force_on_start` (m, 3) and the end tensions T_A, T_B (m,) are the catenaries'
    (`CatenarySolution`), d_k (m,) in N. Returns (F (m, 3), T'_B (m,)). An attachment end with
    T_A = 0 gets F = 0 (no tangent is needed). Float or AutoDiffXd arrays."""
    start = unilateral(tension_at_start + dashpot)
    pulls = _values(tension_at_start) > 0.0
    scale = np.where(pulls, start / np.where(pulls, tension_at_start, 1.0), 0.0 * start)
    return force_on_start * scale[:, None], unilateral(tension_at_end + dashpot)


def elastic_tensions(stretch, stretch_rate, unstretched, axial_stiffness, damping):
    """T_k = EA δ_k / ℓ_k + c_k δ̇_k where δ_k ≥ 0 and that exceeds `SLACK_TENSION`, else 0
    (Hooke's law on the unstretched length ℓ_k with a Kelvin–Voigt dashpot; unilateral: no push).

    Works for float and AutoDiffXd arrays: the taut/slack decision is taken on the values.
    """
    tension = axial_stiffness * stretch / unstretched + damping * stretch_rate
    if tension.dtype == object:
        taut = ((ExtractValue(stretch)[:, 0] >= 0.0)
                & (ExtractValue(tension)[:, 0] > SLACK_TENSION))
    else:
        taut = (stretch >= 0.0) & (tension > SLACK_TENSION)
    return unilateral(tension, taut)


#: The registered cable models by name (`plant.model` in a scenario), in registration order.
CABLE_MODELS: dict[str, type] = {}


def register_cable_model(name: str):
    """Class decorator: register a `CableModel` under `name`."""
    def register(cls):
        if name in CABLE_MODELS:
            raise ValueError(f"cable model {name!r} is registered already")
        cls.name = name
        CABLE_MODELS[name] = cls
        return cls
    return register


class CableModel:
    """The interface every cable model implements (module docstring)."""

    #: The name it is registered under (`register_cable_model`).
    name = ""
    command_port = "cable_tensions"
    state_names: tuple[str, ...] = ()
    #: The output port of the cable state, when there is one.
    state_port = None
    tensions_from_state = False
    #: Whether `tensions` reads the length rates (so the plant computes them only then).
    needs_length_rates = False
    #: Whether the model is built for one reference pose (e.g. its unstretched lengths), so a
    #: diagram linearised at another pose needs a model of its own.
    built_for_reference = False
    #: Whether the plant asks `forces` for force vectors instead of `tensions` along the chords.
    force_vectors = False
    #: Capabilities the scenario's checks and the build read (instead of tests on the name):
    #: the cables are wound on winches whose encoders count their free lengths (`reel_state`,
    #: `free_lengths`: the estimator's forward kinematics and the winch controllers apply);
    #: they sag under their weight; they have a state of their own; faults can be injected.
    on_winches = False
    sags = False
    has_state = False
    takes_faults = False
    #: The registered name of the straight model a controller is designed on for these cables
    #: (the LQR's linearisation has no sag); None: these cables themselves.
    straight_twin = None

    def num_states(self, num_cables: int) -> int:
        return len(self.state_names) * num_cables

    def tensions(self, lengths, length_rates, cable_state, command):
        raise NotImplementedError

    def forces(self, attachments, anchors, unit, lengths, length_rates, cable_state, command):
        """(forces on the attachment points (m, 3), tensions at the winches (m,))."""
        tensions = self.tensions(lengths, length_rates, cable_state, command)
        return unit * tensions[:, None], tensions

    def state_derivatives(self, cable_state, tensions, command):
        return cable_state[:0]

    def rest_state(self, lengths, tensions=None) -> np.ndarray:
        """The cable state at rest with straight lengths L_k carrying `tensions` (N)."""
        return np.zeros(0)

    def slack(self, tensions, command) -> np.ndarray:
        """1.0 for each cable that pulls nothing, else 0.0."""
        return (_values(tensions) <= 0.0).astype(float)

    def check(self, num_cables: int) -> None:
        """Raise InputError unless the model fits a robot of `num_cables` cables."""

    @classmethod
    def from_scenario(cls, scenario, reference_position):
        """The model of a scenario's plant (`c4drake.scenario.Scenario`), built for the
        end-effector at `reference_position` where it needs one."""
        raise NotImplementedError


@register_cable_model("rigid")
class IdealCable(CableModel):
    """The paper's cable: rigid and massless, pulling with the commanded tension along its chord
    (eq. 9), or with T = τ / r for a reel torque τ (eq. 12, `actuation="torques"`); it cannot
    push, so T = max(command, 0). No state of its own."""

    takes_faults = True

    def __init__(self, reel_radius: float = 0.1, actuation: str = DEFAULT_ACTUATION):
        self.reel_radius = positive_number(reel_radius, "reel_radius", "m")
        self.actuation = one_of(actuation, "actuation", ACTUATIONS)
        self.command_port = "cable_tensions" if actuation == "tensions" else "actuator_torques"
        self.command_scale = 1.0 if actuation == "tensions" else 1.0 / self.reel_radius

    @classmethod
    def from_scenario(cls, scenario, reference_position):
        return cls(scenario.plant.reel_radius, scenario.plant.actuation)

    def tensions(self, lengths, length_rates, cable_state, command):
        return np.maximum(command * self.command_scale, 0.0)

    def slack(self, tensions, command) -> np.ndarray:
        return (_values(command) <= 0.0).astype(float)

    def __eq__(self, other):
        return type(other) is IdealCable and (other.reel_radius, other.actuation) == (
            self.reel_radius, self.actuation)


@register_cable_model("elastic")
class ElasticWinchCable(CableModel):
    """An elastic, massless cable wound on a reel driven by its motor torque τ_k (eq. 5):

        unstretched free length   ℓ_k = ℓ0_k − r θ_k            (θ_k > 0 winds cable in)
        stretch                   δ_k = L_k − ℓ_k                (L_k: pulley-to-attachment)
        tension                   `elastic_tensions`(δ_k, L̇_k + r θ̇_k, ℓ_k, EA, c_k)
        reel                      J_r θ̈_k = τ_k − r T_k

    `unstretched_lengths` ℓ0_k (m) are the free lengths at θ = 0, `axial_stiffness` EA (N),
    `damping` c_k (N·s/m, 1 or m values), `reel_radius` r (m), `reel_inertia` J_r (kg·m², reel
    plus motor as seen at the reel). The pulleys are fixed points; the cable's own mass and sag
    are neglected (a taut 6 mm rope of 50 m weighs ≈ 7 kg against ≥ 100 N of tension). At
    exactly zero stretch a cable counts as taut, so a linearisation there takes the stretching
    side. State per cable: reel angle θ_k and rate θ̇_k.
    """

    command_port = "actuator_torques"
    state_names = ("reel_angle", "reel_rate")
    state_port = "reel_state"
    tensions_from_state = True
    needs_length_rates = True
    built_for_reference = True
    on_winches = True
    has_state = True

    def __init__(self, unstretched_lengths, axial_stiffness=1.45e6, damping=0.0,
                 reel_radius=0.1, reel_inertia=0.2):
        lengths = np.asarray(unstretched_lengths, dtype=float).reshape(-1)
        if lengths.size == 0 or not (np.all(np.isfinite(lengths)) and np.all(lengths > 0)):
            raise InputError(f"unstretched_lengths = {unstretched_lengths!r}: must be positive "
                             "numbers (m), one per cable")
        self.unstretched_lengths = lengths
        m = lengths.size
        self.axial_stiffness = positive_number(axial_stiffness, "axial_stiffness", "N")
        self.damping = vector(damping, "damping", m, "N·s/m", minimum=0.0)
        self.reel_radius = positive_number(reel_radius, "reel_radius", "m")
        self.reel_inertia = positive_number(reel_inertia, "reel_inertia", "kg·m²")

    @classmethod
    def from_scenario(cls, scenario, reference_position):
        """Unstretched lengths at reel angle 0: the straight-line lengths with the end-effector
        at `reference_position`; the rope and reels of `plant.cable` (`winch_parameters`)."""
        lengths, EA, damping, reel_radius, reel_inertia = cls.winch_parameters(
            scenario, reference_position)
        return cls(lengths, EA, damping, reel_radius, reel_inertia)

    @staticmethod
    def winch_parameters(scenario, reference_position):
        """(ℓ0_k, EA, c_k, r, J_r) of a scenario's winch cables: the straight-line lengths with
        the end-effector at `reference_position` (the reels' zero), the rope's EA, the dashpots
        c_k = 2 ζ_c √(m EA / ℓ_k) (`cable_damping`), the reels' radius and inertia."""
        config, rope = scenario.plant, scenario.plant.cable
        lengths = scenario.geometry.cable_lengths(np.asarray(reference_position, dtype=float))
        EA = rope.axial_stiffness()
        return (lengths, EA, cable_damping(EA, lengths, config.mass, rope.damping_ratio),
                config.reel_radius, rope.reel_inertia)

    def check(self, num_cables: int) -> None:
        if self.unstretched_lengths.size != num_cables:
            raise InputError(f"unstretched_lengths = {self.unstretched_lengths.tolist()}: must "
                             f"be {num_cables} positive numbers (m), one per cable")

    def _split(self, cable_state):
        m = self.unstretched_lengths.size
        return cable_state[:m], cable_state[m:]

    def tensions(self, lengths, length_rates, cable_state, command):
        angles, rates = self._split(cable_state)
        r = self.reel_radius
        free = self.unstretched_lengths - r * angles
        return elastic_tensions(lengths - free, length_rates + r * rates, free,
                                self.axial_stiffness, self.damping)

    def state_derivatives(self, cable_state, tensions, command):
        _, rates = self._split(cable_state)
        return np.concatenate([rates, (command - self.reel_radius * tensions)
                               / self.reel_inertia])

    def rest_state(self, lengths, tensions) -> np.ndarray:
        """θ that gives `tensions` (all ≥ 0) at rest with straight lengths L_k:
        ℓ_k = L_k EA / (EA + T_k), θ_k = (ℓ0_k − ℓ_k) / r; θ̇ = 0."""
        tensions = np.asarray(tensions, dtype=float)
        m = self.unstretched_lengths.size
        if tensions.shape != (m,) or np.any(tensions < 0.0):
            raise InputError(f"tensions = {tensions.tolist()}: must be {m} numbers ≥ 0 (N)")
        EA = self.axial_stiffness
        free = np.asarray(lengths, dtype=float) * EA / (EA + tensions)
        return np.concatenate([(self.unstretched_lengths - free) / self.reel_radius,
                               np.zeros(m)])


@register_cable_model("catenary")
class CatenaryWinchCable(ElasticWinchCable):
    """An elastic catenary with weight (`ElasticCatenary`, Irvine 1981) wound on a reel driven by
    its motor torque τ_k, quasi-statically: the cable takes its static shape at every instant.

        unstretched free length   ℓ_k = ℓ0_k − r θ_k                (θ_k > 0 winds cable in)
        catenary                  force_on_start F_A,k, T_A,k = |F_A,k|, tension_at_end T_B,k
                                  (attachment, pulley, ℓ_k)
        dashpot                   d_k = c_k (L̇_k + r θ̇_k)
        force on the end-effector F_k = (T_A,k + d_k)⁺ F_A,k / T_A,k
        reel                      J_r θ̈_k = τ_k − r (T_B,k + d_k)⁺

    with (x)⁺ = max(x, 0) (`sagging_end_forces`). The damping is a Kelvin–Voigt dashpot (in
    parallel with the rope's elasticity) on the cable's stretch rate L̇_k + r θ̇_k (the chord's
    rate less the paid-out length's), lumped at the two ends: it adds d_k to the tension at each
    end, along the cable's tangent there (so w → 0 gives `ElasticWinchCable`'s d_k L̂_k). It
    neglects how the strain rate and the damping force vary along the sagging arc, and it
    damps no change of shape at constant chord (the sag's and the transverse swing's). A cable
    never pushes: an end whose damped tension would be ≤ 0 is slack (0 N) while the catenary
    keeps its static shape. It neglects the cable's inertia and so its transverse and axial
    waves (`c4drake.model.lumped_mass` is the dynamic reference), bending stiffness, aerodynamic drag
    and the pulley's geometry. Parameters as `ElasticWinchCable`, plus `weight_per_length` w
    (N per unstretched metre). The last solution warm-starts the next solve (it changes Newton's
    iterations, not the converged answer, to 1e-13 relative) through its span Jacobian's
    first-order prediction; a warm start that fails falls back to the cold start. On floats the
    compiled kernel (`catenary_kernels.warm_solve`) keeps the last catenaries in `kernel_memory`
    and returns them unsolved when the end points and lengths repeat exactly.
    """

    force_vectors = True
    needs_length_rates = True
    sags = True
    straight_twin = "elastic"

    def __init__(self, unstretched_lengths, weight_per_length=2.45, axial_stiffness=1.45e6,
                 damping=0.0, reel_radius=0.1, reel_inertia=0.2):
        super().__init__(unstretched_lengths, axial_stiffness, damping, reel_radius,
                         reel_inertia)
        self.rope = ElasticCatenary(weight_per_length, self.axial_stiffness)
        self._guess = None
        m = self.unstretched_lengths.size
        #: The compiled solves' memory (`catenary_kernels.warm_solve`): last solution and
        #: scratch, its vectors, its inputs.
        self.kernel_memory = (np.zeros((2 * catenary_kernels.NUM_ROWS, m)),
                              np.zeros((3, m, 3)), np.zeros(2 + 7 * m))

    @property
    def weight_per_length(self) -> float:
        return self.rope.weight_per_length

    @classmethod
    def from_scenario(cls, scenario, reference_position):
        """As `ElasticWinchCable.from_scenario`, with the rope's weight (`plant.cable`)."""
        lengths, EA, damping, reel_radius, reel_inertia = cls.winch_parameters(
            scenario, reference_position)
        return cls(lengths, scenario.plant.cable.weight(), EA, damping, reel_radius,
                   reel_inertia)

    def solve(self, attachments, anchors, free_lengths) -> CatenarySolution:
        """The catenaries of the cables with free lengths ℓ_k, warm-started."""
        if JIT and attachments.dtype == float and free_lengths.dtype == float:
            work, vectors, cache = self.kernel_memory
            status = catenary_kernels.warm_solve(
                np.ascontiguousarray(attachments), np.ascontiguousarray(anchors, dtype=float),
                np.ascontiguousarray(free_lengths), self.rope.weight_per_length,
                self.rope.compliance, work, vectors, cache)
            if status == catenary_kernels.OK:
                return CatenarySolution._from_kernel(
                    attachments, anchors, free_lengths, self.rope.weight_per_length,
                    self.rope.compliance, work[:catenary_kernels.NUM_ROWS].copy(),
                    vectors.copy())
        guess = self._guess
        try:
            solution = self.rope.solve(attachments, anchors, free_lengths, guess)
        except CatenaryError:
            if guess is None:
                raise
            solution = self.rope.solve(attachments, anchors, free_lengths)
        self._guess = solution
        return solution

    def forces(self, attachments, anchors, unit, lengths, length_rates, cable_state, command):
        angles, rates = self._split(cable_state)
        r = self.reel_radius
        solution = self.solve(attachments, anchors, self.unstretched_lengths - r * angles)
        dashpot = self.damping * (length_rates + r * rates)
        return sagging_end_forces(solution.force_on_start, solution.tension_at_start,
                                  solution.tension_at_end, dashpot)

    def tensions(self, lengths, length_rates, cable_state, command):
        raise NotImplementedError("a catenary cable gives force vectors (`forces`)")

    def rest_state_between(self, attachments, anchors, tensions) -> np.ndarray:
        """θ that gives the winches `tensions` (all > 0, N) at rest with the end-effector's
        attachment points `attachments` (the taut branch of `ElasticCatenary.unstretched_length`);
        θ̇ = 0."""
        tensions = np.asarray(tensions, dtype=float)
        m = self.unstretched_lengths.size
        if tensions.shape != (m,) or not np.all(tensions > 0.0):
            raise InputError(f"tensions = {tensions.tolist()}: must be {m} numbers > 0 (N)")
        free = self.rope.unstretched_length(attachments, anchors, tensions, at="end")
        return self.state_for_lengths(free)

    def state_for_lengths(self, free_lengths) -> np.ndarray:
        """The cable state at rest with free lengths ℓ_k: θ_k = (ℓ0_k − ℓ_k) / r, θ̇ = 0."""
        free = np.asarray(free_lengths, dtype=float)
        return np.concatenate([(self.unstretched_lengths - free) / self.reel_radius,
                               np.zeros_like(free)])

    def rest_state(self, lengths, tensions) -> np.ndarray:
        raise NotImplementedError("a catenary cable's rest state needs the end points "
                                  "(`rest_state_between`)")


@register_cable_model("lumped_mass")
class LumpedMassCable(CableModel):
    """The cables of a `LumpedMassPlant`: `unstretched_lengths` ℓ0_k (m) at reel angle 0,
    `num_segments` N, `weight_per_length` w (N per unstretched m), `axial_stiffness` EA (N),
    `damping` c_k of the massless cable (N·s/m, 1 or m values; each segment gets N c_k),
    `reel_radius` r (m), `reel_inertia` J_r (kg·m²). The chains' dynamics are
    `c4drake.model.lumped_mass`; they drive their own plant
    (`c4drake.systems.lumped_mass_plant.LumpedMassPlant`), not `CablePlant`."""

    state_names = ("reel_angle", "reel_rate")
    state_port = "reel_state"
    command_port = "actuator_torques"
    built_for_reference = True
    sags = True
    has_state = True

    def __init__(self, unstretched_lengths, num_segments=10, weight_per_length=2.45,
                 axial_stiffness=2.92e6, damping=0.0, reel_radius=0.1, reel_inertia=0.2):
        lengths = np.asarray(unstretched_lengths, dtype=float).reshape(-1)
        if lengths.size == 0 or not (np.all(np.isfinite(lengths)) and np.all(lengths > 0)):
            raise InputError(f"unstretched_lengths = {unstretched_lengths!r}: must be positive "
                             "numbers (m), one per cable")
        if not isinstance(num_segments, (int, np.integer)) or isinstance(num_segments, bool) \
                or num_segments < 2:
            raise InputError(f"num_segments = {num_segments!r}: must be an integer ≥ 2")
        self.unstretched_lengths = lengths
        self.num_segments = int(num_segments)
        self.weight_per_length = positive_number(weight_per_length, "weight_per_length", "N/m")
        self.axial_stiffness = positive_number(axial_stiffness, "axial_stiffness", "N")
        self.damping = vector(damping, "damping", lengths.size, "N·s/m", minimum=0.0)
        self.reel_radius = positive_number(reel_radius, "reel_radius", "m")
        self.reel_inertia = positive_number(reel_inertia, "reel_inertia", "kg·m²")

    @classmethod
    def like(cls, lengths, num_segments, weight_per_length, axial_stiffness, mass,
             damping_ratio=0.02, reel_radius=0.1, reel_inertia=0.2):
        """Cables whose dashpots are the elastic plant's (`cable_damping`, ratio ζ_c with the
        end-effector mass `mass`)."""
        return cls(lengths, num_segments, weight_per_length, axial_stiffness,
                   cable_damping(axial_stiffness, lengths, mass, damping_ratio), reel_radius,
                   reel_inertia)

    @property
    def num_nodes(self) -> int:
        return self.num_segments - 1

    def num_states(self, num_cables: int) -> int:
        return 2 * num_cables + 6 * num_cables * self.num_nodes

    @classmethod
    def from_scenario(cls, scenario, reference_position, num_segments=None):
        """Unstretched lengths at reel angle 0: the straight-line lengths with the end-effector
        at `reference_position`; the rope and reels of `plant.cable`; `num_segments` (default
        `plant.num_segments`)."""
        config, rope = scenario.plant, scenario.plant.cable
        lengths = scenario.geometry.cable_lengths(np.asarray(reference_position, dtype=float))
        return cls.like(lengths, config.num_segments if num_segments is None else num_segments,
                        rope.weight(), rope.axial_stiffness(), config.mass,
                        rope.damping_ratio, config.reel_radius, rope.reel_inertia)

    def check(self, num_cables: int) -> None:
        raise InputError("lumped-mass cables drive their own plant (LumpedMassPlant), not "
                         "CablePlant")
