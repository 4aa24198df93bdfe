"""What a real C4 measures, as pure functions: winch encoders (quantised cable lengths), sensor
noise, and the state observer that turns the encoders' forward kinematics into a full state.

Encoders: a winch of reel radius r with N counts per turn resolves Δ = 2π r / N of cable; counting
from the home pose (lengths ℓ_h, where the count is zero), it reads ℓ̃_k = ℓ_h,k + Δ round((ℓ_k −
ℓ_h,k) / Δ), an error of at most Δ / 2 per cable.

Observer, per coordinate q of the pose (P and roll-pitch-yaw θ), with y the forward kinematics of
the encoder readings and a the acceleration the controller's model gives for the commanded wrench:
    q̂' = q̂_v + l₁ (y − q̂),   q̂_v' = a + l₂ (y − q̂),   l₁ = 2 ζ_f ω_f,  l₂ = ω_f².
With the model exact its error obeys ë + l₁ ė + l₂ e = 0 whatever the control (the separation
principle): the closed loop's poles are the controller's and the observer's −ζ_f ω_f ± ω_f
√(ζ_f² − 1).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.autodiffutils import ExtractValue

from c4drake.validation import finite_number, positive_number


def encoder_resolution(reel_radius, counts_per_turn) -> float:
    """Δ = 2π r / N, the cable length of one encoder count (m)."""
    return (2.0 * math.pi * positive_number(reel_radius, "reel_radius", "m")
            / positive_number(counts_per_turn, "counts_per_turn", "counts"))


def encoder_counts(lengths, home_lengths, resolution) -> np.ndarray:
    """round((ℓ − ℓ_h) / Δ): the count of each winch (float; AutoDiffXd lengths use values)."""
    lengths = np.asarray(lengths)
    values = lengths if lengths.dtype != object else ExtractValue(lengths).reshape(lengths.shape)
    return np.round((values - home_lengths) / resolution)


def quantized_lengths(lengths, home_lengths, resolution):
    """ℓ̃ = ℓ_h + Δ round((ℓ − ℓ_h) / Δ), the lengths the encoders read. For AutoDiffXd lengths
    the value is quantised and the derivative kept (a quantiser's describing function near a
    count is 1; its true derivative, 0 between counts, would cut the loop in a linearisation)."""
    lengths = np.asarray(lengths)
    read = home_lengths + resolution * encoder_counts(lengths, home_lengths, resolution)
    if lengths.dtype != object:
        return read
    return lengths + (read - ExtractValue(lengths).reshape(lengths.shape))


def drum_readings(lengths, zero_lengths, home_lengths, resolution, scales, offsets):
    """What encoders on drums of the true radii s_k r read when homed on the true robot: the
    drum has turned by (ℓ − ℓ_0) / (s r) from where its count is zero, at the true lengths
    `zero_lengths` ℓ_0, and the controller takes r per radian from the model's home
    `home_lengths` ℓ_h, with the homing's error `offsets` o (m):
    ℓ̃ = ℓ_h + o + Δ round((ℓ − ℓ_0) / (s Δ)). With s = 1, o = 0 and ℓ_0 = ℓ_h it is
    `quantized_lengths`. For AutoDiffXd lengths the value is quantised and the derivative 1/s
    kept (as `quantized_lengths`)."""
    lengths = np.asarray(lengths)
    drum = (lengths - zero_lengths) / scales
    values = drum if lengths.dtype != object else ExtractValue(drum).reshape(drum.shape)
    counted = resolution * np.round(values / resolution)
    if lengths.dtype != object:
        return home_lengths + offsets + counted
    return home_lengths + offsets + drum + (counted - values)


def sample_noise(seed: int, index: int, std, size: int) -> np.ndarray:
    """Zero-mean Gaussian noise of standard deviation `std` (1 or `size` values) for sample
    `index` of a sensor seeded `seed`: a pure function of (seed, index), so a run repeats
    exactly and a Context carries no generator."""
    std = np.broadcast_to(np.asarray(std, dtype=float), (size,))
    if not std.any():
        return np.zeros(size)
    return std * np.random.default_rng((int(seed), int(index))).standard_normal(size)


def observer_gains(bandwidth, damping) -> tuple[float, float]:
    """(l₁, l₂) = (2 ζ_f ω_f, ω_f²) of the observer (module docstring)."""
    omega = finite_number(bandwidth, "estimator.bandwidth", "rad/s", 0.0, strict=True)
    zeta = finite_number(damping, "estimator.damping", "1", 0.0, strict=True)
    return 2.0 * zeta * omega, omega * omega


def observer_poles(bandwidth, damping) -> np.ndarray:
    """The two roots of s² + l₁ s + l₂ (each of the six coordinates has them)."""
    l1, l2 = observer_gains(bandwidth, damping)
    return np.roots([1.0, l1, l2]).astype(complex)


def observer_covariance(bandwidth, damping, measurement_density, acceleration_density=0.0):
    """The observer's steady-state error covariance per coordinate, 2 × 2 (position, rate):
    A P + P Aᵀ + r l lᵀ + q g gᵀ = 0 with A = [[−l₁, 1], [−l₂, 0]], l = (l₁, l₂), g = (0, 1), for
    white measurement noise of spectral density r (m² s; a sampled noise of variance σ² every
    Δt has r ≈ σ² Δt) and acceleration noise of density q (m² s⁻³), for e = q − q̂."""
    l1, l2 = observer_gains(bandwidth, damping)
    r, q = float(measurement_density), float(acceleration_density)
    M = np.array([[-2.0 * l1, 2.0, 0.0], [-l2, -l1, 1.0], [0.0, -2.0 * l2, 0.0]])
    c = -np.array([r * l1 * l1, r * l1 * l2, r * l2 * l2 + q])
    p11, p12, p22 = np.linalg.solve(M, c)
    return np.array([[p11, p12], [p12, p22]])
