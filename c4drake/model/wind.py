"""Wind on the robot: the mean speed's height profile, drag on the end-effector and on the cables,
and gusts from a turbulence spectrum (`WindConfig`, a scenario-style section).

- **Air.** ρ = 1.225 kg/m³, ISO 2533:1975's standard atmosphere at sea level (15 °C, 101 325 Pa);
  `standard_air_density` gives its troposphere at a site's altitude.
- **Mean speed** U(z) at height z from U_ref at `reference_height` z_ref: the power law
  U = U_ref (z / z_ref)^α (IEC 61400-1:2019 §6.3.1.2, normal wind profile, α = 0.2) or the
  logarithmic profile U = U_ref ln(z / z₀) / ln(z_ref / z₀) (EN 1991-1-4:2005 eq. 4.3–4.5,
  c_r(z) = k_r ln(z / z₀); z₀ = 0.05 m and z_min = 2 m for terrain category II, Table 4.1), or
  "uniform". Below z_min both profiles take U(z_min) (EN 1991-1-4 eq. 4.4). The direction is
  the one the wind blows *towards*, in degrees counter-clockwise from +x, the same at all heights
  (no veer).
- **Drag.** Quasi-steady, F = ½ ρ C_d A |v| v on the end-effector (v the air's velocity relative
  to it; its projected area A taken the same from every direction, its centre of pressure at P,
  so no moment). On a cable of diameter d, per metre, the cross-flow (independence) principle:
  only the velocity's component normal to the axis, v_n = v − (v·t̂) t̂, makes drag,
  q = ½ ρ C_d d |v_n| v_n (Hoerner, *Fluid-Dynamic Drag*, 1965, ch. 3; the axial skin friction,
  ~2 % of it, is neglected).
- **Gusts.** A point's velocity fluctuation (u along the mean wind, v across it, w vertical),
  each component a stationary Gaussian process with the Kaimal spectrum of IEC 61400-1:2019
  Annex C, f S_k(f) / σ_k² = 4 f L_k / U / (1 + 6 f L_k / U)^{5/3}, with σ₁ = I U (I the
  turbulence intensity), σ₂ = 0.8 σ₁, σ₃ = 0.5 σ₁ and L_k = 8.1, 2.7, 0.66 Λ₁, Λ₁ = 0.7 z up to
  60 m (42 m above; §6.3.1), the three components independent. Sampled by the spectral
  representation (Shinozuka & Deodatis, *Appl. Mech. Rev.* 44, 1991) with Gaussian Fourier
  coefficients and an inverse FFT: the series is periodic in its duration.

Neglected: the spatial coherence of gusts (one fluctuation for the whole robot, which makes the
gust on long cables conservative), the cables' and the end-effector's own motion in the cables'
drag (the plants give it), vortex shedding and galloping, the tower's wake, the dependence of C_d
on the Reynolds number (an 8 mm cable at 2–20 m/s has Re ≈ 10³–10⁴, C_d ≈ 1.0–1.2 for a circular
cylinder, more for a stranded rope).
"""

import dataclasses

import numpy as np

from c4drake.errors import InputError
from c4drake.validation import finite_number, one_of, positive_number

#: ISO 2533:1975, sea level: density (kg/m³), temperature (K), pressure (Pa), lapse rate (K/m).
STANDARD_AIR_DENSITY = 1.225
_T0, _P0, _LAPSE = 288.15, 101325.0, 0.0065
#: ISO 2533: g₀ (m/s²), molar mass of air (kg/mol), gas constant (J/(mol K)).
_G0, _MOLAR_MASS, _GAS_CONSTANT = 9.80665, 0.0289644, 8.31432
#: The mean-speed profiles.
PROFILES = ("power", "log", "uniform")
#: IEC 61400-1:2019 Annex C (Kaimal): σ_k / σ₁ and L_k / Λ₁ for u, v, w.
KAIMAL_SIGMA_RATIOS = np.array([1.0, 0.8, 0.5])
KAIMAL_SCALE_RATIOS = np.array([8.1, 2.7, 0.66])


