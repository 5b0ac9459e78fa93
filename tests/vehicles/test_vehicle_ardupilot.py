"""``gustguard vehicle --autopilot ardupilot`` seen by a plain pymavlink ground station over real
UDP on loopback: it must behave as the ArduCopter SITL was seen to (notes/mavlink.md) — its
heartbeat, nothing streamed until asked, arming refused during the pre-arm delay, ArduCopter
mode numbers, takeoff only in GUIDED with a finite param7 altitude, the ground auto-disarm and
its FRAME_CLASS / FRAME_TYPE. One vehicle for the module; the tests run in file order."""
from __future__ import annotations

import time

import pytest

from app.vehicles.mavlink_common import mavlink
from tests.support.mavlink_support import NAN, Gcs, VehicleProcess, free_udp_port

pytestmark = [pytest.mark.slow]

PREARM_S = 4.0
TAKEOFF_ALT_M = 6.0
AP = {"STABILIZE": 0, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "ACRO": 1,
      "POSHOLD": 16, "BRAKE": 17}
ATTITUDE, LOCAL_POSITION_NED, EXTENDED_SYS_STATE = 30, 32, 245


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    gcs = Gcs(port)
    vehicle = VehicleProcess(port, "--autopilot", "ardupilot", "--prearm-delay", str(PREARM_S), "--frame", "plus",
                             "--stock", "--seed", "4").start()
    try:
        hb = gcs.wait_heartbeat(timeout=30.0)
        assert hb is not None, f"no heartbeat from gustguard vehicle; log:\n{vehicle.log()}"
        yield gcs
    finally:
        vehicle.kill()
        gcs.close()
        print(vehicle.log()[-3000:])


def _heartbeat(gcs: Gcs, cond=lambda hb: True, timeout=3.0):
    return gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type == mavlink.MAV_TYPE_QUADROTOR
                    and cond(m), timeout)


def _armed(hb) -> bool:
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def _set_mode(gcs: Gcs, name: str):
    return gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, AP[name])


def test_heartbeat_is_an_arducopter_in_stabilize_and_nothing_streams_unasked(link):
    gcs = link
    hb = _heartbeat(gcs)
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == mavlink.MAV_TYPE_QUADROTOR
    assert hb.custom_mode == AP["STABILIZE"] and hb.base_mode == 81  # as the SITL: disarmed in STABILIZE
    seen = set()
    gcs.drain()
    gcs.pump(2.5, until=lambda m: seen.add(m.get_type()) and False)
    assert seen <= {"HEARTBEAT", "STATUSTEXT", "TIMESYNC"}, seen  # no telemetry until asked
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, 20000)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("ATTITUDE", timeout=3.0) is not None


def test_frame_parameters_are_reported_even_by_a_stock_vehicle(link):
    gcs = link
    got = {}
    for pid in ("FRAME_CLASS", "FRAME_TYPE"):
        gcs.send(mavlink.MAVLink_param_request_read_message(1, 1, pid.encode(), -1))
        pv = gcs.wait("PARAM_VALUE", lambda m, p=pid: m.param_id == p, timeout=3.0)
        assert pv is not None, pid
        got[pid] = pv.param_value
    assert got == {"FRAME_CLASS": 1.0, "FRAME_TYPE": 0.0}  # quad, plus (ArduPilot FRAME_TYPE 0)


def test_arming_is_refused_until_the_position_estimate_is_ready(link):
    gcs = link
    for msg_id, us in ((LOCAL_POSITION_NED, 100000), (EXTENDED_SYS_STATE, 200000)):
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, us).result == mavlink.MAV_RESULT_ACCEPTED
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    early = ack.result
    if early != mavlink.MAV_RESULT_ACCEPTED:  # unless this loaded box took longer than the delay to get here
        assert early == mavlink.MAV_RESULT_FAILED
        assert gcs.wait("STATUSTEXT", lambda m: "Need Position Estimate" in m.text, timeout=2.0) is not None
        assert gcs.latest("LOCAL_POSITION_NED") is None  # no EKF origin yet: no local position either
        assert gcs.wait("LOCAL_POSITION_NED", timeout=PREARM_S + 5.0) is not None
        ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, _armed) is not None


