"""What a source can do is resolved once, when it is installed (app/live/capabilities.py), and the
routes ask for it through FastAPI dependencies (app/api/capabilities.py): a route needing a
capability the source lacks answers 409 with a one-line reason, before its body is looked at; a
replay being shown refuses the live-only ones. A command's answer, and a state read right after it,
is the snapshot published after the command was applied (no poll for a fresh one). A gain change is
validated by the source. In-process (TestClient) on the built-in simulator and on a MAVLink link
with no vehicle at its end (both real sources)."""
from __future__ import annotations

import time

import pytest

from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.dashboard_in_process import in_process_dashboard
from tests.support.dashboard_proc import free_port, wait_for

WIND = {"speed_m_s": 4.0, "gust_m_s": 1.0, "from_deg": 90.0, "model": "constant"}
SURVEY = {"area_north_m": 120.0, "area_east_m": 80.0, "altitude_m": 60.0}


def refusal(r) -> str:
    assert r.status_code == 409, (r.status_code, r.text)
    return r.json()["detail"]


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    with in_process_dashboard(log_dir=tmp_path_factory.mktemp("logs"), fault_injection=True) as client:
        wait_for(lambda: client.get("/api/health").json()["status"] == "ok", timeout_s=120)
        yield client


def test_the_simulator_has_its_capabilities_and_refuses_a_vehicles(sim):
    assert sim.get("/api/health").json()["capabilities"] == ["loop_timing", "missions", "simulated"]
    why = refusal(sim.post("/api/vehicle/arm", json={"armed": True}))
    assert why.startswith("this source cannot arm") and "it is the built-in simulator" in why, why
    assert "MAVLink vehicle" in why, why
    assert "cannot arm" in refusal(sim.get("/api/vehicle/modes"))
    assert "airframe" in refusal(sim.put("/api/vehicle/airframe", json={"drag_scale": 2.0}))
    assert sim.post("/api/vehicle/arm", json={"armed": 1}).status_code == 409  # what it cannot do, before the body
    assert sim.get("/api/debug/loop").status_code == 200


def test_a_commands_answer_and_the_next_read_show_the_change(sim):
    for obs_h in (20.0, 24.0, 28.0):  # paced by the loop (0.1 s apart): each answer waits for its own
        r = sim.put("/api/gains", json={"obs_h": obs_h})
        assert r.status_code == 200 and r.json()["obs_h"] == obs_h, r.text
        assert sim.get("/api/state").json()["gains"]["obs_h"] == obs_h
    for enabled in (False, True):
        assert sim.put("/api/compensation", json={"enabled": enabled}).json() == {"enabled": enabled}
        assert sim.get("/api/state").json()["compensation"] is enabled
    for paused in (True, False):
        assert sim.post("/api/pause", json={"paused": paused}).json() == {"paused": paused}
        assert sim.get("/api/state").json()["paused"] is paused
    assert sim.put("/api/wind", json=WIND).json()["speed_m_s"] == WIND["speed_m_s"]
    assert sim.get("/api/state").json()["wind"]["speed_m_s"] == WIND["speed_m_s"]
    try:
        assert sim.put("/api/sim/speedup", json={"speedup": 3}).json()["speedup"] == 3.0
        assert sim.get("/api/state").json()["speedup"] == 3.0
    finally:
        sim.put("/api/sim/speedup", json={"speedup": 1})
    before = sim.get("/api/state").json()["gains"]
    r = sim.put("/api/gains", json={"obs_h": 20.0, "att_kp": 1e6})  # validated by the source: all or nothing
    assert r.status_code == 422 and [d["loc"] for d in r.json()["detail"]] == [["body", "att_kp"]], r.text
    assert sim.get("/api/state").json()["gains"] == before


def test_a_replay_refuses_what_only_the_live_flight_can_do(sim):
    session = sim.get("/api/recording").json()["session"]
    wait_for(lambda: any(s["name"] == session and s["telemetry_bytes"] > 2000
                         for s in sim.get("/api/logs").json()["sessions"]), timeout_s=30)
    assert sim.post("/api/replay", json={"name": session}).json()["active"]
    try:
        why = refusal(sim.post("/api/debug/inject", json={"sensor": "roll", "value": "nan"}))
        assert why.startswith("this source cannot take an injected sensor fault: it is a replay"), why
        assert "it is a replay" in refusal(sim.put("/api/wind", json=WIND))
        assert "it is a replay" in refusal(sim.post("/api/mission", json=SURVEY))
        assert "it is a replay" in refusal(sim.post("/api/mission/abort"))
        assert "read-only" in refusal(sim.put("/api/gains", json={"obs_h": 22.0}))
        # the live loop's own, a replay shown or not: its pace and its timing
        assert sim.put("/api/sim/speedup", json={"speedup": 1}).status_code == 200
        loop = sim.get("/api/debug/loop")
        assert loop.status_code == 200 and loop.json()["source"] == "sim", loop.text
        assert sim.get("/api/mission").json()["state"] == "idle"
    finally:
        sim.post("/api/replay/stop")
    assert sim.post("/api/debug/inject", json={"sensor": "roll", "value": 0.0, "duration_s": 0.01}).status_code == 200


@pytest.fixture(scope="module")
def mavlink():
    source = MavlinkSource(f"udpin:127.0.0.1:{free_port()}")  # nothing at the other end: never connected
    with in_process_dashboard(source=source, fault_injection=True) as client:
        yield client


def test_a_mavlink_vehicle_refuses_what_only_the_simulator_can_do(mavlink):
    assert mavlink.get("/api/health").json()["capabilities"] == ["airframe", "missions", "vehicle_actions"]
    why = refusal(mavlink.post("/api/debug/inject", json={"sensor": "roll", "value": "nan"}))
    assert why == ("this source cannot take an injected sensor fault: it is a MAVLink vehicle; "
                   "only the built-in simulator can (serve --source sim)"), why
    assert "real time" in refusal(mavlink.put("/api/sim/speedup", json={"speedup": 2}))
    assert "cannot set the wind" in refusal(mavlink.put("/api/wind", json=WIND))
    assert "loop timing" in refusal(mavlink.get("/api/debug/loop"))
    assert "cannot be reset" in refusal(mavlink.post("/api/reset"))  # the source's own refusal
    assert mavlink.get("/api/health").json()["baseline"] is None


@pytest.mark.parametrize(("route", "body", "field"), [
    ("POST /api/vehicle/arm", {"armed": 1}, "armed"),
    ("PUT /api/vehicle/mode", {"mode": 5}, "mode"),
    ("POST /api/vehicle/takeoff", {"altitude_m": -1.0}, "altitude_m"),
    ("PUT /api/vehicle/airframe", {"mass_kg": "heavy"}, "mass_kg"),
])
def test_a_vehicles_bad_body_is_422_naming_the_field(mavlink, route, body, field):
    method, path = route.split(" ", 1)
    r = mavlink.request(method, path, json=body)
    assert r.status_code == 422, r.text
    assert [d["loc"][-1] for d in r.json()["detail"]] == [field], r.text


def test_a_vehicles_gain_change_is_validated_by_the_source_before_the_link(mavlink):
    r = mavlink.put("/api/gains", json={"obs_h": 1e6})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "obs_h"], r.text
    t0 = time.monotonic()
    r = mavlink.put("/api/gains", json={"obs_h": 20.0})
    assert r.status_code == 503 and "not connected" in r.json()["detail"], r.text  # no vehicle: nothing to confirm
    assert time.monotonic() - t0 < 10