def standard_air_density(altitude=0.0) -> np.ndarray:
    """ρ (kg/m³) of ISO 2533's troposphere at `altitude` (geopotential m above sea level,
    ≤ 11 km):
    T = T₀ − L h, p = p₀ (T / T₀)^{g₀ M / (R L)}, ρ = p M / (R T)."""
    h = np.asarray(altitude, dtype=float)
    T = _T0 - _LAPSE * h
    p = _P0 * (T / _T0) ** (_G0 * _MOLAR_MASS / (_GAS_CONSTANT * _LAPSE))
    return p * _MOLAR_MASS / (_GAS_CONSTANT * T)


def gust_length_scale(height) -> np.ndarray:
    """Λ₁ (m), IEC 61400-1:2019 §6.3.1: 0.7 z up to 60 m, 42 m above."""
    return np.minimum(0.7 * np.asarray(height, dtype=float), 42.0)


@dataclasses.dataclass
class WindConfig:
    """Steady wind with gusts (module docstring): `mean_speed` U_ref (m/s, the 10-minute mean at
    `reference_height`, m), `direction` (deg, counter-clockwise from +x, where the wind blows
    to), the `profile` ("power" with `power_exponent` α, "log" with `roughness_length` z₀ (m),
    or "uniform"), `minimum_height` z_min (m), `turbulence_intensity` I = σ₁ / U,
    `air_density` ρ (kg/m³), the end-effector's `ee_drag_coefficient` and projected `ee_area`
    (m²), the cables' `cable_drag_coefficient` and `cable_diameter` (m), and the gusts' `seed`
    and `gust_time_step` Δt (s, the series' sampling: it resolves the spectrum up to 1/(2 Δt)).
    Defaults: no wind (`mean_speed` 0: nothing is added to a plant or a study); IEC 61400-1's
    α = 0.2, EN 1991-1-4's category II (z₀ = 0.05 m, z_min = 2 m), I = 0.15 (between IEC
    61400-1's classes B and A at 15 m/s), C_d = 1.2 for the 1 m cube's face (Hoerner 1965: 1.05
    for a cube face-on, more with its edges and nozzle) and for the 8 mm rope (a circular
    cylinder below the drag crisis, Re < 2·10⁵); Δt = 0.1 s (Nyquist 5 Hz: 3.7 % of the Kaimal
    u variance at 12 m/s and 10 m lies above it, `gust_bins` puts it back into the band)."""

    mean_speed: float = 0.0
    direction: float = 0.0
    reference_height: float = 10.0
    profile: str = "power"
    power_exponent: float = 0.2
    roughness_length: float = 0.05
    minimum_height: float = 2.0
    turbulence_intensity: float = 0.15
    air_density: float = STANDARD_AIR_DENSITY
    ee_drag_coefficient: float = 1.2
    ee_area: float = 1.0
    cable_drag_coefficient: float = 1.2
    cable_diameter: float = 0.008
    seed: int = 0
    gust_time_step: float = 0.1

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """InputError naming the first field out of range."""
        finite_number(self.mean_speed, "wind.mean_speed", "m/s", 0.0)
        finite_number(self.direction, "wind.direction", "deg")
        positive_number(self.reference_height, "wind.reference_height", "m")
        one_of(self.profile, "wind.profile", PROFILES)
        finite_number(self.power_exponent, "wind.power_exponent", "1", 0.0, maximum=1.0)
        positive_number(self.roughness_length, "wind.roughness_length", "m")
        positive_number(self.minimum_height, "wind.minimum_height", "m")
        if self.profile == "log" and not (self.roughness_length < self.minimum_height
                                          and self.roughness_length < self.reference_height):
            raise InputError(f"wind.roughness_length = {self.roughness_length!r}: must be below "
                             f"minimum_height = {self.minimum_height!r} and reference_height = "
                             f"{self.reference_height!r} (m) for the log profile")
        finite_number(self.turbulence_intensity, "wind.turbulence_intensity", "1", 0.0)
        positive_number(self.air_density, "wind.air_density", "kg/m³")
        for name, unit in (("ee_drag_coefficient", "1"), ("ee_area", "m²"),
                           ("cable_drag_coefficient", "1"), ("cable_diameter", "m")):
            finite_number(getattr(self, name), f"wind.{name}", unit, 0.0)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise InputError(f"wind.seed = {self.seed!r}: must be an integer ≥ 0")
        positive_number(self.gust_time_step, "wind.gust_time_step", "s")

    @property
    def calm(self) -> bool:
        """True without wind (`mean_speed` 0, so no gusts either): today's still air."""
        return self.mean_speed == 0.0

    @property
    def unit_direction(self) -> np.ndarray:
        """ê, the horizontal unit vector the wind blows along, (3,)."""
        angle = np.deg2rad(self.direction)
        return np.array([np.cos(angle), np.sin(angle), 0.0])

    def speed(self, height) -> np.ndarray:
        """U(z), m/s, at heights z (any shape): the profile, U(z_min) below z_min."""
        z = np.maximum(np.asarray(height, dtype=float), self.minimum_height)
        if self.profile == "power":
            return self.mean_speed * (z / self.reference_height) ** self.power_exponent
        if self.profile == "log":
            z0 = self.roughness_length
            return self.mean_speed * np.log(z / z0) / np.log(self.reference_height / z0)
        return np.full(z.shape, float(self.mean_speed))

    def velocity(self, height, gust=None) -> np.ndarray:
        """The air's velocity (..., 3) at heights z (...): U(z) ê plus `gust` (3,) or (..., 3),
        world frame (as `gusts` gives it)."""
        v = self.speed(height)[..., None] * self.unit_direction
        return v if gust is None else v + np.asarray(gust, dtype=float)


