"""``MavlinkSource`` (the dashboard's MAVLink FlightSource) against ``gustguard vehicle`` over
real UDP on loopback: the flight in the snapshot, the compensation switch through PARAM_SET
with the flight reacting, link loss and automatic reconnection, and the ground-side
estimate against a vehicle without gustguard on board."""
from __future__ import annotations

import math
import time

import pytest

from app.control.params import PARAM_SPECS, ParamError, default_gains
from app.live.source import NotSupported, SourceUnavailable, WindSettings
from app.vehicles.mavlink_link.source import MavlinkSource
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.vehicle import MavlinkVehicle
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll

pytestmark = [pytest.mark.slow]

TAKEOFF_ALT_M = 5.0


def _wait(pred, timeout: float, step: float = 0.01):
    return poll(pred, timeout, step)


def _attitude_error_rms_deg(src: MavlinkSource, seconds: float) -> float:
    """RMS of roll/pitch minus the vehicle's own attitude target, one sample per ATTITUDE message."""
    errs, last = [], None
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        s = src.snapshot()
        if s.t_s != last:
            last = s.t_s
            errs.append((s.attitude_rad[0] - s.attitude_ref_rad[0]) ** 2 + (s.attitude_rad[1] - s.attitude_ref_rad[1]) ** 2)
        time.sleep(0.004)
    assert len(errs) > 5 * seconds  # enough samples for an RMS (the 50 Hz stream rate itself: bench/bench_mavlink.py)
    return math.degrees(math.sqrt(sum(errs) / len(errs)))


@pytest.fixture(scope="module")
def flight():
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = VehicleProcess(port, "--takeoff-alt", str(TAKEOFF_ALT_M), "--seed", "5").start()
    box = {"vehicle": vehicle, "port": port}
    try:
        assert src.wait_connected(30.0), f"no link; vehicle log:\n{vehicle.log()}"
        yield src, box
    finally:
        src.stop()
        box["vehicle"].kill()


def test_snapshot_shows_the_vehicle_and_its_flight(flight):
    src, _ = flight
    time.sleep(1.2)  # the 1 Hz messages (EXTENDED_SYS_STATE, BATTERY_STATUS, ...) once more
    s = src.snapshot()
    link = s.link
    assert s.source == "mavlink" and link["state"] == "connected"
    assert link["autopilot"] == "PX4" and link["vehicle_type"] == "quadrotor" and link["gustguard_onboard"] is True
    assert not s.armed and s.mode == "POSCTL" and link["landed_state"] == "on_ground"
    assert s.compensation is True and s.gains == dict(default_gains())  # read back from the vehicle
    assert src.arm().confirmed and src.snapshot().armed  # answered once the heartbeat says so
    assert src.takeoff(TAKEOFF_ALT_M).confirmed
    assert _wait(lambda: src.snapshot().position_ned_m[2] < -(TAKEOFF_ALT_M - 0.7), 15.0), src.snapshot().position_ned_m
    assert _wait(lambda: src.snapshot().mode == "AUTO.LOITER", 5.0)
    time.sleep(1.0)
    s = src.snapshot()
    link = s.link
    assert s.armed and link["landed_state"] == "in_air"
    # the telemetry flows and nothing is lost; its rates under load are bench/bench_mavlink.py's
    assert 0.0 < s.loop_hz <= 55.0 and link["telemetry_msgs_per_s"] > 0 and link["packet_loss_pct"] < 1.0
    assert link["heartbeat_age_s"] < 1.5
    assert s.estimate_origin == "onboard" and s.estimate is not None and s.disturbance is not None
    assert len(s.motor_thrust_n) == 4 and 2.0 < sum(s.motor_thrust_n) / 4 < 6.0
    assert link["battery"]["remaining_pct"] > 90 and link["battery"]["voltage_v"] > 14.0
    assert link["gps"]["fix_type"] == 3 and abs(link["gps"]["lat_deg"] - 24.795085) < 1e-4
    assert math.hypot(*s.position_ned_m[:2]) < 4.0 and abs(s.setpoint_ned_m[2] + TAKEOFF_ALT_M) < 0.5
    q = s.q_wxyz
    assert abs(sum(x * x for x in q) - 1.0) < 1e-3
    # the on-board estimate follows the simulator's truth (both arrive as DEBUG_VECT)
    est, tru = [], []
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        s = src.snapshot()
        est.append(s.estimate[1])
        tru.append(s.disturbance[1])
        time.sleep(0.02)
    err = math.sqrt(sum((a - b) ** 2 for a, b in zip(est, tru)) / len(est))
    rms = math.sqrt(sum(b * b for b in tru) / len(tru))
    assert rms > 1.0 and err < 0.3 * rms, (err, rms)
    with pytest.raises(NotSupported):
        src.set_wind(WindSettings(5.0, 2.0, 90.0, "sines"))
    with pytest.raises(NotSupported):
        src.set_paused(True)


