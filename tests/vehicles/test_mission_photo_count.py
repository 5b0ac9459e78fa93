"""A live MAVLink survey's photo count (app/vehicles/mavlink_link/mission_progress.py): PX4 reports each
photo once, as CAMERA_IMAGE_CAPTURED on its ground link; a photo whose message the link lost (cut while it
was taken) still counts, because photos_taken spans the image indices, and a repeated or failed capture
counts nothing. Fed real pymavlink messages, the way the source's I/O thread hands them over."""
from __future__ import annotations

from types import SimpleNamespace

from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.mission_progress import MissionProgress

_MAV = mavlink.MAVLink(None)


def _captured(index: int, result: int = 1):
    msg = mavlink.MAVLink_camera_image_captured_message(
        time_boot_ms=1000 * index, time_utc=0, camera_id=0, lat=0, lon=0, alt=0, relative_alt=20000,
        q=[1.0, 0.0, 0.0, 0.0], image_index=index, capture_result=result, file_url=b"")
    return _MAV.decode(bytearray(msg.pack(_MAV)))  # as it comes off the wire


def _following() -> MissionProgress:
    snap = SimpleNamespace(attitude_rad=(0.0, 0.0, 0.0), position_ned_m=(0.0, 0.0, -20.0), compensation=True)
    host = SimpleNamespace(snapshot=lambda: snap, link=SimpleNamespace(state="connected", reconnect_count=0))
    progress = MissionProgress(host)
    progress._started_once, progress._state = True, "flying"
    return progress


def test_photos_lost_on_the_link_still_count_and_repeats_or_failures_do_not():
    progress = _following()
    for index in (7, 8, 8, 9, 12, 13):  # 10 and 11 taken while the link was cut; 8 heard twice
        progress._on_trigger(_captured(index), 0.0)
    progress._on_trigger(_captured(14, result=0), 0.0)  # the camera failed: no photo
    assert progress.status().photos_taken == 7  # 7..13
    assert [p.t_s for p in progress.photos] == [7.0, 8.0, 9.0, 12.0, 13.0]  # the photos heard, once each
    assert [p.index for p in progress.photos] == [0, 1, 2, 3, 4]


def test_a_new_mission_counts_from_its_own_first_photo():
    progress = _following()
    for index in (0, 1, 2):
        progress._on_trigger(_captured(index), 0.0)
    assert progress.status().photos_taken == 3
    plan = SimpleNamespace(speed_m_s=5.0, photo_count=10)
    progress._begin(plan, "hold", (), None, "px4")
    progress._state = "flying"
    for index in (3, 5):  # the camera's index goes on from the last mission's
        progress._on_trigger(_captured(index), 0.0)
    assert progress.status().photos_taken == 3  # 3..5


def test_the_photo_taken_as_the_mission_starts_counts():
    """A real PX4 SITL took its first photo (the camera item's "one at once") 0.9 s after MISSION_START, while
    the dashboard was still checking the start: that photo was lost from the count (60 of 61 heard)."""
    progress = _following()
    plan = SimpleNamespace(speed_m_s=5.0, photo_count=10)
    progress._begin(plan, "hold", (), None, "px4")  # uploading, starting: not "flying" yet
    progress._on_trigger(_captured(0), 0.0)
    progress._state = "flying"
    for index in (1, 2):
        progress._on_trigger(_captured(index), 0.0)
    assert progress.status().photos_taken == 3
    assert [p.index for p in progress.photos] == [0, 1, 2]
