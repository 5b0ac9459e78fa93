"""The dashboard API flying an ArduPilot-flavoured ``gustguard vehicle`` (ArduCopter's behaviour as
seen on SITL: nothing streamed until asked, a pre-arm delay, GUIDED-only takeoff with param7
altitude, its mode numbers) — separate processes over UDP on loopback."""
import time

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess, state, wait_state
from tests.support.mavlink_support import VehicleProcess, free_udp_port

pytestmark = [pytest.mark.slow]

PREARM_S = 3.0
TAKEOFF_ALT_M = 5.0


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--autopilot", "ardupilot", "--stock", "--prearm-delay", str(PREARM_S)).start()
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}").start(timeout_s=120.0)
    try:
        s = wait_state(server, lambda s: (s["link"] or {}).get("state") == "connected"
                       and (s["link"] or {}).get("frame") is not None, 30)
        assert s["link"]["autopilot"] == "ArduPilot" and s["link"]["autopilot_kind"] == "ardupilot", s["link"]
        yield server
    finally:
        vehicle.kill()
        server.stop()


def put_mode(server, name: str):
    return httpx.put(server.base + "/api/vehicle/mode", json={"mode": name}, headers=server.auth, timeout=20)


def test_telemetry_flows_because_the_link_asked_for_it(link):
    s = wait_state(link, lambda s: s["link"]["attitude_hz"] > 20, 10)
    assert s["link"]["attitude_hz"] > 20  # an ArduPilot vehicle sends nothing unasked
    assert s["mode"] == "STABILIZE" and s["link"]["frame"] == "quad X" and s["link"]["frame_known"] is True


def test_arducopter_modes_are_served_and_px4_names_refused(link):
    m = httpx.get(link.base + "/api/vehicle/modes", timeout=10).json()
    assert m["autopilot"] == "ardupilot" and m["takeoff_mode"] == "GUIDED"
    assert {"GUIDED", "LOITER", "RTL", "LAND", "STABILIZE"} <= set(m["modes"]) and "POSCTL" not in m["modes"]
    for px4_name in ("POSCTL", "OFFBOARD", "AUTO.LOITER"):  # PX4's main 3 / 6 would be ArduCopter AUTO / RTL
        r = put_mode(link, px4_name)
        assert r.status_code == 422 and "unknown ArduPilot mode" in r.text, r.text
    assert state(link)["mode"] == "STABILIZE"


def test_every_flyable_mode_round_trips_on_the_ground(link):
    for name in ("LOITER", "POSHOLD", "ALT_HOLD", "BRAKE", "GUIDED", "STABILIZE"):
        r = put_mode(link, name)
        assert r.status_code == 200 and r.json()["confirmed"] and r.json()["mode"] == name, r.text
    r = put_mode(link, "AUTO")
    assert r.status_code == 409 and "no mission" in r.text  # the vehicle's own reason


def test_arm_waits_out_the_prearm_checks_then_is_answered_armed(link):
    deadline = time.monotonic() + PREARM_S + 15
    while True:
        r = httpx.post(link.base + "/api/vehicle/arm", json={"armed": True}, headers=link.auth, timeout=20)
        if r.status_code == 200 or time.monotonic() > deadline:
            break
        assert r.status_code == 409 and "Need Position Estimate" in r.text, r.text
        time.sleep(0.5)
    assert r.status_code == 200, r.text
    assert r.json()["armed"] is True and r.json()["confirmed"] is True and r.json()["mode"] == "STABILIZE"


def test_bad_altitudes_are_refused_before_anything_is_sent(link):
    for body in ({"altitude_m": -5}, {"altitude_m": 1e6}, {"altitude_m": 0.2}):
        r = httpx.post(link.base + "/api/vehicle/takeoff", json=body, headers=link.auth, timeout=20)
        assert r.status_code == 422 and "altitude_m" in r.text
    assert state(link)["mode"] == "STABILIZE"  # not even the switch to GUIDED happened


def test_takeoff_from_stabilize_switches_to_guided_and_climbs_to_the_altitude(link):
    s = state(link)
    if not s["armed"]:  # ArduCopter disarms on the ground after 10 s without a takeoff
        assert httpx.post(link.base + "/api/vehicle/arm", json={"armed": True}, headers=link.auth,
                          timeout=20).status_code == 200
    r = httpx.post(link.base + "/api/vehicle/takeoff", json={"altitude_m": TAKEOFF_ALT_M}, headers=link.auth,
                   timeout=30)
    assert r.status_code == 200, r.text
    assert r.json()["mode"] == "GUIDED" and "GUIDED first" in r.json()["note"]
    s = wait_state(link, lambda s: -s["position_m"]["d"] > TAKEOFF_ALT_M - 0.5, 60)
    assert -s["position_m"]["d"] > TAKEOFF_ALT_M - 0.5
    time.sleep(1.5)
    s = state(link)
    assert abs(-s["position_m"]["d"] - TAKEOFF_ALT_M) < 0.8 and s["mode"] == "GUIDED"
    assert s["estimate"] is not None and s["estimate_origin"] == "ground"  # quad X read from FRAME_TYPE


def test_rtl_and_land_are_the_arducopter_modes(link):
    r = httpx.post(link.base + "/api/vehicle/rtl", headers=link.auth, timeout=20)
    assert r.status_code == 200 and r.json()["mode"] == "RTL", r.text
    r = httpx.post(link.base + "/api/vehicle/land", headers=link.auth, timeout=20)
    assert r.status_code == 200 and r.json()["mode"] == "LAND", r.text
    s = wait_state(link, lambda s: not s["armed"], 120)  # descent + auto-disarm; slow on a loaded box
    assert not s["armed"] and s["mode"] == "LAND"