def test_takeoff_is_refused_outside_guided_and_without_a_finite_altitude(link):
    gcs = link
    ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, TAKEOFF_ALT_M)
    assert ack.result == mavlink.MAV_RESULT_DENIED  # in STABILIZE
    assert gcs.wait("STATUSTEXT", lambda m: "only in GUIDED" in m.text, timeout=2.0) is not None
    assert _set_mode(gcs, "GUIDED").result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, lambda m: m.custom_mode == AP["GUIDED"] and m.base_mode == 217) is not None
    for bad in (NAN, 0.0, -5.0, 1e6):  # NaN / missing / negative / absurd: refused, never obeyed
        ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, bad)
        assert ack.result == mavlink.MAV_RESULT_DENIED, bad
    time.sleep(0.5)
    es = gcs.wait("EXTENDED_SYS_STATE", timeout=2.0)
    assert es.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_guided_takeoff_climbs_to_param7_above_home(link):
    gcs = link
    hb = _heartbeat(gcs)
    if not _armed(hb):  # it may have auto-disarmed on the ground meanwhile, as ArduCopter does
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, TAKEOFF_ALT_M)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    lp = gcs.wait("LOCAL_POSITION_NED", lambda m: m.z < -(TAKEOFF_ALT_M - 0.5), timeout=60.0)
    assert lp is not None, "did not climb to the takeoff altitude"
    assert _heartbeat(gcs, lambda m: m.custom_mode == AP["GUIDED"]) is not None  # stays in GUIDED, as ArduCopter
    time.sleep(2.0)
    lp = gcs.wait("LOCAL_POSITION_NED", timeout=2.0)
    assert abs(lp.z + TAKEOFF_ALT_M) < 0.8  # holds there


def test_every_flyable_mode_is_its_arducopter_number_and_others_are_refused(link):
    gcs = link
    for name in ("LOITER", "POSHOLD", "BRAKE", "ALT_HOLD", "GUIDED", "LOITER"):
        ack = _set_mode(gcs, name)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, name
        assert _heartbeat(gcs, lambda m, n=name: m.custom_mode == AP[n]) is not None, name
    for name, result in (("AUTO", mavlink.MAV_RESULT_DENIED), ("STABILIZE", mavlink.MAV_RESULT_DENIED),
                         ("ACRO", mavlink.MAV_RESULT_UNSUPPORTED)):
        assert _set_mode(gcs, name).result == result, name
        assert _heartbeat(gcs).custom_mode == AP["LOITER"], name  # refused: the mode stays
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 8)  # no ArduCopter mode 8
    assert ack.result == mavlink.MAV_RESULT_DENIED


def test_rtl_then_land_stays_in_land_and_disarms_on_the_ground(link):
    gcs = link
    assert _set_mode(gcs, "RTL").result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, lambda m: m.custom_mode == AP["RTL"]) is not None
    assert _set_mode(gcs, "LAND").result == mavlink.MAV_RESULT_ACCEPTED
    hb = _heartbeat(gcs, lambda m: not _armed(m), timeout=90.0)  # descent + disarm; slow on a loaded box
    assert hb is not None, "did not land and disarm"
    assert hb.custom_mode == AP["LAND"]  # ArduCopter stays in LAND on the ground
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_FAILED  # not in LAND


def test_armed_on_the_ground_without_takeoff_it_disarms_itself(link):
    gcs = link
    assert _set_mode(gcs, "GUIDED").result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, _armed) is not None
    hb = _heartbeat(gcs, lambda m: not _armed(m), timeout=60.0)
    assert hb is not None, "still armed on the ground"
    assert gcs.wait("STATUSTEXT", lambda m: "auto-disarmed" in m.text, timeout=3.0) is not None \
        or any("auto-disarmed" in t for t in gcs.statustexts)
