"""Wind (`c4drake.model.wind`): drag on the end-effector and on straight cables against
½ ρ C_d A v² written out here, the height profiles against their formulas, and the gusts'
periodogram and variance against the Kaimal spectrum integrated here by scipy's quad, within
their sampling error."""

import numpy as np
import pytest
from scipy.integrate import quad

from c4drake.errors import InputError
from c4drake.model import wind as wind_model
from c4drake.model.wind import (GustSeries, WindConfig, cable_drag_per_length,
                                cable_loads_per_length, cable_wind_loads, gust_bins, gusts,
                                platform_wind_force, standard_air_density)

RHO, CD, AREA, D = 1.225, 1.2, 1.0, 0.008


def test_standard_atmosphere():
    # ISO 2533:1975's table, 4 digits at geometric altitudes: 1.2250 kg/m³ at sea level, 1.1117
    # at 1 km, 1.0066 at 2 km; the function takes geopotential altitude (0.6 m lower at 2 km,
    # 6e-5 kg/m³ denser), hence 1.5e-4
    np.testing.assert_allclose(standard_air_density([0.0, 1000.0, 2000.0]),
                               [1.2250, 1.1117, 1.0066], atol=1.5e-4)
    assert abs(standard_air_density() - 1.225) < 1e-5


@pytest.mark.parametrize("speed", [5.0, 10.0, 15.0, 25.0])
@pytest.mark.parametrize("direction", [0.0, 37.0, 200.0])
def test_platform_drag_is_half_rho_cd_a_v_squared(speed, direction):
    wind = WindConfig(mean_speed=speed, direction=direction, profile="uniform")
    F = platform_wind_force(wind, [3.0, -2.0, 17.0])
    expected = 0.5 * RHO * CD * AREA * speed ** 2
    assert abs(np.linalg.norm(F) - expected) <= 1e-9 * expected
    e = np.array([np.cos(np.deg2rad(direction)), np.sin(np.deg2rad(direction)), 0.0])
    np.testing.assert_allclose(F, expected * e, rtol=0, atol=1e-9 * expected)
    # the magnitudes: 74 N at 10 m/s, 165 N at 15 m/s on 1 m², C_d = 1.2
    if speed in (10.0, 15.0):
        assert round(expected) == {10.0: 74, 15.0: 165}[speed]
    # relative velocity: a platform moving with the wind feels none
    assert np.all(platform_wind_force(wind, [0, 0, 5.0], platform_velocity=speed * e) == 0.0)


def test_drag_at_height_follows_the_profile():
    z = np.array([0.5, 2.0, 5.0, 10.0, 33.0, 50.0])
    power = WindConfig(mean_speed=12.0, profile="power")
    U = 12.0 * (np.maximum(z, 2.0) / 10.0) ** 0.2
    np.testing.assert_allclose(power.speed(z), U, rtol=1e-15)
    F = platform_wind_force(power, np.column_stack([np.zeros_like(z), np.zeros_like(z), z]))
    np.testing.assert_allclose(F[:, 0], 0.5 * RHO * CD * AREA * U ** 2, rtol=1e-12)
    log = WindConfig(mean_speed=12.0, profile="log", roughness_length=0.3, minimum_height=5.0)
    np.testing.assert_allclose(log.speed(z), 12.0 * np.log(np.maximum(z, 5.0) / 0.3)
                               / np.log(10.0 / 0.3), rtol=1e-15)


@pytest.mark.parametrize("seed", range(5))
def test_cable_drag_uses_the_normal_component_only(seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(20, 3)) * 8.0
    t = rng.normal(size=(20, 3))
    q = cable_drag_per_length(RHO, CD, D, v, t)
    that = t / np.linalg.norm(t, axis=1)[:, None]
    sin2 = 1.0 - ((v * that).sum(axis=1) / np.linalg.norm(v, axis=1)) ** 2
    expected = 0.5 * RHO * CD * D * (v * v).sum(axis=1) * sin2     # ½ ρ C_d d (v sin θ)²
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), expected, rtol=1e-9)
    assert np.abs((q * that).sum(axis=1)).max() <= 1e-12 * expected.max()   # normal to the cable
    # in the plane of the cable and the wind, on the wind's side
    assert np.abs((q * np.cross(v, that)).sum(axis=1)).max() <= 1e-12 * expected.max() * 8.0
    assert np.all((q * v).sum(axis=1) > 0.0)


