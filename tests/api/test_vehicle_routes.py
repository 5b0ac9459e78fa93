"""Vehicle actions through the dashboard API on a real MAVLink link (server and a PX4-flavoured
``gustguard vehicle`` are separate processes over UDP on loopback): operator-only, confirmed by
the vehicle, a bad altitude refused before anything is sent. (The ArduPilot flavour:
tests/api/test_vehicle_routes_ardupilot.py; the 409 on the built-in simulator: tests/api/test_api_capabilities.py, in-process.)"""
import time

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess, state, wait_state
from tests.support.mavlink_support import VehicleProcess, free_udp_port

pytestmark = [pytest.mark.slow]

TAKEOFF_ALT_M = 6.0


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    vehicle = VehicleProcess(port).start()  # boots disarmed on the ground; first, as the server waits for it
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}").start(timeout_s=120.0)
    try:
        s = wait_state(server, lambda s: (s["link"] or {}).get("state") == "connected"
                       and (s["link"] or {}).get("gustguard_onboard") and (s["link"] or {}).get("frame_known"), 30)
        assert s["link"]["frame"] == "quad X", s["link"]
        yield server
    finally:
        vehicle.kill()
        server.stop()


def test_viewer_cannot_arm(link):
    r = httpx.post(link.base + "/api/vehicle/arm", json={"armed": True}, timeout=10)
    assert r.status_code == 401
    time.sleep(0.5)
    assert state(link)["armed"] is False


def test_px4_modes_are_served(link):
    r = httpx.get(link.base + "/api/vehicle/modes", timeout=10)
    assert r.status_code == 200
    m = r.json()
    assert m["autopilot"] == "px4" and "POSCTL" in m["modes"] and "AUTO.LOITER" in m["modes"]
    assert "GUIDED" not in m["modes"] and m["current"] == "POSCTL" and m["takeoff_mode"] is None


def test_takeoff_disarmed_is_refused_with_the_reason(link):
    r = httpx.post(link.base + "/api/vehicle/takeoff", json={"altitude_m": 5}, headers=link.auth, timeout=20)
    assert r.status_code == 409 and "arm it first" in r.text


@pytest.mark.parametrize("body", [{"altitude_m": -5}, {"altitude_m": 0}, {"altitude_m": 1e6}, {"altitude_m": "high"},
                                  {"altitude_m": None}, {"alt": 10}])
def test_bad_takeoff_altitude_is_422_naming_the_field(link, body):
    r = httpx.post(link.base + "/api/vehicle/takeoff", json=body, headers=link.auth, timeout=20)
    assert r.status_code == 422, r.text
    assert "altitude_m" in r.text or "alt" in r.text


def test_reset_and_pause_on_a_vehicle_are_409_with_the_reason(link):
    r = httpx.post(link.base + "/api/reset", headers=link.auth, timeout=20)
    assert r.status_code == 409 and "cannot be reset" in r.text
    r = httpx.post(link.base + "/api/pause", json={"paused": True}, headers=link.auth, timeout=20)
    assert r.status_code == 409


def test_arm_is_answered_armed_and_takeoff_reaches_the_asked_altitude(link):
    auth = link.auth
    r = httpx.post(link.base + "/api/vehicle/arm", json={"armed": True}, headers=auth, timeout=20)
    assert r.status_code == 200, r.text
    assert r.json()["accepted"] is True and r.json()["confirmed"] is True and r.json()["armed"] is True
    r = httpx.post(link.base + "/api/vehicle/takeoff", json={"altitude_m": TAKEOFF_ALT_M}, headers=auth, timeout=20)
    assert r.status_code == 200, r.text
    assert r.json()["confirmed"] is True  # climbing
    s = wait_state(link, lambda s: s["mode"] == "AUTO.LOITER" and -s["position_m"]["d"] > TAKEOFF_ALT_M - 0.7, 60)
    assert s["mode"] == "AUTO.LOITER"
    time.sleep(1.5)
    assert abs(-state(link)["position_m"]["d"] - TAKEOFF_ALT_M) < 0.7  # holds the altitude asked for


def test_modes_by_name_and_bad_names(link):
    r = httpx.put(link.base + "/api/vehicle/mode", json={"mode": "WARP"}, headers=link.auth, timeout=20)
    assert r.status_code == 422 and "unknown PX4 mode" in r.text
    r = httpx.put(link.base + "/api/vehicle/mode", json={"mode": "GUIDED"}, headers=link.auth, timeout=20)
    assert r.status_code == 422  # an ArduPilot name: never sent to a PX4 vehicle as some number
    for name in ("POSCTL", "AUTO.LOITER"):
        r = httpx.put(link.base + "/api/vehicle/mode", json={"mode": name}, headers=link.auth, timeout=20)
        assert r.status_code == 200 and r.json()["mode"] == name and r.json()["confirmed"], r.text
    r = httpx.put(link.base + "/api/vehicle/mode", json={"mode": "MANUAL"}, headers=link.auth, timeout=20)
    assert r.status_code == 409 and "MANUAL" in r.text  # the vehicle refused it, and said why
    assert state(link)["mode"] == "AUTO.LOITER"


def test_rtl_then_land(link):
    r = httpx.post(link.base + "/api/vehicle/rtl", headers=link.auth, timeout=20)
    assert r.status_code == 200 and r.json()["mode"] == "AUTO.RTL", r.text
    r = httpx.post(link.base + "/api/vehicle/land", headers=link.auth, timeout=20)
    assert r.status_code == 200 and r.json()["mode"] == "AUTO.LAND", r.text
    s = wait_state(link, lambda s: not s["armed"], 120)  # descent + auto-disarm; slow on a loaded box
    assert not s["armed"] and s["link"]["landed_state"] == "on_ground"
