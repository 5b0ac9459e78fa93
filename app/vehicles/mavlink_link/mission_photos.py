"""Where and how a survey photo was taken, from what the vehicle reports of it (``MissionPhoto``):

- CAMERA_FEEDBACK (ArduPilot): its lat/lon/alt_rel about home and its roll/pitch/yaw (degrees);
- CAMERA_IMAGE_CAPTURED (PX4's GCS link): its lat/lon/relative_alt and attitude quaternion;
- CAMERA_TRIGGER (no position of its own): where the vehicle is now (``snap``, the source's snapshot).

``rotation_deg`` is None: a stock camera report does not say how the image was rotated.
"""
from __future__ import annotations

import math
from typing import Optional

from app.survey.live_status import MissionPhoto
from app.vehicles import mission_items as mi
from app.vehicles.coordinates import ne_from_latlon


def tilt_deg(roll_rad: float, pitch_rad: float) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, math.cos(roll_rad) * math.cos(pitch_rad)))))


def feedback_photo(fb, home: mi.Home, index: int, line: int, compensation: bool) -> MissionPhoto:
    """The photo a CAMERA_FEEDBACK reports."""
    n, e = ne_from_latlon(fb.lat * 1e-7, fb.lng * 1e-7, home.lat_deg, home.lon_deg)
    roll, pitch, yaw = (math.radians(fb.roll), math.radians(fb.pitch), math.radians(fb.yaw))
    return MissionPhoto(index=index, line=line, t_s=fb.time_usec * 1e-6, position_ned_m=(n, e, -float(fb.alt_rel)),
                        attitude_rad=(roll, pitch, yaw), tilt_deg=tilt_deg(roll, pitch), rotation_deg=None,
                        compensation=compensation)


def triggered_photo(trig, home: Optional[mi.Home], snap, index: int, line: int) -> MissionPhoto:
    """The photo a CAMERA_IMAGE_CAPTURED (where it says) or CAMERA_TRIGGER (where the vehicle is) reports."""
    captured = trig.get_type() == "CAMERA_IMAGE_CAPTURED"
    roll, pitch, yaw = snap.attitude_rad
    position = tuple(snap.position_ned_m)
    if captured and home is not None and (trig.lat or trig.lon):
        n, e = ne_from_latlon(trig.lat * 1e-7, trig.lon * 1e-7, home.lat_deg, home.lon_deg)
        position = (n, e, -trig.relative_alt * 1e-3)
        w, x, y, z = trig.q
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    t_s = trig.time_boot_ms * 1e-3 if captured else trig.time_usec * 1e-6
    return MissionPhoto(index=index, line=line, t_s=t_s, position_ned_m=position, attitude_rad=(roll, pitch, yaw),
                        tilt_deg=tilt_deg(roll, pitch), rotation_deg=None, compensation=bool(snap.compensation))
