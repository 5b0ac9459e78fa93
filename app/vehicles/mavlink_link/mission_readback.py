"""A mission read back from the vehicle compared with the one uploaded, by meaning, as each autopilot
stores it (what a real ArduCopter 4.7 and PX4 did, ../shared/notes/ardupilot-sitl.md, px4-sih.md):

- a NAV item keeps its command, parameters, latitude/longitude and altitude; its frame may come back
  as the float variant of the integer frame it was sent in (ArduPilot reads GLOBAL_RELATIVE_ALT_INT 6
  back as GLOBAL_RELATIVE_ALT 3, GLOBAL_INT 5 as GLOBAL 0, GLOBAL_TERRAIN_ALT_INT 11 as 10): the same
  altitude reference, so the same item;
- a DO_* / CONDITION_* item has no position, so its frame means nothing (ArduPilot answers 0 for the
  MISSION 2 sent; PX4 keeps 2): not compared;
- ArduPilot's item 0 is its home, stored as the vehicle has it: not compared (``first_item``);
- parameters and altitude as float32 (what MAVLink carries); NaN equals NaN.

``readback_difference`` names the first item that differs and how, in a line (no dump of items).
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

from app.vehicles import mission_items as mi
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.params import f32

# an integer frame -> the float frame with the same altitude reference
SAME_REFERENCE = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                  mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
                  mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT}


def _same_f32(x: float, y: float) -> bool:
    x, y = f32(x), f32(y)
    return x == y or (math.isnan(x) and math.isnan(y))


def is_nav(command: int) -> bool:
    """A NAV_* command (positions, takeoff, land): below MAV_CMD_NAV_LAST in MAVLink's numbering."""
    return command < mavlink.MAV_CMD_NAV_LAST


def altitude_reference(command: int, frame: int) -> Optional[int]:
    """The frame as it bears on the item's meaning: the float frame of the same altitude reference for
    a NAV item, None (no meaning) for a DO_* / CONDITION_* item."""
    if not is_nav(command):
        return None
    return SAME_REFERENCE.get(frame, frame)


def item_difference(sent: mi.MissionItem, back: mi.MissionItem) -> Optional[str]:
    """How ``back`` means something else than ``sent`` (None: the same item)."""
    if back.command != sent.command:
        return f"command {back.command} read back, {sent.command} sent"
    if altitude_reference(sent.command, sent.frame) != altitude_reference(back.command, back.frame):
        return f"frame {back.frame} read back, {sent.frame} sent"
    for name in ("param1", "param2", "param3", "param4"):
        if not _same_f32(getattr(sent, name), getattr(back, name)):
            return f"{name} {getattr(back, name)!r} read back, {getattr(sent, name)!r} sent"
    if (back.x, back.y) != (sent.x, sent.y):
        return f"position {back.x},{back.y} read back, {sent.x},{sent.y} sent (degE7)"
    if not _same_f32(sent.z, back.z):
        return f"altitude {back.z!r} read back, {sent.z!r} sent"
    return None


def readback_difference(sent: Sequence[mi.MissionItem], back: Sequence[mi.MissionItem],
                        autopilot: Optional[str]) -> Optional[str]:
    """None when the vehicle holds the mission uploaded; else the first difference, in a line."""
    if len(back) != len(sent):
        return f"the mission read back has {len(back)} items, {len(sent)} were uploaded"
    for a, b in list(zip(sent, back))[mi.first_item(autopilot):]:
        why = item_difference(a, b)
        if why is not None:
            return f"the mission read back differs at item {a.seq}: {why}"
    return None
