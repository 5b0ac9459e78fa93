"""``gustguard vehicle --autopilot ardupilot --stock`` against what a real ArduCopter 4.7 SITL did when the
dashboard's bench flew it (bench/bench_sitl.py), seen by a plain pymavlink ground station over real UDP on
loopback. The real firmware:

- sent no MISSION_CURRENT unasked, even flying a mission; asked for (SET_MESSAGE_INTERVAL), it streams it
  at that rate only (seq 0 until started, total = the last item's seq, mission_mode 0 outside AUTO);
- has no WIND_COV: asked for it, it answered DENIED and "No ap_message for mavlink id (231)"; its own WIND
  was all zero (direction -180, speed 0) in a 6 m/s wind: it does not estimate the wind;
- flying a survey, reported MISSION_ITEM_REACHED for its NAV items and DO_CHANGE_SPEED but not for the
  camera's DO_SET_CAM_TRIGG_DIST items, nor for the final NAV_LOITER_UNLIM (held for ever); said
  "Mission: N name" as each item started and "Reached command #N" at each waypoint; photos as
  CAMERA_FEEDBACK only (no CAMERA_TRIGGER), img_idx from 1;
- refused SETUP_SIGNING while armed ("ERROR: Won't setup signing when armed") and kept its old state.

One vehicle for the module; the tests run in file order (the last one turns signing on)."""
from __future__ import annotations

import pytest

from app.survey.planner import SurveyArea, plan_survey
from app.vehicles import mission_items as mi
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_signing import setup_signing_message
from app.vehicles.mavlink_vehicle.config import HOME_ALT_AMSL_M, HOME_LAT_DEG, HOME_LON_DEG
from tests.support.mavlink_support import Gcs, VehicleProcess, free_udp_port, upload

pytestmark = [pytest.mark.slow]

HOME = mi.Home(HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M)
# one line of 12 m and back at 6 m, 4 m/s: a flight of ~15 s after the takeoff
PLAN = plan_survey(SurveyArea(0.0, 12.0, 0.0, 5.0), altitude_m=6.0, speed_m_s=4.0)
GUIDED, AUTO = 4, 3


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    gcs = Gcs(port)
    vehicle = VehicleProcess(port, "--autopilot", "ardupilot", "--stock", "--prearm-delay", "0",
                             "--mission-ready-delay", "0", "--seed", "8").start()
    try:
        assert gcs.wait_heartbeat(timeout=30.0) is not None, f"no heartbeat; log:\n{vehicle.log()}"
        yield gcs
    finally:
        vehicle.kill()
        gcs.close()
        print(vehicle.log()[-3000:])


def _interval(gcs: Gcs, msg_id: int, hz: float):
    return gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)


def _count(gcs: Gcs, msg_type: str, seconds: float) -> list:
    seen = []
    gcs.pump(seconds, until=lambda m: m.get_type() == msg_type and seen.append(m) and False)
    return seen


def test_mission_current_only_when_asked_and_no_wind_cov_but_a_zero_wind(link):
    gcs = link
    items = mi.survey_mission(PLAN, "hold", HOME, "ardupilot")
    assert upload(gcs, items).type == mavlink.MAV_MISSION_ACCEPTED
    gcs.drain()
    assert _count(gcs, "MISSION_CURRENT", 2.5) == []  # a mission loaded, nothing asked: none
    texts_before = len(gcs.statustexts)
    ack = _interval(gcs, mavlink.MAVLINK_MSG_ID_WIND_COV, 2.0)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED
    gcs.pump(1.0)
    assert "No ap_message for mavlink id (231)" in gcs.statustexts[texts_before:]
    for msg_id, hz in ((mavlink.MAVLINK_MSG_ID_MISSION_CURRENT, 1.0), (mavlink.MAVLINK_MSG_ID_WIND, 2.0)):
        assert _interval(gcs, msg_id, hz).result == mavlink.MAV_RESULT_ACCEPTED
    currents = _count(gcs, "MISSION_CURRENT", 3.5)
    assert 2 <= len(currents) <= 5, len(currents)
    # (seq, total, state, mission_mode) as the real one sent them before AUTO: total = the last item's seq
    assert {(m.seq, m.total, m.mission_state, m.mission_mode) for m in currents} == \
        {(0, len(items) - 1, mavlink.MISSION_STATE_NOT_STARTED, 0)}
    wind = gcs.wait("WIND", timeout=3.0)
    assert wind is not None and (wind.direction, wind.speed, wind.speed_z) == (-180.0, 0.0, 0.0)
    assert gcs.latest("WIND_COV") is None


def test_a_survey_reports_its_nav_items_not_the_camera_items_nor_the_final_loiter(link):
    gcs = link
    items = mi.survey_mission(PLAN, "hold", HOME, "ardupilot")
    camera_seqs = {it.seq for it in items if it.command == mi.DO_SET_CAM_TRIGG_DIST}
    final = items[-1]
    assert final.command == mi.NAV_LOITER_UNLIM and camera_seqs
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_MISSION_START, 0, 0).result == mavlink.MAV_RESULT_ACCEPTED
    reached, feedback, triggers = [], [], []

    def watch(m):
        t = m.get_type()
        if t == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif t == "CAMERA_FEEDBACK":
            feedback.append(m.img_idx)
        elif t == "CAMERA_TRIGGER":
            triggers.append(m.seq)
        return t == "MISSION_CURRENT" and m.seq == final.seq
    assert gcs.pump(90.0, until=watch) is not None, f"the final item never became current; reached {reached}"
    gcs.pump(4.0, until=lambda m: watch(m) and False)  # holding at the loiter point
    nav = [it.seq for it in items[1:] if it.command != mi.DO_SET_CAM_TRIGG_DIST and it.seq != final.seq]
    assert reached == nav, (reached, nav)  # takeoff, DO_CHANGE_SPEED, the waypoints: in order, nothing else
    assert abs(len(feedback) - PLAN.photo_count) <= 0.1 * PLAN.photo_count and feedback[:2] == [1, 2], \
        (feedback, PLAN.photo_count)  # (the real one: 64 of 66)
    assert triggers == []
    waypoints = [it.seq for it in items[1:] if it.command == mi.NAV_WAYPOINT]
    assert f"Mission: {final.seq} LoitUnlim" in gcs.statustexts  # (then nothing: the loiter is never done)
    assert [t for t in gcs.statustexts if t.startswith("Reached command #")] == \
        [f"Reached command #{s}" for s in waypoints]


def test_setup_signing_is_refused_while_armed_and_taken_on_the_ground(link):
    gcs = link
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type != mavlink.MAV_TYPE_GCS, 3.0)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # (still flying the last test's mission)
    key = bytes(range(32))
    texts_before = len(gcs.statustexts)
    gcs.send(setup_signing_message(gcs.target, key))
    gcs.pump(1.5)
    assert "ERROR: Won't setup signing when armed" in gcs.statustexts[texts_before:]
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 9) is not None  # LAND: unsigned, still answered
    landed = gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type != mavlink.MAV_TYPE_GCS
                      and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 40.0)
    assert landed is not None, "not landed and disarmed"
    gcs.send(setup_signing_message(gcs.target, key))
    gcs.pump(1.0)
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) is None  # unsigned
