"""``gustguard vehicle`` seen by a plain pymavlink ground station over real UDP on loopback.

One vehicle subprocess for the module (the tests run in file order and fly one flight:
heartbeat and streams on the ground, parameters, commands, arm + takeoff, offboard, bad
input, GCS loss, landing).
"""
from __future__ import annotations

import collections
import math
import time

import pytest

from app.control.params import PARAM_SPECS
from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle.config import HOME_LAT_DEG, HOME_LON_DEG
from tests.support.mavlink_support import NAN, Gcs, VehicleProcess, free_udp_port

pytestmark = [pytest.mark.slow]

TAKEOFF_ALT_M = 5.0
GCS_TIMEOUT_S = 2.0


@pytest.fixture(scope="module")
def link():
    port = free_udp_port()
    gcs = Gcs(port)
    vehicle = VehicleProcess(port, "--takeoff-alt", str(TAKEOFF_ALT_M), "--gcs-timeout", str(GCS_TIMEOUT_S),
                             "--seed", "3").start()
    try:
        hb = gcs.wait_heartbeat(timeout=30.0)
        assert hb is not None, f"no heartbeat from gustguard vehicle; log:\n{vehicle.log()}"
        yield gcs, vehicle
    finally:
        vehicle.kill()
        gcs.close()
        print(vehicle.log()[-3000:])


def _count(gcs: Gcs, seconds: float, seen=None) -> collections.Counter:
    """Messages of each type (DEBUG_VECT by name) received in ``seconds``; ``seen(msg)`` sees each."""
    counts: collections.Counter = collections.Counter()

    def tally(m):
        t = m.get_type()
        if t == "DEBUG_VECT":
            t = "DEBUG_VECT:" + m.name
        counts[t] += 1
        if seen is not None:
            seen(m)
        return False
    gcs.drain()
    gcs.pump(seconds, until=tally)
    return counts


def _mode(hb) -> px4.Px4Mode:
    return px4.decode_custom_mode(hb.custom_mode)


def _heartbeat(gcs: Gcs, cond=lambda hb: True, timeout=3.0):
    return gcs.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1 and m.type == mavlink.MAV_TYPE_QUADROTOR
                    and cond(m), timeout)


def test_heartbeat_is_an_honest_px4_quadrotor_on_mavlink2(link):
    gcs, _ = link
    hb = _heartbeat(gcs)
    assert hb is not None
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2 frame
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # boots disarmed, on the ground
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert _mode(hb) == px4.MODE_POSCTL


def test_streams_at_their_rates_with_home_at_the_paper_reference(link):
    gcs, _ = link
    # the 50 Hz streams are judged against their twin ATTITUDE_QUATERNION in the same window, and it on
    # the vehicle's own clock (time_boot_ms: simulated time), so a loaded machine, which slows every
    # stream alike, does not fail the test; absolute rates: bench/bench_mavlink.py
    boot_ms: list[int] = []
    n = _count(gcs, 2.0, seen=lambda m: m.get_type() == "ATTITUDE_QUATERNION" and boot_ms.append(m.time_boot_ms))
    per_s = {k: v / 2.0 for k, v in n.items()}
    assert n["ATTITUDE_QUATERNION"] >= 20, n
    assert 45.0 <= 1000.0 * (len(boot_ms) - 1) / (boot_ms[-1] - boot_ms[0]) <= 55.0, (boot_ms[0], boot_ms[-1], n)
    for name in ("ATTITUDE", "DEBUG_VECT:GG_DHAT", "DEBUG_VECT:GG_DTRUE", "ATTITUDE_TARGET", "SERVO_OUTPUT_RAW"):
        assert 0.9 <= n[name] / n["ATTITUDE_QUATERNION"] <= 1.1, (name, n)   # 50 Hz, as its twin
    assert 0.5 <= per_s.get("HEARTBEAT", 0) <= 1.5, per_s   # the wall clock's 1 Hz, as an autopilot's
    for name in ("SYS_STATUS", "BATTERY_STATUS", "GPS_RAW_INT", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                 "EXTENDED_SYS_STATE", "SYSTEM_TIME"):
        assert per_s.get(name, 0) > 0, (name, per_s)
    gp = gcs.latest("GLOBAL_POSITION_INT")
    # on the ground at home: within a few metres of nav error of the GNSS reference point
    assert abs(gp.lat * 1e-7 - HOME_LAT_DEG) < 5e-5 and abs(gp.lon * 1e-7 - HOME_LON_DEG) < 5e-5
    assert abs(HOME_LAT_DEG - 24.795085) < 1e-6 and abs(HOME_LON_DEG + 107.412597) < 1e-6
    bat = gcs.latest("BATTERY_STATUS")
    assert 0 < bat.battery_remaining <= 100 and bat.voltages[0] > 3000


