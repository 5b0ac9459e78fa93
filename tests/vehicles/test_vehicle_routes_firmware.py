"""The dashboard's answers agree with the vehicle (real ``gustguard serve`` and ``gustguard vehicle``
processes, UDP on loopback), on a vehicle whose COMMAND_ACKs come 3.5 s late (a loaded machine: later
than QGroundControl's 3 s per try) and that has no camera:

- arm and takeoff are done by the vehicle before their ACK: the answer is 202 "sent, not acknowledged
  yet; armed / climbing", never a 503;
- the survey is refused with a confirmation to give (409, ``confirmation_required``) and nothing is
  flown; confirmed (``without_photos``), it flies."""
from __future__ import annotations

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess, state, wait_state
from tests.support.mavlink_support import VehicleProcess, free_udp_port

PLAN_BODY = {"altitude_m": 10.0, "area_north_m": 20.0, "area_east_m": 5.0, "speed_m_s": 4.0}


@pytest.mark.slow
def test_late_acks_are_answered_as_what_the_vehicle_does_and_a_camera_less_survey_is_confirmed_first():
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--ack-delay", "3.5", "--no-camera", "--seed", "31").start()
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}").start(timeout_s=120.0)
    try:
        s = wait_state(server, lambda s: (s["link"] or {}).get("state") == "connected", 60)
        assert s["link"]["state"] == "connected", s["link"]
        # the airframe profile routes, with the token (tests/api/test_auth.py checks them without it)
        r = httpx.put(server.base + "/api/vehicle/airframe", json={"drag_scale": 2.0}, headers=server.auth, timeout=30)
        assert r.status_code == 200, r.text
        r = httpx.put(server.base + "/api/vehicle/airframe", json={"mass_kg": -1}, headers=server.auth, timeout=30)
        assert r.status_code == 422 and "mass_kg" in r.text, r.text
        r = httpx.delete(server.base + "/api/vehicle/airframe", headers=server.auth, timeout=30)
        assert r.status_code == 200, r.text
        r = httpx.post(server.base + "/api/mission", json=PLAN_BODY, headers=server.auth, timeout=60)
        assert r.status_code == 409, r.text
        d = r.json()["detail"][0]
        assert d["type"] == "confirmation_required" and d["camera"]["present"] is False, d
        assert "no camera configured (TRIG_MODE = 0)" in d["msg"] and "without_photos" in d["msg"]
        assert state(server)["armed"] is False and (state(server)["mission"] is None
                                                     or state(server)["mission"]["state"] == "idle")
        r = httpx.post(server.base + "/api/vehicle/arm", json={"armed": True}, headers=server.auth, timeout=30)
        assert r.status_code == 202, r.text
        body = r.json()
        assert body["acknowledged"] is False and body["armed"] is True
        assert body["note"] == "sent, not acknowledged yet; armed", body
        r = httpx.post(server.base + "/api/vehicle/takeoff", json={"altitude_m": 8}, headers=server.auth, timeout=30)
        assert r.status_code == 202, r.text
        assert r.json()["note"].endswith("sent, not acknowledged yet; climbing"), r.json()
        s = wait_state(server, lambda s: -s["position_m"]["d"] > 6.0, 30)
        assert -s["position_m"]["d"] > 6.0, s["position_m"]
        r = httpx.post(server.base + "/api/mission", json={**PLAN_BODY, "without_photos": True}, headers=server.auth,
                       timeout=120)
        assert r.status_code == 202, r.text
        assert r.json()["state"] == "flying"
        s = wait_state(server, lambda s: (s["mission"] or {}).get("line", 0) >= 1, 60)
        assert s["mission"]["photos_taken"] == 0
        assert any("no photos" in a for a in s["alerts"]), s["alerts"]
    finally:
        vehicle.kill()
        server.stop()
