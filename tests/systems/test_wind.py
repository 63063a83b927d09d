"""Dryden turbulence and wind drag (aerialftc.systems.wind)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from aerialftc.systems.wind import (
    WindSpec,
    _shaping_filter,
    dryden_psd,
    dryden_series,
    wind_as_mapping,
    wind_drag,
    wind_from_mapping,
    wind_table,
)
from aerialftc.vehicles import LARGE_AM

SIGMA, V = 1.5, 10.0  # m/s


@pytest.mark.parametrize("component,scale", [("u", 50.0), ("v", 50.0), ("w", 5.0)])
def test_spectra_integrate_to_the_variance(component, scale):
    # one-sided: ∫₀^∞ Φ dω = σ², and the shaping filter's stationary variance is σ² too
    total = quad(lambda w: dryden_psd(w, SIGMA, scale, V, component), 0, np.inf)[0]
    assert total == pytest.approx(SIGMA**2, rel=1e-8)
    _, _, P, C = _shaping_filter(SIGMA, scale, V, component, 0.02)
    assert (C @ P @ C.T)[0, 0] == pytest.approx(SIGMA**2, rel=1e-10)


@pytest.mark.parametrize("component,scale", [("u", 50.0), ("v", 50.0), ("w", 5.0)])
def test_welch_estimate_matches_the_dryden_psd(component, scale):
    """Welch (Hann, 4096-sample segments, 50 % overlap, about 510 averaged) of 2^20 samples at
    50 Hz against 2π·Φ(2πf), in 9 log-spaced bands from 8 bins to f_s/10 (each ≥ 5 bins;
    aliasing at f_s/10 < 2 %): every band within 7 % (seen: ≤ 3.5 %)."""
    h, n = 0.02, 2**20
    y = dryden_series(SIGMA, scale, V, component, period=h, n=n, rng=np.random.default_rng(1))
    f, S = welch(y, fs=1 / h, nperseg=4096)
    S_an = 2 * math.pi * dryden_psd(2 * math.pi * f, SIGMA, scale, V, component)
    edges = np.geomspace(8 / (4096 * h), 0.1 / h, 10)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        band = (f >= a) & (f < b)
        assert band.sum() >= 5
        assert S[band].mean() / S_an[band].mean() == pytest.approx(1.0, abs=0.07), (a, b)


def test_u_autocorrelation_at_the_samples_is_exponential():
    # the exact discretisation keeps R(τ) = σ² exp(−V τ / L) at the sample instants
    h, L = 0.05, 20.0
    y = dryden_series(SIGMA, L, V, "u", period=h, n=400_000, rng=np.random.default_rng(2))
    for lag in (0, 20, 40):
        r = np.mean(y[: y.size - lag] * y[lag:])
        assert r == pytest.approx(SIGMA**2 * math.exp(-V * lag * h / L), abs=0.05 * SIGMA**2)


def test_table_is_seeded_and_along_the_mean_wind():
    spec = WindSpec(mean=(0.0, 3.0, 0.0), sigma=(1.0, 0.0, 0.0), scale=(30.0, 30.0, 2.0))
    a = wind_table(spec, seed=4, period=0.05, duration=4000.0)
    np.testing.assert_array_equal(a, wind_table(spec, seed=4, period=0.05, duration=4000.0))
    assert not np.array_equal(a, wind_table(spec, seed=5, period=0.05, duration=4000.0))
    # u lies along the mean wind (world +Y here): X and Z carry no gust
    assert np.abs(a[:, 0]).max() < 1e-12 and np.all(a[:, 2] == 0.0)
    assert a[:, 1].mean() == pytest.approx(3.0, abs=0.3)  # the mean's std ≈ 0.07
    assert a[:, 1].std() > 0.5


def test_drag_closed_form():
    # at rest in a 5 m/s wind along X, level: ½ ρ C_d A v² along +X
    area = (0.02, 0.03, 0.04)
    f = wind_drag([0, 0, 0], np.eye(3), [5.0, 0, 0], area)
    np.testing.assert_allclose(f, [0.5 * 1.225 * 0.02 * 25.0, 0, 0], rtol=1e-12)
    # yawed 90°: the wind along world X is along body −y
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    f = wind_drag([0, 0, 0], Rz, [5.0, 0, 0], area)
    np.testing.assert_allclose(f, [0, -0.5 * 1.225 * 0.03 * 25.0, 0], atol=1e-12)
    # moving with the air: no drag
    np.testing.assert_allclose(wind_drag([5.0, 0, 0], Rz, [5.0, 0, 0], area), 0.0, atol=1e-15)


def test_low_altitude_model_and_mapping():
    spec = WindSpec.low_altitude(5.0, 2.0)  # 2 m < 10 ft: evaluated at 10 ft
    h = 10.0
    assert spec.sigma[2] == pytest.approx(0.5)
    assert spec.sigma[0] == pytest.approx(0.5 / (0.177 + 0.000823 * h) ** 0.4)
    assert spec.scale[0] == pytest.approx(h / (0.177 + 0.000823 * h) ** 1.2 * 0.3048)
    assert spec.scale[2] == pytest.approx(h * 0.3048)
    assert spec.convection_speed == pytest.approx(5.0)
    assert wind_from_mapping({"w20": 5.0, "height": 2.0}) == spec
    back = wind_from_mapping(wind_as_mapping(spec))
    assert back == spec
    np.testing.assert_allclose(spec.drag_areas(LARGE_AM)[2], 4 * 0.068 * 0.085)


@pytest.mark.parametrize(
    "table,match",
    [
        ({"sigmaa": [1, 1, 1]}, "did you mean 'sigma'"),
        ({"sigma": [1, 1, 1]}, "needs a mean wind or an airspeed"),
        ({"mean": [1, 2]}, "wind.mean"),
        ({"scale": [1, 0, 1]}, "wind.scale"),
        ({"w20": 5.0, "sigma": [1, 1, 1]}, "not both"),
        ({"w20": "strong"}, "wind.w20"),
        ({"seed": -1}, "wind.seed"),
    ],
)
def test_bad_wind_tables_are_named(table, match):
    with pytest.raises(ValueError, match=match):
        wind_from_mapping(table)
