"""The dashboard's HTTP/WebSocket API against a real ``gustguard serve`` (uvicorn + viser + the
real-time simulator loop) on free ports."""
from __future__ import annotations

import dataclasses
import json
import math
import socket
import time

import httpx
import pytest
from websockets.sync.client import connect

from app.control.params import PARAM_SPECS, default_gains, updated_gains
from app.live.snapshot import Snapshot
from app.live.source import NotSupported, SourceUnavailable
from tests.support.dashboard_in_process import in_process_dashboard
from tests.support.dashboard_proc import ServerProcess, wait_for

AXES = ("roll", "pitch", "yaw")


def state(http) -> dict:
    r = http.get("/api/state")
    assert r.status_code == 200
    return r.json()



def stream_frames(server, duration_s: float) -> list[dict]:
    frames = []
    with connect(server.ws_base + "/api/stream", open_timeout=10) as ws:
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            frames.append(json.loads(ws.recv(timeout=5)))
    return frames


# -- read-only routes ---------------------------------------------------------------------------

def test_health_reports_the_simulator_at_its_real_time_rate(http):
    # the loop's rate is measured over its last ~2 s of ticks: give it that long after start-up. Only
    # that it runs is asserted here (a loaded machine slows it); its real-time rate is bench/bench_dashboard.py's
    h = wait_for(lambda: (r := http.get("/api/health").json())["loop_hz"] > 0 and r, timeout_s=15)
    assert h["status"] == "ok"
    assert h["source"] == "sim"
    assert isinstance(h["viser_port"], int)


def test_state_has_the_contract_fields_and_moves(http):
    s1 = state(http)
    for key in ("t", "attitude_deg", "position_m", "disturbance", "estimate", "compensation", "gains", "wind"):
        assert key in s1, key
    assert set(s1["attitude_deg"]) == set(AXES)
    assert set(s1["position_m"]) == {"n", "e", "d"}
    assert set(s1["disturbance"]) == set(AXES) and set(s1["estimate"]) == set(AXES)
    assert isinstance(s1["compensation"], bool)
    assert {"speed_m_s", "gust_m_s", "from_deg", "model"} <= set(s1["wind"])
    # hovering near the 10 m hold point, in degrees (not radians), in the seed's wind
    assert -12.0 < s1["position_m"]["d"] < -8.0
    assert all(abs(s1["attitude_deg"][a]) < 30.0 for a in ("roll", "pitch"))
    assert s1["wind"]["speed_m_s"] == pytest.approx(6.1)
    time.sleep(0.3)
    s2 = state(http)
    assert s2["t"] > s1["t"] + 0.15
    assert s2["attitude_deg"] != s1["attitude_deg"]


def test_params_are_the_spec(http):
    got = http.get("/api/params").json()
    assert got == [dataclasses.asdict(p) for p in PARAM_SPECS]


def test_gains_match_state(http):
    gains = http.get("/api/gains").json()
    assert set(gains) == {p.name for p in PARAM_SPECS}
    assert gains == state(http)["gains"]


def test_debug_loop_reports_timing(http):
    wait_for(lambda: http.get("/api/debug/loop").json()["ticks"] > 2500)
    d = http.get("/api/debug/loop", params={"last": 2000}).json()
    assert d["source"] == "sim"
    assert d["samples"] == 2000
    assert d["ticks"] > 2000
    assert set(d["lateness_ms"]) == {"p50", "p90", "p99", "p999", "max"}
    assert 0 <= d["lateness_ms"]["p50"] <= d["lateness_ms"]["p99"] <= d["lateness_ms"]["max"]
    assert http.get("/api/debug/loop", params={"last": 1}).status_code == 422


def test_openapi_docs_and_page_are_served(http, server):
    assert http.get("/docs").status_code == 200
    spec = http.get("/openapi.json").json()
    for path in ("/api/health", "/api/state", "/api/gains", "/api/compensation", "/api/wind", "/api/reset",
                 "/api/pause", "/api/params"):
        assert path in spec["paths"], path
    gains_schema = spec["paths"]["/api/gains"]["put"]["requestBody"]["content"]["application/json"]["schema"]
    assert gains_schema["properties"]["obs_h"]["anyOf"][0]["maximum"] == 60.0  # from the spec
    page = http.get("/")
    assert page.status_code == 200 and 'id="comp-switch"' in page.text
    assert http.get("/app.js").status_code == 200
    assert http.get("/style.css").status_code == 200
    viser_page = httpx.get(server.viser_url, timeout=10)
    assert viser_page.status_code == 200 and "<html" in viser_page.text.lower()


