"""The mission protocol of ``gustguard vehicle`` over real UDP on loopback, seen by a plain pymavlink
ground station: a survey plan uploaded and read back identical, refusals acked with the right
MISSION_ACK, an upload left unanswered cancelled, and the mission flown in AUTO.MISSION with
MISSION_ITEM_REACHED in order and one CAMERA_FEEDBACK per planned photo, the GCS link lost on the way."""
from __future__ import annotations

import math
import struct
import time

import pytest

from app.survey.planner import SurveyArea, plan_survey
from app.vehicles import mission_items as mi
from app.vehicles import px4_modes as px4
from app.vehicles.coordinates import ne_from_latlon
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle.config import HOME_ALT_AMSL_M, HOME_LAT_DEG, HOME_LON_DEG
from app.vehicles.mavlink_vehicle.mission import PX4_MISSION_CHECK_S
from tests.support.mavlink_support import Gcs, VehicleProcess, free_udp_port, upload

pytestmark = [pytest.mark.slow]

HOME = mi.Home(HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_AMSL_M)
GCS_TIMEOUT_S = 2.0
# 2 lines of 20 m, 9 photos each, at 10 m and 4 m/s: about 25 s from takeoff to the last photo
PLAN = plan_survey(SurveyArea(-10.0, 10.0, -2.5, 2.5), altitude_m=10.0, speed_m_s=4.0)


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def download(gcs: Gcs, timeout_s: float = 10.0) -> list:
    gcs.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0))
    count = gcs.wait("MISSION_COUNT", lambda m: m.mission_type == 0, timeout_s)
    assert count is not None, "no MISSION_COUNT"
    out = []
    for seq in range(count.count):
        for _ in range(3):
            gcs.send(mavlink.MAVLink_mission_request_int_message(1, 1, seq, 0))
            m = gcs.wait("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s, 1.0)
            if m is not None:
                out.append(m)
                break
        else:
            raise AssertionError(f"item {seq} not sent")
    gcs.send(mavlink.MAVLink_mission_ack_message(1, 1, mavlink.MAV_MISSION_ACCEPTED, 0))
    return out


def same(msg, it: mi.MissionItem) -> bool:
    return (msg.seq, msg.command, msg.frame, msg.x, msg.y, msg.autocontinue) == (it.seq, it.command, it.frame, it.x,
                                                                                  it.y, it.autocontinue) \
        and all(f32(a) == f32(b) or (math.isnan(a) and math.isnan(b))
                for a, b in zip((msg.param1, msg.param2, msg.param3, msg.param4, msg.z),
                                (it.param1, it.param2, it.param3, it.param4, it.z)))


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    gcs = Gcs(port)
    vehicle = VehicleProcess(port, "--gcs-timeout", str(GCS_TIMEOUT_S), "--seed", "7").start()
    try:
        assert gcs.wait_heartbeat(timeout=30.0) is not None, f"no heartbeat; log:\n{vehicle.log()}"
        yield gcs, vehicle
    finally:
        vehicle.kill()
        gcs.close()
        print(vehicle.log()[-3000:])


def test_survey_mission_uploads_and_reads_back_identical(link):
    gcs, _ = link
    items = mi.survey_mission(PLAN, "hold", HOME, "px4")
    before = gcs.wait("MISSION_CURRENT", timeout=3.0)  # no mission yet: as a real PX4, total 65535
    assert before is not None and (before.total, before.mission_state) == (65535, mavlink.MISSION_STATE_NO_MISSION)
    ack = upload(gcs, items)
    assert ack is not None and ack.type == mavlink.MAV_MISSION_ACCEPTED, ack
    back = download(gcs)
    assert len(back) == len(items)
    assert all(same(m, it) for m, it in zip(back, items)), [(m.to_dict(), it) for m, it in zip(back, items)
                                                            if not same(m, it)]
    cur = gcs.wait("MISSION_CURRENT", lambda m: m.total == len(items), 3.0)
    assert cur is not None and cur.seq == 0 and cur.mission_state == mavlink.MISSION_STATE_NOT_STARTED
    # the home the items are about, asked for the way MAVProxy's wp module does
    assert gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION).result == mavlink.MAV_RESULT_ACCEPTED
    home = gcs.wait("HOME_POSITION", timeout=3.0)
    assert home is not None and (home.latitude, home.longitude) == (round(HOME_LAT_DEG * 1e7), round(HOME_LON_DEG * 1e7))


