"""The flight recorder, fault handling and replay end to end, against real ``gustguard serve``
processes: a NaN sensor value (serve --fault-injection) → fallback + alert, the loop keeps
its rate, the alert is logged; logs list and download, path traversal refused; a server
killed with SIGKILL loses ≤ 1 s; a second server replays that log and its frames are the
recorded rows.
"""
from __future__ import annotations

import json
import math
import threading
import time

import httpx
import pytest
from websockets.sync.client import connect

from app.api.state_json import state_dict
from app.recording.columns import COLUMNS
from app.recording.reader import read_events, read_telemetry
from tests.support.dashboard_proc import CHROMIUM_ARGS, ServerProcess, wait_for
from tests.support.viser_client import RawViserClient

pytestmark = [pytest.mark.slow]


@pytest.fixture(scope="module")
def log_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("flight-logs")


@pytest.fixture(scope="module")
def server(log_dir):
    srv = ServerProcess("--fault-injection", log_dir=log_dir).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def operator(server):
    with httpx.Client(base_url=server.base, timeout=15.0, headers=server.auth) as client:
        yield client


def session_of(client) -> str:
    return client.get("/api/recording").json()["session"]



# -- faults ---------------------------------------------------------------------------------------

def test_nan_sensor_value_falls_back_alerts_and_the_loop_keeps_flying(server, operator, log_dir):
    wait_for(lambda: operator.get("/api/health").json()["loop_hz"] > 0, 15)
    s0 = operator.get("/api/state").json()
    assert s0["compensation"] is True and not s0["alerts"]
    r = operator.post("/api/debug/inject", json={"sensor": "roll", "value": "nan", "duration_s": 0.2})
    assert r.status_code == 200, r.text
    s = wait_for(lambda: (x := operator.get("/api/state").json())["alerts"] and x)
    assert s["compensation"] is False and s["gains"]["comp_en"] == 0.0  # the PID baseline took over
    assert len(s["alerts"]) == 1, s["alerts"]  # one alert for the episode, not one per tick
    assert "non-finite" in s["alerts"][0] and "compensation off" in s["alerts"][0]
    # the loop keeps running, the vehicle keeps hovering (2 simulated seconds: however long a loaded box takes)
    t1 = s["t"]
    s2 = wait_for(lambda: (x := operator.get("/api/state").json())["t"] > t1 + 2.0 and x, 30)
    assert operator.get("/api/health").json()["loop_hz"] > 0  # still ticking (t advanced above)
    assert abs(s2["attitude_deg"]["roll"]) < 20 and -12 < s2["position_m"]["d"] < -8
    loop = operator.get("/api/debug/loop", params={"last": 2000}).json()
    print(f"after the NaN: loop {loop['loop_hz']:.0f} Hz, lateness {loop['lateness_ms']}")
    # the fault and who injected it are in the log
    events = read_events(log_dir / session_of(operator) / "events.jsonl")
    alert = [e for e in events if e["what"] == "alert"]
    assert len(alert) == 1 and alert[0]["who"] == "system" and "non-finite" in alert[0]["new"]
    inject = [e for e in events if e["what"] == "fault_injection"]
    assert inject[0]["who"] == "operator@127.0.0.1" and inject[0]["new"]["value"] == "nan"
    # the event is stamped with the flight time of the latest published snapshot (every 10 ms, and
    # later on a loaded machine), which may already show the fault: the same moment, ± 0.1 s
    assert abs(alert[0]["t_s"] - inject[0]["t_s"]) < 0.1
    # the firmware's fallback changed a gain without any operator: the recorder wrote it
    assert events[0]["what"] == "session_start" and events[0]["new"]["gains"]["comp_en"] == 1.0
    fallback = [e for e in events if e["what"] == "gains_in_force"]
    assert [(e["t_s"], e["old"], e["new"]) for e in fallback] == [(alert[0]["t_s"], {"comp_en": 1.0}, {"comp_en": 0.0})]
    # the operator turns compensation back on: an event with old → new
    assert operator.put("/api/compensation", json={"enabled": True}).json() == {"enabled": True}
    # (not necessarily the last line: the recorder's own gains_in_force event may follow it)
    switched = wait_for(lambda: [e for e in read_events(log_dir / session_of(operator) / "events.jsonl")
                                 if e["what"] == "compensation"])
    assert len(switched) == 1
    assert {"who": "operator@127.0.0.1", "old": False, "new": True}.items() <= switched[0].items()
    # a second fault is a second alert (and a second event)
    operator.post("/api/debug/inject", json={"sensor": "q", "value": "inf"})
    wait_for(lambda: len(operator.get("/api/state").json()["alerts"]) == 2)
    wait_for(lambda: sum(e["what"] == "alert" for e in read_events(log_dir / session_of(operator) / "events.jsonl"))
             == 2)
    operator.put("/api/compensation", json={"enabled": True})


