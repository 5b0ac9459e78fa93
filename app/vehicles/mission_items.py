"""A survey plan as a standard MAVLink mission (pure: no I/O).

``survey_mission(plan, end_action, home)`` turns an ``app.survey.planner.SurveyPlan`` (NED metres
about home) into MISSION_ITEM_INT items, frame GLOBAL_RELATIVE_ALT_INT (lat/lon in degE7, altitude in
metres above home) for the positions and MAV_FRAME_MISSION for the DO commands:

====  ===================================================================================
  0   (ArduPilot only) home: NAV_WAYPOINT at home, frame GLOBAL, altitude AMSL. ArduPilot keeps
      item 0 as its home and overwrites whatever is uploaded there; PX4's item 0 is the first
      item it flies (mavlink.io mission protocol; ArduPilot's AP_Mission).
  1   NAV_TAKEOFF to the plan's altitude (above home), at home
  2   DO_CHANGE_SPEED: ground speed = the plan's speed
  3   NAV_WAYPOINT: start of line 1
  4   DO_SET_CAM_TRIGG_DIST: the plan's trigger distance, param3 = 1 (one photo at once, at the
      line's first trigger point)
  5   NAV_WAYPOINT: end of line 1
  6   DO_SET_CAM_TRIGG_DIST 0: no photos in the turn
  …   the same four items for every further line (start, camera on, end, camera off); the last
      line's "camera off" is the DO_SET_CAM_TRIGG_DIST 0 after the last line
  n   end: ``hold`` = NAV_LOITER_UNLIM at the last line's end; ``return`` = NAV_WAYPOINT at the
      first line's start, then NAV_LOITER_UNLIM there. No RTL: the vehicle stays up (the
      operator lands it).
====  ===================================================================================

The camera is switched off in every turn (as QGroundControl's survey does with "images in
turnarounds" off), so the photos taken are the plan's triggers: each line from its start to
its end is (photos on the line − 1) × trigger distance long.

``MissionLayout`` says, for every item, which line the vehicle is on while it flies towards it
and where it is in NED (for progress and time left), and ``to_qgc_wpl`` writes the items as a
QGC WPL 110 file (MAVProxy's ``wp load``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterable, Optional

from app.survey.live_status import END_ACTIONS
from app.vehicles.coordinates import latlon_from_ne, ne_from_latlon
from app.vehicles.mavlink_common import mavlink

# the MAV_CMD / MAV_FRAME numbers a survey uses (pymavlink's names, common.xml)
NAV_WAYPOINT, NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM
NAV_RETURN_TO_LAUNCH, NAV_LAND = mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_LAND
NAV_TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
DO_CHANGE_SPEED, DO_SET_CAM_TRIGG_DIST = mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST
NAV_COMMANDS = (NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF)
FRAME_GLOBAL, FRAME_MISSION = mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_MISSION
FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_INT
FRAME_GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
GLOBAL_FRAMES = (FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT)
RELATIVE_FRAMES = (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT)


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT: ``x``/``y`` latitude/longitude in degE7 for a global frame, ``z`` the altitude
    (m; above home for the relative frames, AMSL for the others)."""

    seq: int
    command: int
    frame: int = FRAME_MISSION
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1

    @property
    def lat_deg(self) -> float:
        return self.x * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.y * 1e-7

    @property
    def has_position(self) -> bool:
        return self.frame in GLOBAL_FRAMES and self.command in NAV_COMMANDS

    def fields(self) -> tuple:
        """Everything a read-back must reproduce (float32 parameters compared as such by the caller)."""
        return (self.seq, self.command, self.frame, self.param1, self.param2, self.param3, self.param4,
                self.x, self.y, self.z, self.autocontinue)