# -- gains ------------------------------------------------------------------------------------------

def test_put_gains_is_a_partial_update(http):
    before = http.get("/api/gains").json()
    r = http.put("/api/gains", json={"obs_h": 25.0, "att_kp": 7.0})
    assert r.status_code == 200, r.text
    after = r.json()
    assert after["obs_h"] == 25.0 and after["att_kp"] == 7.0
    assert {k: v for k, v in after.items() if k not in ("obs_h", "att_kp")} == \
           {k: v for k, v in before.items() if k not in ("obs_h", "att_kp")}
    assert state(http)["gains"]["obs_h"] == 25.0
    assert http.put("/api/gains", json={"obs_h": before["obs_h"], "att_kp": before["att_kp"]}).status_code == 200
    assert http.get("/api/gains").json() == before


@pytest.mark.parametrize("body, reason", [
    ({"no_such_gain": 1.0}, "no_such_gain: unknown parameter"),
    ({"obs_h": 1000.0}, "obs_h: 1000 outside [1, 60]"),
    ({"obs_c": 2.0}, "obs_c: 2 outside"),  # c > 1.5 diverges: refused
    ({"obs_h": 20.0, "att_kp": 99.0}, "att_kp: 99 outside"),  # one bad value: the good one is not applied
    ({"obs_h": "fast"}, "obs_h: expected a number"),
    ({"obs_h": None}, "obs_h: expected a number"),
    ({"comp_en": 0.5}, "comp_en: must be a whole number"),
    ([1, 2], "expected a JSON object"),
    ("{obs_h: 3", "malformed JSON"),
])
def test_bad_gains_are_refused_with_the_reason_and_change_nothing(http, body, reason):
    before = http.get("/api/gains").json()
    if isinstance(body, str):
        r = http.put("/api/gains", content=body, headers={"content-type": "application/json"})
    else:
        r = http.put("/api/gains", json=body)
    assert r.status_code == 422, r.text
    msgs = [d["msg"] for d in r.json()["detail"]]
    assert any(reason in m for m in msgs), msgs
    assert http.get("/api/gains").json() == before
    assert state(http)["gains"] == before


# -- compensation, wind, pause, reset -----------------------------------------------------------------

def test_compensation_switch(http):
    try:
        r = http.put("/api/compensation", json={"enabled": False})
        assert r.status_code == 200 and r.json() == {"enabled": False}
        s = state(http)
        assert s["compensation"] is False and s["gains"]["comp_en"] == 0.0
        r = http.put("/api/compensation", json={"enabled": True})
        assert r.json() == {"enabled": True}
        assert state(http)["compensation"] is True
    finally:
        http.put("/api/compensation", json={"enabled": True})


@pytest.mark.parametrize("body", [{"enabled": "yes"}, {"enabled": 1}, {}, {"enabled": True, "extra": 1}])
def test_compensation_bad_bodies(http, body):
    before = state(http)["compensation"]
    r = http.put("/api/compensation", json=body)
    assert r.status_code == 422, r.text
    assert state(http)["compensation"] == before


def test_compensation_malformed_json(http):
    r = http.put("/api/compensation", content="{enabled: tru", headers={"content-type": "application/json"})
    assert r.status_code == 422