def test_a_fallback_after_the_operator_turned_compensation_back_on_is_a_new_alert(server, operator):
    """A fault that persists re-raises the same alert every tick; one alert per episode — unless
    the fault changes something again: the operator turns compensation back on during it and
    the firmware turns it off again. That must be news, not folded into the old alert."""
    assert operator.put("/api/compensation", json={"enabled": True}).json() == {"enabled": True}
    n0 = len(operator.get("/api/state").json()["alerts"])
    assert operator.post("/api/debug/inject", json={"sensor": "roll", "value": "nan", "duration_s": 1.5}).status_code == 200
    s = wait_for(lambda: (x := operator.get("/api/state").json())["compensation"] is False and len(x["alerts"]) > n0 and x)
    n1 = len(s["alerts"])
    time.sleep(0.3)  # the fault goes on (it lasts 1.5 s): still one alert for it
    assert len(operator.get("/api/state").json()["alerts"]) == n1
    assert operator.put("/api/compensation", json={"enabled": True}).status_code == 200  # during the fault
    s = wait_for(lambda: (x := operator.get("/api/state").json())["compensation"] is False and len(x["alerts"]) > n1 and x)
    assert len(s["alerts"]) == n1 + 1 and "compensation off" in s["alerts"][-1], s["alerts"]
    # the fault lasts 1.5 s of simulated time: on a loaded box the loop's clock runs behind the wall's, so
    # wait for it to end rather than sleeping 1.5 s; then compensation can be turned back on and stays on
    time.sleep(1.5)
    wait_for(lambda: operator.put("/api/compensation", json={"enabled": True}).json() == {"enabled": True},
             timeout_s=20.0, interval_s=0.2)
    time.sleep(0.2)
    assert operator.get("/api/state").json()["compensation"] is True


def test_fault_injection_is_validated_and_off_by_default(server, operator):
    for bad in ({"sensor": "altimeter", "value": "nan"}, {"sensor": "roll", "value": "broken"},
                {"sensor": "roll", "value": "nan", "duration_s": 0}, {"sensor": "roll"}):
        assert operator.post("/api/debug/inject", json=bad).status_code == 422, bad
    assert httpx.post(server.base + "/api/debug/inject", json={"sensor": "roll", "value": "nan"}).status_code == 401


# -- logs -----------------------------------------------------------------------------------------

def test_logs_are_listed_and_downloadable(server, operator, log_dir):
    name = session_of(operator)
    listing = httpx.get(server.base + "/api/logs", timeout=10).json()  # a viewer may list and download
    assert listing["recording"]["recording"] is True and listing["recording"]["session"] == name
    assert name in [s["name"] for s in listing["sessions"]]
    r = httpx.get(f"{server.base}/api/logs/{name}/telemetry.csv", timeout=10)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert name in r.headers["content-disposition"]
    lines = r.text.splitlines()
    assert lines[0].split(",") == COLUMNS and len(lines) > 300  # 100 Hz for several seconds
    assert (log_dir / name / "telemetry.csv").read_bytes().startswith(r.content)  # the file, as written so far
    r = httpx.get(f"{server.base}/api/logs/{name}/events.jsonl", timeout=10)
    assert r.status_code == 200
    assert any(json.loads(line)["what"] == "fault_injection" for line in r.text.splitlines())