def test_compensation_switch_acts_on_the_vehicle_and_the_flight_reacts(flight):
    src, box = flight
    on = _attitude_error_rms_deg(src, 5.0)
    assert src.set_compensation(False) is False  # the value the vehicle confirmed
    s = src.snapshot()
    assert s.compensation is False and s.gains["comp_en"] == 0.0
    assert "param GG_COMP_EN = 0" in box["vehicle"].log()
    time.sleep(0.5)
    off = _attitude_error_rms_deg(src, 5.0)
    assert off > 1.5 * on, (on, off)  # the PID baseline holds the attitude worse in the same wind
    assert src.set_compensation(True) is True
    gains = src.set_gains({"obs_h": 25.0, "att_kp": 6.5})
    assert gains["obs_h"] == 25.0 and gains["att_kp"] == 6.5 and len(gains) == len(PARAM_SPECS)
    with pytest.raises(ParamError):  # refused before anything is sent
        src.set_gains({"obs_c": 5.0})
    with pytest.raises(ParamError):
        src.set_gains({"no_such_gain": 1.0})
    assert src.snapshot().gains["obs_c"] == 1.0
    src.set_gains({"obs_h": 30.0, "att_kp": 6.0})


def test_killed_vehicle_is_lost_within_5_s_and_reconnects(flight):
    src, box = flight
    assert src.snapshot().link["state"] == "connected"
    box["vehicle"].kill()
    t_kill = time.monotonic()
    assert _wait(lambda: src.snapshot().link["state"] == "lost", 6.0)
    lost_after = time.monotonic() - t_kill
    assert lost_after <= 5.0, lost_after
    s = src.snapshot()
    assert s.link["heartbeat_age_s"] > 2.0 and any("link lost" in a for a in s.alerts)
    t0 = time.monotonic()
    with pytest.raises(SourceUnavailable):
        src.set_compensation(False)
    assert time.monotonic() - t0 < 0.5  # refused at once, not after a timeout
    box["vehicle"] = VehicleProcess(box["port"], "--start", "hover", "--seed", "6").start()
    t_start = time.monotonic()
    assert _wait(lambda: src.snapshot().link["state"] == "connected", 30.0), box["vehicle"].log()
    s = src.snapshot()
    print(f"link lost {lost_after:.2f} s after the kill; reconnected {time.monotonic() - t_start:.2f} s after restart")
    assert s.link["reconnect_count"] == 1 and s.link["lost_count"] == 1
    assert any("reconnected" in a for a in s.alerts)
    assert _wait(lambda: src.snapshot().armed and src.snapshot().estimate is not None, 5.0)
    assert src.set_compensation(True) is True


def test_stock_vehicle_gets_a_ground_side_estimate():
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = MavlinkVehicle(VehicleConfig(connection=f"udpout:127.0.0.1:{port}", start="hover", stock=True, seed=2))
    vehicle.start()
    try:
        assert src.wait_connected(20.0)
        # "connected" comes with the first heartbeat; whether gustguard runs on board is known a little later
        assert _wait(lambda: src.snapshot().link["gustguard_onboard"] is not None, 10.0)
        s = src.snapshot()
        assert s.link["gustguard_onboard"] is False and s.compensation is False
        assert _wait(lambda: src.snapshot().estimate is not None, 3.0)
        time.sleep(1.0)
        est, tru, last = [], [], None
        t_end = time.monotonic() + 4.0
        while time.monotonic() < t_end:
            s = src.snapshot()
            if s.t_s != last and s.estimate is not None:
                last = s.t_s
                est.append(s.estimate)
                tru.append(vehicle.disturbance)  # the truth, read from the in-process simulator
            time.sleep(0.004)
        assert s.estimate_origin == "ground" and s.link["estimate_input"] == "actuator_outputs"
        assert s.disturbance is None  # a stock vehicle sends no truth
        for axis in (0, 1):
            err = math.sqrt(sum((a[axis] - b[axis]) ** 2 for a, b in zip(est, tru)) / len(est))
            rms = math.sqrt(sum(b[axis] ** 2 for b in tru) / len(tru))
            assert rms > 0.5 and err < 0.35 * rms, (axis, err, rms)
        with pytest.raises(NotSupported):
            src.set_compensation(True)
        with pytest.raises(NotSupported):
            src.set_gains({"att_kp": 5.0})
        gains = src.set_gains({"obs_h": 20.0})  # the ground-side observer's gains
        assert gains["obs_h"] == 20.0 and src.snapshot().gains["obs_h"] == 20.0
    finally:
        vehicle.stop()
        src.stop()


def test_recorder_on_a_mavlink_link_writes_a_readable_tlog(tmp_path):
    from pymavlink import mavutil

    from app.recording.service import RecordingService

    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = MavlinkVehicle(VehicleConfig(connection=f"udpout:127.0.0.1:{port}", start="hover", seed=4))
    vehicle.start()
    rec = RecordingService(tmp_path, src)
    try:
        assert src.wait_connected(20.0)
        rec.open()
        time.sleep(2.0)
        session = rec.recorder.session_dir
    finally:
        rec.close()
        vehicle.stop()
        src.stop()
    log = mavutil.mavlink_connection(str(session / "mavlink.tlog"))
    kinds: dict[str, int] = {}
    stamps = []
    senders = set()
    while (m := log.recv_match(blocking=False)) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
        stamps.append(m._timestamp)
        if m.get_type() == "HEARTBEAT":
            senders.add(m.get_srcSystem())
    assert {1, 255} <= senders, senders  # the vehicle's heartbeats and our own (what we sent)
    assert kinds.get("ATTITUDE", 0) >= 50  # ~2 s at 50 Hz
    assert kinds.get("DEBUG_VECT", 0) >= 50  # GG_DHAT / GG_DTRUE
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] > 1.0
    assert abs(stamps[-1] - time.time()) < 60  # real Unix time stamps
