"""The live survey on a MAVLink vehicle, ground side: ``MavlinkSource.start_mission`` /
``abort_mission`` / ``mission_photos`` and the ``MissionStatus`` in its snapshot.

start (``MissionClient.start``, on the caller's thread; MissionBusy while a mission is active):

1. the plan as mission items about the vehicle's home (``app.vehicles.mission_items``; item 0 = home on
   ArduPilot), state ``uploading``;
2. the camera asked for (``camera``: CAM1_TYPE / TRIG_MODE): without one (or no answer) the start is
   refused with ``CameraNotConfirmed`` unless ``without_photos`` (the operator confirmed a survey without
   photos);
3. upload (MISSION_COUNT → MISSION_REQUEST_INT n → MISSION_ITEM_INT n … → MISSION_ACK; a missing answer is
   sent again up to RETRIES times); a NO_SPACE or no answer soon after the vehicle booted (a real
   ArduCopter's first seconds) is "vehicle not ready for missions": tried again every NOT_READY_RETRY_S
   for up to NOT_READY_WAIT_S; then read back (MISSION_REQUEST_LIST → MISSION_COUNT →
   MISSION_REQUEST_INT → MISSION_ITEM_INT) and compared by meaning (``mission_readback``: ArduPilot's
   float frames and frame-less DO items, its home at item 0);
4. fly it with the safe action routes (``actions``): PX4 arm, then AUTO.MISSION (PX4 takes off with the
   mission's NAV_TAKEOFF; retried while PX4 still checks the new mission, as a real one refuses the mode
   for a second or two after an upload); ArduPilot GUIDED (if disarmed in a mode it cannot arm in), arm,
   AUTO, then MAV_CMD_MISSION_START (what a ground station sends ArduCopter instead of raising the
   throttle). State ``flying``.

A vehicle that answers the upload with MISSION_ACK UNSUPPORTED (no mission support) → NotSupported;
one that refuses an item, does not answer, reads back something else or refuses to arm / switch →
SourceUnavailable with the reason (the vehicle's STATUSTEXT when it gave one); the state goes back to
what it was.

Following it (the I/O thread: the current item, line, time left, progress, photos, ``done``, the
vehicle leaving the mission mode, a reconnection's read-back) is ``mission_progress.MissionProgress``,
the base of ``MissionClient``.

abort (``MissionClient.abort``): the vehicle's position hold (PX4 AUTO.LOITER, ArduPilot LOITER) →
``aborted``.
"""
from __future__ import annotations

import threading
import time

from app.live.source import NotSupported, SourceUnavailable
from app.survey.live_status import END_ACTIONS, MissionBusy, MissionStatus
from app.vehicles import mission_items as mi
from app.vehicles import modes
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link import actions
from app.vehicles.mavlink_link.camera import CameraNotConfirmed, camera_check
from app.vehicles.mavlink_link.host import SourceHost
from app.vehicles.mavlink_link.mission_progress import FOLLOWED_MESSAGE_IDS, MISSION_MODE, MissionProgress

__all__ = ["FOLLOWED_MESSAGE_IDS", "MissionClient"]

MODE_RETRY_S = 0.5  # PX4's mission mode, refused while it checks a new mission: asked again this often
MODE_RETRY_FOR_S = 10.0  # for up to this long (a real PX4 took < 2 s)
MODE_TRY_CONFIRM_S = 1.5  # each try waits this long for the heartbeat (1 Hz) to show the mode
HOLD_MODE = {modes.PX4: "AUTO.LOITER", modes.ARDUPILOT: "LOITER"}
ARDUPILOT_ARMABLE = ("STABILIZE", "ALT_HOLD", "LOITER", "POSHOLD", "GUIDED", "AUTO")


