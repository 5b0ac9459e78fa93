"""``MavlinkSource.start_mission`` against ``gustguard vehicle`` over real UDP on loopback: a small survey
uploaded, verified, flown and followed to "done" with its photos; the link cut mid-mission by a
relay that stops forwarding (the vehicle flies on, the status keeps its values, the mission is picked
up on reconnect); ArduPilot's start sequence and abort → position hold; a vehicle without mission
support → NotSupported."""
from __future__ import annotations

import math
import socket
import threading
import time

import pytest

from app.live.source import NotSupported
from app.survey.live_status import MissionBusy
from app.survey.planner import SurveyArea, plan_survey
from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll

pytestmark = [pytest.mark.slow]

# 2 lines of 20 m, 9 photos each, at 10 m and 4 m/s
PLAN = plan_survey(SurveyArea(-10.0, 10.0, -2.5, 2.5), altitude_m=10.0, speed_m_s=4.0)


class UdpRelay:
    """vehicle (udpout to ``port``) ⇄ relay ⇄ the source listening on ``to_port``; ``cut`` stops forwarding
    both ways (the link lost, both ends still running)."""

    def __init__(self, to_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.ground = ("127.0.0.1", to_port)
        self.vehicle_addr = None
        self.cut = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (socket.timeout, OSError):
                continue
            if self.cut:
                continue
            if addr == self.ground:
                if self.vehicle_addr is not None:
                    self.sock.sendto(data, self.vehicle_addr)
            else:
                self.vehicle_addr = addr
                self.sock.sendto(data, self.ground)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sock.close()


def _connected_source(*vehicle_args, relay=False, lost_after_s=3.0):
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}", lost_after_s=lost_after_s)
    src.start()
    r = UdpRelay(port) if relay else None
    vehicle = VehicleProcess(r.port if r else port, *vehicle_args).start()
    assert src.wait_connected(30.0), f"no link; vehicle log:\n{vehicle.log()}"
    assert poll(lambda: src.home_from_vehicle, 15.0), "no HOME_POSITION"
    return src, vehicle, r


def _status(src):
    return src.snapshot().mission


def test_start_mission_flies_the_plan_to_done_and_survives_a_cut_link():
    src, vehicle, relay = _connected_source("--seed", "11", "--gcs-timeout", "2", relay=True, lost_after_s=2.0)
    try:
        assert src.snapshot().mission is None  # never started
        st = src.start_mission(PLAN, "hold")
        assert st.state == "flying" and st.lines == 2 and st.photos_planned == PLAN.photo_count
        with pytest.raises(MissionBusy):
            src.start_mission(PLAN, "hold")
        assert poll(lambda: _status(src).line == 1, 30.0), _status(src)
        s1 = _status(src)
        assert s1.eta_s is not None and 0 < s1.eta_s < 2 * PLAN.flight_time_s + 10 and s1.progress < 0.6
        # the link cut mid-line: the dashboard keeps the last values and shows the loss; the vehicle flies on
        relay.cut = True
        assert poll(lambda: src.snapshot().link["state"] == "lost", 10.0)
        frozen = _status(src)
        time.sleep(2.5)
        assert _status(src) == frozen and frozen.state == "flying"
        assert any("link lost" in a for a in src.snapshot().alerts)
        relay.cut = False
        assert poll(lambda: src.snapshot().link["state"] == "connected", 20.0), src.snapshot().link
        assert poll(lambda: any("picked up again" in a for a in src.snapshot().alerts), 15.0), src.snapshot().alerts
        done = poll(lambda: _status(src).state == "done", 60.0)
        st = _status(src)
        assert done, (st, src.snapshot().alerts[-5:], vehicle.log()[-1500:])
        assert st.progress == 1.0 and st.line == 2 and st.eta_s is None
        assert abs(st.photos_taken - PLAN.photo_count) <= 1, st  # counted from img_idx: none lost with the link
        photos = src.mission_photos()
        assert 0 < len(photos) <= st.photos_taken
        assert [p.index for p in photos] == sorted(p.index for p in photos)
        assert all(p.rotation_deg is None and 0.0 <= p.tilt_deg < 30.0 for p in photos)
        assert all(abs(p.position_ned_m[2] + PLAN.altitude_m) < 1.0 for p in photos)
        assert src.mission_photos(photos[-1].index) == [photos[-1]]
        assert "GCS link lost: the mission continues" in vehicle.log()
        assert src.snapshot().mode == "AUTO.MISSION"
    finally:
        src.stop()
        vehicle.kill()
        relay.close()


def test_ardupilot_mission_starts_in_auto_and_abort_holds_position():
    src, vehicle, _ = _connected_source("--seed", "12", "--autopilot", "ardupilot", "--prearm-delay", "0")
    try:
        st = src.start_mission(PLAN, "return")
        assert st.state == "flying" and src.snapshot().mode == "AUTO"
        assert poll(lambda: _status(src).photos_taken >= 2, 40.0), (_status(src), vehicle.log()[-1500:])
        st = src.abort_mission()
        assert st.state == "aborted" and src.snapshot().mode == "LOITER"
        p0 = src.snapshot().position_ned_m
        time.sleep(3.0)
        p1 = src.snapshot().position_ned_m
        assert math.dist(p0[:2], p1[:2]) < 3.0 and _status(src).state == "aborted"
    finally:
        src.stop()
        vehicle.kill()


def test_a_vehicle_without_missions_is_not_supported():
    src, vehicle, _ = _connected_source("--seed", "13", "--no-missions")
    try:
        with pytest.raises(NotSupported, match="does not take missions"):
            src.start_mission(PLAN, "hold")
        assert poll(lambda: _status(src) is None, 3.0) and not src.snapshot().armed  # nothing was done
        with pytest.raises(ValueError, match="end_action"):
            src.start_mission(PLAN, "land")
    finally:
        src.stop()
        vehicle.kill()
