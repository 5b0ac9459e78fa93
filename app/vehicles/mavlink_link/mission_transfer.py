"""The mission protocol of the live survey, ground side (``MissionTransfer``, the base of
``mission_progress.MissionProgress`` and ``mission.MissionClient``): upload, download and the read-back
check, on the caller's thread, fed by the I/O thread's protocol messages (``_to_inbox``).

- upload: MISSION_COUNT → MISSION_REQUEST_INT n → MISSION_ITEM_INT n … → MISSION_ACK; a missing answer is
  sent again up to RETRIES times. A NO_SPACE, or no answer at all, soon after the vehicle booted
  (NOT_READY_BOOT_S) is ``NotReady``: a real ArduCopter answers NO_SPACE in its first seconds and
  accepts the same upload ~15 s later; ``upload_when_ready`` tries again every NOT_READY_RETRY_S for up
  to NOT_READY_WAIT_S and then says "vehicle not ready for missions: ..." (never a dump of items).
- download: MISSION_REQUEST_LIST → MISSION_COUNT → MISSION_REQUEST_INT n → MISSION_ITEM_INT n, then
  MISSION_ACK.
- verify: the read-back compared by meaning (``mission_readback``).
"""
from __future__ import annotations

import collections
import threading
import time
from typing import Optional

from app.live.source import NotSupported, SourceUnavailable
from app.vehicles import mission_items as mi
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link import actions
from app.vehicles.mavlink_link.host import SourceHost
from app.vehicles.mavlink_link.mission_readback import readback_difference

REPLY_TIMEOUT_S = 1.0
RETRIES = 5
NOT_READY_BOOT_S = 120.0  # a NO_SPACE / unanswered upload this soon after boot: not ready yet, try again
NOT_READY_WAIT_S = 30.0  # for up to this long (a real ArduCopter took ~15 s)
NOT_READY_RETRY_S = 2.0
PROTOCOL_MESSAGE_IDS = (mavlink.MAVLINK_MSG_ID_MISSION_COUNT, mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT,
                        mavlink.MAVLINK_MSG_ID_MISSION_REQUEST, mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT,
                        mavlink.MAVLINK_MSG_ID_MISSION_ACK)  # what the source puts in the inbox
PLAN = mavlink.MAV_MISSION_TYPE_MISSION
MISSION_RESULT_NAMES = {
    mavlink.MAV_MISSION_ACCEPTED: "accepted", mavlink.MAV_MISSION_ERROR: "error",
    mavlink.MAV_MISSION_UNSUPPORTED_FRAME: "unsupported frame", mavlink.MAV_MISSION_UNSUPPORTED: "unsupported",
    mavlink.MAV_MISSION_NO_SPACE: "no space", mavlink.MAV_MISSION_INVALID: "invalid",
    mavlink.MAV_MISSION_INVALID_PARAM1: "invalid param1", mavlink.MAV_MISSION_INVALID_PARAM2: "invalid param2",
    mavlink.MAV_MISSION_INVALID_PARAM3: "invalid param3", mavlink.MAV_MISSION_INVALID_PARAM4: "invalid param4",
    mavlink.MAV_MISSION_INVALID_PARAM5_X: "invalid x / latitude", mavlink.MAV_MISSION_INVALID_PARAM6_Y: "invalid y / longitude",
    mavlink.MAV_MISSION_INVALID_PARAM7: "invalid z / altitude", mavlink.MAV_MISSION_INVALID_SEQUENCE: "invalid sequence",
    mavlink.MAV_MISSION_DENIED: "denied", mavlink.MAV_MISSION_OPERATION_CANCELLED: "cancelled"}


def item_from_message(m) -> mi.MissionItem:
    return mi.MissionItem(m.seq, m.command, m.frame, m.param1, m.param2, m.param3, m.param4, int(m.x), int(m.y),
                          m.z, 0, m.autocontinue)


class NotReady(Exception):
    """The vehicle refused or ignored an upload soon after boot: its mission storage is not ready yet."""