def drag_force(density, drag_coefficient, area, velocity) -> np.ndarray:
    """F = ½ ρ C_d A |v| v (..., 3), N: quasi-steady drag of air moving at `velocity` (..., 3)
    relative to a body of projected area A."""
    v = np.asarray(velocity, dtype=float)
    return (0.5 * density * drag_coefficient * area) * np.linalg.norm(v, axis=-1)[..., None] * v


def cable_drag_per_length(density, drag_coefficient, diameter, velocity, tangent) -> np.ndarray:
    """q = ½ ρ C_d d |v_n| v_n (..., 3), N per metre of cable: the cross-flow principle, v_n the
    part of the relative air velocity normal to the cable's direction `tangent` (..., 3)."""
    t = np.asarray(tangent, dtype=float)
    t = t / np.linalg.norm(t, axis=-1)[..., None]
    v = np.asarray(velocity, dtype=float)
    normal = v - (v * t).sum(axis=-1)[..., None] * t
    return drag_force(density, drag_coefficient, diameter, normal)


def platform_wind_force(wind: WindConfig, position, platform_velocity=None,
                        gust=None) -> np.ndarray:
    """The wind's force on the end-effector at `position` (…, 3) (its height picks U(z)),
    moving at `platform_velocity` (…, 3) (default at rest), N (…, 3)."""
    position = np.asarray(position, dtype=float)
    v = wind.velocity(position[..., 2], gust)
    if platform_velocity is not None:
        v = v - np.asarray(platform_velocity, dtype=float)
    return drag_force(wind.air_density, wind.ee_drag_coefficient, wind.ee_area, v)