def test_request_message_autopilot_version(link):
    gcs, _ = link
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    av = gcs.wait("AUTOPILOT_VERSION", timeout=2.0)
    assert av is not None and av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    ack = gcs.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.wait("AUTOPILOT_VERSION", timeout=2.0) is not None


def test_set_message_interval_changes_the_attitude_rate(link):
    gcs, _ = link
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 100000)  # 10 Hz
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    # rates are judged against ATTITUDE_QUATERNION's untouched 50 Hz in the same window, so a
    # loaded machine (which slows every stream alike) does not fail the test; absolute rates: bench/
    n = _count(gcs, 2.0)
    assert n["ATTITUDE_QUATERNION"] >= 20, n  # the others are untouched and keep streaming
    assert 0.12 <= n["ATTITUDE"] / n["ATTITUDE_QUATERNION"] <= 0.3, n  # 10 Hz against 50
    assert 0.12 <= n["DEBUG_VECT:GG_DHAT"] / n["ATTITUDE_QUATERNION"] <= 0.3, n  # the estimate follows it
    gcs.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                                   0, 0, 0, 0, 0, 0)
    mi = gcs.wait("MESSAGE_INTERVAL", lambda m: m.message_id == mavlink.MAVLINK_MSG_ID_ATTITUDE, 2.0)
    assert mi is not None and mi.interval_us == 100000
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 5000)  # 200 Hz
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    n = _count(gcs, 1.0)
    assert n["ATTITUDE"] / max(n["ATTITUDE_QUATERNION"], 1) >= 2.5, n  # 200 Hz against 50
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, 0)  # back to default
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    n = _count(gcs, 1.0)
    assert 0.75 <= n["ATTITUDE"] / max(n["ATTITUDE_QUATERNION"], 1) <= 1.33, n  # 50 Hz again, like its twin
    ack = gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 100000)  # not a streamed message
    assert ack.result == mavlink.MAV_RESULT_DENIED


def test_parameters_list_set_readback_and_refusal(link):
    gcs, _ = link
    values = {}
    gcs.conn.mav.param_request_list_send(1, 1)

    def collect(m):
        if m.get_type() == "PARAM_VALUE":
            values[m.param_id] = m
        return len(values) == len(PARAM_SPECS)
    assert gcs.pump(5.0, until=collect) is not None, values.keys()
    assert set(values) == {p.mavlink_id for p in PARAM_SPECS}
    assert {"GG_COMP_EN", "GG_OBS_H", "GG_OBS_C", "GG_ATT_KP"} <= set(values)
    assert all(v.param_count == len(PARAM_SPECS) for v in values.values())
    assert values["GG_COMP_EN"].param_value == 1.0 and values["GG_OBS_H"].param_value == 14.0  # the defaults

    def set_and_echo(pid, value):
        gcs.conn.mav.param_set_send(1, 1, pid.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
        return gcs.wait("PARAM_VALUE", lambda m: m.param_id == pid, 3.0)

    echo = set_and_echo("GG_OBS_H", 25.0)
    assert echo is not None and echo.param_value == 25.0
    gcs.conn.mav.param_request_read_send(1, 1, b"GG_OBS_H", -1)
    back = gcs.wait("PARAM_VALUE", lambda m: m.param_id == "GG_OBS_H", 3.0)
    assert back.param_value == 25.0
    # out of range (c must stay <= 1.5 for a stable DHGO): refused, old value echoed, reason said
    gcs.statustexts.clear()
    echo = set_and_echo("GG_OBS_C", 5.0)
    assert echo is not None and echo.param_value == 1.0
    gcs.pump(0.5)
    assert any("GG_OBS_C" in t and "refused" in t for t in gcs.statustexts), gcs.statustexts
    assert set_and_echo("GG_OBS_C", NAN).param_value == 1.0
    assert set_and_echo("GG_COMP_EN", 0.5).param_value == 1.0  # a switch takes whole numbers only
    assert set_and_echo("GG_OBS_H", 30.0).param_value == 30.0


def test_refusals_are_nacked_with_a_reason(link):
    gcs, _ = link
    gcs.statustexts.clear()
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_SERVO, 5, 1500)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)  # disarmed
    assert ack.result == mavlink.MAV_RESULT_DENIED
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.MANUAL)  # no RC on this vehicle
    assert ack.result == mavlink.MAV_RESULT_DENIED
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.OFFBOARD)  # no setpoint stream yet
    assert ack.result == mavlink.MAV_RESULT_DENIED
    gcs.pump(0.3)
    text = " | ".join(gcs.statustexts)
    assert "not supported" in text and "takeoff denied" in text and "MANUAL" in text and "OFFBOARD" in text, text