@dataclass(frozen=True)
class Home:
    """The NED origin of the plan: latitude, longitude (deg) and its altitude AMSL (m)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float = 0.0


def _degE7(v: float) -> int:
    return int(round(v * 1e7))


def _at(seq: int, command: int, ned: tuple[float, float, float], home: Home, **params) -> MissionItem:
    lat, lon = latlon_from_ne(ned[0], ned[1], home.lat_deg, home.lon_deg)
    return MissionItem(seq, command, FRAME_GLOBAL_RELATIVE_ALT_INT, x=_degE7(lat), y=_degE7(lon), z=float(-ned[2]),
                       **params)


def survey_mission(plan, end_action: str, home: Home, autopilot: str = "px4") -> tuple[MissionItem, ...]:
    """The mission flying ``plan`` (see the module doc); ``autopilot`` ``px4`` or ``ardupilot`` (item 0 = home)."""
    if end_action not in END_ACTIONS:
        raise ValueError(f"end_action must be one of {', '.join(END_ACTIONS)}, got {end_action!r}")
    if autopilot not in ("px4", "ardupilot"):
        raise ValueError(f"autopilot must be px4 or ardupilot, got {autopilot!r}")
    lines = tuple(getattr(plan, "lines", ()))
    if not lines:
        raise ValueError("the plan has no lines to fly")
    if not all(math.isfinite(v) for v in (home.lat_deg, home.lon_deg, home.alt_amsl_m)):
        raise ValueError("home must be finite")
    items: list[MissionItem] = []

    def add(item_or_command, ned=None, **params) -> None:
        seq = len(items)
        if ned is None:
            items.append(MissionItem(seq, item_or_command, FRAME_MISSION, **params))
        else:
            items.append(_at(seq, item_or_command, ned, home, **params))

    if autopilot == "ardupilot":
        items.append(MissionItem(0, NAV_WAYPOINT, FRAME_GLOBAL, x=_degE7(home.lat_deg), y=_degE7(home.lon_deg),
                                 z=float(home.alt_amsl_m)))
    alt_m = float(plan.altitude_m)
    add(NAV_TAKEOFF, (0.0, 0.0, -alt_m))
    add(DO_CHANGE_SPEED, param1=1.0, param2=float(plan.speed_m_s), param3=-1.0)  # 1 = ground speed; -1 = no throttle change
    for start, end in lines:
        add(NAV_WAYPOINT, start)
        add(DO_SET_CAM_TRIGG_DIST, param1=float(plan.trigger_distance_m), param3=1.0)
        add(NAV_WAYPOINT, end)
        add(DO_SET_CAM_TRIGG_DIST, param1=0.0)
    if end_action == "return":
        add(NAV_WAYPOINT, lines[0][0])
        add(NAV_LOITER_UNLIM, lines[0][0])
    else:
        add(NAV_LOITER_UNLIM, lines[-1][1])
    return tuple(items)


def first_item(autopilot: Optional[str]) -> int:
    """The first item a vehicle flies: 1 on ArduPilot (0 is home), 0 on PX4."""
    return 1 if autopilot == "ardupilot" else 0


def item_ned(item: MissionItem, home: Home) -> Optional[tuple[float, float, float]]:
    """The item's position in NED about ``home`` (None for an item without one, or at lat/lon 0/0,
    which means "where the vehicle is" for takeoff and loiter)."""
    if not item.has_position or (item.x == 0 and item.y == 0):
        return None
    n, e = ne_from_latlon(item.lat_deg, item.lon_deg, home.lat_deg, home.lon_deg)
    alt_rel = item.z if item.frame in RELATIVE_FRAMES else item.z - home.alt_amsl_m
    return n, e, -alt_rel


@dataclass(frozen=True)
class MissionLayout:
    """For each item (by seq): the line (1-based) the vehicle is on while flying towards it (0 before the
    first line), its NED position (None when it has none), and the path length from the start of the
    first line to it (m); the survey path's length and the number of lines."""

    lines: int
    line_of_item: tuple[int, ...]
    ned_of_item: tuple[Optional[tuple[float, float, float]], ...]
    path_to_item_m: tuple[float, ...]
    path_length_m: float
    speed_m_s: float
    final_seq: int

    def remaining_m(self, current_seq: int, position_ned: tuple[float, float, float]) -> float:
        """Path left: from ``position_ned`` to the current item, then along the items after it."""
        if not 0 <= current_seq < len(self.ned_of_item):
            return 0.0
        target_seq = next((s for s in range(current_seq, len(self.ned_of_item)) if self.ned_of_item[s] is not None),
                          None)
        if target_seq is None:
            return 0.0
        return math.dist(position_ned, self.ned_of_item[target_seq]) + self.path_length_m - self.path_to_item_m[target_seq]


def mission_layout(items: Iterable[MissionItem], home: Home, speed_m_s: float = 5.0) -> MissionLayout:
    """The layout of a survey mission as ``survey_mission`` writes it: a line starts at a DO_SET_CAM_TRIGG_DIST
    with a distance > 0, and the waypoint after it is that line's end."""
    items = tuple(items)
    line = 0
    line_of, ned_of, path_to = [], [], []
    last: Optional[tuple[float, float, float]] = None
    length = 0.0
    speed = speed_m_s
    for it in items:
        if it.command == DO_SET_CAM_TRIGG_DIST and it.param1 > 0:
            line += 1  # the camera switched on: a line starts
        if it.command == DO_CHANGE_SPEED and it.param2 > 0:
            speed = it.param2
        home_item = it.seq == 0 and it.frame == FRAME_GLOBAL  # ArduPilot's item 0
        ned = None if home_item or it.command == NAV_TAKEOFF else item_ned(it, home)
        if ned is not None:  # the path starts at the first positioned item after takeoff (line 1's start)
            if last is not None:
                length += math.dist(last, ned)
            last = ned
        line_of.append(line)
        ned_of.append(ned)
        path_to.append(length)
    return MissionLayout(lines=line, line_of_item=tuple(line_of), ned_of_item=tuple(ned_of),
                         path_to_item_m=tuple(path_to), path_length_m=length, speed_m_s=speed,
                         final_seq=len(items) - 1)


def to_qgc_wpl(items: Iterable[MissionItem]) -> str:
    """The items as a QGC WPL 110 text file (tab separated; lat/lon in degrees; frames without _INT)."""
    out = ["QGC WPL 110"]
    for it in items:
        frame = {FRAME_GLOBAL_INT: FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT_INT: FRAME_GLOBAL_RELATIVE_ALT}.get(it.frame,
                                                                                                        it.frame)
        out.append("\t".join([str(it.seq), str(it.current), str(frame), str(it.command),
                              *(f"{p:.8f}" for p in (it.param1, it.param2, it.param3, it.param4)),
                              f"{it.lat_deg:.8f}", f"{it.lon_deg:.8f}", f"{it.z:.6f}", str(it.autocontinue)]))
    return "\n".join(out) + "\n"


def with_seq(items: Iterable[MissionItem], first: int = 0) -> tuple[MissionItem, ...]:
    """The items renumbered from ``first``."""
    return tuple(replace(it, seq=first + k) for k, it in enumerate(items))
