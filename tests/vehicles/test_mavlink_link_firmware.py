"""``MavlinkSource`` against ``gustguard vehicle`` flavours that behave as the real firmware did
(../shared/notes/ardupilot-sitl.md, px4-sih.md), over real UDP on loopback:

- ArduPilot answers an upload NO_SPACE in its first seconds after boot: the start says "vehicle not ready
  for missions", tries again, and the mission is flown to done, its photos within ±10 % of the plan;
- ArduPilot reads NAV items back with frame 3 and DO_* items with frame 0 and holds its own home at item 0:
  the read-back is accepted by meaning (``mission_readback``), and a real difference is still refused;
- PX4 without a camera (TRIG_MODE 0): the survey is refused until confirmed, then flown without photos."""
from __future__ import annotations

import dataclasses

import pytest

from app.live.source import SourceUnavailable
from app.survey.planner import SurveyArea, plan_survey
from app.vehicles import mission_items as mi
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.camera import CameraNotConfirmed
from app.vehicles.mavlink_link.mission_readback import readback_difference
from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll

# 2 lines of 20 m, 9 photos each, at 10 m and 4 m/s
PLAN = plan_survey(SurveyArea(-10.0, 10.0, -2.5, 2.5), altitude_m=10.0, speed_m_s=4.0)


def _connected(*vehicle_args):
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    vehicle = VehicleProcess(port, *vehicle_args).start()
    assert src.wait_connected(30.0), vehicle.log()
    assert poll(lambda: src.home_from_vehicle, 20.0), "no HOME_POSITION"
    return src, vehicle


@pytest.mark.slow
def test_ardupilot_no_space_after_boot_is_retried_then_the_mission_flies_with_its_photos():
    src, vehicle = _connected("--autopilot", "ardupilot", "--prearm-delay", "0", "--mission-ready-delay", "6",
                              "--seed", "21")
    try:
        assert (src.last_boot_ms or 0) < 6000  # the start comes inside the vehicle's not-ready time
        st = src.start_mission(PLAN, "hold")
        assert st.state == "flying" and src.snapshot().mode == "AUTO"
        alerts = list(src.alerts)
        assert any(a.startswith("vehicle not ready for missions: MISSION_ACK no space") for a in alerts), alerts
        assert any("ready for missions: the upload was accepted" in a for a in alerts), alerts
        # what the vehicle holds: ArduPilot's frames, its own home at 0 — the same mission by meaning
        back = src.mission.download()
        sent = src.mission.items
        nav = [b for b in back[1:] if b.command in mi.NAV_COMMANDS]
        do = [b for b in back[1:] if b.command not in mi.NAV_COMMANDS]
        assert nav and {b.frame for b in nav} == {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT}
        assert do and {b.frame for b in do} == {mavlink.MAV_FRAME_GLOBAL}
        assert {s.frame for s in sent[1:] if s.command in mi.NAV_COMMANDS} == {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
        assert readback_difference(sent, back, "ardupilot") is None
        moved = dataclasses.replace(back[3], x=back[3].x + 10)  # 1 m north: another mission
        assert "differs at item 3: position" in readback_difference(sent, [*back[:3], moved, *back[4:]], "ardupilot")
        wrong_alt = dataclasses.replace(back[3], frame=mavlink.MAV_FRAME_GLOBAL)  # AMSL, not above home
        assert "frame 0 read back, 6 sent" in readback_difference(sent, [*back[:3], wrong_alt, *back[4:]], "ardupilot")
        done = poll(lambda: src.snapshot().mission.state == "done", 120.0)
        m = src.snapshot().mission
        assert done, (m, vehicle.log()[-1500:])
        assert abs(m.photos_taken - PLAN.photo_count) <= 0.1 * PLAN.photo_count, (m.photos_taken, PLAN.photo_count)
    finally:
        src.stop()
        vehicle.kill()


def test_a_vehicle_never_ready_for_missions_is_refused_clearly_without_items():
    src, vehicle = _connected("--autopilot", "ardupilot", "--prearm-delay", "0", "--mission-ready-delay", "600",
                              "--seed", "22")
    try:
        from app.vehicles.mavlink_link import mission_transfer as mission_mod
        wait = mission_mod.NOT_READY_WAIT_S
        mission_mod.NOT_READY_WAIT_S = 3.0  # (a shorter patience than the 30 s default, for the test)
        try:
            with pytest.raises(SourceUnavailable) as exc:
                src.start_mission(PLAN, "hold")
        finally:
            mission_mod.NOT_READY_WAIT_S = wait
        text = str(exc.value)
        assert text.startswith("vehicle not ready for missions: MISSION_ACK no space"), text
        assert "MissionItem" not in text and len(text) < 300, text  # a reason, not a dump of items
        assert poll(lambda: src.snapshot().mission is None, 3.0) and not src.snapshot().armed  # nothing was done
    finally:
        src.stop()
        vehicle.kill()


@pytest.mark.slow
def test_without_a_camera_the_survey_waits_for_confirmation_and_takes_no_photos():
    src, vehicle = _connected("--no-camera", "--seed", "23")
    try:
        with pytest.raises(CameraNotConfirmed) as exc:
            src.start_mission(PLAN, "hold")
        assert exc.value.check.present is False and exc.value.check.param == "TRIG_MODE"
        assert "no camera configured (TRIG_MODE = 0)" in str(exc.value)
        assert poll(lambda: src.snapshot().mission is None, 3.0) and not src.snapshot().armed  # nothing was done
        st = src.start_mission(PLAN, "hold", without_photos=True)
        assert st.state == "flying"
        assert poll(lambda: any("no photos" in a for a in src.snapshot().alerts), 3.0), src.snapshot().alerts
        assert poll(lambda: src.snapshot().mission.line >= 2, 90.0), (src.snapshot().mission, vehicle.log()[-1000:])
        assert src.snapshot().mission.photos_taken == 0 and src.mission_photos() == []
    finally:
        src.stop()
        vehicle.kill()