def cable_wind_loads(wind: WindConfig, starts, ends, gust=None, nodes: int = 24) -> np.ndarray:
    """The drag per metre averaged over each straight cable from `starts` to `ends` (m, 3), N/m
    (m, 3): q(z) of `cable_drag_per_length` integrated along the chord by Gauss–Legendre with
    `nodes` points on each side of z_min (where the profile has a kink; 24 give the profiles'
    average to ~2e-12 relative over the C4's cables, 16 to ~3e-9). Times the chord length it
    is the cable's total drag; as an `ElasticCatenary` load it neglects the cable's stretch (q is
    per stretched metre, ≤ 0.3 % more per unstretched metre) and the sag's change of v_n."""
    a = np.atleast_2d(np.asarray(starts, dtype=float))
    b = np.atleast_2d(np.asarray(ends, dtype=float))
    x, weights = np.polynomial.legendre.leggauss(int(nodes))
    dz = b[:, 2] - a[:, 2]
    cross = np.where(dz != 0.0, (wind.minimum_height - a[:, 2]) / np.where(dz != 0.0, dz, 1.0),
                     0.0)
    cut = np.clip(cross, 0.0, 1.0)[:, None]
    # the two pieces [0, cut] and [cut, 1] of the chord parameter s, each by Gauss–Legendre
    s = np.concatenate([0.5 * cut * (1.0 + x), cut + 0.5 * (1.0 - cut) * (1.0 + x)], axis=1)
    ws = np.concatenate([0.5 * cut * weights, 0.5 * (1.0 - cut) * weights], axis=1)
    z = a[:, None, 2] + s * dz[:, None]
    q = cable_drag_per_length(wind.air_density, wind.cable_drag_coefficient, wind.cable_diameter,
                              wind.velocity(z, gust), (b - a)[:, None, :])
    return (ws[..., None] * q).sum(axis=1)


def cable_loads_per_length(wind: WindConfig, starts, ends, weight_per_length, gust=None,
                           nodes: int = 24) -> np.ndarray:
    """Each straight cable's distributed load q (m, 3), N/m, for `ElasticCatenary(
    load_per_length=q)`: its weight (0, 0, −w) (`weight_per_length` w, N per unstretched metre)
    plus the wind's drag per metre averaged over the chord from `starts` to `ends` (m, 3)
    (`cable_wind_loads`: the normal component of U(z) ê + `gust` at each height of the chord, the
    profile included; for the uniform profile the drag at mid-height)."""
    w = positive_number(weight_per_length, "weight_per_length", "N/m")
    q = cable_wind_loads(wind, starts, ends, gust, nodes)
    q[:, 2] -= w
    return q


def kaimal_spectrum(frequency, mean_speed, sigma, length_scale) -> np.ndarray:
    """S(f), (m/s)²/Hz, one-sided: f S / σ² = 4 f L / U / (1 + 6 f L / U)^{5/3}
    (IEC 61400-1:2019 Annex C); ∫₀^∞ S df = σ²."""
    f = np.asarray(frequency, dtype=float)
    tau = length_scale / mean_speed
    return sigma ** 2 * 4.0 * tau / (1.0 + 6.0 * f * tau) ** (5.0 / 3.0)


def kaimal_variance_above(frequency, mean_speed, sigma, length_scale) -> np.ndarray:
    """∫_f^∞ S df = σ² (1 + 6 f L / U)^{−2/3}, the variance above `frequency` (Hz)."""
    tau = length_scale / mean_speed
    return sigma ** 2 * (1.0 + 6.0 * np.asarray(frequency, dtype=float) * tau) ** (-2.0 / 3.0)