@pytest.mark.parametrize("path", [
    "/api/logs/..%2F..%2Fetc/telemetry.csv",
    "/api/logs/%2E%2E/telemetry.csv",
    "/api/logs/../../etc/passwd",
    "/api/logs/gustguard-20200101-000000/telemetry.csv",  # well-formed, not there
    "/api/logs/gustguard-20200101-000000%2F..%2F..%2Fx/telemetry.csv",
    "/api/logs/{session}/session.json",  # only the two documented files
    "/api/logs/{session}/..%2F..%2F..%2Fetc%2Fpasswd",
    "/api/logs/{session}%00/telemetry.csv",
    "/api/logs/etc/passwd",
])
def test_path_traversal_is_refused(server, operator, path):
    url = server.base + path.replace("{session}", session_of(operator))
    # with the token: refused even for the operator (and a viewer's downloads are rate-limited after four)
    r = httpx.get(url, timeout=10, headers=server.auth)
    assert r.status_code in (404, 422), (path, r.status_code)
    assert "root:" not in r.text


# -- SIGKILL -------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def killed(server, operator, log_dir):
    """Fly ~3 s more, poll /api/state up to the kill, SIGKILL. Returns (session, last t seen)."""
    name = session_of(operator)
    last_seen = [0.0]
    stop = threading.Event()

    def poll() -> None:
        with httpx.Client(base_url=server.base, timeout=2.0) as c:
            while not stop.is_set():
                try:
                    last_seen[0] = c.get("/api/state").json()["t"]
                except Exception:
                    return  # the server is gone
    thread = threading.Thread(target=poll, daemon=True)
    thread.start()
    time.sleep(3.0)
    seen = last_seen[0]
    server.kill()  # no shutdown code runs: no flush, no close
    stop.set()
    thread.join(5)
    return name, max(seen, last_seen[0])


def test_the_recorder_survives_sigkill_with_at_most_a_second_lost(killed, log_dir):
    name, last_seen = killed
    frames = list(read_telemetry(log_dir / name / "telemetry.csv"))  # a torn last line is skipped
    last_recorded = frames[-1].t_s
    lost = last_seen - last_recorded
    print(f"SIGKILL: last t seen {last_seen:.3f} s, last t recorded {last_recorded:.3f} s, lost {lost * 1000:.0f} ms")
    assert lost <= 1.0
    dts = [b.t_s - a.t_s for a, b in zip(frames, frames[1:])]
    assert max(dts) < 0.05  # no hole: every published snapshot is there (100 Hz)
    assert len(read_events(log_dir / name / "events.jsonl")) >= 3


# -- replay -----------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def replayer(killed, log_dir):
    srv = ServerProcess(log_dir=log_dir).start()  # a new process on the same logs
    yield srv
    srv.stop()


def replayed_frames(srv, seconds: float) -> list[dict]:
    frames = []
    with connect(srv.ws_base + "/api/stream", open_timeout=10) as ws:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            f = json.loads(ws.recv(timeout=5))
            if f["source"] == "replay":
                frames.append(f)
    return frames


