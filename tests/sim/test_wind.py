"""Tests for sim/wind.py and sim/dryden.py.

The MIL-F-8785C numbers are recomputed here from the spec's formulas (in feet), independently of
sim.dryden, so the model is checked against the spec rather than against itself.
"""
from __future__ import annotations

import math
import pathlib
import random

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

from sim import dryden as dr  # noqa: E402
from sim.wind import WIND_MODELS, WindConfig, WindModel, make_wind, mean_wind_ned  # noqa: E402

FT = 0.3048


# ---------------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------------
def mil_spec(h_m: float, w20: float):
    """(sigma_u, sigma_v, sigma_w, L_u, L_v, L_w) in m/s and m, straight from the spec (feet)."""
    h_ft = min(max(h_m / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / k**0.4
    l_uv_ft = h_ft / k**1.2
    return sigma_uv, sigma_uv, sigma_w, l_uv_ft * FT, l_uv_ft * FT, h_ft * FT


def phi_u(omega, sigma, length, v):
    return sigma**2 * (2 * length / (math.pi * v)) / (1 + (length * omega / v) ** 2)


def phi_vw(omega, sigma, length, v):
    x = length * omega / v
    return sigma**2 * (length / (math.pi * v)) * (1 + 3 * x**2) / (1 + x**2) ** 2


def run(model, dt: float, n: int, position=(0.0, 0.0, -20.0), t0: float = 0.0) -> np.ndarray:
    step = model.step
    out = [step(t0 + (k + 1) * dt, dt, position) for k in range(n)]
    return np.array(out)


def along_cross(from_deg: float):
    """Independent unit vectors (N, E) of the along-wind and cross-wind axes."""
    to = math.radians(from_deg + 180.0)
    along = np.array([math.cos(to), math.sin(to)])
    cross = np.array([-along[1], along[0]])
    return along, cross


# ---------------------------------------------------------------------------------------------
# Dryden: the MIL-spec parameters and the exact discretisation
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("h_m", [0.0, 1.0, 3.048, 10.0, 30.0, 80.0, 200.0, 304.8, 1000.0])
def test_dryden_parameters_match_spec(h_m):
    p = dr.dryden_parameters(h_m, 6.1)
    expected = mil_spec(h_m, 6.1)
    got = (p.sigma_u, p.sigma_v, p.sigma_w, p.length_u, p.length_v, p.length_w)
    assert got == pytest.approx(expected, rel=1e-12)
    assert p.altitude_m == pytest.approx(min(max(h_m, 10 * FT), 1000 * FT), rel=1e-12)


def test_dryden_parameters_at_1000ft_are_isotropic():
    p = dr.dryden_parameters(1000 * FT, 10.0)
    assert p.sigma_u == pytest.approx(1.0) and p.sigma_w == pytest.approx(1.0)
    assert p.length_u == pytest.approx(1000 * FT) and p.length_w == pytest.approx(1000 * FT)


@pytest.mark.parametrize("delta", [0.0, 1e-9, 1e-6, 1e-3, 0.0499, 0.05, 0.2, 1.0, 7.0, 60.0])
def test_discretisation_preserves_stationary_covariance(delta):
    # First order: a^2 + b^2 = 1 (unit variance stays unit variance).
    a, b = dr.first_order_coefficients(delta)
    assert a == pytest.approx(math.exp(-delta), rel=1e-14)
    assert a * a + b * b == pytest.approx(1.0, abs=1e-14)
    # Second order: F P F^T + Q = P with P the stationary covariance of x1' = -x1 + m, x2' = -x2 + x1.
    a, d, l11, l21, l22 = dr.second_order_coefficients(delta)
    F = a * np.array([[1.0, 0.0], [d, 1.0]])
    L = np.array([[l11, 0.0], [l21, l22]])
    P = np.array([[0.5, 0.25], [0.25, 0.25]])
    np.testing.assert_allclose(F @ P @ F.T + L @ L.T, P, atol=1e-14)
    # and the noise covariance is the exact integral (checked against small-delta asymptotics)
    if 0 < delta < 1e-3:
        Q = L @ L.T
        np.testing.assert_allclose(Q, [[delta, delta**2 / 2], [delta**2 / 2, delta**3 / 3]], rtol=1e-2)


# ---------------------------------------------------------------------------------------------
# Dryden: sigma, spectrum, autocorrelation and mean from long runs at three step sizes
# ---------------------------------------------------------------------------------------------
# (dt, duration, altitude_m): dt = 1 kHz and 100 Hz at the 10 ft floor, 20 Hz at 30 m.
DRYDEN_CASES = {
    "1kHz_10ft": (0.001, 2000.0, 1.0),  # 1 m is below the 10 ft floor: clamped to 3.048 m
    "100Hz_10ft": (0.01, 3000.0, 1.0),
    "20Hz_30m": (0.05, 20000.0, 30.0),
}
DRYDEN_SPEED = 15.0  # also W20 and V; short time constants keep the statistics tight
DRYDEN_FROM = 90.0   # from the east: mean (0, -15, 0), along-wind = west, cross-wind = north


@pytest.fixture(scope="module")
def dryden_runs():
    cache = {}

    def get(name):
        if name not in cache:
            dt, duration, h = DRYDEN_CASES[name]
            cfg = WindConfig(model="dryden", speed_m_s=DRYDEN_SPEED, from_deg=DRYDEN_FROM, seed=7)
            wind = make_wind(cfg)
            out = run(wind, dt, int(round(duration / dt)), position=(12.0, -3.0, -h))
            along, cross = along_cross(DRYDEN_FROM)
            mean = np.array([0.0, -DRYDEN_SPEED, 0.0])
            fluct = out - mean
            u = fluct[:, :2] @ along
            v = fluct[:, :2] @ cross
            w = fluct[:, 2]
            cache[name] = (dt, duration, h, out, u, v, w)
        return cache[name]

    return get


@pytest.mark.parametrize("case", list(DRYDEN_CASES))
def test_dryden_sigma_matches_mil_spec_at_every_step_size(dryden_runs, case):
    dt, duration, h, out, u, v, w = dryden_runs(case)
    su, sv, sw, *_ = mil_spec(h, DRYDEN_SPEED)
    assert np.std(u) == pytest.approx(su, rel=0.10)
    assert np.std(v) == pytest.approx(sv, rel=0.10)
    assert np.std(w) == pytest.approx(sw, rel=0.10)


@pytest.mark.parametrize("case", list(DRYDEN_CASES))
def test_dryden_mean_is_configured_mean_wind(dryden_runs, case):
    dt, duration, h, out, u, v, w = dryden_runs(case)
    su, sv, sw, lu, lv, lw = mil_spec(h, DRYDEN_SPEED)
    mean = out.mean(axis=0)
    # Standard error of a time mean of a process with correlation time T is ~ sigma sqrt(2T/D).
    for got, want, s, length in ((mean[0], 0.0, sv, lv), (mean[1], -DRYDEN_SPEED, su, lu), (mean[2], 0.0, sw, lw)):
        tol = 5 * s * math.sqrt(2 * (length / DRYDEN_SPEED) / duration)
        assert abs(got - want) < tol


@pytest.mark.parametrize("case", list(DRYDEN_CASES))
def test_dryden_spectrum_matches_analytic(dryden_runs, case):
    from scipy.signal import welch

    dt, duration, h, out, u, v, w = dryden_runs(case)
    su, sv, sw, lu, lv, lw = mil_spec(h, DRYDEN_SPEED)
    V = DRYDEN_SPEED
    omega_nyquist = math.pi / dt
    checked = 0
    for x, sigma, length, phi in ((u, su, lu, phi_u), (v, sv, lv, phi_vw), (w, sw, lw, phi_vw)):
        T = length / V
        nperseg = 2 ** math.ceil(math.log2(40 * T / dt))
        f, S = welch(x, fs=1 / dt, nperseg=nperseg)
        omega = 2 * math.pi * f
        expected = 2 * math.pi * phi(omega, sigma, length, V)  # one-sided per-hertz PSD
        # Bands in units of 1/T; stay well below Nyquist so aliasing of the sampled process is < 2 %.
        for lo, hi, tol in ((0.5, 2.0, 0.20), (2.0, 6.0, 0.12), (6.0, 20.0, 0.10)):
            band = (omega >= lo / T) & (omega < hi / T) & (omega < omega_nyquist / 8)
            if band.sum() < 3:
                continue
            ratio = S[band].mean() / expected[band].mean()
            assert ratio == pytest.approx(1.0, abs=tol), (lo, hi, ratio)
            checked += 1
    assert checked >= 8


def test_dryden_autocorrelation_matches_continuous_process(dryden_runs):
    # R_u(tau) = exp(-tau/T_u);  R_v(tau) = (1 - tau / (2 T_v)) exp(-tau/T_v): zero at tau = 2 T_v.
    dt, duration, h, out, u, v, w = dryden_runs("100Hz_10ft")
    su, sv, sw, lu, lv, lw = mil_spec(h, DRYDEN_SPEED)
    for x, length, rho in ((u, lu, lambda r: math.exp(-r)), (v, lv, lambda r: (1 - r / 2) * math.exp(-r))):
        T = length / DRYDEN_SPEED
        x = x - x.mean()
        var = np.mean(x * x)
        for r in (0.5, 1.0, 2.0):
            k = int(round(r * T / dt))
            got = np.mean(x[:-k] * x[k:]) / var
            assert got == pytest.approx(rho(k * dt / T), abs=0.06), (r, got)


def test_dryden_uses_and_clamps_altitude():
    cfg = WindConfig(model="dryden", seed=3)

    def seq(z):
        return run(make_wind(cfg), 0.01, 500, position=(0.0, 0.0, z))

    # At or below 10 ft (and below ground) all clamp to 10 ft; at or above 1000 ft all clamp to 1000 ft.
    np.testing.assert_array_equal(seq(0.0), seq(-10 * FT))
    np.testing.assert_array_equal(seq(5.0), seq(-1.0))
    np.testing.assert_array_equal(seq(-1000 * FT), seq(-2000.0))
    assert not np.array_equal(seq(-10.0), seq(-50.0))


def test_dryden_retunes_lazily_while_climbing():
    wind = make_wind(WindConfig(model="dryden", seed=1))
    dt = 0.01
    for k in range(2000):  # climb from the ground to 100 m at 5 m/s
        h = 5.0 * k * dt
        out = wind.step((k + 1) * dt, dt, (0.0, 0.0, -h))
        assert all(math.isfinite(c) for c in out)
    assert abs(wind.parameters.altitude_m - h) <= 1.0
    assert wind.parameters.length_w == pytest.approx(wind.parameters.altitude_m)
    assert wind.parameters.sigma_u == pytest.approx(mil_spec(wind.parameters.altitude_m, 6.1)[0])


def test_dryden_reset_replays_a_climb_and_descent_exactly():
    wind = make_wind(WindConfig(model="dryden", seed=4))

    # up from 20 m to 26 m and back to 20.6 m: the run ends within the retune tolerance of its start
    heights = [20.0 + 6.0 * math.sin(math.pi * k / 600) + 0.001 * k for k in range(600)]

    def climb():
        return np.array([wind.step((k + 1) * 0.01, 0.01, (0.0, 0.0, -h)) for k, h in enumerate(heights)])

    first = climb()
    wind.reset()
    np.testing.assert_array_equal(climb(), first)


def test_dryden_calm_mean_wind_uses_airspeed_floor_and_w20_override():
    wind = make_wind(WindConfig(model="dryden", speed_m_s=0.0, dryden_w20_m_s=8.0, seed=2))
    out = run(wind, 0.01, 3000, position=(0.0, 0.0, -5.0))
    assert np.all(np.isfinite(out)) and np.std(out[:, 2]) > 0
    assert wind.airspeed_m_s == 1.0
    assert wind.parameters.sigma_w == pytest.approx(0.8)


def test_dryden_zero_dt_does_not_advance():
    # The simulator samples the wind at reset with dt = 0 before stepping.
    wind = make_wind(WindConfig(model="dryden", seed=5))
    first = wind.step(0.0, 0.0, (0.0, 0.0, -20.0))
    assert wind.step(0.0, 0.0, (0.0, 0.0, -20.0)) == first
    nxt = wind.step(0.001, 0.001, (0.0, 0.0, -20.0))
    assert nxt != first and abs(nxt[0] - first[0]) < 0.1  # a small, continuous step from the same state


def test_dryden_rejects_bad_dt():
    wind = make_wind(WindConfig(model="dryden"))
    with pytest.raises(ValueError):
        wind.step(0.0, -0.001, (0.0, 0.0, -10.0))
    with pytest.raises(ValueError):
        wind.step(0.0, float("nan"), (0.0, 0.0, -10.0))


# ---------------------------------------------------------------------------------------------
# sines
# ---------------------------------------------------------------------------------------------
def test_sines_mean_peak_and_axes():
    from_deg = 135.0  # from the south-east: blows toward the north-west
    cfg = WindConfig(model="sines", speed_m_s=6.1, gust_m_s=5.6, from_deg=from_deg, seed=0)
    wind = make_wind(cfg)
    out = run(wind, 0.01, 200_000)  # 2000 s
    along, cross = along_cross(from_deg)
    v0 = np.array([6.1 * along[0], 6.1 * along[1], 0.0])
    assert v0[0] > 0 and v0[1] < 0
    np.testing.assert_allclose(wind.mean_ned_m_s, v0, atol=1e-12)
    np.testing.assert_allclose(out.mean(axis=0), v0, atol=0.05)
    fl = out - v0
    u, v, w = fl[:, :2] @ along, fl[:, :2] @ cross, fl[:, 2]
    assert np.max(np.abs(u)) <= 5.6 + 1e-9
    assert np.max(np.abs(u)) >= 0.6 * 5.6
    assert 0.2 * 5.6 <= np.max(np.abs(v)) <= 0.5 * 5.6 + 1e-9
    assert 0.05 * 5.6 <= np.max(np.abs(w)) <= 0.2 * 5.6 + 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_sines_peak_is_bounded_and_reached_for_several_seeds(seed):
    wind = make_wind(WindConfig(model="sines", gust_m_s=5.6, from_deg=0.0, seed=seed))
    out = run(wind, 0.01, 60_000)  # 600 s
    u = -(out[:, 0] + 6.1)  # from the north: along-wind is south
    assert 0.6 * 5.6 <= np.max(np.abs(u)) <= 5.6 + 1e-9


def test_sines_single_component_reaches_gust_amplitude():
    wind = make_wind(WindConfig(model="sines", sines_components=1, gust_m_s=4.0, from_deg=0.0))
    out = run(wind, 0.001, 30_000)  # 30 s > one period at >= 0.3 rad/s
    u = -(out[:, 0] + 6.1)
    assert np.max(u) == pytest.approx(4.0, rel=1e-4) and np.min(u) == pytest.approx(-4.0, rel=1e-4)


def test_sines_frequencies_in_band_and_gust_spectrum():
    cfg = WindConfig(model="sines", sines_components=8, sines_min_rad_s=0.5, sines_max_rad_s=2.0, seed=5)
    wind = make_wind(cfg)
    for comps, total in ((wind.components_along, 5.6), (wind.components_cross, 2.8), (wind.components_down, 1.12)):
        assert len(comps) == 8
        assert all(0.5 <= nu <= 2.0 for _, nu, _ in comps)
        assert sum(a for a, _, _ in comps) == pytest.approx(total)


def test_sines_zero_gust_is_constant():
    wind = make_wind(WindConfig(model="sines", gust_m_s=0.0, from_deg=270.0))
    out = run(wind, 0.01, 1000)
    np.testing.assert_array_equal(out, np.tile([0.0, 6.1, 0.0], (1000, 1)))


# ---------------------------------------------------------------------------------------------
# gust and constant
# ---------------------------------------------------------------------------------------------
def test_gust_one_minus_cos():
    cfg = WindConfig(model="gust", speed_m_s=6.1, gust_m_s=5.6, from_deg=0.0, gust_start_s=10.0, gust_duration_s=3.0)
    wind = make_wind(cfg)
    dt = 0.001
    t = dt * np.arange(1, 20_001)
    out = run(wind, dt, 20_000)
    v0 = np.array([-6.1, 0.0, 0.0])
    before, during, after = t <= 10.0, (t > 10.0) & (t < 13.0), t >= 13.0
    np.testing.assert_array_equal(out[before], np.tile(v0, (before.sum(), 1)))
    np.testing.assert_array_equal(out[after], np.tile(v0, (after.sum(), 1)))
    assert np.all(out[during, 1:] == 0.0)
    g = -(out[:, 0] + 6.1)  # along-wind (south) fluctuation
    mid = wind.step(11.5, dt, (0.0, 0.0, -20.0))
    assert mid == pytest.approx((-6.1 - 5.6, 0.0, 0.0), abs=1e-12)
    assert g.max() == pytest.approx(5.6, abs=1e-6) and g.min() >= 0.0
    np.testing.assert_allclose(g[during], 2.8 * (1 - np.cos(2 * np.pi * (t[during] - 10.0) / 3.0)), atol=1e-12)
    # continuous: no step larger than the 1-cos slope allows
    assert np.max(np.abs(np.diff(g))) <= 5.6 * math.pi / 3.0 * dt * 1.01


@pytest.mark.parametrize(
    "from_deg, expected",
    [(0.0, (-6.1, 0.0, 0.0)), (90.0, (0.0, -6.1, 0.0)), (180.0, (6.1, 0.0, 0.0)), (270.0, (0.0, 6.1, 0.0)),
     (-90.0, (0.0, 6.1, 0.0)), (450.0, (0.0, -6.1, 0.0))],
)
def test_constant_is_exactly_v0(from_deg, expected):
    wind = make_wind(WindConfig(model="constant", speed_m_s=6.1, from_deg=from_deg))
    out = run(wind, 0.001, 100)
    assert all(tuple(row) == expected for row in out.tolist())
    assert mean_wind_ned(6.1, from_deg) == expected


def test_constant_at_arbitrary_bearing():
    wind = make_wind(WindConfig(model="constant", speed_m_s=5.0, from_deg=30.0))
    n, e, d = wind.step(0.001, 0.001, (0.0, 0.0, 0.0))
    assert (n, e, d) == pytest.approx((-5 * math.cos(math.radians(30)), -5 * math.sin(math.radians(30)), 0.0))


# ---------------------------------------------------------------------------------------------
# every model: reproducible, reset replays, independent of the caller's random streams
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", WIND_MODELS)
def test_reproducible_reset_and_independent_of_global_rng(model):
    cfg = WindConfig(model=model, seed=11, gust_start_s=0.5, gust_duration_s=2.0)
    a = make_wind(cfg)
    assert isinstance(a, WindModel)
    ref = run(a, 0.001, 5000)  # > one 4096-step noise block
    a.reset()
    np.testing.assert_array_equal(run(a, 0.001, 5000), ref)

    b = make_wind(cfg)
    np.random.seed(123)
    random.seed(123)
    rows = []
    for k in range(5000):
        np.random.standard_normal(3)
        random.random()
        rows.append(b.step((k + 1) * 0.001, 0.001, (0.0, 0.0, -20.0)))
    np.testing.assert_array_equal(np.array(rows), ref)

    other = run(make_wind(WindConfig(model=model, seed=12, gust_start_s=0.5, gust_duration_s=2.0)), 0.001, 5000)
    if model in ("sines", "dryden"):
        assert not np.array_equal(other, ref)
    else:  # deterministic models ignore the seed
        np.testing.assert_array_equal(other, ref)


# ---------------------------------------------------------------------------------------------
# configuration validation
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs",
    [
        {"model": "turbulent"},
        {"model": 3},
        {"speed_m_s": -1.0},
        {"gust_m_s": -0.1},
        {"speed_m_s": float("nan")},
        {"gust_m_s": float("inf")},
        {"from_deg": float("nan")},
        {"from_deg": "north"},
        {"seed": -1},
        {"seed": 1.5},
        {"seed": True},
        {"sines_components": 0},
        {"sines_min_rad_s": 0.0},
        {"sines_min_rad_s": 3.0, "sines_max_rad_s": 1.0},
        {"sines_cross_ratio": -0.5},
        {"gust_duration_s": 0.0},
        {"gust_start_s": float("inf")},
        {"dryden_w20_m_s": -2.0},
        {"dryden_min_airspeed_m_s": 0.0},
    ],
)
def test_bad_config_raises_value_error(kwargs):
    with pytest.raises(ValueError) as err:
        WindConfig(**kwargs)
    assert "\n" not in str(err.value) and str(err.value)


def test_defaults_and_make_wind_type_check():
    cfg = WindConfig()
    assert (cfg.model, cfg.speed_m_s, cfg.gust_m_s, cfg.from_deg, cfg.seed) == ("sines", 6.1, 5.6, 0.0, 0)
    assert WIND_MODELS == ("sines", "dryden", "constant", "gust")
    with pytest.raises(TypeError):
        make_wind({"model": "sines"})
