"""The camera the simulated vehicle has, as its autopilot's parameters say (what a ground station reads
before a survey): ArduPilot ``CAM1_TYPE`` (0 none, the default; 1 servo), PX4 ``TRIG_MODE`` (0 disabled,
the default; 4 distance-based on command, what a survey's DO_SET_CAM_TRIGG_DIST needs) with
``TRIG_INTERFACE`` 3 (MAVLink). Without one (``VehicleConfig.camera`` False, ``--no-camera``) the
mission's distance trigger takes no photos, as the firmware does (``mission``).
"""
from __future__ import annotations

from typing import Optional

from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle.frame import param_value_message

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