def test_bad_items_are_acked_with_the_error_and_the_old_mission_stays(link):
    gcs, _ = link
    good = mi.survey_mission(PLAN, "hold", HOME, "px4")
    spline = mi.MissionItem(1, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, x=good[2].x,
                            y=good[2].y, z=10.0)
    cases = [
        ((good[0], spline), mavlink.MAV_MISSION_UNSUPPORTED),
        ((good[0], mi.MissionItem(1, mi.NAV_WAYPOINT, 1, x=0, y=0, z=10.0)), mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        ((good[0], mi.MissionItem(1, mi.NAV_WAYPOINT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, x=good[2].x, y=good[2].y,
                                  z=math.nan)), mavlink.MAV_MISSION_INVALID_PARAM7),
        ((good[0], mi.MissionItem(1, mi.DO_SET_CAM_TRIGG_DIST, param1=-3.0)), mavlink.MAV_MISSION_INVALID_PARAM1),
        ((mi.MissionItem(0, mi.NAV_WAYPOINT, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, x=good[2].x + 2_000_000,
                         y=good[2].y, z=10.0),), mavlink.MAV_MISSION_INVALID_PARAM5_X),  # 22 km away
    ]
    for items, result in cases:
        gcs.statustexts.clear()
        ack = upload(gcs, items)
        assert ack is not None and ack.type == result, (items, ack)
        said = gcs.wait("STATUSTEXT", lambda m: "refused" in m.text, 2.0)  # the reason follows the MISSION_ACK
        assert said is not None or any("refused" in t for t in gcs.statustexts), gcs.statustexts
    gcs.send(mavlink.MAVLink_mission_count_message(1, 1, 2000, 0))
    assert gcs.wait("MISSION_ACK", lambda m: m.type == mavlink.MAV_MISSION_NO_SPACE, 3.0) is not None
    back = download(gcs)
    assert len(back) == len(good) and all(same(m, it) for m, it in zip(back, good))


def test_an_unanswered_upload_is_retried_then_cancelled(link):
    gcs, _ = link
    gcs.drain()
    gcs.send(mavlink.MAVLink_mission_count_message(1, 1, 3, 0))
    requests = []
    ack = gcs.pump(10.0, until=lambda m: (m.get_type() == "MISSION_REQUEST_INT" and requests.append(m.seq))
                   or m.get_type() == "MISSION_ACK")
    assert ack is not None and ack.type == mavlink.MAV_MISSION_OPERATION_CANCELLED
    assert len(requests) >= 3 and set(requests) == {0}  # the first item asked for again and again
    assert len(download(gcs)) == len(mi.survey_mission(PLAN, "hold", HOME, "px4"))  # the old one stays


def test_the_mission_is_flown_with_photos_and_goes_on_without_the_gcs(link):
    gcs, vehicle = link
    items = mi.survey_mission(PLAN, "hold", HOME, "px4")
    layout = mi.mission_layout(items, HOME)
    assert upload(gcs, items).type == mavlink.MAV_MISSION_ACCEPTED
    uploaded_at = time.monotonic()
    gcs.drain()
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout=10.0).result == mavlink.MAV_RESULT_ACCEPTED
    # as a real PX4: right after the upload the switch is ACKed but not done ("Switching to Mission is
    # currently not available"), a repeat is temporarily rejected; asked again a little later, it is done
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.AUTO, px4.AUTO_MISSION, timeout=10.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("STATUSTEXT", lambda m: "currently not available" in m.text, 2.0) is not None \
        or any("currently not available" in t for t in gcs.statustexts)
    again = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.AUTO, px4.AUTO_MISSION, timeout=10.0)
    assert again is not None
    if time.monotonic() - uploaded_at < PX4_MISSION_CHECK_S:  # (on a starved machine the check may be over)
        assert again.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    time.sleep(1.6)
    gcs.discard()  # (the telemetry of 1.6 s: its answer is not queued behind it)
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.AUTO, px4.AUTO_MISSION,
                       timeout=10.0).result == mavlink.MAV_RESULT_ACCEPTED
    reached, photos, triggers, gcs_lost = [], [], [], []
    state = {"silenced": False}

    def watch(m):
        t = m.get_type()
        if t == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
            if m.seq >= 4 and not state["silenced"]:  # the end of line 1: the ground station goes quiet
                state["silenced"] = True
                gcs.heartbeats = False
        elif t == "CAMERA_IMAGE_CAPTURED":  # what a real PX4's GCS link carries (no CAMERA_FEEDBACK)
            photos.append(m)
        elif t in ("CAMERA_FEEDBACK", "CAMERA_TRIGGER"):
            triggers.append(m)
        elif t == "STATUSTEXT" and "GCS link lost" in m.text:
            gcs_lost.append(m.text)
            gcs.heartbeats = True  # and comes back
        # the last item, a NAV_LOITER_UNLIM, is never reported reached by PX4: the one before it ends the run
        return t == "MISSION_ITEM_REACHED" and m.seq == layout.final_seq - 1
    done = gcs.pump(90.0, until=watch)
    assert done is not None, (reached, len(photos), vehicle.log()[-2000:])
    # as a real PX4 SITL: the item reached last once a NAV item is flown again (a waypoint's DO items run at
    # once, so each waypoint shows as the camera item after it), said once and then with the 1 Hz MISSION_CURRENTs
    said = [s for i, s in enumerate(reached) if i == 0 or reached[i - 1] != s]
    assert said == [s for s in range(len(items) - 1) if items[s + 1].command in mi.NAV_COMMANDS], reached
    assert len(reached) > len(said), reached  # (repeated)
    assert gcs_lost and "mission continues" in gcs_lost[0], gcs_lost
    assert abs(len(photos) - PLAN.photo_count) <= 1, (len(photos), PLAN.photo_count)
    assert [p.image_index for p in photos] == list(range(len(photos))) and not triggers
    assert all(p.capture_result == 1 and p.camera_id == 1 for p in photos)
    planned = PLAN.trigger_positions_ned()
    for p in photos:  # each photo near a planned trigger point, at the survey altitude
        n, e = ne_from_latlon(p.lat * 1e-7, p.lon * 1e-7, HOME_LAT_DEG, HOME_LON_DEG)
        nearest = min(math.hypot(n - q[0], e - q[1]) for q in planned)
        assert nearest < 1.5 and abs(p.relative_alt * 1e-3 - PLAN.altitude_m) < 1.0, (n, e, p.relative_alt, nearest)
    hb = gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type != mavlink.MAV_TYPE_GCS, 3.0)
    assert px4.decode_custom_mode(hb.custom_mode) == px4.MODE_MISSION  # holds at the end, still in the mission
    cur = gcs.wait("MISSION_CURRENT", timeout=3.0)
    assert cur.seq == layout.final_seq and cur.mission_state == mavlink.MISSION_STATE_ACTIVE  # (PX4 says no more)
    end = PLAN.lines[-1][1]  # it settles there (passing the end at speed, it comes back)
    lp = gcs.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x - end[0], m.y - end[1]) < 1.0
                  and abs(m.z - end[2]) < 1.0, timeout=10.0)
    assert lp is not None, (gcs.latest("LOCAL_POSITION_NED"), end)
