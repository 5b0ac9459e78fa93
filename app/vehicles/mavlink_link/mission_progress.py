"""The live survey on a MAVLink vehicle followed, ground side (``MissionProgress``, the base of
``mission.MissionClient``): what the vehicle reports of the mission it flies, on the source's I/O
thread, as the ``MissionStatus`` in its snapshot and the survey's photos.

Following: MISSION_CURRENT (asked for at 1 Hz: a real ArduCopter sends none unasked) or
MISSION_ITEM_REACHED (then the next NAV item is current) → the current item → line k of n (``MissionLayout``),
time left = path left / the plan's speed, progress = path flown / path length; MISSION_ITEM_REACHED of
the last item, MISSION_CURRENT saying COMPLETE, or holding at a final NAV_LOITER_UNLIM (within
LOITER_DONE_M for LOITER_DONE_S) → ``done``; CAMERA_FEEDBACK (ArduPilot; PX4 sends CAMERA_IMAGE_CAPTURED
on its GCS link, CAMERA_TRIGGER on others, counted by their index, a trigger's photo placed where the
vehicle is) → one ``MissionPhoto`` (``mission_photos``: position from its lat/lon/alt_rel about home,
attitude and tilt from its roll/pitch/yaw, rotation_deg None: a stock camera feedback does not tell);
photos_taken from the feedback's img_idx, so photos whose feedback was lost on the link still count.
The vehicle leaving the mission mode for LEFT_MODE_S (an operator, a failsafe) → ``aborted``.

Link loss: the status keeps its last values (the link alert shows on the dashboard); when the link
comes back the mission is read back again (``mission_transfer``): the same → followed on from
MISSION_CURRENT; another one → ``aborted`` with an alert.
"""
from __future__ import annotations

import math
import threading
import time
from typing import Optional

from app.live.source import NotSupported, SourceUnavailable
from app.survey.live_status import MissionPhoto, MissionStatus
from app.vehicles import mission_items as mi
from app.vehicles import modes
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link import actions
from app.vehicles.mavlink_link.host import SourceHost
from app.vehicles.mavlink_link.mission_photos import feedback_photo, triggered_photo
from app.vehicles.mavlink_link.mission_transfer import PROTOCOL_MESSAGE_IDS, MissionTransfer

LEFT_MODE_S = 2.0
LOITER_DONE_M = 2.0  # at the final NAV_LOITER_UNLIM, within this (horizontally) ...
LOITER_DONE_S = 3.0  # ... for this long: done (PX4 never reports a loiter-unlimited item reached)
MISSION_MODE = {modes.PX4: "AUTO.MISSION", modes.ARDUPILOT: "AUTO"}