def test_replay_reproduces_the_recorded_flight(replayer, killed, log_dir):
    name, _ = killed
    auth = replayer.auth
    # as the stream sends it (a non-finite value, e.g. the injected NaN, is null)
    recorded = {f.t_s: state_dict(f) for f in read_telemetry(log_dir / name / "telemetry.csv")}
    assert name in [s["name"] for s in httpx.get(replayer.base + "/api/logs", timeout=10).json()["sessions"]]
    r = httpx.post(replayer.base + "/api/replay", json={"name": name, "speed": 2.0}, headers=auth, timeout=10)
    assert r.status_code == 200, r.text
    info = r.json()
    assert info["active"] and info["name"] == name and info["speed"] == 2.0
    try:
        frames = replayed_frames(replayer, 2.0)
        assert len(frames) > 40  # the stream keeps its rate
        ts = [f["t"] for f in frames]
        assert all(b >= a for a, b in zip(ts, ts[1:]))
        span = ts[-1] - ts[0]
        assert 3.0 < span < 5.0, span  # 2 s of wall time at 2× ≈ 4 s of flight
        keys = ("attitude_deg", "attitude_ref_deg", "position_m", "disturbance", "estimate", "compensation",
                "q_wxyz", "motor_thrust_n", "velocity_m_s")
        for f in frames:
            row = recorded[f["t"]]  # every replayed frame is a recorded row, at its own time
            for k in keys:
                assert f[k] == row[k], (f["t"], k, f[k], row[k])
        # the 3D view follows: a viser tab receives the replayed pose (viser z = up = −d); compared
        # with the replay paused, so that a vehicle moving fast (a fault drill) cannot outrun the view
        tab = RawViserClient(f"ws://127.0.0.1:{replayer.viser_port}")
        try:
            assert httpx.post(replayer.base + "/api/pause", json={"paused": True}, headers=auth,
                              timeout=10).status_code == 200
            time.sleep(1.0)
            state = httpx.get(replayer.base + "/api/state", timeout=10).json()
            quad = wait_for(lambda: tab.positions.get("/quad"))
            assert state["source"] == "replay"
            assert quad[2] == pytest.approx(-state["true_position_m"]["d"], abs=0.05)
            assert quad[1] == pytest.approx(state["true_position_m"]["n"], abs=0.05)  # north → viser y
            assert httpx.post(replayer.base + "/api/pause", json={"paused": False}, headers=auth,
                              timeout=10).status_code == 200
        finally:
            tab.close()
        # speed, pause and read-only
        assert httpx.put(replayer.base + "/api/replay", json={"speed": 8.0}, headers=auth,
                         timeout=10).json()["speed"] == 8.0
        assert httpx.put(replayer.base + "/api/gains", json={"obs_h": 20.0}, headers=auth,
                         timeout=10).status_code == 409
        assert httpx.put(replayer.base + "/api/replay", json={"speed": 0}, headers=auth, timeout=10).status_code == 422
        assert httpx.post(replayer.base + "/api/replay", json={"name": "gustguard-19990101-000000"}, headers=auth,
                          timeout=10).status_code == 404
        assert httpx.post(replayer.base + "/api/pause", json={"paused": True}, headers=auth,
                          timeout=10).status_code == 200
        t_paused = httpx.get(replayer.base + "/api/state", timeout=10).json()["t"]
        time.sleep(0.3)
        assert httpx.get(replayer.base + "/api/state", timeout=10).json()["t"] == t_paused
    finally:
        r = httpx.post(replayer.base + "/api/replay/stop", headers=auth, timeout=10)
    assert r.status_code == 200 and r.json()["active"] is False
    live = httpx.get(replayer.base + "/api/state", timeout=10).json()
    assert live["source"] == "sim" and not math.isclose(live["t"], t_paused)
    # the new session logged the replay, who started it and who stopped it
    events_path = log_dir / httpx.get(replayer.base + "/api/recording", timeout=10).json()["session"] / "events.jsonl"
    replay_events = wait_for(lambda: (e := [x for x in read_events(events_path) if x["what"] == "replay"])
                             and e[-1]["new"] is None and e)
    assert replay_events[0]["new"]["name"] == name and replay_events[0]["who"] == "operator@127.0.0.1"


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.skipif(not __import__("pathlib").Path("/usr/bin/chromium").exists(), reason="no /usr/bin/chromium")
def test_the_page_shows_replay_with_a_speed_control(replayer, killed):
    name, _ = killed
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path="/usr/bin/chromium", args=CHROMIUM_ARGS)
        page = b.new_page()
        try:
            page.goto(f"{replayer.base}/?view=0&token={replayer.token}", timeout=60_000)
            page.wait_for_function("() => window.__gustguard && window.__gustguard.streamFrames > 3", timeout=60_000)
            assert page.locator("#st-replay").is_hidden()
            button = page.locator(f"button.replay-btn[data-name='{name}']")
            button.wait_for(timeout=20_000)
            button.click(timeout=20_000)
            page.wait_for_function("() => !document.querySelector('#st-replay').hidden", timeout=20_000)
            page.wait_for_function("() => document.querySelector('#st-replay').textContent === 'REPLAY 1×'",
                                   timeout=20_000)
            assert page.locator("#replay-name").inner_text() == name
            assert page.locator("#card-replay").is_visible()
            page.select_option("#replay-speed", "4")
            page.wait_for_function("() => document.querySelector('#st-replay').textContent === 'REPLAY 4×'",
                                   timeout=20_000)
            assert httpx.get(replayer.base + "/api/replay", timeout=10).json()["speed"] == 4.0
            page.locator("#btn-replay-stop").click(timeout=20_000)
            page.wait_for_function("() => document.querySelector('#st-replay').hidden", timeout=20_000)
            assert httpx.get(replayer.base + "/api/state", timeout=10).json()["source"] == "sim"
        finally:
            b.close()
            httpx.post(replayer.base + "/api/replay/stop", headers=replayer.auth, timeout=10)
