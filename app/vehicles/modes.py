"""Flight modes per autopilot: which autopilot a HEARTBEAT comes from, its mode names, and how a
name is commanded (pure, no pymavlink).

Two flavours, told apart by HEARTBEAT.autopilot:

- ``px4`` (MAV_AUTOPILOT_PX4 = 12): custom_mode = ``main << 16 | sub << 24`` (``px4_modes``);
  MAV_CMD_DO_SET_MODE param1 = CUSTOM_MODE_ENABLED, param2 = main mode, param3 = sub mode.
- ``ardupilot`` (MAV_AUTOPILOT_ARDUPILOTMEGA = 3), a copter (ArduCopter's mode numbers,
  ArduCopter/mode.h ``Mode::Number``): custom_mode = the mode number; DO_SET_MODE param1 =
  CUSTOM_MODE_ENABLED, param2 = the number. Checked on ArduCopter 4.7-dev SITL
  (/work/shared/notes/mavlink.md).

One flavour's encoding must never reach the other (PX4's POSCTL = main 3 is ArduCopter's AUTO):
every name is looked up in the table of the autopilot the link is following, and an unknown
autopilot has no modes at all.
"""
from __future__ import annotations

from typing import Optional

from app.vehicles import px4_modes as px4

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
PX4, ARDUPILOT = "px4", "ardupilot"
AUTOPILOT_LABELS = {PX4: "PX4", ARDUPILOT: "ArduPilot"}

# ArduCopter custom_mode numbers
ARDUCOPTER_MODES: dict[str, int] = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "CIRCLE": 7,
    "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15, "POSHOLD": 16, "BRAKE": 17, "THROW": 18,
    "AVOID_ADSB": 19, "GUIDED_NOGPS": 20, "SMART_RTL": 21, "FLOWHOLD": 22, "FOLLOW": 23, "ZIGZAG": 24,
    "SYSTEMID": 25, "AUTOROTATE": 26, "AUTO_RTL": 27,
}
ARDUCOPTER_NAMES: dict[int, str] = {n: name for name, n in ARDUCOPTER_MODES.items()}
AP_GUIDED, AP_LAND, AP_RTL, AP_LOITER = ARDUCOPTER_MODES["GUIDED"], ARDUCOPTER_MODES["LAND"], \
    ARDUCOPTER_MODES["RTL"], ARDUCOPTER_MODES["LOITER"]

# PX4 modes by name (PX4 itself refuses a mode it cannot fly, e.g. a stick mode without RC)
PX4_MODES: dict[str, px4.Px4Mode] = {
    "MANUAL": px4.Px4Mode(px4.MANUAL), "STABILIZED": px4.Px4Mode(px4.STABILIZED), "ACRO": px4.Px4Mode(px4.ACRO),
    "ALTCTL": px4.Px4Mode(px4.ALTCTL), "POSCTL": px4.MODE_POSCTL, "OFFBOARD": px4.MODE_OFFBOARD,
    "AUTO.TAKEOFF": px4.MODE_TAKEOFF, "AUTO.LOITER": px4.MODE_LOITER, "AUTO.MISSION": px4.Px4Mode(px4.AUTO, px4.AUTO_MISSION),
    "AUTO.RTL": px4.MODE_RTL, "AUTO.LAND": px4.MODE_LAND,
}
PX4_ALIASES = {"POSITION": "POSCTL", "HOLD": "AUTO.LOITER", "LOITER": "AUTO.LOITER", "TAKEOFF": "AUTO.TAKEOFF",
               "LAND": "AUTO.LAND", "RTL": "AUTO.RTL", "RETURN": "AUTO.RTL", "MISSION": "AUTO.MISSION"}

# the mode a takeoff needs, and the modes RTL / land put the vehicle in, per flavour
TAKEOFF_MODE = {PX4: None, ARDUPILOT: "GUIDED"}  # None: any mode (PX4 switches to AUTO.TAKEOFF itself)
RTL_MODE = {PX4: "AUTO.RTL", ARDUPILOT: "RTL"}
LAND_MODE = {PX4: "AUTO.LAND", ARDUPILOT: "LAND"}


def flavour(autopilot: Optional[int]) -> Optional[str]:
    """``px4`` / ``ardupilot`` from HEARTBEAT.autopilot; None for any other autopilot."""
    return {MAV_AUTOPILOT_PX4: PX4, MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT}.get(autopilot)


def mode_names(kind: Optional[str]) -> list[str]:
    """The mode names a ground station can ask ``kind`` for (its own names), in table order."""
    if kind == PX4:
        return list(PX4_MODES)
    if kind == ARDUPILOT:
        return list(ARDUCOPTER_MODES)
    return []


def mode_name(kind: Optional[str], custom_mode: int) -> str:
    """HEARTBEAT.custom_mode as the autopilot names it (``MODE(n)`` for a number it has no name for)."""
    if kind == PX4:
        return px4.decode_custom_mode(custom_mode).name
    if kind == ARDUPILOT:
        return ARDUCOPTER_NAMES.get(int(custom_mode), f"MODE({int(custom_mode)})")
    return f"MODE({int(custom_mode)})"


def canonical(kind: Optional[str], name: str) -> str:
    """The autopilot's own spelling of ``name`` (upper case, PX4 aliases resolved); ValueError if unknown."""
    key = str(name).strip().upper()
    if kind == PX4:
        key = PX4_ALIASES.get(key, key)
        if key in PX4_MODES:
            return key
    elif kind == ARDUPILOT:
        if key in ARDUCOPTER_MODES:
            return key
    else:
        raise ValueError("the vehicle's autopilot is not known (no PX4 or ArduPilot heartbeat yet): no modes to set")
    raise ValueError(f"unknown {AUTOPILOT_LABELS[kind]} mode {name!r} (known: {', '.join(mode_names(kind))})")


def custom_mode(kind: Optional[str], name: str) -> int:
    """HEARTBEAT.custom_mode the vehicle reports in mode ``name``."""
    key = canonical(kind, name)
    return PX4_MODES[key].custom_mode if kind == PX4 else ARDUCOPTER_MODES[key]


def set_mode_params(kind: Optional[str], name: str) -> tuple[float, float, float]:
    """MAV_CMD_DO_SET_MODE param1..3 for mode ``name`` of autopilot ``kind`` (ValueError if it has no such mode)."""
    key = canonical(kind, name)
    if kind == PX4:
        m = PX4_MODES[key]
        return float(px4.FLAG_CUSTOM_MODE_ENABLED), float(m.main), float(m.sub)
    return float(px4.FLAG_CUSTOM_MODE_ENABLED), float(ARDUCOPTER_MODES[key]), 0.0
