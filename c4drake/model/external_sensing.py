"""External measurements of the end-effector, as pure functions: a total station or a laser
tracker (a spherical instrument: a distance and two angles to a target on the end-effector), an
IMU on the platform, their noise, biases, latency and dropouts, and the line of sight, blocked by
a cable or by the printed part (the systems: `c4drake.systems.total_station`, `laser_tracker`,
`imu`).

Spherical instrument at S sighting the target x (`spherical_measurement`), Δ = x − S:
    d = |Δ|,   Hz = atan2(Δ_y, Δ_x),   V = atan2(√(Δ_x² + Δ_y²), Δ_z)
(the slope distance, the horizontal direction counter-clockwise from the frame's +x — a
surveyor's instrument counts clockwise from its own zero; the frame's is taken here — and the
zenith angle, 0 straight up); x = S + d (sin V cos Hz, sin V sin Hz, cos V) inverts it
(`spherical_point`). Noise per reading, Gaussian, independent (`instrument_std`): σ_d = a + b d
(a range noise a, a ppm figure b), σ_V = σ_θ + e_T / d and σ_Hz = σ_θ + e_T / (d sin V), with
σ_θ the angle noise and e_T a transverse noise (m, across the beam; a laser tracker's
figure). A constant bias per channel; the 360° prism's error (`prism_error_offset`).

IMU at P, its axes the end-effector's (`imu_measurement`): the specific force f = Rᵀ (a − g)
and the angular rate Rᵀ ω, with a the average acceleration over the sample from the velocity's
samples, (v_k − v_{k−1}) / Δt — what an IMU's delta-velocity output gives — and ω at the
sample. Each axis reads f + b + n: white noise n of standard deviation N / √Δt for a noise
density N (the discretisation of the Kalibr IMU noise model, ethz-asl/kalibr wiki "IMU Noise
Model"), and a bias b = b₀ + β, with β a first-order Gauss–Markov process of standard
deviation σ_b (the data sheet's in-run bias stability) and correlation time τ,
β_{k+1} = φ β_k + σ_b √(1 − φ²) w_k, φ = exp(−Δt / τ) (`gauss_markov_step`).

Line of sight (`Occluders`): the straight segment from the instrument to the target is blocked
where it passes within `cable_clearance` of a cable (the straight chord from its attachment point
to its pulley: `c4drake.model.interference.segment_distance`) or within `box_clearance` of a box
of the part (`segment_box_distance`, exact).

Neglected: refraction and the atmosphere's scale on the distance (a ppm figure absorbs a
calibrated part), the instruments' own systematic errors beyond a constant bias, a sagging
cable's curve (its chord is tested: the catenary hangs up to ≈ w L² / 8 H below it, 0.1–0.3 m
for 40 m of 8 mm steel at 1–3 kN, so a ray passing just under a chord may in truth be blocked),
the towers and the frame's members as occluders, and the IMU's lever arm (it sits at P: off P,
ω × (ω × r) + α × r would add to f).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.autodiffutils import ExtractValue

from c4drake.errors import InputError
from c4drake.model import sight_kernels
from c4drake.model.interference import segment_distance
from c4drake.model.jit import ENABLED as JIT
from c4drake.model.rigid_body import rotation_matrix, rotation_rows
from c4drake.model.sensing import sample_noise
from c4drake.model.wrench import gravity_vector

#: One arcsecond (rad).
ARCSECOND = math.pi / (180.0 * 3600.0)
#: The six facets of a 360° prism repeat its error every 60° of the sight's azimuth.
PRISM_FACETS = 6


def _values(x) -> np.ndarray:
    x = np.asarray(x)
    return x if x.dtype != object else ExtractValue(x).reshape(x.shape)


def spherical_measurement(station, target) -> np.ndarray:
    """[d, Hz, V] of `target` (..., 3) seen from `station` (3,) (module docstring); float or
    AutoDiffXd."""
    delta = np.asarray(target) - np.asarray(station, dtype=float)
    if delta.shape == (3,) and delta.dtype == float:          # one point: the same, in math
        x, y, z = delta.tolist()
        return np.array([math.sqrt(x * x + y * y + z * z), math.atan2(y, x),
                         math.atan2(math.sqrt(x * x + y * y), z)])
    x, y, z = delta[..., 0], delta[..., 1], delta[..., 2]
    horizontal = np.sqrt(x * x + y * y)
    return np.stack([np.sqrt(x * x + y * y + z * z), np.arctan2(y, x),
                     np.arctan2(horizontal, z)], axis=-1)


def spherical_point(station, measurement) -> np.ndarray:
    """The point x = S + d (sin V cos Hz, sin V sin Hz, cos V) of a measurement [d, Hz, V]
    (..., 3) from `station` S."""
    m = np.asarray(measurement, dtype=float)
    d, hz, v = m[..., 0], m[..., 1], m[..., 2]
    return np.asarray(station, dtype=float) + d[..., None] * np.stack(
        [np.sin(v) * np.cos(hz), np.sin(v) * np.sin(hz), np.cos(v)], axis=-1)


def instrument_std(distance, zenith, range_noise, range_ppm, angle_noise,
                   transverse_noise=0.0) -> np.ndarray:
    """[σ_d, σ_Hz, σ_V] at slope distance `distance` (m) and zenith angle `zenith` (rad):
    σ_d = `range_noise` + `range_ppm` d (m; the ppm figure as a fraction, 1.5e-6 for 1.5 ppm),
    σ_V = `angle_noise` + `transverse_noise` / d, σ_Hz = `angle_noise` + `transverse_noise` /
    (d sin V) (rad; `transverse_noise` in m, across the beam)."""
    d = float(distance)
    across = d * max(abs(math.sin(float(zenith))), 1e-9)
    return np.array([range_noise + range_ppm * d, angle_noise + transverse_noise / across,
                     angle_noise + transverse_noise / d])


def prism_error_offset(station, target, yaw, magnitude) -> np.ndarray:
    """Where a 360° prism at `target` appears to be, minus where it is (m, (3,)), sighted from
    `station` with the end-effector at heading `yaw` (rad): `magnitude` (m) horizontally,
    (cos 6ψ) along the sight and (sin 6ψ) across it, ψ the sight's azimuth in the prism's
    frame (the prism turns with the end-effector). The magnitude is Leica's centring accuracy of
    its 360° prisms (2.0 mm GRZ122, 5.0 mm GRZ4; Leica iCON/Nova user manuals, "Type and
    centring accuracy of the prism"); the errors' dependence on the angle of incidence, up to
    several millimetres, is Lackner & Lienhart's (JISDM 2016, "Impact of prism type and prism
    orientation on the accuracy of automated total station measurements") and Tombrink,
    Klingbeil & Kuhlmann's (J. Appl. Geodesy 2025, "Using robotic total station networks for
    360° prism deviation reduction"); the cosine of 6ψ, the six facets' period, is a stylised
    form (an assumption)."""
    if magnitude == 0.0:
        return np.zeros(3)
    sight = _values(target) - np.asarray(station, dtype=float)
    horizontal = math.hypot(float(sight[0]), float(sight[1]))
    if horizontal == 0.0:
        return np.zeros(3)
    along = np.array([sight[0] / horizontal, sight[1] / horizontal, 0.0])
    across = np.array([-along[1], along[0], 0.0])
    psi = math.atan2(-along[1], -along[0]) - float(yaw)
    return magnitude * (math.cos(PRISM_FACETS * psi) * along
                        + math.sin(PRISM_FACETS * psi) * across)


def dropped(seed: int, index: int, probability: float) -> bool:
    """Whether reading `index` of an instrument seeded `seed` is lost at random (probability
    `probability`): a pure function of (seed, index), a stream apart from the noise's."""
    if probability <= 0.0:
        return False
    return bool(np.random.default_rng((int(seed), int(index), 1)).random() < probability)


def white_noise_std(density, period) -> float:
    """σ = N / √Δt of a sampled white noise of density N (per √Hz) read every Δt s."""
    return float(density) / math.sqrt(float(period))


def gauss_markov_step(bias, sigma, tau, period, unit_normal) -> np.ndarray:
    """β_{k+1} = φ β_k + σ_b √(1 − φ²) w, φ = exp(−Δt / τ): the next sample of a first-order
    Gauss–Markov bias of standard deviation `sigma` and correlation time `tau` (s), for the
    standard normal draws `unit_normal`; stationary when β₀ has standard deviation σ_b."""
    phi = math.exp(-float(period) / float(tau))
    return phi * np.asarray(bias, dtype=float) + np.asarray(sigma, dtype=float) * math.sqrt(
        1.0 - phi * phi) * np.asarray(unit_normal, dtype=float)


def imu_measurement(rpy, previous_velocity, velocity, omega, period, g=None):
    """(f, ω_E), each (3,): the specific force Rᵀ ((v − v_prev) / Δt − g) and the angular rate
    Rᵀ ω in the end-effector's axes, R of the roll-pitch-yaw `rpy`, g the gravity vector
    (default (0, 0, −9.81) m/s²); float or AutoDiffXd."""
    R = rotation_matrix(rpy)
    gravity = gravity_vector() if g is None else np.asarray(g, dtype=float)
    a = (np.asarray(velocity) - np.asarray(previous_velocity)) / float(period)
    return R.T @ (a - gravity), R.T @ np.asarray(omega)


def _box_frame(points, centres, axes):
    """Points (..., 3) in the frames of boxes (B, ...): along, across, up."""
    d = points - centres
    ex, ey = axes[..., 0], axes[..., 1]
    return np.stack([d[..., 0] * ex + d[..., 1] * ey, -d[..., 0] * ey + d[..., 1] * ex,
                     d[..., 2]], axis=-1)


def segment_box_distance(p0, p1, centres, axes, half) -> np.ndarray:
    """The least distance (m) from the segment p0–p1 to each of B boxes (0 where it enters one):
    `centres` (B, 3), `axes` (B, 2) the unit horizontal direction of each box's first axis,
    `half` (B, 3) its half extents (along, across, up: `c4drake.printing.planning.Boxes`).

    In the box's frame the squared distance along q(t) = q₀ + t δ is Σ_i max(|q_i| − h_i, 0)²,
    a quadratic in t between the parameters where some q_i crosses ±h_i: its least value on each
    of those pieces, in closed form, and the least of those (exact, no search)."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    if len(centres) == 0:
        return np.zeros(0)
    axes = np.asarray(axes, dtype=float).reshape(-1, 2)
    h = np.asarray(half, dtype=float).reshape(-1, 3)
    q0 = _box_frame(np.asarray(p0, dtype=float), centres, axes)
    dq = _box_frame(np.asarray(p1, dtype=float), centres, axes) - q0
    moving = dq != 0.0
    step = np.where(moving, dq, 1.0)
    crossings = np.concatenate([np.where(moving, (h - q0) / step, 0.0),
                                np.where(moving, (-h - q0) / step, 0.0)], axis=1)
    t = np.sort(np.concatenate([np.zeros((len(h), 1)), np.ones((len(h), 1)),
                                np.clip(crossings, 0.0, 1.0)], axis=1), axis=1)
    lo, hi = t[:, :-1], t[:, 1:]
    mid = 0.5 * (lo + hi)
    q_mid = q0[:, None, :] + mid[..., None] * dq[:, None, :]
    side = np.where(q_mid > h[:, None, :], 1.0, np.where(q_mid < -h[:, None, :], -1.0, 0.0))
    # on a piece, axis i outside contributes (q0_i − side h_i + t δ_i)²
    offset = q0[:, None, :] - side * h[:, None, :]
    active = side != 0.0
    A = (active * dq[:, None, :] ** 2).sum(axis=-1)
    B = 2.0 * (active * dq[:, None, :] * offset).sum(axis=-1)
    best = np.where(A > 0.0, -B / np.where(A > 0.0, 2.0 * A, 1.0), lo)
    best = np.clip(best, lo, hi)
    q = q0[:, None, :] + best[..., None] * dq[:, None, :]
    outside = np.maximum(np.abs(q) - h[:, None, :], 0.0)
    return np.sqrt((outside * outside).sum(axis=-1).min(axis=1))


@dataclasses.dataclass(frozen=True)
class Occluders:
    """What can block a line of sight: the cables from the attachment points P + R b_k
    (`body_points` (m, 3)) to the pulleys `anchors` (m, 3), within `cable_clearance` (m: the
    cable's radius and the beam's half-width), and the part's boxes (`box_centres` (B, 3),
    `box_axes` (B, 2), `box_half` (B, 3); none by default) within `box_clearance` (m)."""

    anchors: np.ndarray
    body_points: np.ndarray
    cable_clearance: float
    box_centres: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    box_axes: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    box_half: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    box_clearance: float = 0.0

    @classmethod
    def of(cls, geometry, cable_clearance, boxes=None, box_clearance=0.0) -> "Occluders":
        """The cables of `geometry` and the part `boxes` (anything with `centres`, `axes`,
        `half`, e.g. a print plan's `Boxes`; None: no part)."""
        if not (cable_clearance >= 0.0 and box_clearance >= 0.0):
            raise InputError(f"clearances = {cable_clearance!r}, {box_clearance!r}: must be "
                             "≥ 0 (m)")
        anchors = np.array(geometry.anchor_points(), dtype=float)
        body = np.array(geometry.body_points(), dtype=float)
        if boxes is None or len(boxes.centres) == 0:
            return cls(anchors, body, float(cable_clearance), box_clearance=float(box_clearance))
        return cls(anchors, body, float(cable_clearance),
                   np.array(boxes.centres, dtype=float).reshape(-1, 3),
                   np.array(boxes.axes, dtype=float).reshape(-1, 2),
                   np.array(boxes.half, dtype=float).reshape(-1, 3), float(box_clearance))

    def cable_distances(self, start, end, position, R) -> np.ndarray:
        """The distance (m) from the segment start–end to each cable, (m,) (the compiled
        `sight_kernels.cable_distances` when `jit.ENABLED`)."""
        attachments = np.asarray(position, dtype=float) + self.body_points @ np.asarray(R).T
        start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
        if JIT:
            out = np.empty(len(self.anchors))
            sight_kernels.cable_distances(start, end, attachments, self.anchors, out)
            return out
        return segment_distance(start, end, attachments, self.anchors)[0]

    def blocked(self, start, end, position, R) -> bool:
        """Whether the segment start–end passes within its clearance of a cable (at the
        end-effector pose (`position`, R)) or of a box of the part."""
        if self.cable_distances(start, end, position, R).min() < self.cable_clearance:
            return True
        return bool(len(self.box_centres)) and bool(np.any(segment_box_distance(
            start, end, self.box_centres, self.box_axes, self.box_half) < self.box_clearance))


@dataclasses.dataclass(frozen=True)
class SphericalInstrument:
    """A total station or a laser tracker at `station` (3,) sighting a target at `offset` (3,,
    end-effector frame) from P: its noise (`instrument_std`'s `range_noise`, `range_ppm`,
    `angle_noise`, `transverse_noise`), constant `bias` [d, Hz, V] (m, rad, rad), the 360°
    prism's `prism_error` (m; 0 for a reflector without one), the chance `dropout` that a
    reading is lost, the `occluders` of its line of sight (None: never blocked) and its `seed`."""

    station: np.ndarray
    offset: np.ndarray
    range_noise: float
    range_ppm: float
    angle_noise: float
    transverse_noise: float = 0.0
    bias: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    prism_error: float = 0.0
    dropout: float = 0.0
    occluders: Occluders = None
    seed: int = 0

    def reading(self, ee_state, index: int):
        """(measurement [d, Hz, V] (3,), valid) of reading `index` with the end-effector at
        `ee_state` (12; float or AutoDiffXd: the noise and the validity from its values)."""
        x = np.asarray(ee_state)
        values = _values(x)
        R = (np.array(rotation_rows(*values[3:6].tolist())).reshape(3, 3) if x.dtype != object
             else rotation_matrix(x[3:6]))
        target = x[:3] + R @ self.offset
        target_values = _values(target)
        apparent = target + prism_error_offset(self.station, target_values, values[5],
                                               self.prism_error)
        measured = spherical_measurement(self.station, apparent)
        d, _, v = _values(measured)
        std = instrument_std(d, v, self.range_noise, self.range_ppm, self.angle_noise,
                             self.transverse_noise)
        measured = measured + self.bias + sample_noise(self.seed, index, std, 3)
        valid = not dropped(self.seed, index, self.dropout) and not (
            self.occluders is not None and self.occluders.blocked(
                self.station, target_values, values[:3], _values(R)))
        return measured, valid


def latency_split(period, latency) -> tuple[int, float]:
    """(d, r) with `latency` L = d Δt + r, 0 ≤ r < Δt, for readings every `period` Δt: a reading
    taken at k Δt is delivered at k Δt + L, on the delivery clock of offset r (a remainder
    within 1e-9 Δt of 0 or Δt counts as 0: a latency of whole samples)."""
    T, L = float(period), float(latency)
    if not (T > 0.0 and L >= 0.0 and math.isfinite(T) and math.isfinite(L)):
        raise InputError(f"period = {period!r}, latency = {latency!r}: must be > 0 and ≥ 0 (s)")
    d = math.floor(L / T + 1e-9)
    r = L - d * T
    return d, (0.0 if abs(r) <= 1e-9 * T else r)


@dataclasses.dataclass(frozen=True)
class ImuSensor:
    """An IMU at P (module docstring), read every `period` s: noise densities
    `accelerometer_density` (m/s²/√Hz) and `gyro_density` (rad/s/√Hz), constant biases
    `accelerometer_bias` (m/s², 3) and `gyro_bias` (rad/s, 3), in-run bias stabilities
    `accelerometer_stability` (m/s²) and `gyro_stability` (rad/s) as Gauss–Markov biases of
    correlation time `bias_time` (s), the chance `dropout` that a reading is lost, its `seed`."""

    period: float
    accelerometer_density: float
    gyro_density: float
    accelerometer_bias: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    gyro_bias: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    accelerometer_stability: float = 0.0
    gyro_stability: float = 0.0
    bias_time: float = 100.0
    dropout: float = 0.0
    seed: int = 0

    #: The memory between readings: the last velocity (3), the Gauss–Markov biases (6) and
    #: whether there was a reading before (1).
    MEMORY = 10

    def reading(self, ee_state, index: int, memory):
        """([f, ω_E] (6,), valid, memory after) of reading `index` (`imu_measurement` plus
        biases and noise), `memory` (`MEMORY` values) before it: the first reading takes the
        platform at rest (v_prev = v) and draws the biases from their stationary law."""
        x = np.asarray(ee_state)
        memory = np.asarray(memory)
        first = _values(memory[9]) == 0.0
        previous = x[6:9] if first else memory[0:3]
        f, omega = imu_measurement(x[3:6], previous, x[6:9], x[9:12], self.period)
        stability = np.r_[np.full(3, self.accelerometer_stability),
                          np.full(3, self.gyro_stability)]
        unit = (np.zeros(6) if not stability.any() else
                np.random.default_rng((int(self.seed), int(index), 2)).standard_normal(6))
        beta = (stability * unit if first else
                gauss_markov_step(_values(memory[3:9]), stability, self.bias_time, self.period,
                                  unit))
        white = sample_noise(self.seed, index, np.r_[
            np.full(3, white_noise_std(self.accelerometer_density, self.period)),
            np.full(3, white_noise_std(self.gyro_density, self.period))], 6)
        bias = np.r_[self.accelerometer_bias, self.gyro_bias] + beta
        values = np.concatenate([f, omega]) + bias + white
        return (values, not dropped(self.seed, index, self.dropout),
                np.concatenate([x[6:9], beta, [1.0]]))