class MissionClient(MissionProgress):
    """One source's live mission: started and aborted here, followed by ``MissionProgress``."""

    def __init__(self, src: SourceHost) -> None:
        super().__init__(src)
        self._start_lock = threading.Lock()

    # -- start / abort (the caller's thread) -------------------------------------------------------
    def start(self, plan, end_action: str = "hold", without_photos: bool = False) -> MissionStatus:
        if end_action not in END_ACTIONS:
            raise ValueError(f"end_action must be one of {', '.join(END_ACTIONS)}, got {end_action!r}")
        if not getattr(plan, "lines", None):
            raise ValueError("plan must be a survey plan with at least one line")
        if not self._start_lock.acquire(blocking=False):
            raise MissionBusy("a mission is being started on this vehicle")
        if self.active:
            self._start_lock.release()
            raise MissionBusy(f"a mission is {self._state} on this vehicle")
        before = (self._state, self._started_once)
        try:
            src = self.src
            self._target()
            kind = src.autopilot_kind
            if kind is None:
                raise NotSupported("the vehicle is neither PX4 nor ArduPilot: gustguard does not know its missions")
            if src.home_latlon is None or not src.home_from_vehicle:
                raise SourceUnavailable("the vehicle's home position is not known yet (no HOME_POSITION): "
                                        "the survey is planned about home")
            camera = camera_check(src)
            if camera.present is not True and not without_photos:
                raise CameraNotConfirmed(camera)
            lat, lon, alt = src.home_latlon
            home = mi.Home(lat, lon, alt)
            self._begin(plan, end_action, mi.survey_mission(plan, end_action, home, kind), home, kind)
            items = self.items
            self.upload_when_ready(items)
            self.verify(self.download())
            self._check_abort()
            self._fly(kind)
            self._state = "flying"
            photos = f"{plan.photo_count} photos planned" if camera.present else f"no photos ({camera.text})"
            src.alert(f"mission started: {self.layout.lines} lines, {photos}, {len(items)} items")
            return self.status()
        except actions.Refused as exc:
            self._state, self._started_once = before
            raise SourceUnavailable(str(exc)) from None
        except BaseException:
            self._state, self._started_once = before
            raise
        finally:
            self._start_lock.release()

    def _fly(self, kind: str) -> None:
        src = self.src
        armed = actions._heartbeat_armed(src)
        if kind == modes.PX4:
            if not armed:
                actions.arm(src, True)
            self._check_abort()
            self._switch_when_checked(MISSION_MODE[kind])
            return
        if not armed:
            if actions._mode_now(src) not in ARDUPILOT_ARMABLE:
                actions.set_mode(src, "GUIDED")
            actions.arm(src, True)
        self._check_abort()
        if not actions.set_mode(src, MISSION_MODE[kind]).confirmed:
            raise SourceUnavailable("the vehicle accepted AUTO but its heartbeat does not show it")
        actions._command(src, "to start the mission", mavlink.MAV_CMD_MISSION_START, (0.0, 0.0))

    def _switch_when_checked(self, mode: str) -> None:
        """PX4 checks a new mission before its mission mode is available: a switch right after the upload
        is ACKed, then "Switching to Mission is currently not available", and a repeat is temporarily
        rejected (seen on a real PX4). Retry, as QGroundControl does, every MODE_RETRY_S (each try
        waiting MODE_TRY_CONFIRM_S for the heartbeat) for up to MODE_RETRY_FOR_S, until it shows the mode."""
        t_end = time.monotonic() + MODE_RETRY_FOR_S
        while True:
            try:
                if actions.set_mode(self.src, mode, MODE_TRY_CONFIRM_S).confirmed:
                    return
                why = f"the vehicle accepted {mode} but its heartbeat does not show it"
            except actions.Refused as exc:
                if exc.result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                    raise
                why = str(exc)
            self._check_abort()
            if time.monotonic() + MODE_RETRY_S > t_end:
                if actions.shows_mode(self.src, mode):  # the last switch, shown late (a loaded machine)
                    return
                raise SourceUnavailable(f"{why} (tried for {MODE_RETRY_FOR_S:g} s after the upload)")
            time.sleep(MODE_RETRY_S)

    def abort(self) -> MissionStatus:
        if self._state == "uploading":
            self._abort_requested = True
        if self._state != "flying":
            return self.status() or MissionStatus()
        kind = self.kind or self.src.autopilot_kind
        try:
            actions.set_mode(self.src, HOLD_MODE[kind])
        except actions.Refused as exc:
            raise SourceUnavailable(f"could not stop the mission: {exc}") from None
        self._state = "aborted"
        self.src.alert(f"mission aborted: holding position ({HOLD_MODE[kind]})")
        return self.status()
