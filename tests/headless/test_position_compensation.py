"""The issue's acceptance numbers for position compensation, in the seed's wind (22 km/h mean,
20 km/h gusts), and ``gustguard fly --position-compensation``.

Attitude + position compensation against the PID baseline: navigation-position RMS at least
50 % lower in the sinusoid wind and 30 % lower in Dryden turbulence. (Attitude-only compensation
is the unchanged code path, held to its numbers by test_paper_reproduction.py.)
"""
import json
import subprocess
import sys

import pytest

from app.headless.fly import FlyConfig, fly_hover

CASES = [("sines", 0), ("sines", 1), ("dryden", 0), ("dryden", 1)]
REQUIRED_CUT = {"sines": 0.5, "dryden": 0.3}


@pytest.fixture(scope="module")
def results():
    out = {}
    for turbulence, seed in CASES:
        cfg = FlyConfig(duration_s=30.0, turbulence=turbulence, seed=seed)
        out[turbulence, seed] = (fly_hover(cfg, False, False), fly_hover(cfg, True, True))
    return out


@pytest.mark.parametrize("turbulence,seed", CASES)
def test_attitude_and_position_compensation_cut_the_nav_position_rms(results, turbulence, seed):
    pid, both = results[turbulence, seed]
    assert both["position_compensation"] and both["compensation"] and not pid["position_compensation"]
    assert both["position_rms_m"] <= (1.0 - REQUIRED_CUT[turbulence]) * pid["position_rms_m"]
    assert not both["alerts"]


@pytest.mark.parametrize("turbulence,seed", CASES)
def test_the_wind_estimate_is_valid_and_follows_the_gusty_wind(results, turbulence, seed):
    for run in results[turbulence, seed]:
        w = run["wind_estimate_error"]
        assert w["valid_fraction"] > 0.9
        assert w["speed_error_rms_m_s"] < 3.0  # the mean wind is 6.1 m/s with 5.6 m/s gusts
        assert abs(w["final_bearing_error_deg"]) < 45.0


def gustguard(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "app.cli.main", *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_fly_both_and_both_gives_the_four_combinations_with_their_metrics():
    r = gustguard("fly", "--duration", "7", "--compensation", "both", "--position-compensation", "both", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["config"]["position_compensation"] == "both"
    flags = [(run["compensation"], run["position_compensation"]) for run in doc["runs"]]
    assert flags == [(False, False), (True, False), (False, True), (True, True)]
    for run in doc["runs"]:
        assert run["tilt_rms_deg"] > 0 and run["body_rate_rms_deg_s"] > 0
        assert set(run["wind_estimate_error"]) >= {"speed_error_rms_m_s", "bearing_error_rms_deg", "valid_fraction"}


@pytest.mark.slow
def test_fly_default_keeps_the_paper_comparison():
    r = gustguard("fly", "--duration", "6", "--json")
    assert r.returncode == 0, r.stderr
    runs = json.loads(r.stdout)["runs"]
    assert [(x["compensation"], x["position_compensation"]) for x in runs] == [(False, False), (True, False)]


@pytest.mark.slow
def test_fly_table_shows_the_position_switch():
    r = gustguard("fly", "--duration", "6", "--compensation", "on", "--position-compensation", "on")
    assert r.returncode == 0, r.stderr
    assert "pos comp" in r.stdout and "tilt" in r.stdout


@pytest.mark.slow
def test_fly_refuses_a_bad_position_compensation_value_in_one_line():
    r = gustguard("fly", "--position-compensation", "maybe", "--json")
    assert r.returncode != 0 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "position-compensation" in lines[0]
