"""The issue's acceptance numbers in the seed's wind (22 km/h mean, 20 km/h gusts), several seeds.

Compensation must cut attitude RMS by ≥ 40 % and hover position RMS by ≥ 20 % against the
PID baseline, with roll/pitch estimate NRMSE ≤ 0.15 at h = 30.
"""
import pytest

from app.headless.fly import FlyConfig, fly

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def results():
    return {seed: fly(FlyConfig(duration_s=60.0, seed=seed, compensation="both")) for seed in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_compensation_cuts_attitude_rms_by_40_percent(results, seed):
    off, on = results[seed]["runs"]
    assert on["attitude_rms_deg"] <= 0.6 * off["attitude_rms_deg"]


@pytest.mark.parametrize("seed", SEEDS)
def test_compensation_cuts_hover_position_rms_by_20_percent(results, seed):
    off, on = results[seed]["runs"]
    assert on["position_rms_m"] <= 0.8 * off["position_rms_m"]


@pytest.mark.parametrize("seed", SEEDS)
def test_estimate_tracks_the_true_disturbance(results, seed):
    on = results[seed]["runs"][1]
    assert on["estimate_nrmse"]["roll"] <= 0.15
    assert on["estimate_nrmse"]["pitch"] <= 0.15
