"""``gustguard serve --gains FILE``: the dashboard's PID baseline flies the file's pid gains with
compensation off, the compensated side keeps its own, and ``/api/health`` says which baseline flies."""
from __future__ import annotations

import json
import subprocess

import httpx
import pytest

from app.cli.main import main
from app.control.params import SPEC_BY_NAME
from app.tune.gains_file import gains_document
from tests.support.dashboard_proc import REPO, ServerProcess, free_ports, gustguard_command

PID = {"att_kp": 7.5, "rate_kd": 25.0, "rate_ki": 120.0, "pos_kd": 2.4}
COMPENSATED = {"att_kp": 6.5}
SIDE_NAMES = ("att_kp", "rate_kd", "rate_ki", "pos_kd")


def _tuned_file(tmp_path):
    doc = gains_document(pid=PID, compensated=COMPENSATED, tuned_for={"margin_floor_ms": 25.0},
                         note="a file as gustguard tune writes it")
    f = tmp_path / "tuned.json"
    f.write_text(json.dumps(doc))
    return f


def _side(gains: dict) -> dict:
    return {name: gains[name] for name in SIDE_NAMES}


def _switch(server, enabled: bool) -> dict:
    r = httpx.put(server.base + "/api/compensation", json={"enabled": enabled}, headers=server.auth, timeout=10)
    assert r.status_code == 200, r.text
    return server.get("/api/gains")


@pytest.mark.slow
def test_serve_flies_the_files_pid_gains_as_the_labelled_baseline(tmp_path):
    f = _tuned_file(tmp_path)
    server = ServerProcess("--gains", str(f)).start()
    try:
        baseline = server.get("/api/health")["baseline"]
        assert baseline == {"label": "PID (tuned at equal margin)", "file": "tuned.json", "margin_floor_ms": 25.0,
                            "gains": {**PID}}
        on = server.get("/api/gains")
        assert on["comp_en"] == 1.0
        compensated = {n: SPEC_BY_NAME[n].default for n in SIDE_NAMES} | COMPENSATED
        assert _side(on) == compensated  # the compensated side keeps its own
        assert _side(_switch(server, False)) == PID  # off: the file's PID
        r = httpx.put(server.base + "/api/gains", json={"rate_kd": 27.0}, headers=server.auth, timeout=10)
        assert r.status_code == 200, r.text
        assert _side(_switch(server, True)) == compensated  # the edit stayed on the PID side
        assert _side(_switch(server, False)) == {**PID, "rate_kd": 27.0}
        state = server.get("/api/state")
        assert state["compensation"] is False and state["status"] != "starting"
    finally:
        server.stop()


@pytest.mark.slow
def test_serve_without_gains_reports_the_default_baseline():
    server = ServerProcess().start()
    try:
        baseline = server.get("/api/health")["baseline"]
        assert baseline == {"label": "PID (default gains)", "file": None, "margin_floor_ms": None, "gains": {}}
        off = _switch(server, False)
        assert _side(off) == {n: SPEC_BY_NAME[n].default for n in SIDE_NAMES}
    finally:
        server.stop()


def test_a_hand_written_pid_section_is_not_called_tuned(tmp_path):
    from app.live.baseline import serve_gains

    f = tmp_path / "mine.json"
    f.write_text(json.dumps({"pid": {"gains": {"rate_ki": 90}}}))
    chosen = serve_gains(f)
    assert chosen.baseline.label == "PID (gains from mine.json)" and chosen.baseline.margin_floor_ms is None
    assert chosen.changes == () and dict(chosen.baseline.gains) == {"rate_ki": 90.0}
    f.write_text(json.dumps({"compensated": {"observer": "dhgo"}}))
    assert serve_gains(f).baseline.label == "PID (default gains)" and serve_gains(f).observer == "dhgo"
    with pytest.raises(ValueError, match="contradicts --observer"):
        serve_gains(f, observer="eso")


@pytest.mark.parametrize("doc,why", [
    ("{not json", "not JSON"),
    ({"pid": {"gains": {"nosuch": 1}}}, "unknown gain 'nosuch'"),
    ({"pid": {"gains": {"rate_ki": 1e6}}}, "rate_ki"),
    ({"format": "other/9"}, "format"),
])
def test_a_bad_gains_file_exits_2_with_one_line(doc, why, tmp_path, capsys):
    f = tmp_path / "bad.json"
    f.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    port, viser_port = free_ports(2)
    rc = main(["serve", "--gains", str(f), "--port", str(port), "--viser-port", str(viser_port),
               "--log-dir", str(tmp_path / "logs")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and why in err and str(f) in err


def test_the_real_command_refuses_an_unknown_file_with_one_line(tmp_path):
    port, viser_port = free_ports(2)
    missing = tmp_path / "none.json"
    r = subprocess.run([*gustguard_command(), "serve", "--gains", str(missing), "--port", str(port),
                        "--viser-port", str(viser_port), "--log-dir", str(tmp_path / "logs")],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "no such file" in r.stderr and str(missing) in r.stderr


@pytest.mark.slow
def test_a_fault_that_turns_compensation_off_hands_over_to_the_baselines_gains(tmp_path):
    from tests.support.dashboard_proc import wait_for

    from app.live.baseline import serve_gains
    from app.live.flight import LoopConfig, SimFlightLoop

    chosen = serve_gains(_tuned_file(tmp_path))
    loop = SimFlightLoop(LoopConfig(gain_changes=chosen.changes, baseline=chosen.baseline))
    loop.start()
    try:
        assert wait_for(lambda: loop.snapshot().loop_hz > 0, timeout_s=120)
        assert _side(dict(loop.vehicle.fc.gains))["att_kp"] == COMPENSATED["att_kp"]
        loop.inject_sensor_fault("roll_rad", float("nan"))
        assert wait_for(lambda: not loop.snapshot().compensation, timeout_s=20)
        assert _side(dict(loop.vehicle.fc.gains)) == PID and _side(loop.snapshot().gains) == PID
        assert any("compensation off" in a for a in loop.snapshot().alerts)
    finally:
        loop.stop()


def test_gains_are_refused_for_a_vehicle(tmp_path, capsys):
    f = _tuned_file(tmp_path)
    port, viser_port, udp = free_ports(3)
    rc = main(["serve", "--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{udp}", "--gains", str(f),
               "--port", str(port), "--viser-port", str(viser_port), "--log-dir", str(tmp_path / "logs")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "--gains is for the built-in simulator" in err
