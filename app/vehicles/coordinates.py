"""Conversions both MAVLink ends need (pure, no pymavlink).

Attitude: ZYX Euler angles (roll, pitch, yaw; rad) ↔ unit quaternion (w, x, y, z).
Position: latitude/longitude (deg) ↔ local north/east (m) about a home point: the
equirectangular approximation on a sphere of the WGS-84 equatorial radius.
"""
from __future__ import annotations

import math

EARTH_RADIUS_M = 6378137.0


def euler_to_quat(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def quat_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def latlon_from_ne(n_m: float, e_m: float, home_lat_deg: float, home_lon_deg: float) -> tuple[float, float]:
    """(lat, lon) in degrees of the point ``n_m`` north and ``e_m`` east of home."""
    lat = home_lat_deg + math.degrees(n_m / EARTH_RADIUS_M)
    lon = home_lon_deg + math.degrees(e_m / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))))
    return lat, lon


def ne_from_latlon(lat_deg: float, lon_deg: float, home_lat_deg: float, home_lon_deg: float) -> tuple[float, float]:
    """(north, east) in metres of (lat, lon) from home."""
    n = math.radians(lat_deg - home_lat_deg) * EARTH_RADIUS_M
    e = math.radians(lon_deg - home_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))
    return n, e
