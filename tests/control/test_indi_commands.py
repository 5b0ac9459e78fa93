"""INDI wherever a controller is chosen: ``margins --observer indi``, ``fly --observer indi --json``,
``sweep --observer indi``, and the dashboard (``serve --observer indi``: the margins route and the
compensation switch's label)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.cli_in_process import run_cli
from tests.support.dashboard_proc import ServerProcess

from app.view.panel import observer_flown, switch_label

REPO = Path(__file__).resolve().parents[2]
MARGIN_KEYS = ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "motor_lag_limit_s", "disk_alpha")


def _gustguard(*args: str, timeout_s: float = 600.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app.cli.main", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout_s)


def test_margins_of_indi_report_the_quantities_of_the_others(capsys):
    out = run_cli(capsys, "margins", "--observer", "indi", "--json")
    assert out.returncode == 0, out.stderr
    runs = {r["compensation"]: r for r in json.loads(out.stdout)["runs"]}
    indi, pid = runs[True]["margins"], runs[False]["margins"]
    for axis in ("roll", "pitch"):
        assert indi[axis]["stable"] and all(indi[axis][k] is not None for k in MARGIN_KEYS[1:]), indi[axis]
        assert indi[axis]["delay_margin_s"] > 0.005 and indi[axis]["motor_lag_limit_s"] > 0.04
    assert indi["worst_roll_pitch"]["delay_margin_s"] != pid["worst_roll_pitch"]["delay_margin_s"]
    # a lower cutoff changes INDI's loop (and nothing of the PID's)
    low = json.loads(run_cli(capsys, "margins", "--observer", "indi", "--json", "--gain", "indi_fc_hz=10").stdout)
    low_runs = {r["compensation"]: r["margins"] for r in low["runs"]}
    assert low_runs[True]["roll"]["delay_margin_s"] != indi["roll"]["delay_margin_s"]
    assert low_runs[False]["roll"] == pid["roll"]


def test_margins_refuse_a_bad_cutoff_in_one_line(capsys):
    out = run_cli(capsys, "margins", "--observer", "indi", "--gain", "indi_fc_hz=-5")
    assert out.returncode == 2 and "indi_fc_hz" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.slow
def test_fly_and_sweep_fly_indi_and_report_its_margins():
    fly = _gustguard("fly", "--observer", "indi", "--duration", "6", "--json")
    assert fly.returncode == 0, fly.stderr
    runs = {r["compensation"]: r for r in json.loads(fly.stdout)["runs"]}
    assert runs[True]["attitude_rms_deg"] < runs[False]["attitude_rms_deg"]
    assert runs[True]["margins"]["worst_roll_pitch"]["stable"]
    sweep = _gustguard("sweep", "--observer", "indi", "--wind-speed", "6", "--turbulence", "sines", "--seeds", "2",
                       "--h", "10,30", "--c", "0.5,1", "--duration", "6", "--workers", "1", "--json")
    assert sweep.returncode == 0, sweep.stderr
    listed = json.loads(sweep.stdout)["cases"]
    assert len(listed) == 2  # the PID and INDI: h and c do not act on INDI, so it is not repeated over them
    cases = {c["compensation"]: c for c in listed}
    assert cases["on"]["attitude_rms_deg"]["median"] < cases["off"]["attitude_rms_deg"]["median"]
    margin_ms = runs[True]["margins"]["worst_roll_pitch"]["delay_margin_s"] * 1e3
    assert cases["on"]["robustness"]["delay_margin_ms"] == pytest.approx(margin_ms)  # INDI's, not a DHGO's


def test_the_compensation_switch_names_what_it_flies():
    from app.live.flight import LoopConfig, SimFlightLoop
    from app.live.holder import SourceHolder
    from app.vehicles.mavlink_link.source import MavlinkSource

    sim = SourceHolder(SimFlightLoop(LoopConfig(observer="indi"), build_now=False))  # not started
    assert switch_label("comp_en", observer_flown(sim)) == "Compensation (INDI)"
    assert "DHGO" in switch_label("comp_en", "dhgo-lag")
    vehicle = MavlinkSource("udpin:127.0.0.1:14550")  # not started: no socket, no thread
    try:
        assert observer_flown(SourceHolder(vehicle)) is None
    finally:
        vehicle.io.close()
    assert switch_label("comp_en", None) == "Compensation (DHGO)"  # a vehicle's ground-side DHGO
    assert switch_label("comp_pos", "indi") == "Position compensation"


@pytest.fixture(scope="module")
def server():
    srv = ServerProcess("--observer", "indi").start(timeout_s=240)
    yield srv
    srv.stop()


@pytest.mark.slow
def test_the_dashboard_flies_indi_and_reports_its_margins(http):
    """``serve --observer indi``: the gain card's margins route evaluates INDI's loop (the current
    gains, a candidate cutoff, the PID it switches to), and refuses a bad cutoff naming it."""
    m = http.post("/api/margins", json={}).json()
    assert m["observer"] == "indi" and m["compensation"] is True, m
    assert m["margins"]["worst_roll_pitch"]["stable"]
    low = http.post("/api/margins", json={"gains": {"indi_fc_hz": 10}}).json()
    assert low["margins"]["roll"]["delay_margin_s"] != m["margins"]["roll"]["delay_margin_s"]
    bad = http.post("/api/margins", json={"gains": {"indi_fc_hz": 500}})
    assert bad.status_code == 422 and "indi_fc_hz" in bad.text
    pid = http.post("/api/margins", json={"observer": "indi", "compensation": False}).json()
    assert pid["margins"]["roll"]["stable"] and pid["margins"]["roll"] != m["margins"]["roll"]
