"""The camera the simulated vehicle has, as its autopilot's parameters say (what a ground station reads
before a survey): ArduPilot ``CAM1_TYPE`` (0 none, the default; 1 servo), PX4 ``TRIG_MODE`` (0 disabled,
the default; 4 distance-based on command, what a survey's DO_SET_CAM_TRIGG_DIST needs) with
``TRIG_INTERFACE`` 3 (MAVLink). Without one (``VehicleConfig.camera`` False, ``--no-camera``) the
mission's distance trigger takes no photos, as the firmware does (``mission``); ``photo_message`` is a
photo as the real firmware's ground link carries it.
"""
from __future__ import annotations

import math
from typing import Optional

from sim.sensors import Measurement

from app.vehicles.coordinates import euler_to_quat, latlon_from_ne
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.frame import param_value_message
from app.vehicles.mavlink_vehicle.host import VehicleHost

ARDUPILOT_SERVO_CAMERA = 1
PX4_TRIGGER_DISTANCE_ON_COMMAND = 4
PX4_TRIGGER_INTERFACE_MAVLINK = 3


def camera_params(autopilot: str, has_camera: bool) -> dict[str, tuple[float, int]]:
    """name -> (value, MAV_PARAM_TYPE) of the camera parameters this autopilot has."""
    if autopilot == "ardupilot":
        return {"CAM1_TYPE": (float(ARDUPILOT_SERVO_CAMERA if has_camera else 0), mavlink.MAV_PARAM_TYPE_INT8)}
    return {"TRIG_MODE": (float(PX4_TRIGGER_DISTANCE_ON_COMMAND if has_camera else 0), mavlink.MAV_PARAM_TYPE_INT32),
            "TRIG_INTERFACE": (float(PX4_TRIGGER_INTERFACE_MAVLINK), mavlink.MAV_PARAM_TYPE_INT32)}


def camera_param_message(autopilot: str, has_camera: bool, pid: str) -> Optional[object]:
    """PARAM_VALUE for a camera parameter; None if ``pid`` is not one."""
    value = camera_params(autopilot, has_camera).get(pid)
    return None if value is None else param_value_message(autopilot, pid, *value)


def photo_message(v: VehicleHost, m: Measurement, img_idx: int):
    """Photo number ``img_idx`` (from 1), taken at ``m``: PX4's CAMERA_IMAGE_CAPTURED (image_index from 0,
    camera_id 1, capture_result 1; no CAMERA_TRIGGER on a real PX4's GCS link) or ArduPilot's CAMERA_FEEDBACK
    (img_idx from 1; as a real ArduCopter: no CAMERA_TRIGGER, completed_captures 0)."""
    c = v.config
    lat, lon = latlon_from_ne(m.pos_n_m, m.pos_e_m, c.home_lat_deg, c.home_lon_deg)
    if not flavour.is_ardupilot(v):
        q = euler_to_quat(m.roll_rad, m.pitch_rad, m.yaw_rad)
        return mavlink.MAVLink_camera_image_captured_message(
            v.time_boot_ms, v.epoch_unix_us(), 1, int(round(lat * 1e7)), int(round(lon * 1e7)),
            int(round((c.home_alt_amsl_m - m.pos_d_m) * 1000)), int(round(-m.pos_d_m * 1000)), list(q),
            img_idx - 1, 1, b"")
    return mavlink.MAVLink_camera_feedback_message(
        v.time_usec, 0, 0, img_idx, int(round(lat * 1e7)), int(round(lon * 1e7)),
        c.home_alt_amsl_m - m.pos_d_m, -m.pos_d_m, math.degrees(m.roll_rad), math.degrees(m.pitch_rad),
        math.degrees(m.yaw_rad) % 360.0, 0.0, mavlink.CAMERA_FEEDBACK_PHOTO, 0)