def test_cable_along_the_wind_feels_none_and_across_it_all():
    wind = WindConfig(mean_speed=15.0, direction=90.0, profile="uniform")
    along = cable_wind_loads(wind, [[0.0, -20.0, 10.0]], [[0.0, 20.0, 10.0]])
    assert np.abs(along).max() < 1e-12
    across = cable_wind_loads(wind, [[-20.0, 0.0, 4.0]], [[25.0, 0.0, 50.0]])
    expected = 0.5 * RHO * CD * D * 15.0 ** 2
    np.testing.assert_allclose(across, [[0.0, expected, 0.0]], rtol=0, atol=1e-9 * expected)
    # one 50 m × 8 mm cable across a 15 m/s wind: the 30–80 N
    assert 30.0 < expected * 50.0 < 80.0


def test_cable_loads_average_the_profile_along_the_chord():
    wind = WindConfig(mean_speed=12.0, direction=20.0, profile="log")
    rng = np.random.default_rng(7)
    starts = np.column_stack([rng.uniform(-5, 5, 6), rng.uniform(-5, 5, 6),
                              [0.5, 1.0, 3.0, 5.0, 40.0, 20.0]])
    ends = np.array([[25, 25, 50], [-25, 25, 3], [-25, -25, 50], [25, -25, 3.0],
                     [24, 24, 50.0], [-25, 0, 20.0]])
    q = cable_wind_loads(wind, starts, ends)
    for k in range(6):
        chord = ends[k] - starts[k]

        def load(s, j):
            z = starts[k, 2] + s * chord[2]
            return cable_drag_per_length(RHO, CD, D, wind.velocity(z), chord)[j]

        points = [(wind.minimum_height - starts[k, 2]) / chord[2]] if chord[2] else None
        exact = [quad(load, 0.0, 1.0, args=(j,), points=points, epsabs=0, epsrel=1e-13)[0]
                 for j in range(3)]
        np.testing.assert_allclose(q[k], exact, rtol=0, atol=1e-9 * np.abs(exact).max())


@pytest.mark.parametrize("profile", ["power", "log", "uniform"])
def test_cable_loads_per_length_are_weight_plus_the_chords_drag(profile):
    # against a direct computation: the drag ½ ρ C_d d |v_n| v_n of the profile's speed at 20 001
    # heights along the chord, averaged by the midpoint rule (error ~ (1/n)², the z_min kink
    # ~1/n: 2e-6 relative), plus the weight straight down
    wind = WindConfig(mean_speed=14.0, direction=-35.0, profile=profile)
    starts = np.array([[0.5, 0.5, 0.5], [-0.5, 0.5, 1.5], [0.5, -0.5, 10.0], [1.0, 2.0, 7.0]])
    ends = np.array([[24.3, 25.7, 50.0], [-25.0, 25.0, 3.0], [24.3, -25.7, 50.0],
                     [-25.0, -25.0, 7.0]])
    q = cable_loads_per_length(wind, starts, ends, 2.4)
    n = 20001
    s = (np.arange(n) + 0.5) / n
    for k in range(len(starts)):
        chord = ends[k] - starts[k]
        v = wind.velocity(starts[k, 2] + s * chord[2])
        t = chord / np.linalg.norm(chord)
        normal = v - (v @ t)[:, None] * t
        drag = 0.5 * RHO * CD * D * np.linalg.norm(normal, axis=1)[:, None] * normal
        expected = drag.mean(axis=0) + [0.0, 0.0, -2.4]
        np.testing.assert_allclose(q[k], expected, rtol=0, atol=2e-6 * np.abs(expected).max())
    # a uniform wind: the drag at mid-height exactly
    if profile == "uniform":
        middle = cable_drag_per_length(RHO, CD, D, wind.velocity(0.5 * (starts[:, 2] + ends[:, 2])),
                                       ends - starts)
        np.testing.assert_allclose(q + [0.0, 0.0, 2.4], middle, rtol=0, atol=1e-12)
    # still air: the weight alone, bit for bit the load ElasticCatenary takes for weight_per_length
    assert np.array_equal(cable_loads_per_length(WindConfig(), starts, ends, 2.4),
                          np.tile([0.0, 0.0, -2.4], (4, 1)))