def test_arm_takeoff_and_hover(link):
    gcs, _ = link
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    ack = gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    hb = _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_TAKEOFF)
    assert hb is not None
    lp = gcs.wait("LOCAL_POSITION_NED", lambda m: m.z < -(TAKEOFF_ALT_M - 0.7), timeout=15.0)
    assert lp is not None, "did not climb to the takeoff altitude"
    assert _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_LOITER, timeout=5.0) is not None
    assert gcs.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR, 3.0)
    # in wind the on-board estimate tracks the truth the simulator reports alongside it
    gcs.drain()
    pairs = collections.defaultdict(dict)

    def collect(m):
        if m.get_type() == "DEBUG_VECT":
            pairs[m.time_usec][m.name] = (m.x, m.y, m.z)
        return False
    gcs.pump(3.0, until=collect)
    both = [(v["GG_DHAT"], v["GG_DTRUE"]) for v in pairs.values() if len(v) == 2]
    assert len(both) > 100
    pitch_err = math.sqrt(sum((a[1] - b[1]) ** 2 for a, b in both) / len(both))
    pitch_rms = math.sqrt(sum(b[1] ** 2 for _, b in both) / len(both))
    assert pitch_rms > 1.0 and pitch_err < 0.4 * pitch_rms, (pitch_err, pitch_rms)
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)  # in the air: refused
    assert ack.result == mavlink.MAV_RESULT_DENIED
    lp = gcs.latest("LOCAL_POSITION_NED")
    assert math.hypot(lp.x, lp.y) < 4.0 and abs(lp.z + TAKEOFF_ALT_M) < 1.5


def test_offboard_attitude_setpoint_and_setpoint_loss(link):
    gcs, _ = link
    roll = math.radians(10.0)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]

    def stream(seconds):
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            gcs.conn.mav.set_attitude_target_send(0, 1, 1, 0b00000111, q, 0, 0, 0, 0.52)
            gcs.pump(0.05)
    stream(0.6)
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.OFFBOARD)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    stream(1.2)
    att = gcs.latest("ATTITUDE")
    assert abs(math.degrees(att.roll) - 10.0) < 3.0, math.degrees(att.roll)
    at = gcs.latest("ATTITUDE_TARGET")
    assert abs(math.degrees(2 * math.atan2(at.q[1], at.q[0])) - 10.0) < 1.0
    # stop streaming: after 1 s the vehicle holds position and says so
    gcs.statustexts.clear()
    hb = _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_LOITER, timeout=3.0)
    assert hb is not None
    gcs.pump(0.2)
    assert any("offboard setpoints lost" in t for t in gcs.statustexts), gcs.statustexts


def test_offboard_position_setpoint(link):
    gcs, _ = link
    start = gcs.wait("LOCAL_POSITION_NED", timeout=1.0)
    target = (start.x + 3.0, start.y, -TAKEOFF_ALT_M)
    mask = 0b110111111000  # position + yaw; no velocity, acceleration or yaw rate

    def stream(seconds):
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            gcs.conn.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, *target,
                                                            0, 0, 0, 0, 0, 0, 0.0, 0.0)
            gcs.pump(0.1)
    stream(0.5)
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.OFFBOARD)
    assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    stream(4.0)
    pt = gcs.latest("POSITION_TARGET_LOCAL_NED")
    assert abs(pt.x - target[0]) < 1e-3 and abs(pt.z - target[2]) < 1e-3
    lp = gcs.latest("LOCAL_POSITION_NED")
    assert lp.x - start.x > 1.5 and abs(lp.z - target[2]) < 1.5, (start.x, lp.x, lp.z)
    assert _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_LOITER, timeout=3.0) is not None  # stream stopped


def test_a_message_flood_does_not_stall_the_physics(link):
    """Through a flood of 3000 parameter-list requests the physics goes on and the vehicle keeps
    answering. Only what holds on a busy machine is asserted; the real-time figures (largest
    ATTITUDE gap, vehicle clock vs wall clock, ticks skipped) are bench/bench_mavlink_flood.py's."""
    gcs, _ = link

    def vehicle_clock_s() -> float:
        gcs.drain()
        m = gcs.wait("ATTITUDE", timeout=5.0)
        assert m is not None, "no ATTITUDE from the vehicle"
        return m.time_boot_ms / 1000.0
    before = vehicle_clock_s()
    for _ in range(3000):  # each asks for the whole parameter list
        gcs.conn.mav.param_request_list_send(1, 1)
    seen = []
    gcs.pump(2.0, until=lambda m: m.get_type() == "ATTITUDE" and seen.append(m.time_boot_ms))
    assert seen, "the vehicle stopped streaming ATTITUDE during the flood"
    after = vehicle_clock_s()
    assert after > before  # the physics advanced through the flood
    assert gcs.wait("SYS_STATUS", timeout=5.0) is not None  # and the vehicle still answers
    gcs.conn.mav.param_request_read_send(1, 1, b"GG_OBS_H", -1)
    assert gcs.wait("PARAM_VALUE", lambda m: m.param_id == "GG_OBS_H", timeout=10.0) is not None


