"""The mission protocol on the simulated vehicle (``MissionProtocol``, the base of ``mission.VehicleMission``,
which flies the mission): https://mavlink.io/en/services/mission.html, plan missions only (fence and
rally: none). Every message goes to its handler by message id (``HANDLERS``).

- upload: MISSION_COUNT → the vehicle asks MISSION_REQUEST_INT 0, 1, … → MISSION_ITEM_INT (MISSION_ITEM
  too) → MISSION_ACK. A request is repeated every REQUEST_TIMEOUT_S up to REQUEST_RETRIES times, then
  the upload is cancelled (MISSION_ACK OPERATION_CANCELLED) and the old mission stays. An item the vehicle
  cannot fly ends the upload with the matching MISSION_ACK error (UNSUPPORTED, UNSUPPORTED_FRAME,
  INVALID_PARAMn, NO_SPACE) and a STATUSTEXT saying why; an item out of order is answered with a new
  request for the one expected. A vehicle started with ``missions=False`` (``--no-missions``) answers
  every upload with MISSION_ACK UNSUPPORTED, as an autopilot without mission support.
- download: MISSION_REQUEST_LIST → MISSION_COUNT; MISSION_REQUEST_INT / MISSION_REQUEST n → the item.
- MISSION_CLEAR_ALL (a flying mission stops: position hold), MISSION_SET_CURRENT.
- item 0: on ArduPilot it is home (whatever is uploaded there is replaced by the vehicle's home, and the
  mission starts at 1); on PX4 it is the first item flown.
- as a real ArduCopter 4.7 does: items are read back with the frames it stores (``ardupilot_stored``:
  NAV 6 -> 3, DO_* -> 0), and an upload in the first ``VehicleConfig.mission_ready_s`` after boot is
  answered NO_SPACE.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Optional

from app.vehicles import mission_items as mi
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.config import ALTITUDE_LIMIT_M, POSITION_SETPOINT_LIMIT_M, finite
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.statustext import SEV_WARNING

MAX_ITEMS = 1000
REQUEST_TIMEOUT_S = 0.5
REQUEST_RETRIES = 6
SPEED_LIMITS_M_S = (0.5, 15.0)
SUPPORTED_COMMANDS = (mi.NAV_WAYPOINT, mi.NAV_LOITER_UNLIM, mi.NAV_RETURN_TO_LAUNCH, mi.NAV_LAND, mi.NAV_TAKEOFF,
                      mi.DO_CHANGE_SPEED, mi.DO_SET_CAM_TRIGG_DIST)
PLAN = mavlink.MAV_MISSION_TYPE_MISSION
MISSION_TYPE_ALL = mavlink.MAV_MISSION_TYPE_ALL


class ItemRefused(ValueError):
    def __init__(self, result: int, reason: str) -> None:
        super().__init__(reason)
        self.result = result


class _Upload:
    def __init__(self, partner: tuple[int, int], count: int, now: float) -> None:
        self.partner = partner
        self.items: list[mi.MissionItem] = []
        self.count = count
        self.requested_at = now
        self.retries = 0


class MissionProtocol:
    """The vehicle's mission as stored (``items``), the upload in progress and the protocol's answers.
    What the protocol changes in the mission is done by the hooks the subclass provides (``accepted``,
    ``clear``, ``set_current``, ``send_current``)."""

    def __init__(self) -> None:
        self.items: tuple[mi.MissionItem, ...] = ()
        self.upload: Optional[_Upload] = None
        self.current = 0

    # -- hooks (``mission.VehicleMission``) --------------------------------------------------
    def accepted(self, v: VehicleHost) -> None:
        """A new mission (``items``) was uploaded and acknowledged."""
        raise NotImplementedError

    def clear(self, v: VehicleHost) -> None:
        raise NotImplementedError

    def set_current(self, v: VehicleHost, seq) -> tuple[bool, str]:
        raise NotImplementedError

    def send_current(self, v: VehicleHost, force: bool = False) -> None:
        raise NotImplementedError

    def current_message(self, v: VehicleHost):
        raise NotImplementedError

    # -- protocol ---------------------------------------------------------------------------
    def handle(self, v: VehicleHost, msg, src: tuple[int, int]) -> None:
        """One mission-protocol message from ``src`` (system, component), by its handler in ``HANDLERS``;
        MISSION_ACK from a ground station (the end of a download) has nothing to do."""
        handler = HANDLERS.get(msg.get_msgId())
        if handler is not None:
            handler(self, v, msg, src, getattr(msg, "mission_type", PLAN))

    def _request_list(self, v: VehicleHost, msg, src: tuple[int, int], mission_type: int) -> None:
        count = len(self.items) if mission_type == PLAN else 0
        v.queue_out([mavlink.MAVLink_mission_count_message(src[0], src[1], count, mission_type)])

    def _send_item(self, v: VehicleHost, msg, src: tuple[int, int], mission_type: int) -> None:
        if mission_type != PLAN or not 0 <= msg.seq < len(self.items):
            self._ack(v, src, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
            return
        as_int = msg.get_msgId() == mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT
        v.queue_out([item_message(self.items[msg.seq], src, as_int, current=msg.seq == self.current)])

    def _clear_all(self, v: VehicleHost, msg, src: tuple[int, int], mission_type: int) -> None:
        if mission_type in (PLAN, MISSION_TYPE_ALL):
            self.clear(v)
        self._ack(v, src, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def _set_current_message(self, v: VehicleHost, msg, src: tuple[int, int], mission_type: int) -> None:
        ok, reason = self.set_current(v, msg.seq)
        if not ok:
            v.statustext(reason, SEV_WARNING, key="mission:setcurrent")
            self.send_current(v, force=True)
        if flavour.is_ardupilot(v):  # ArduPilot answers it with one MISSION_CURRENT (GCS_Common.cpp)
            v.queue_out([self.current_message(v)])

    def _ack(self, v: VehicleHost, dst: tuple[int, int], result: int, mission_type: int = PLAN) -> None:
        v.queue_out([mavlink.MAVLink_mission_ack_message(dst[0], dst[1], result, mission_type)])

    def _count(self, v: VehicleHost, msg, src: tuple[int, int], mission_type: int) -> None:
        now = time.monotonic()
        if mission_type != PLAN:
            self._ack(v, src, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if not v.config.missions:
            self._ack(v, src, mavlink.MAV_MISSION_UNSUPPORTED)
            v.statustext("mission upload refused: this vehicle flies no missions", SEV_WARNING, key="mission")
            return
        if self.upload is not None and self.upload.partner != src:
            self._ack(v, src, mavlink.MAV_MISSION_DENIED)
            v.statustext("mission upload refused: another upload is in progress", SEV_WARNING, key="mission:busy")
            return
        if v.time_boot_ms < v.config.mission_ready_s * 1000.0:
            self._ack(v, src, mavlink.MAV_MISSION_NO_SPACE)  # its mission storage not ready yet (real ArduCopter)
            return
        if msg.count > MAX_ITEMS:
            self._ack(v, src, mavlink.MAV_MISSION_NO_SPACE)
            v.statustext(f"mission upload refused: {msg.count} items, at most {MAX_ITEMS}", SEV_WARNING, key="mission")
            return
        if msg.count == 0:
            self.upload = None
            self.clear(v)
            self._ack(v, src, mavlink.MAV_MISSION_ACCEPTED)
            return
        self.upload = _Upload(src, msg.count, now)
        self._request(v)

    def _request(self, v: VehicleHost) -> None:
        up = self.upload
        up.requested_at = time.monotonic()
        v.queue_out([mavlink.MAVLink_mission_request_int_message(up.partner[0], up.partner[1], len(up.items), PLAN)])

    def _item(self, v: VehicleHost, msg, src: tuple[int, int], mission_type: int) -> None:
        up = self.upload
        if up is None or src != up.partner or mission_type != PLAN:
            return  # not asked for (a late duplicate): ignored, as the protocol says
        expected = len(up.items)
        if msg.seq != expected:
            if msg.seq > expected:
                self._request(v)  # ask again for the one expected
            return
        try:
            item = checked_item(v, msg)
            if flavour.is_ardupilot(v):
                item = ardupilot_stored(item)
        except ItemRefused as exc:
            self.upload = None
            self._ack(v, src, exc.result)
            v.statustext(f"mission item {msg.seq} refused: {exc}", SEV_WARNING, key=f"mission:item:{exc}"[:60])
            return
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            self._request(v)
            return
        self.upload = None
        items = up.items
        if flavour.is_ardupilot(v):
            items[0] = home_item(v)
        self.items = tuple(items)
        self._ack(v, src, mavlink.MAV_MISSION_ACCEPTED)
        v.log(f"mission of {len(self.items)} items accepted")
        self.accepted(v)

    def upload_timeouts(self, v: VehicleHost, now: float) -> None:
        """Every 10 ms: an item not sent within REQUEST_TIMEOUT_S is asked for again, REQUEST_RETRIES times."""
        up = self.upload
        if up is not None and now - up.requested_at > REQUEST_TIMEOUT_S:
            up.retries += 1
            if up.retries > REQUEST_RETRIES:
                self.upload = None
                self._ack(v, up.partner, mavlink.MAV_MISSION_OPERATION_CANCELLED)
                v.statustext(f"mission upload timed out at item {len(up.items)} of {up.count}", SEV_WARNING,
                             key="mission:timeout")
            else:
                self._request(v)


HANDLERS = {
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: MissionProtocol._request_list,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT: MissionProtocol._send_item,
    mavlink.MAVLINK_MSG_ID_MISSION_REQUEST: MissionProtocol._send_item,
    mavlink.MAVLINK_MSG_ID_MISSION_COUNT: MissionProtocol._count,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT: MissionProtocol._item,
    mavlink.MAVLINK_MSG_ID_MISSION_ITEM: MissionProtocol._item,
    mavlink.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: MissionProtocol._clear_all,
    mavlink.MAVLINK_MSG_ID_MISSION_SET_CURRENT: MissionProtocol._set_current_message,
}
MESSAGE_IDS = frozenset(HANDLERS) | {mavlink.MAVLINK_MSG_ID_MISSION_ACK}  # what goes to ``handle``


def ardupilot_stored(item: mi.MissionItem) -> mi.MissionItem:
    """The item as ArduCopter stores and reads it back (seen on a real one): a NAV item's integer frame as
    its float variant (GLOBAL_RELATIVE_ALT_INT 6 -> GLOBAL_RELATIVE_ALT 3, GLOBAL_INT 5 -> GLOBAL 0), a
    DO_* item's frame 0; parameters and position unchanged."""
    if item.command not in mi.NAV_COMMANDS:
        return replace(item, frame=mavlink.MAV_FRAME_GLOBAL)
    float_frame = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                   mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL}
    return replace(item, frame=float_frame.get(item.frame, item.frame))