def test_gust_series_interpolates_the_samples_and_repeats():
    wind = WindConfig(mean_speed=12.0, turbulence_intensity=0.2, gust_time_step=0.05, seed=4)
    series = GustSeries(wind, 30.0, height=8.0)
    t, g = gusts(wind, 30.0, 0.05, height=8.0)
    assert series.period == 30.0
    for k in (0, 1, 17, 599):
        np.testing.assert_array_equal(series.at(t[k]), g[k])
        mid = 0.5 * (g[k] + g[(k + 1) % 600])
        np.testing.assert_allclose(series.at(t[k] + 0.025), mid, rtol=0, atol=1e-12)
    np.testing.assert_allclose(series.at(30.0 + 1.234), series.at(1.234), rtol=0, atol=1e-12)
    assert np.all(GustSeries(WindConfig(), 5.0).at(2.0) == 0.0)


def kaimal(f, U, sigma, L):
    """IEC 61400-1:2019 Annex C, written out: S(f) = 4 σ² L / U / (1 + 6 f L / U)^{5/3}."""
    return 4.0 * sigma ** 2 * (L / U) / (1.0 + 6.0 * f * L / U) ** (5.0 / 3.0)


#: The gusts at 10 m in a 12 m/s wind, I = 0.15: 400 s records at 10 Hz, 100 seeds.
WIND = WindConfig(mean_speed=12.0, direction=30.0, turbulence_intensity=0.15)
N, DT, SEEDS = 4000, 0.1, 100


@pytest.fixture(scope="module")
def records():
    e = WIND.unit_direction
    axes = np.array([e, [-e[1], e[0], 0.0], [0.0, 0.0, 1.0]])
    out = []
    for seed in range(SEEDS):
        t, g = gusts(WIND, N * DT, DT, seed=seed)
        assert t.shape == (N,) and g.shape == (N, 3)
        out.append(g @ axes.T)            # back to (u, v, w)
    return np.array(out)                  # (seeds, N, 3)


