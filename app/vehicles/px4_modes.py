"""PX4 flight modes as MAVLink carries them (pure, no pymavlink).

PX4 packs its mode into HEARTBEAT.custom_mode as ``main_mode << 16 | sub_mode << 24``
(PX4 src/modules/commander/px4_custom_mode.h). ``gustguard vehicle`` identifies as a PX4
autopilot and implements the subset below; the ground link uses the same table to name
the mode of any PX4 vehicle.
"""
from __future__ import annotations

from typing import NamedTuple

# main modes
MANUAL, ALTCTL, POSCTL, AUTO, ACRO, OFFBOARD, STABILIZED, RATTITUDE = 1, 2, 3, 4, 5, 6, 7, 8
# AUTO sub modes
AUTO_READY, AUTO_TAKEOFF, AUTO_LOITER, AUTO_MISSION, AUTO_RTL, AUTO_LAND = 1, 2, 3, 4, 5, 6
AUTO_RTGS, AUTO_FOLLOW_TARGET, AUTO_PRECLAND = 7, 8, 9

# MAV_MODE_FLAG bits (common.xml), repeated here so this module stays free of pymavlink
FLAG_CUSTOM_MODE_ENABLED = 1
FLAG_TEST_ENABLED = 2
FLAG_AUTO_ENABLED = 4
FLAG_GUIDED_ENABLED = 8
FLAG_STABILIZE_ENABLED = 16
FLAG_HIL_ENABLED = 32
FLAG_MANUAL_INPUT_ENABLED = 64
FLAG_SAFETY_ARMED = 128


class Px4Mode(NamedTuple):
    main: int
    sub: int = 0

    @property
    def custom_mode(self) -> int:
        return (self.main << 16) | (self.sub << 24)

    @property
    def name(self) -> str:
        return mode_name(self.main, self.sub)


_MAIN_NAMES = {MANUAL: "MANUAL", ALTCTL: "ALTCTL", POSCTL: "POSCTL", ACRO: "ACRO", OFFBOARD: "OFFBOARD",
               STABILIZED: "STABILIZED", RATTITUDE: "RATTITUDE"}
_AUTO_NAMES = {AUTO_READY: "AUTO.READY", AUTO_TAKEOFF: "AUTO.TAKEOFF", AUTO_LOITER: "AUTO.LOITER",
               AUTO_MISSION: "AUTO.MISSION", AUTO_RTL: "AUTO.RTL", AUTO_LAND: "AUTO.LAND", AUTO_RTGS: "AUTO.RTGS",
               AUTO_FOLLOW_TARGET: "AUTO.FOLLOW_TARGET", AUTO_PRECLAND: "AUTO.PRECLAND"}

def mode_name(main: int, sub: int = 0) -> str:
    if main == AUTO:
        return _AUTO_NAMES.get(sub, f"AUTO.{sub}")
    return _MAIN_NAMES.get(main, f"MODE({main})")


MODE_POSCTL = Px4Mode(POSCTL)
MODE_OFFBOARD = Px4Mode(OFFBOARD)
MODE_TAKEOFF = Px4Mode(AUTO, AUTO_TAKEOFF)
MODE_LOITER = Px4Mode(AUTO, AUTO_LOITER)
MODE_RTL = Px4Mode(AUTO, AUTO_RTL)
MODE_LAND = Px4Mode(AUTO, AUTO_LAND)
MODE_MISSION = Px4Mode(AUTO, AUTO_MISSION)

# what the simulated vehicle can fly (no RC, so no manual modes; AUTO.MISSION with a mission loaded)
SUPPORTED = (MODE_POSCTL, MODE_OFFBOARD, MODE_TAKEOFF, MODE_LOITER, MODE_RTL, MODE_LAND, MODE_MISSION)
BY_NAME = {m.name: m for m in SUPPORTED}
BY_NAME.update({"POSITION": MODE_POSCTL, "HOLD": MODE_LOITER, "LOITER": MODE_LOITER, "TAKEOFF": MODE_TAKEOFF,
                "LAND": MODE_LAND, "RTL": MODE_RTL, "RETURN": MODE_RTL, "MISSION": MODE_MISSION})


def decode_custom_mode(custom_mode: int) -> Px4Mode:
    return Px4Mode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def base_mode_flags(mode: Px4Mode, armed: bool) -> int:
    """HEARTBEAT.base_mode as PX4 reports it for a mode (commander's get_mavlink_mode_state)."""
    flags = FLAG_CUSTOM_MODE_ENABLED
    if mode.main in (MANUAL, ACRO):
        flags |= FLAG_MANUAL_INPUT_ENABLED
    elif mode.main in (ALTCTL, STABILIZED, RATTITUDE):
        flags |= FLAG_MANUAL_INPUT_ENABLED | FLAG_STABILIZE_ENABLED
    elif mode.main == POSCTL:
        flags |= FLAG_MANUAL_INPUT_ENABLED | FLAG_STABILIZE_ENABLED | FLAG_GUIDED_ENABLED
    elif mode.main in (AUTO, OFFBOARD):
        flags |= FLAG_AUTO_ENABLED | FLAG_STABILIZE_ENABLED | FLAG_GUIDED_ENABLED
    if armed:
        flags |= FLAG_SAFETY_ARMED
    return flags
