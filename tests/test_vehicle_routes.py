"""Vehicle actions through the dashboard API on a real MAVLink link (server and vehicle are
separate processes over UDP on loopback): operator-only, confirmed by the vehicle, 409 on the
built-in simulator."""
import time

import httpx
import pytest

from dashboard_proc import ServerProcess
from tests.mavlink_support import VehicleProcess, free_udp_port


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    vehicle = VehicleProcess(port).start()  # boots disarmed on the ground; first, as the server waits for it
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}").start()
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            link_state = httpx.get(server.base + "/api/state", timeout=10).json()["link"]
            if link_state and link_state.get("state") == "connected" and link_state.get("gustguard_onboard"):
                break
            time.sleep(0.3)
        yield server
    finally:
        vehicle.kill()
        server.stop()


def state(server) -> dict:
    return httpx.get(server.base + "/api/state", timeout=10).json()


def test_viewer_cannot_arm(link):
    r = httpx.post(link.base + "/api/vehicle/arm", json={"armed": True}, timeout=10)
    assert r.status_code == 401
    time.sleep(0.5)
    assert state(link)["armed"] is False


def test_operator_arms_takes_off_and_the_vehicle_confirms(link):
    auth = link.auth
    r = httpx.post(link.base + "/api/vehicle/arm", json={"armed": True}, headers=auth, timeout=20)
    assert r.status_code == 200, r.text
    assert r.json()["accepted"] is True
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not state(link)["armed"]:
        time.sleep(0.2)
    assert state(link)["armed"] is True
    r = httpx.post(link.base + "/api/vehicle/takeoff", headers=auth, timeout=20)
    assert r.status_code == 200, r.text
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and -state(link)["position_m"]["d"] < 3.0:
        time.sleep(0.3)
    assert -state(link)["position_m"]["d"] >= 3.0  # climbing


def test_bad_mode_is_refused_with_the_reason(link):
    r = httpx.put(link.base + "/api/vehicle/mode", json={"mode": "WARP"}, headers=link.auth, timeout=20)
    assert r.status_code == 422 and "unknown PX4 mode" in r.text
    r = httpx.put(link.base + "/api/vehicle/mode", json={"mode": "AUTO.LOITER"}, headers=link.auth, timeout=20)
    assert r.status_code == 200, r.text


def test_vehicle_actions_are_409_on_the_simulator():
    server = ServerProcess().start()
    try:
        r = httpx.post(server.base + "/api/vehicle/arm", json={"armed": False}, headers=server.auth, timeout=10)
        assert r.status_code == 409 and "MAVLink vehicle" in r.text
    finally:
        server.stop()