class MissionProgress(MissionTransfer):
    """One source's live mission as followed: its plan and layout, what the vehicle reported of it,
    its photos; ``MissionClient`` starts and aborts it."""

    def __init__(self, src: SourceHost) -> None:
        super().__init__(src)
        self._state = "idle"
        self._started_once = False
        self.plan = None
        self.end_action = "hold"
        self.layout: Optional[mi.MissionLayout] = None
        self.home: Optional[mi.Home] = None
        self.current_seq: Optional[int] = None
        self.photos: list[MissionPhoto] = []
        self._img_seen: set[int] = set()
        self._trig_seen: set[tuple[str, int]] = set()  # (message, image_index or seq) of this mission's photos
        self._trig_span: tuple[int, int] | None = None  # the lowest and highest index of them
        self._feedback_seen = False  # the vehicle sends CAMERA_FEEDBACK (ArduPilot): CAMERA_TRIGGER not counted
        self._at_end_since: Optional[float] = None  # monotonic s: holding at the final NAV_LOITER_UNLIM since
        self._img_max = 0
        self._img_base = 0
        self._flown_m = 0.0
        self._eta_s: Optional[float] = None
        self._left_mode_since: Optional[float] = None
        self._seen_mission_mode = False
        self._reconnects_seen = 0
        self._resyncing = False
        self._cached: Optional[MissionStatus] = None

    def _begin(self, plan, end_action: str, items: tuple[mi.MissionItem, ...], home: mi.Home, kind: str) -> None:
        """Follow a new mission from its upload on (state ``uploading``): nothing flown or photographed yet."""
        self.plan, self.end_action, self.items, self.home, self.kind = plan, end_action, items, home, kind
        self.layout = mi.mission_layout(items, home, plan.speed_m_s)
        self.current_seq = mi.first_item(kind)
        self.photos = []
        self._img_seen = set()
        self._trig_seen = set()
        self._trig_span = None
        self._img_base = self._img_max
        self._flown_m = 0.0
        self._eta_s = None
        self._seen_mission_mode = False
        self._left_mode_since = None
        self._at_end_since = None
        self._abort_requested = False
        self._reconnects_seen = self.src.link.reconnect_count
        self._state, self._started_once = "uploading", True

    # -- status ------------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        return self._state in ("uploading", "flying")

    def status(self, position_ned=None) -> Optional[MissionStatus]:
        """The MissionStatus now (None before any mission); while the link is down, the last one."""
        if not self._started_once:
            return None
        if self.src.link.state == "lost" and self._cached is not None:
            return self._cached
        lay = self.layout
        line = 0
        progress = 0.0
        if lay is not None and self.current_seq is not None and 0 <= self.current_seq < len(lay.line_of_item):
            line = lay.line_of_item[self.current_seq]
            if self._state == "flying" and position_ned is not None:
                remaining = lay.remaining_m(self.current_seq, position_ned)
                flown = max(0.0, min(lay.path_length_m, lay.path_length_m - remaining))
                if line >= 1 or self.current_seq > self._first_line_seq():
                    self._flown_m = max(self._flown_m, flown)
                self._eta_s = remaining / max(lay.speed_m_s, 0.1)
        if lay is not None and lay.path_length_m > 0:
            progress = min(1.0, self._flown_m / lay.path_length_m)
        if self._state == "done":
            progress, self._eta_s, line = 1.0, None, lay.lines if lay is not None else line
            self._flown_m = lay.path_length_m if lay is not None else self._flown_m
        elif self._state != "flying":
            self._eta_s = None
        st = MissionStatus(state=self._state, line=line, lines=lay.lines if lay is not None else 0,
                           photos_taken=max(0, self._img_max - self._img_base),
                           photos_planned=self.plan.photo_count if self.plan is not None else 0,
                           eta_s=self._eta_s, progress=progress, distance_flown_m=self._flown_m,
                           end_action=self.end_action)
        self._cached = st
        return st

    def _first_line_seq(self) -> int:
        lay = self.layout
        return next((s for s, n in enumerate(lay.ned_of_item) if n is not None), 0) if lay is not None else 0

    def photos_since(self, since_index: int = 0) -> list[MissionPhoto]:
        return [p for p in list(self.photos) if p.index >= since_index]

    # -- the I/O thread ----------------------------------------------------------------------
    def on_message(self, msg, now: float) -> None:
        """One of the FOLLOWED_MESSAGE_IDS, by its handler in ``HANDLERS``."""
        HANDLERS[msg.get_msgId()](self, msg, now)

    def _on_current(self, msg, now: float) -> None:
        if self._state == "flying":
            self.current_seq = msg.seq
            if self.layout is not None and (getattr(msg, "mission_state", 0) == mavlink.MISSION_STATE_COMPLETE
                                            and msg.seq == self.layout.final_seq):
                self._finish("the vehicle reports the mission complete")

    def _on_item_reached(self, msg, now: float) -> None:
        if self._state != "flying" or self.layout is None:
            return
        if msg.seq == self.layout.final_seq:
            self.current_seq = msg.seq
            self._finish("the last item reached")
            return
        # the vehicle flies on to the next NAV item (the DO items between run at once): its current item even
        # before (or without) a MISSION_CURRENT saying so
        following = [it.seq for it in self.items[msg.seq + 1:] if it.command in mi.NAV_COMMANDS]
        if following and (self.current_seq is None or following[0] > self.current_seq):
            self.current_seq = following[0]

    def _on_feedback(self, msg, now: float) -> None:
        self._feedback_seen = True
        if self._state in ("flying", "uploading") or (self._state == "done" and msg.img_idx > self._img_max):
            self._photo(msg)

    def _on_trigger(self, msg, now: float) -> None:
        # PX4: CAMERA_IMAGE_CAPTURED on its GCS link, CAMERA_TRIGGER on others; the first photo can come
        # while the start is still being checked ("uploading"), as on a real PX4 SITL
        if not self._feedback_seen and self._state in ("uploading", "flying", "done"):
            self._triggered(msg)

    def tick(self, now: float) -> None:
        """From the source's I/O tick: the vehicle leaving the mission mode; a reconnection to pick up."""
        src = self.src
        if self._state == "flying" and src.link.state == "connected" and self.kind is not None:
            mode = actions._mode_now(src)
            if mode == MISSION_MODE[self.kind]:
                self._seen_mission_mode = True
                self._left_mode_since = None
            elif self._seen_mission_mode:
                if self._left_mode_since is None:
                    self._left_mode_since = now
                elif now - self._left_mode_since > LEFT_MODE_S:
                    self._state = "aborted"
                    src.alert(f"mission aborted: the vehicle left {MISSION_MODE[self.kind]} (now {mode})")
        if self._state == "flying" and self._holding_at_the_end(now):
            self._finish(f"holding at the last item for {LOITER_DONE_S:g} s")
        if src.link.reconnect_count != self._reconnects_seen:
            self._reconnects_seen = src.link.reconnect_count
            if self._state == "flying" and not self._resyncing:
                self._resyncing = True
                threading.Thread(target=self._resync, name="gustguard-mission-resync", daemon=True).start()

    def _holding_at_the_end(self, now: float) -> bool:
        """At the final NAV_LOITER_UNLIM (current, within LOITER_DONE_M) for LOITER_DONE_S."""
        lay = self.layout
        at_end = False
        if lay is not None and self.current_seq == lay.final_seq and self.items \
                and self.items[-1].command == mi.NAV_LOITER_UNLIM and lay.ned_of_item[-1] is not None:
            pos = self.src.snapshot().position_ned_m
            end = lay.ned_of_item[-1]
            at_end = math.hypot(pos[0] - end[0], pos[1] - end[1]) < LOITER_DONE_M
        if not at_end:
            self._at_end_since = None
            return False
        if self._at_end_since is None:
            self._at_end_since = now
        return now - self._at_end_since >= LOITER_DONE_S

    def _finish(self, why: str) -> None:
        if self._state != "done":
            self._state = "done"
            self.src.alert(f"mission done: {why}")

    def _triggered(self, trig) -> None:
        """A photo from PX4's CAMERA_IMAGE_CAPTURED (where and how it was taken) or CAMERA_TRIGGER (no
        position of its own: where the vehicle is now), counted once by its index; photos_taken spans
        the indices from the mission's first photo seen to its last."""
        captured = trig.get_type() == "CAMERA_IMAGE_CAPTURED"
        key = (trig.get_type(), int(trig.image_index if captured else trig.seq))
        if key in self._trig_seen or (captured and trig.capture_result != 1):
            return
        if any(k[0] != key[0] for k in self._trig_seen):
            return  # the vehicle reports both: count one kind only
        self._trig_seen.add(key)
        low, high = self._trig_span or (key[1], key[1])
        self._trig_span = low, high = min(low, key[1]), max(high, key[1])
        self._img_max = self._img_base + high - low + 1  # by index: a photo whose message the link lost counts
        self.photos.append(triggered_photo(trig, self.home, self.src.snapshot(), len(self._trig_seen) - 1,
                                           self._line_now()))

    def _photo(self, fb) -> None:
        idx = int(fb.img_idx)
        if not self._img_seen and idx <= self._img_base:
            self._img_base = self._img_max = 0  # the vehicle counts from 1 again for this mission
        if idx in self._img_seen:
            return
        self._img_seen.add(idx)
        self._img_max = max(self._img_max, idx)
        if self.home is not None:
            self.photos.append(feedback_photo(fb, self.home, idx - self._img_base - 1, self._line_now(),
                                              bool(self.src.snapshot().compensation)))

    def _line_now(self) -> int:
        lay, seq = self.layout, self.current_seq
        return lay.line_of_item[seq] if lay is not None and seq is not None and seq < len(lay.line_of_item) else 0

    # -- reconnect --------------------------------------------------------------------------------
    def _resync(self) -> None:
        try:
            time.sleep(0.2)
            back = self.download()
            self.verify(back)
            self.src.alert(f"link back: mission picked up again at item {self.current_seq}")
        except (SourceUnavailable, NotSupported) as exc:
            if self.src.link.state != "lost":  # (lost again: the next reconnection tries again)
                self._state = "aborted"
                self.src.alert(f"mission aborted: after the link came back, {exc}")
        finally:
            self._resyncing = False


_M = mavlink
# message id -> handler(client, msg, now): what the source hands the live mission (``FOLLOWED_MESSAGE_IDS``)
HANDLERS = {
    _M.MAVLINK_MSG_ID_MISSION_CURRENT: MissionProgress._on_current,
    _M.MAVLINK_MSG_ID_MISSION_ITEM_REACHED: MissionProgress._on_item_reached,
    _M.MAVLINK_MSG_ID_CAMERA_FEEDBACK: MissionProgress._on_feedback,
    _M.MAVLINK_MSG_ID_CAMERA_TRIGGER: MissionProgress._on_trigger,
    _M.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED: MissionProgress._on_trigger,
    **{msg_id: MissionTransfer._to_inbox for msg_id in PROTOCOL_MESSAGE_IDS},
}
FOLLOWED_MESSAGE_IDS = frozenset(HANDLERS)