def target_bins():
    """Each bin's expected variance from the Kaimal spectrum integrated here by quad over
    [(k − ½) Δf, (k + ½) Δf] and scaled by the represented share φ, (3, N/2)."""
    U, df = 12.0, 1.0 / (N * DT)
    Lambda = 0.7 * 10.0
    bins = np.empty((3, N // 2))
    for c, (ratio, scale) in enumerate([(1.0, 8.1), (0.8, 2.7), (0.5, 0.66)]):
        sigma, L = 0.15 * U * ratio, scale * Lambda
        edges = np.append((np.arange(1, N // 2 + 1) - 0.5) * df, 0.5 / DT)
        bins[c] = [quad(kaimal, a, b, args=(U, sigma, L), epsrel=1e-12)[0]
                   for a, b in zip(edges[:-1], edges[1:])]
        bins[c] *= sigma ** 2 / bins[c].sum()
    return bins


def test_the_bins_are_the_kaimal_spectrum():
    f, variance, share = gust_bins(WIND, N, DT)
    np.testing.assert_allclose(f, np.arange(1, N // 2 + 1) / (N * DT), rtol=1e-15)
    np.testing.assert_allclose(variance, target_bins(), rtol=1e-9)
    # what the 10 Hz record leaves out (above 5 Hz, below 1.25 mHz): 6 % of u's variance, 19 %
    # of w's (its length scale is 12 times shorter) — put back by the scaling
    df = 1.0 / (N * DT)
    represented = [quad(kaimal, 0.5 * df, 0.5 / DT, args=(12.0, 1.0, scale * 7.0),
                        epsrel=1e-12)[0] for scale in (8.1, 2.7, 0.66)]
    np.testing.assert_allclose(share, represented, rtol=1e-9)
    np.testing.assert_allclose(share, [0.94, 0.92, 0.81], atol=0.005)


def test_periodogram_matches_the_spectrum_within_its_sampling_error(records):
    """The periodogram of one record at bin k, 2 Δt |û_k|² / N, is v_k/Δf times an exponential
    variable (a Gaussian coefficient's squared modulus): averaged over the seeds and summed over
    a band of bins, its standard error is √(Σ v_k² / seeds). Each of the 12 log-spaced bands
    must lie within 4.5 standard errors (a false alarm ~1e-5 per band; the seeds are fixed)."""
    spectrum = np.abs(np.fft.rfft(records, axis=1)[:, 1:N // 2]) ** 2 * (2.0 * DT / N)
    df = 1.0 / (N * DT)
    observed = spectrum.mean(axis=0).T * df                    # (3, N/2 − 1), variance per bin
    expected = target_bins()[:, :-1]                           # the Nyquist bin is real-valued
    edges = np.unique(np.geomspace(1, N // 2 - 1, 13).astype(int))
    for c in range(3):
        for a, b in zip(edges[:-1], edges[1:]):
            got, want = observed[c, a - 1:b - 1].sum(), expected[c, a - 1:b - 1].sum()
            error = np.sqrt((expected[c, a - 1:b - 1] ** 2).sum() / SEEDS)
            assert abs(got - want) <= 4.5 * error, (c, a, b, got, want, error)


def test_variance_is_i_u_squared_within_its_sampling_error(records):
    """A record's variance is Σ |C_k|² / 2 (the mean is exactly 0: no bin at f = 0), expected
    σ² = (I U)² (× 0.8², 0.5² for v, w), with variance Σ v_k² (+ v_N² for the real Nyquist bin):
    the mean over the seeds within 4.5 standard errors, and each record's within 4.5 of its
    own."""
    bins = target_bins()
    spread = np.sqrt((bins ** 2).sum(axis=1) + bins[:, -1] ** 2)    # std of one record's var
    sigma2 = (0.15 * 12.0 * np.array([1.0, 0.8, 0.5])) ** 2
    variances = records.var(axis=1)                                 # (seeds, 3)
    assert np.abs(records.mean(axis=1)).max() < 1e-12
    assert np.all(np.abs(variances.mean(axis=0) - sigma2) <= 4.5 * spread / np.sqrt(SEEDS))
    assert np.all(np.abs(variances - sigma2) <= 4.5 * spread)
    # the sampling error itself: one 400 s record's σ_u has a standard error of 6 %
    np.testing.assert_allclose(0.5 * spread[0] / sigma2[0], 0.06, atol=0.005)


def test_gusts_are_reproducible_and_vanish_without_wind():
    a = gusts(WIND, 60.0, 0.05)[1]
    assert np.array_equal(a, gusts(WIND, 60.0, 0.05, seed=WIND.seed)[1])
    assert not np.array_equal(a, gusts(WIND, 60.0, 0.05, seed=1)[1])
    t, calm = gusts(WindConfig(), 10.0, 0.1)
    assert t.shape == (100,) and np.all(calm == 0.0)


@pytest.mark.parametrize("field, value, message", [
    ("mean_speed", -1.0, "wind.mean_speed = -1.0: must be a finite number ≥ 0 (m/s)"),
    ("profile", "cubic", "wind.profile = 'cubic': must be one of power, log, uniform"),
    ("roughness_length", 0.0, "wind.roughness_length = 0.0: must be a positive number (m)"),
    ("seed", -3, "wind.seed = -3: must be an integer ≥ 0"),
    ("cable_diameter", float("nan"), "wind.cable_diameter = nan: must be a finite number ≥ 0"),
    ("gust_time_step", 0.0, "wind.gust_time_step = 0.0: must be a positive number (s)"),
])
def test_bad_wind_is_one_input_error(field, value, message):
    with pytest.raises(InputError) as error:
        WindConfig(**{field: value})
    assert str(error.value).startswith(message)
    with pytest.raises(InputError, match="num_samples = 7: must be an even integer"):
        gust_bins(WindConfig(), 7, 0.1)
    assert wind_model.PROFILES == ("power", "log", "uniform")
