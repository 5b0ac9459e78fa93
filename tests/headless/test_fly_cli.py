"""`gustguard fly`: the JSON contract, the table, and clear refusals of bad options."""
import json
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.slow]

RUN_KEYS = {"compensation", "attitude_rms_deg", "position_rms_m", "position_max_m", "estimate_nrmse",
            "sim_seconds", "wall_seconds"}


def gustguard(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "app.cli.main", *args], capture_output=True, text=True, timeout=timeout)


def test_json_is_exactly_one_object_with_the_contract_keys():
    r = gustguard("fly", "--duration", "8", "--compensation", "both", "--seed", "3", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)  # the whole stdout is one JSON object
    assert doc["config"]["seed"] == 3 and doc["config"]["duration_s"] == 8.0
    assert doc["config"]["observer"] == "dhgo-lag" and doc["config"]["h"] == 14.0  # the default compensation
    assert [run["compensation"] for run in doc["runs"]] == [False, True]
    for run in doc["runs"]:
        assert RUN_KEYS <= set(run)
        assert set(run["estimate_nrmse"]) == {"roll", "pitch", "yaw"}
        assert run["sim_seconds"] == 8.0
        assert 0 < run["attitude_rms_deg"] < 10 and 0 < run["position_rms_m"] <= run["position_max_m"]


def test_same_seed_same_numbers_and_other_seed_differs():
    a = json.loads(gustguard("fly", "--duration", "6", "--compensation", "on", "--seed", "1", "--json").stdout)
    b = json.loads(gustguard("fly", "--duration", "6", "--compensation", "on", "--seed", "1", "--json").stdout)
    c = json.loads(gustguard("fly", "--duration", "6", "--compensation", "on", "--seed", "2", "--json").stdout)
    assert a["runs"][0]["attitude_rms_deg"] == b["runs"][0]["attitude_rms_deg"]
    assert a["runs"][0]["attitude_rms_deg"] != c["runs"][0]["attitude_rms_deg"]


def test_table_without_json():
    r = gustguard("fly", "--duration", "6", "--compensation", "off", "--turbulence", "dryden", "--observer", "eso")
    assert r.returncode == 0, r.stderr
    assert "off (PID)" in r.stdout and "att RMS" in r.stdout


@pytest.mark.parametrize("args,reason", [
    (["--duration", "-5"], "duration"),
    (["--h", "0"], "h"),
    (["--h", "-3"], "h"),
    (["--c", "2.5"], "obs_c"),
    (["--c", "0"], "obs_c"),
    (["--turbulence", "hurricane"], "turbulence"),
    (["--observer", "kalman"], "observer"),
    (["--rate", "50"], "rate"),
    (["--wind-speed", "-1"], "speed"),
])
def test_invalid_options_exit_non_zero_with_one_line_reason(args, reason):
    r = gustguard("fly", *args, "--json")
    assert r.returncode != 0
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert reason in r.stderr
