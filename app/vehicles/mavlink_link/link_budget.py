"""The telemetry the dashboard asks a vehicle for, fitted to what its link carries.

On loopback, Wi-Fi or a cable the streams go at the rates the ground-side estimates want
(``FULL_INTERVALS_US``: 50 Hz attitude, targets and motor outputs, 30 Hz local position). A survey
aircraft's telemetry radio (SiK class, 57600 baud) carries ~4-5 KB/s for both directions: those rates
(~9 KB/s, more with the GG_ DEBUG_VECTs) would make commands and parameters queue behind telemetry. So
per link kind (``LINK_BUDGET_B_S``) the fast streams are scaled down together until the requested
telemetry takes at most TELEMETRY_SHARE of the budget (the rest is left for commands, parameters,
missions, the uplink and retries), never below MIN_FAST_HZ (what the ground-side wind needs); the slow
ones (≤ 10 Hz) keep their rates. ATTITUDE_QUATERNION is never asked for: it says what ATTITUDE says.

The link kind is ``radio`` when the connection is a serial device or the link's radio reports itself
(RADIO_STATUS, a SiK radio's own message), ``network`` otherwise; ``serve`` can force it.
"""
from __future__ import annotations

from typing import Mapping, Optional

from app.vehicles.mavlink_common import mavlink

_ID = mavlink
FULL_INTERVALS_US = {_ID.MAVLINK_MSG_ID_ATTITUDE: 20000, _ID.MAVLINK_MSG_ID_ATTITUDE_TARGET: 20000,
                     _ID.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 20000, _ID.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 33333,
                     _ID.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100000, _ID.MAVLINK_MSG_ID_GPS_RAW_INT: 200000,
                     _ID.MAVLINK_MSG_ID_SYS_STATUS: 1000000, _ID.MAVLINK_MSG_ID_SYSTEM_TIME: 1000000,
                     _ID.MAVLINK_MSG_ID_BATTERY_STATUS: 1000000, _ID.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1000000,
                     _ID.MAVLINK_MSG_ID_MISSION_CURRENT: 1000000}  # (a real ArduCopter sends it only when asked)
WIND_INTERVAL_US = 500000
LINK_BUDGET_B_S: dict[str, Optional[float]] = {"network": None, "radio": 4500.0}
TELEMETRY_SHARE = 0.6
MIN_FAST_HZ = 5.0
SLOW_HZ = 10.0  # streams at or below this keep their rate
FRAME_OVERHEAD_B = 12  # MAVLink 2: 10 header + 2 checksum
SIGNATURE_B = 13


def frame_bytes(msg_id: int, signed: bool = False) -> int:
    """A message's size on the wire (MAVLink 2, full payload: an upper bound, trailing zeros are cut)."""
    cls = mavlink.mavlink_map.get(msg_id)
    payload = cls.unpacker.size if cls is not None else 40
    return payload + FRAME_OVERHEAD_B + (SIGNATURE_B if signed else 0)


def telemetry_b_s(intervals_us: Mapping[int, float], signed: bool = False) -> float:
    return sum(frame_bytes(i, signed) * 1e6 / us for i, us in intervals_us.items() if us > 0)


def wind_message(autopilot: Optional[str], onboard: bool) -> int:
    """The wind estimate to ask for: gustguard's on board and PX4's EKF send WIND_COV; a stock ArduPilot has
    none (asked for one, a real ArduCopter answered DENIED and "No ap_message for mavlink id (231)") and
    sends its own WIND (ardupilotmega dialect)."""
    if autopilot == "ardupilot" and not onboard:
        return _ID.MAVLINK_MSG_ID_WIND
    return _ID.MAVLINK_MSG_ID_WIND_COV


def fitted_intervals(kind: str, signed: bool = False, onboard_debug: bool = False,
                     autopilot: Optional[str] = None) -> dict[int, int]:
    """The intervals (µs) to request on a link of this kind from this autopilot (``px4`` / ``ardupilot``).
    ``onboard_debug``: the vehicle runs gustguard and streams its GG_ DEBUG_VECTs (following ATTITUDE): on a
    budget they are asked for at the fitted rate too."""
    wanted = dict(FULL_INTERVALS_US)
    wanted[wind_message(autopilot, onboard_debug)] = WIND_INTERVAL_US
    budget = LINK_BUDGET_B_S.get(kind)
    if budget is None:
        return {k: int(v) for k, v in wanted.items()}
    if onboard_debug:
        wanted[_ID.MAVLINK_MSG_ID_DEBUG_VECT] = wanted[_ID.MAVLINK_MSG_ID_ATTITUDE] / 2  # GG_DHAT + GG_DTRUE
    slow = {k: v for k, v in wanted.items() if 1e6 / v <= SLOW_HZ}
    fast = {k: v for k, v in wanted.items() if k not in slow}
    room = TELEMETRY_SHARE * budget - telemetry_b_s(slow, signed)
    need = telemetry_b_s(fast, signed)
    scale = min(1.0, max(room, 0.0) / need) if need > 0 else 1.0
    out = dict(slow)
    for k, v in fast.items():
        hz = max(MIN_FAST_HZ * (2.0 if k == _ID.MAVLINK_MSG_ID_DEBUG_VECT else 1.0), 1e6 / v * scale)
        out[k] = 1e6 / hz
    return {k: int(round(v)) for k, v in out.items()}


def budget_text(kind: str, intervals_us: Mapping[int, float], signed: bool = False) -> str:
    """One line for the page: the link kind, what the requested telemetry takes of its budget."""
    need = telemetry_b_s(intervals_us, signed)
    budget = LINK_BUDGET_B_S.get(kind)
    att = intervals_us.get(_ID.MAVLINK_MSG_ID_ATTITUDE)
    att_hz = f", attitude {1e6 / att:.0f} Hz" if att else ""
    if budget is None:
        return f"{kind} link: {need / 1000:.1f} KB/s asked{att_hz}"
    return f"{kind} link: {need / 1000:.1f} of {budget / 1000:.1f} KB/s asked{att_hz}"


def is_serial(connection: str) -> bool:
    return connection.startswith("/dev/") or connection.upper().startswith("COM")