def gust_bins(wind: WindConfig, num_samples: int, time_step: float, height=None):
    """The variance each Fourier bin k = 1 … N/2 of an N-sample gust series carries, (3, N/2)
    for u, v, w, with the frequencies k / (N Δt) (N/2,) and φ (3,), the share of the Kaimal
    variance in the represented band [Δf/2, f_Nyquist]. Bin k holds the spectrum's integral over
    [(k − ½) Δf, (k + ½) Δf] (the Nyquist bin up to f_N), scaled by 1/φ so that the series'
    expected variance is σ_k² (the 10-minute σ the turbulence intensity defines)."""
    n = _samples(num_samples)
    dt = positive_number(time_step, "time_step", "s")
    z = wind.reference_height if height is None else float(height)
    U = float(wind.speed(z))
    df = 1.0 / (n * dt)
    k = np.arange(1, n // 2 + 1)
    edges = np.append((k - 0.5) * df, 0.5 * n * df)
    sigma = wind.turbulence_intensity * U * KAIMAL_SIGMA_RATIOS
    if U == 0.0 or wind.turbulence_intensity == 0.0:
        return k * df, np.zeros((3, k.size)), np.ones(3)
    L = (KAIMAL_SCALE_RATIOS * gust_length_scale(z))[:, None]
    above = kaimal_variance_above(edges[None, :], U, sigma[:, None], L)
    band = above[:, :-1] - above[:, 1:]
    share = band.sum(axis=1) / sigma ** 2
    return k * df, band / share[:, None], share


def gusts(wind: WindConfig, duration: float, time_step: float, height=None, seed=None):
    """Gust velocities at one point, (N, 3) in the world frame (u ê + v e_z × ê + w e_z), at the
    times n Δt (N,), N = duration / Δt rounded to an even number: each bin's complex Fourier
    coefficient Gaussian with E|C_k|² = 2 v_k (`gust_bins`; the Nyquist bin's real), u(t) =
    Σ Re C_k e^{2πi f_k t} by an inverse FFT; periodic with period N Δt. `height` picks U(z) and
    Λ₁ (default the reference height); `seed` defaults to the wind's."""
    dt = positive_number(time_step, "time_step", "s")
    n = _samples(2 * int(np.ceil(0.5 * finite_number(duration, "duration", "s", 0.0, True) / dt)))
    _, variance, _ = gust_bins(wind, n, dt, height)
    rng = np.random.default_rng(wind.seed if seed is None else seed)
    coefficients = np.zeros((3, n // 2 + 1), dtype=complex)
    normal = rng.standard_normal((3, n // 2, 2))
    coefficients[:, 1:] = np.sqrt(variance) * (normal[..., 0] + 1j * normal[..., 1])
    # real at Nyquist, and twice as large: irfft counts that bin once, the others twice
    coefficients[:, -1] = 2.0 * np.sqrt(variance[:, -1]) * normal[:, -1, 0]
    series = np.fft.irfft(coefficients, n=n, axis=1) * (0.5 * n)
    e = wind.unit_direction
    axes = np.array([e, [-e[1], e[0], 0.0], [0.0, 0.0, 1.0]])
    return np.arange(n) * dt, series.T @ axes


class GustSeries:
    """The gusts of `gusts` as a function of time: `at(t)` (3,), m/s, linear between the samples
    n Δt and periodic with the series' period N Δt (so any t ≥ 0 has a value, the series
    repeating after it)."""

    def __init__(self, wind: WindConfig, duration: float, height=None, seed=None):
        self.time_step = float(wind.gust_time_step)
        times, values = gusts(wind, duration, self.time_step, height, seed)
        self.period = times.size * self.time_step
        self.values = np.vstack([values, values[:1]])      # the first sample closes the period

    def at(self, t) -> np.ndarray:
        """The gust velocity (3,) at time t (s)."""
        s = (float(t) % self.period) / self.time_step
        k = min(int(s), self.values.shape[0] - 2)
        f = s - k
        return (1.0 - f) * self.values[k] + f * self.values[k + 1]


def _samples(num_samples) -> int:
    if isinstance(num_samples, bool) or not isinstance(num_samples, (int, np.integer)) \
            or num_samples < 2 or num_samples % 2:
        raise InputError(f"num_samples = {num_samples!r}: must be an even integer ≥ 2")
    return int(num_samples)
