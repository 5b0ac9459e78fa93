"""The live survey end to end on a MAVLink vehicle: a real ``gustguard serve --source mavlink`` and a
real ``gustguard vehicle`` (subprocesses, UDP on loopback). The operator's ``POST /api/mission``
uploads the plan as a MAVLink mission, the vehicle flies it in its mission mode, and the dashboard
follows it (``/api/mission``, ``/api/state``'s ``mission``, the photos from CAMERA_FEEDBACK) to
"done"; a second start while it flies is refused (409), and a vehicle without mission support gives
a clear refusal, not a hang."""
from __future__ import annotations

import time

import httpx
import pytest

from tests.support.dashboard_proc import ServerProcess, wait_for
from tests.support.mavlink_support import VehicleProcess, free_udp_port

pytestmark = [pytest.mark.slow]

# two 20 m lines at 10 m altitude and 4 m/s (the planner's body of POST /api/survey/plan)
PLAN_BODY = {"altitude_m": 10.0, "area_north_m": 20.0, "area_east_m": 5.0, "speed_m_s": 4.0}


def _linked(*vehicle_args: str):
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--seed", "5", *vehicle_args).start()
    server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}")
    try:
        server.start(timeout_s=120.0)
        wait_for(lambda: (httpx.get(server.base + "/api/state", timeout=10).json()["link"] or {}).get("state")
                 == "connected", 60)
    except BaseException:
        server.stop()
        vehicle.kill()
        raise
    return vehicle, server


def _mission(server) -> dict:
    return httpx.get(server.base + "/api/mission", timeout=10).json()


def test_the_dashboard_flies_a_survey_as_a_mavlink_mission_and_follows_it():
    vehicle, server = _linked()
    try:
        plan = httpx.post(server.base + "/api/survey/plan", json=PLAN_BODY, timeout=10).json()["plan"]
        assert httpx.post(server.base + "/api/mission", json=PLAN_BODY, timeout=60).status_code == 401  # no token
        r = httpx.post(server.base + "/api/mission", json={**PLAN_BODY, "end_action": "hold"}, headers=server.auth,
                       timeout=120)
        assert r.status_code == 202, (r.text, vehicle.log())
        st = r.json()
        assert st["state"] == "flying" and st["lines"] == plan["lines"] and st["photos_planned"] == plan["photos"]
        assert httpx.post(server.base + "/api/mission", json=PLAN_BODY, headers=server.auth,
                          timeout=60).status_code == 409
        # progress advances line by line, in /api/mission and in the state the page reads
        wait_for(lambda: _mission(server)["line"] >= 1, 60)
        mid = httpx.get(server.base + "/api/state", timeout=10).json()["mission"]
        assert mid["state"] == "flying" and 0.0 <= mid["progress"] < 1.0 and mid["eta_s"] is not None
        done = wait_for(lambda: (m := _mission(server))["state"] in ("done", "aborted") and m, 240)
        assert done["state"] == "done", (done, vehicle.log())
        assert done["progress"] == pytest.approx(1.0, abs=0.02)
        assert abs(done["photos_taken"] - plan["photos"]) <= 1, done
        photos = httpx.get(server.base + "/api/mission/photos", params={"since": 0}, timeout=10).json()["photos"]
        assert abs(len(photos) - plan["photos"]) <= 1
        assert [p["index"] for p in photos] == sorted(p["index"] for p in photos)
        # each photo where the plan put it: on the lines, at the survey height
        assert all(abs(-p["ned"][2] - PLAN_BODY["altitude_m"]) < 3.0 for p in photos), photos
        assert all(p["rotation_deg"] is None and p["tilt_deg"] < 30.0 for p in photos)
        # held at the end (end_action "hold"): the vehicle stays armed and in the air
        s = httpx.get(server.base + "/api/state", timeout=10).json()
        assert s["armed"] and s["position_m"]["d"] < -5.0
    finally:
        server.stop()
        vehicle.kill()


def test_a_vehicle_without_missions_is_refused_clearly():
    vehicle, server = _linked("--no-missions")
    try:
        t0 = time.monotonic()
        r = httpx.post(server.base + "/api/mission", json=PLAN_BODY, headers=server.auth, timeout=120)
        assert r.status_code in (409, 503), r.text  # NotSupported / SourceUnavailable, with the reason
        assert "mission" in r.json()["detail"].lower()
        assert time.monotonic() - t0 < 60.0  # a refusal, not a hang
        assert _mission(server)["state"] in ("idle", "aborted")
    finally:
        server.stop()
        vehicle.kill()