class MissionTransfer:
    """The protocol for one source ``src``; ``MissionProgress`` and ``MissionClient`` keep ``items`` and
    ``kind`` (what was uploaded, to whom) and ``_abort_requested`` up to date."""

    def __init__(self, src: SourceHost) -> None:
        self.src = src
        self._inbox: collections.deque = collections.deque(maxlen=500)  # protocol messages from the I/O thread
        self._cond = threading.Condition()
        self.items: tuple[mi.MissionItem, ...] = ()
        self.kind: Optional[str] = None
        self._abort_requested = False

    def _target(self) -> tuple[int, int]:
        target = self.src.link.target
        if target is None or self.src.link.state == "lost":
            raise SourceUnavailable(f"vehicle not connected ({self.src.connection})")
        return target

    def _send(self, msg) -> None:
        self.src.io.send(msg)

    def _to_inbox(self, msg, now: float) -> None:
        """A protocol message, from the I/O thread: for the upload or download waiting for it."""
        with self._cond:
            self._inbox.append(msg)
            self._cond.notify_all()

    def _clear_inbox(self) -> None:
        with self._cond:
            self._inbox.clear()

    def _wait(self, types: tuple[str, ...], timeout_s: float, pred=lambda m: True):
        t_end = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for m in list(self._inbox):
                    if m.get_type() in types and getattr(m, "mission_type", PLAN) == PLAN and pred(m):
                        self._inbox.remove(m)
                        return m
                left = t_end - time.monotonic()
                if left <= 0 or not self.src.started:
                    return None
                self._cond.wait(min(left, 0.1))

    def _vehicle_reason(self, mark: int) -> str:
        said = [t for t in self.src.alerts_since(mark) if t.startswith("vehicle ")]
        return f": {said[-1]}" if said else ""

    def upload(self, items: tuple[mi.MissionItem, ...]) -> None:
        sys_, comp = self._target()
        self._clear_inbox()
        mark = self.src.alert_mark()
        last = mavlink.MAVLink_mission_count_message(sys_, comp, len(items), PLAN)
        self._send(last)
        requested = False
        misses = 0
        while True:
            m = self._wait(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), REPLY_TIMEOUT_S)
            if m is None:
                misses += 1
                if misses > RETRIES:
                    if self._soon_after_boot():
                        raise NotReady(f"the upload went unanswered {self._boot_age()}")
                    raise SourceUnavailable(f"the vehicle did not answer the mission upload "
                                            f"({'an item request' if requested else 'MISSION_COUNT'} unanswered "
                                            f"{RETRIES + 1} times): does it support missions?")
                self._send(last)
                continue
            misses = 0
            if m.get_type() == "MISSION_ACK":
                if m.type == mavlink.MAV_MISSION_ACCEPTED and requested:
                    return
                time.sleep(actions.REASON_GRACE_S)
                reason = self._vehicle_reason(mark)
                name = MISSION_RESULT_NAMES.get(m.type, str(m.type))
                if m.type == mavlink.MAV_MISSION_UNSUPPORTED and not requested:
                    raise NotSupported(f"the vehicle does not take missions (MISSION_ACK {name}){reason}")
                if m.type == mavlink.MAV_MISSION_NO_SPACE and self._soon_after_boot():
                    raise NotReady(f"MISSION_ACK {name} {self._boot_age()}{reason}")
                raise SourceUnavailable(f"the vehicle refused the mission (MISSION_ACK {name}){reason}")
            if not 0 <= m.seq < len(items):
                continue
            requested = True
            it = items[m.seq]
            last = mavlink.MAVLink_mission_item_int_message(sys_, comp, it.seq, it.frame, it.command, 0,
                                                            it.autocontinue, it.param1, it.param2, it.param3,
                                                            it.param4, it.x, it.y, it.z, PLAN)
            self._send(last)

    def download(self) -> list[mi.MissionItem]:
        sys_, comp = self._target()
        self._clear_inbox()
        count = None
        for _ in range(RETRIES + 1):
            self._send(mavlink.MAVLink_mission_request_list_message(sys_, comp, PLAN))
            count = self._wait(("MISSION_COUNT",), REPLY_TIMEOUT_S)
            if count is not None:
                break
        if count is None:
            raise SourceUnavailable("the vehicle did not answer MISSION_REQUEST_LIST")
        out = []
        for seq in range(count.count):
            for _ in range(RETRIES + 1):
                self._send(mavlink.MAVLink_mission_request_int_message(sys_, comp, seq, PLAN))
                m = self._wait(("MISSION_ITEM_INT",), REPLY_TIMEOUT_S, lambda m, s=seq: m.seq == s)
                if m is not None:
                    out.append(item_from_message(m))
                    break
            else:
                raise SourceUnavailable(f"the vehicle did not send mission item {seq} of {count.count}")
        self._send(mavlink.MAVLink_mission_ack_message(sys_, comp, mavlink.MAV_MISSION_ACCEPTED, PLAN))
        return out

    def verify(self, back: list[mi.MissionItem]) -> None:
        """SourceUnavailable unless the vehicle holds the mission uploaded, compared by meaning
        (``mission_readback``: each autopilot's frames, ArduPilot's home)."""
        why = readback_difference(self.items, back, self.kind)
        if why is not None:
            raise SourceUnavailable(why)

    def _check_abort(self) -> None:
        if self._abort_requested:
            raise SourceUnavailable("mission start cancelled by an abort")

    def _soon_after_boot(self) -> bool:
        """The vehicle booted less than NOT_READY_BOOT_S ago (or its clock is not known yet): a refused or
        unanswered upload may mean its mission storage is not ready yet."""
        boot_ms = self.src.last_boot_ms
        return boot_ms is None or boot_ms < NOT_READY_BOOT_S * 1000.0

    def _boot_age(self) -> str:
        boot_ms = self.src.last_boot_ms
        return "soon after boot" if boot_ms is None else f"{boot_ms * 1e-3:.0f} s after boot"

    def upload_when_ready(self, items: tuple[mi.MissionItem, ...]) -> None:
        """Upload; while the vehicle is not ready for missions (NO_SPACE or no answer soon after boot, as a
        real ArduCopter answers in its first seconds), try again every NOT_READY_RETRY_S for up to
        NOT_READY_WAIT_S, then SourceUnavailable "vehicle not ready for missions: ..."."""
        t_end = time.monotonic() + NOT_READY_WAIT_S
        said = False
        while True:
            try:
                self.upload(items)
                if said:
                    self.src.alert("vehicle ready for missions: the upload was accepted")
                return
            except NotReady as exc:
                if not said:
                    self.src.alert(f"vehicle not ready for missions: {exc}; trying again for up to "
                                   f"{NOT_READY_WAIT_S:g} s")
                    said = True
                self._check_abort()
                if time.monotonic() + NOT_READY_RETRY_S > t_end:
                    raise SourceUnavailable(f"vehicle not ready for missions: {exc} (tried again for "
                                            f"{NOT_READY_WAIT_S:g} s); try again when it has settled") from None
                time.sleep(NOT_READY_RETRY_S)