def home_item(v: VehicleHost) -> mi.MissionItem:
    c = v.config
    return mi.MissionItem(0, mi.NAV_WAYPOINT, mi.FRAME_GLOBAL, x=int(round(c.home_lat_deg * 1e7)),
                          y=int(round(c.home_lon_deg * 1e7)), z=float(c.home_alt_amsl_m))


def item_message(it: mi.MissionItem, dst: tuple[int, int], as_int: bool = True, current: bool = False):
    if as_int:
        return mavlink.MAVLink_mission_item_int_message(dst[0], dst[1], it.seq, it.frame, it.command, int(current),
                                                        it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                        it.x, it.y, it.z, PLAN)
    return mavlink.MAVLink_mission_item_message(dst[0], dst[1], it.seq, it.frame, it.command, int(current),
                                                it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                it.x * 1e-7, it.y * 1e-7, it.z, PLAN)


def checked_item(v: VehicleHost, msg) -> mi.MissionItem:
    """The uploaded item as the vehicle stores it; ItemRefused (MAV_MISSION_RESULT, reason) if it cannot fly it."""
    cmd = msg.command
    if cmd not in SUPPORTED_COMMANDS:
        entry = mavlink.enums["MAV_CMD"].get(cmd)
        name = entry.name if entry is not None else str(cmd)
        raise ItemRefused(mavlink.MAV_MISSION_UNSUPPORTED, f"command {name} ({cmd}) not supported")
    if msg.get_type() == "MISSION_ITEM":
        if not finite(msg.x, msg.y):
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude/longitude not finite")
        x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
    else:
        x, y = int(msg.x), int(msg.y)
    frame = msg.frame
    item = mi.MissionItem(msg.seq, cmd, frame, msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z,
                          0, msg.autocontinue)
    ardupilot_home = flavour.is_ardupilot(v) and msg.seq == 0
    if cmd in mi.NAV_COMMANDS and cmd not in (mi.NAV_LAND, mi.NAV_RETURN_TO_LAUNCH):
        if frame not in mi.GLOBAL_FRAMES:
            raise ItemRefused(mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
                              f"frame {frame} (use GLOBAL_RELATIVE_ALT_INT, GLOBAL_INT or their float variants)")
        if not finite(msg.z):
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM7, "altitude not finite")
        if ardupilot_home:
            return item
        if not (abs(x) <= 900_000_000 and abs(y) <= 1_800_000_000):
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM5_X, "latitude/longitude out of range")
        home = mi.Home(v.config.home_lat_deg, v.config.home_lon_deg, v.config.home_alt_amsl_m)
        ned = mi.item_ned(item, home)
        if ned is not None and math.hypot(ned[0], ned[1]) > POSITION_SETPOINT_LIMIT_M:
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM5_X,
                              f"position {math.hypot(ned[0], ned[1]):.0f} m from home (at most {POSITION_SETPOINT_LIMIT_M:g} m)")
        alt = msg.z if frame in mi.RELATIVE_FRAMES else msg.z - v.config.home_alt_amsl_m
        low = 1.0 if cmd == mi.NAV_TAKEOFF else 0.5
        if not low <= alt <= ALTITUDE_LIMIT_M:
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM7,
                              f"altitude {alt:g} m above home (need {low:g}..{ALTITUDE_LIMIT_M:g} m)")
    elif cmd == mi.DO_SET_CAM_TRIGG_DIST:
        if not (finite(msg.param1) and 0.0 <= msg.param1 <= 1000.0):
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM1, f"trigger distance {msg.param1!r} m (need 0..1000 m)")
    elif cmd == mi.DO_CHANGE_SPEED:
        if not (finite(msg.param2) and (msg.param2 == -1.0 or SPEED_LIMITS_M_S[0] <= msg.param2 <= SPEED_LIMITS_M_S[1])):
            raise ItemRefused(mavlink.MAV_MISSION_INVALID_PARAM2,
                              f"speed {msg.param2!r} m/s (need {SPEED_LIMITS_M_S[0]:g}..{SPEED_LIMITS_M_S[1]:g}, -1 = unchanged)")
    return replace(item, current=0)
