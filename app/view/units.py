"""Display-edge conversions (SI inside, degrees/km/h/bearings for the operator)."""
from __future__ import annotations

import math

KMH_PER_M_S = 3.6


def kmh(speed_m_s: float) -> float:
    return speed_m_s * KMH_PER_M_S


def bearing_deg(north: float, east: float) -> float:
    """Compass bearing (0 = north, 90 = east) of a horizontal direction, in [0, 360)."""
    return math.degrees(math.atan2(east, north)) % 360.0


def from_bearing_deg(toward_north: float, toward_east: float) -> float:
    """The bearing something comes FROM, given the direction it goes toward."""
    return (bearing_deg(toward_north, toward_east) + 180.0) % 360.0