def test_put_wind_changes_the_simulated_wind(http):
    before = state(http)["wind"]
    try:
        r = http.put("/api/wind", json={"speed_m_s": 3.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "constant"})
        assert r.status_code == 200, r.text
        w = state(http)["wind"]
        assert (w["speed_m_s"], w["gust_m_s"], w["from_deg"], w["model"]) == (3.0, 1.0, 90.0, "constant")
        # the true wind at the vehicle follows: constant 3 m/s from the east blows toward the west
        w = wait_for(lambda: (x := state(http)["wind"])["true_ned_m_s"]["e"] < -2.5 and x)
        assert w["current_speed_m_s"] == pytest.approx(3.0, abs=0.05)
        assert w["current_from_deg"] == pytest.approx(90.0, abs=1.0)
        got = http.get("/api/wind").json()
        assert got["model"] == "constant" and "dryden" in got["models"]
    finally:
        http.put("/api/wind", json={k: before[k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")})


@pytest.mark.parametrize("body", [
    {"speed_m_s": 3.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "hurricane"},
    {"speed_m_s": -1.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "sines"},
    {"speed_m_s": 500.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "sines"},
    {"speed_m_s": 3.0, "gust_m_s": 1.0, "from_deg": 400.0, "model": "sines"},
    {"speed_m_s": "windy", "gust_m_s": 1.0, "from_deg": 90.0, "model": "sines"},
    {"speed_m_s": 3.0, "from_deg": 90.0, "model": "sines"},
])
def test_bad_wind_is_refused(http, body):
    before = state(http)["wind"]
    r = http.put("/api/wind", json=body)
    assert r.status_code == 422, r.text
    after = state(http)["wind"]
    assert {k: after[k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")} == \
           {k: before[k] for k in ("speed_m_s", "gust_m_s", "from_deg", "model")}


def test_pause_and_reset(http):
    try:
        r = http.post("/api/pause", json={"paused": True})
        assert r.status_code == 200 and r.json() == {"paused": True}
        t1 = state(http)["t"]
        time.sleep(0.3)
        s = state(http)
        assert s["t"] == t1 and s["paused"] is True
        assert http.post("/api/pause", json={"paused": "no"}).status_code == 422
        assert http.post("/api/pause", json={"paused": False}).json() == {"paused": False}
        time.sleep(0.3)
        assert state(http)["t"] > t1 + 0.15
        time.sleep(1.0)
        r = http.post("/api/reset")
        assert r.status_code == 200 and r.json()["t"] < 0.5
        assert state(http)["t"] < 1.0
    finally:
        http.post("/api/pause", json={"paused": False})


# -- the stream -----------------------------------------------------------------------------------------

def _stalled_client(url: str) -> socket.socket:
    """A WebSocket client that completes the handshake and then never reads."""
    host, port = url.split("//")[1].split("/")[0].split(":")
    s = socket.create_connection((host, int(port)))
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall(b"GET /api/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
              b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
    return s


def test_stream_rate_with_a_stalled_client_alongside(server, http):
    stalled = _stalled_client(server.ws_base)
    try:
        frames = []
        t0 = time.monotonic()
        with connect(server.ws_base + "/api/stream", open_timeout=10) as ws:
            ws.recv(timeout=5)  # the first frame is sent at once
            t0 = time.monotonic()
            while time.monotonic() - t0 < 3.0:
                frames.append(json.loads(ws.recv(timeout=5)))
        rate = len(frames) / (time.monotonic() - t0)
        assert rate >= 20.0, f"stream at {rate:.1f} Hz"
        ts = [f["t"] for f in frames]
        assert all(b >= a for a, b in zip(ts, ts[1:]))
        assert ts[-1] - ts[0] > 2.5  # real time: the simulation advanced with the wall clock
        assert {"attitude_deg", "estimate", "compensation"} <= set(frames[-1])
        assert http.get("/api/health").json()["loop_hz"] > 0  # the loop kept running (its rate: bench/)
    finally:
        stalled.close()


@pytest.mark.slow  # two 4.5 s real-time flights watched on the stream: ~11 s
def test_compensation_reduces_attitude_error(server, http):
    """Same wind (reset replays it), same window: |attitude − reference| is smaller with compensation on."""
    def attitude_rms_deg(enabled: bool) -> float:
        assert http.put("/api/compensation", json={"enabled": enabled}).json() == {"enabled": enabled}
        assert http.post("/api/reset").status_code == 200
        errors = []
        with connect(server.ws_base + "/api/stream", open_timeout=10) as ws:
            while json.loads(ws.recv(timeout=5))["t"] > 1.0:  # a frame encoded before the reset
                pass
            while True:
                f = json.loads(ws.recv(timeout=5))
                assert f["compensation"] is enabled
                if f["t"] > 5.5:
                    break
                if f["t"] >= 1.0:
                    for axis in ("roll", "pitch"):
                        errors.append(f["attitude_deg"][axis] - f["attitude_ref_deg"][axis])
        assert len(errors) > 2 * 20 * 4  # ≥ 20 Hz over 4.5 s, two axes
        return math.sqrt(sum(e * e for e in errors) / len(errors))

    try:
        off = attitude_rms_deg(False)
        on = attitude_rms_deg(True)
    finally:
        http.put("/api/compensation", json={"enabled": True})
    print(f"attitude RMS vs reference: compensation on {on:.2f}°, off {off:.2f}°")
    assert on < 0.8 * off, f"attitude RMS with compensation {on:.2f}° vs without {off:.2f}°"


# -- lifecycle and other sources --------------------------------------------------------------------------

@pytest.mark.slow
def test_sigterm_stops_everything_cleanly():
    srv = ServerProcess().start()
    assert httpx.get(srv.viser_url, timeout=10).status_code == 200
    with connect(srv.ws_base + "/api/stream", open_timeout=10) as ws:
        ws.recv(timeout=5)
        t0 = time.monotonic()
        code = srv.stop(timeout_s=20)
    assert time.monotonic() - t0 < 15
    log = srv.log()
    assert code in (0, -15), log
    assert "Application shutdown complete" in log and "(viser) Server stopped" in log, log
    for port in (srv.port, srv.viser_port):  # nothing listens on either port any more
        with socket.socket() as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT leftovers are fine
            s.bind(("127.0.0.1", port))


@pytest.mark.slow
def test_busy_viser_port_is_an_error_not_a_silent_move():
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        busy = blocker.getsockname()[1]
        srv = ServerProcess()
        srv.args[srv.args.index("--viser-port") + 1] = str(busy)
        with pytest.raises(RuntimeError, match="busy"):
            srv.start(timeout_s=30)
        srv.stop()


class _VehicleLikeSource:
    """A stand-in for a MAVLink source: no wind to set, a vehicle that does not confirm parameters
    (it validates a change first, as MavlinkSource does: the spec's refusal before the link's)."""
    source = "mavlink"

    def __init__(self) -> None:
        self._snap = Snapshot(source="mavlink", gains=dict(default_gains()), disturbance=None,
                              attitude_rad=(float("nan"), 0.0, 0.0), estimate=(0.0, 0.0, 0.0))

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def snapshot(self) -> Snapshot: return self._snap
    def set_gains(self, changes):
        updated_gains(self._snap.gains, changes)
        raise SourceUnavailable("the vehicle did not confirm GG_OBS_H")
    def set_compensation(self, enabled): raise SourceUnavailable("no link")
    def set_wind(self, wind): raise NotSupported("a real vehicle has real wind")
    def reset(self) -> None: ...
    def set_paused(self, paused) -> None: raise NotSupported("a real vehicle cannot be paused")


def test_non_simulator_source_maps_refusals_to_409_and_503():
    with in_process_dashboard(source=_VehicleLikeSource()) as client:
        wind = {"speed_m_s": 3.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "constant"}
        assert "cannot set the wind" in client.put("/api/wind", json=wind).json()["detail"]
        assert client.put("/api/wind", json=wind).status_code == 409
        assert client.post("/api/pause", json={"paused": True}).status_code == 409
        assert client.put("/api/gains", json={"obs_h": 20.0}).status_code == 503
        assert client.put("/api/gains", json={"obs_h": 200.0}).status_code == 422  # the source validated first
        assert client.get("/api/debug/loop").status_code == 409
        assert client.post("/api/mission", json={}).status_code == 409  # it flies no survey
        assert client.get("/api/mission").json()["state"] == "idle"
        s = client.get("/api/state").json()
        assert s["source"] == "mavlink" and s["disturbance"] is None
        assert s["attitude_deg"]["roll"] is None  # a NaN from the vehicle is null, not invalid JSON
        h = client.get("/api/health").json()
        assert h["source"] == "mavlink" and h["capabilities"] == []