def test_bad_input_is_refused_and_the_vehicle_flies_on(link):
    gcs, _ = link
    gcs.statustexts.clear()
    gcs.conn.mav.set_attitude_target_send(0, 1, 1, 0b00000111, [NAN, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
    gcs.conn.mav.set_attitude_target_send(0, 1, 1, 0b00000111, [3.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
    gcs.conn.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                    NAN, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, NAN)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    for addr in list(gcs.conn.clients):  # raw garbage and a truncated frame at the vehicle's socket
        gcs.conn.port.sendto(b"\xfd\x09\x00\x00\x00\xff\xbe\x00\x00\x00garbage", addr)
        gcs.conn.port.sendto(bytes(range(256)), addr)
    gcs.pump(0.5)
    assert any("non-finite" in t for t in gcs.statustexts) and any("norm" in t for t in gcs.statustexts), \
        gcs.statustexts
    hb = _heartbeat(gcs, timeout=2.0)
    assert hb is not None and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    lp = gcs.wait("LOCAL_POSITION_NED", timeout=1.0)
    assert lp.z < -2.0  # still flying


def test_gcs_heartbeat_loss_holds_position(link):
    gcs, _ = link
    ack = gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, px4.POSCTL)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_POSCTL) is not None
    gcs.statustexts.clear()
    gcs.heartbeats = False
    st = gcs.wait("STATUSTEXT", lambda m: "GCS link lost" in m.text, timeout=GCS_TIMEOUT_S + 3.0)
    assert st is not None, gcs.statustexts
    silent = time.monotonic() - gcs.last_heartbeat_sent
    assert GCS_TIMEOUT_S - 0.1 <= silent <= GCS_TIMEOUT_S + 1.0, silent
    assert "holding position" in st.text and st.severity <= mavlink.MAV_SEVERITY_CRITICAL
    hb = _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_LOITER, timeout=2.0)
    assert hb is not None and hb.system_status == mavlink.MAV_STATE_CRITICAL
    gcs.heartbeats = True
    assert gcs.wait("STATUSTEXT", lambda m: "regained" in m.text, timeout=3.0) is not None


def test_land_then_auto_disarm(link):
    gcs, _ = link
    ack = gcs.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _heartbeat(gcs, lambda m: _mode(m) == px4.MODE_LAND) is not None
    hb = _heartbeat(gcs, lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
                    timeout=TAKEOFF_ALT_M / 0.7 + 10.0)
    assert hb is not None, "did not land and disarm"
    lp = gcs.wait("LOCAL_POSITION_NED", timeout=1.0)
    assert abs(lp.z) < 1.5  # on the ground (nav solution error aside)
    es = gcs.wait("EXTENDED_SYS_STATE", timeout=2.0)
    assert es.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_a_simulation_error_rebuilds_the_vehicle_but_keeps_its_parameters_and_battery():
    """The firmware never dies: an exception in the physics rebuilds plant and firmware — without
    handing the vehicle a full battery or forgetting the gains the operator set."""
    from app.vehicles.mavlink_vehicle.config import VehicleConfig
    from app.vehicles.mavlink_vehicle.params import handle_param_set
    from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle

    v = MavlinkVehicle(VehicleConfig(connection=f"udpout:127.0.0.1:{free_udp_port()}", start="hover", seed=3))
    handle_param_set(v, mavlink.MAVLink_param_set_message(1, 1, b"GG_OBS_H", 21.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert v.gains["obs_h"] == 21.0
    v.start()
    try:
        time.sleep(1.0)
        used_mah = v.battery.mah_used
        assert used_mah > 0
        sim_before = v.sim

        def broken_step(_cmd):
            raise FloatingPointError("injected physics failure")
        sim_before.step = broken_step
        deadline = time.monotonic() + 5
        while v.sim is sim_before and time.monotonic() < deadline:
            time.sleep(0.01)
        assert v.sim is not sim_before and v.handler_errors >= 1  # rebuilt
        time.sleep(0.5)  # and flying on
        assert v.gains["obs_h"] == 21.0 and v.fc.gains["obs_h"] == 21.0
        assert v.battery.mah_used > used_mah  # the charge went on falling, no fresh battery
        assert v.armed and v.flying and -12.0 < v.sim.state[2] < -8.0  # still hovering at 10 m
    finally:
        v.stop()
