"""What the link reads out of the vehicle's telemetry: message fields to plain values."""
from __future__ import annotations

import math
from typing import Optional

from app.vehicles.coordinates import quat_to_euler


def mavlink_text(raw) -> str:
    """A char[] field (param id, STATUSTEXT text, DEBUG_VECT name) up to its first NUL."""
    text = raw if isinstance(raw, str) else raw.decode("ascii", "replace")
    return text.split("\x00", 1)[0]


INPUT_FRESH_S = 0.5  # SERVO_OUTPUT_RAW and ATTITUDE_TARGET older than this are not used
PWM_MIN, PWM_MAX = 1000.0, 2000.0  # µs: motor at no thrust .. full thrust


def motor_thrust_n(msgs: dict, received_at: dict, now: float, thrust_max_n: float) -> Optional[tuple]:
    """The four motor thrusts (N) from a recent SERVO_OUTPUT_RAW: linear in PWM, 0 below 950 µs."""
    m = msgs.get("SERVO_OUTPUT_RAW")
    if m is None or now - received_at["SERVO_OUTPUT_RAW"] > INPUT_FRESH_S:
        return None
    pwm = (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw)
    if min(pwm) <= 0:
        return None
    return tuple(0.0 if p < 950 else thrust_max_n * min(1.0, max(0.0, (p - PWM_MIN) / (PWM_MAX - PWM_MIN)))
                 for p in pwm)


def attitude_ref_rad(msgs: dict, received_at: dict, now: float) -> Optional[tuple[float, float, float]]:
    """The attitude reference (roll, pitch, yaw) of a recent ATTITUDE_TARGET with a usable quaternion."""
    m = msgs.get("ATTITUDE_TARGET")
    if m is None or now - received_at["ATTITUDE_TARGET"] > INPUT_FRESH_S or m.type_mask & 128:
        return None
    q = tuple(m.q)
    if not all(math.isfinite(x) for x in q) or abs(sum(x * x for x in q) - 1.0) > 0.2:
        return None
    return quat_to_euler(*q)


SEVERITY_NAMES = {0: "EMERGENCY", 1: "ALERT", 2: "CRITICAL", 3: "ERROR", 4: "WARNING", 5: "NOTICE", 6: "INFO",
                  7: "DEBUG"}  # MAV_SEVERITY


class StatusTextAssembler:
    """STATUSTEXT chunks (those with an ``id``, MAVLink 2) joined into whole texts."""

    def __init__(self) -> None:
        self._chunks: dict[int, list[str]] = {}

    def add(self, msg) -> Optional[str]:
        """The whole text once it is complete (a chunk shorter than 50 characters, or the 20th), else None."""
        text = mavlink_text(msg.text)
        chunk_id = getattr(msg, "id", 0) or 0
        if chunk_id:
            parts = self._chunks.setdefault(chunk_id, [])
            parts.append(text)
            if len(text) >= 50 and len(parts) < 20:
                return None
            text = "".join(self._chunks.pop(chunk_id))
        return text


WIND_FRESH_S = 3.0  # a WIND_COV / WIND older than this is no reading of the wind now


def wind_cov_reading(msgs: dict, received_at: dict, now: float) -> Optional[tuple[float, float, bool]]:
    """(speed m/s, from ° , valid) of a recent WIND_COV (its NaN wind = not valid now); None without one."""
    m = msgs.get("WIND_COV")
    if m is None or now - received_at["WIND_COV"] > WIND_FRESH_S:
        return None
    if not (math.isfinite(m.wind_x) and math.isfinite(m.wind_y)):
        return 0.0, 0.0, False
    return math.hypot(m.wind_x, m.wind_y), math.degrees(math.atan2(-m.wind_y, -m.wind_x)) % 360.0, True


def ardupilot_wind_reading(msgs: dict, received_at: dict, now: float) -> Optional[tuple[float, float, bool]]:
    """(speed m/s, from °, valid) of a recent ArduPilot WIND (its direction is where the wind comes from).
    Exactly zero wind (speed and speed_z 0) is an ArduCopter that does not estimate the wind (no airspeed
    sensor, no drag fusion: a real one sent nothing else in a 6 m/s SITL wind): no reading (None)."""
    m = msgs.get("WIND")
    if m is None or now - received_at["WIND"] > WIND_FRESH_S or (m.speed == 0.0 and m.speed_z == 0.0):
        return None
    ok = math.isfinite(m.speed) and math.isfinite(m.direction)
    return (m.speed, m.direction % 360.0, True) if ok else (0.0, 0.0, False)
