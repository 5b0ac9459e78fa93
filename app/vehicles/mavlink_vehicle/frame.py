"""The simulated vehicle's frame (``VehicleConfig.frame``: x, plus, h or y4) and the parameters that
describe it to a ground station (ArduPilot FRAME_CLASS / FRAME_TYPE, PX4 CA_ROTOR*).

The plant (``sim/``) is a quad X. Another frame is flown as the same rigid body with its motors
elsewhere: the firmware's X motor commands give the wanted wrench (thrust, roll, pitch, yaw
torque); the frame's own motor thrusts are the ones that make that wrench with its geometry
(``app.vehicles.frames``) — those are what SERVO_OUTPUT_RAW reports, in the frame's output
order — and the plant is given the X thrusts that make the same wrench again. Below saturation
the body feels exactly what a vehicle of that frame would (the motor lag is linear, the same on
every motor); at saturation the frame's own motor limits apply.
"""
from __future__ import annotations

import struct
from typing import Optional

import numpy as np

from app.vehicles import frames
from app.vehicles.mavlink_common import mavlink

FRAMES = {"x": frames.QUAD_X, "plus": frames.QUAD_PLUS, "h": frames.QUAD_H, "y4": frames.QUAD_Y4}
ARDUPILOT_FRAME_TYPE = {"x": 1, "plus": 0, "h": 3, "y4": 19}  # FRAME_CLASS 1 (quad) for all
PX4_KM = 0.05  # CA_ROTORn_KM magnitude (PX4's default quad)


def _allocation(geometry: frames.FrameGeometry, arm_m: float, yaw_k_m: float) -> np.ndarray:
    """Rows thrust, roll, pitch, yaw torque; one column per motor output."""
    return np.array([[1.0] * 4,
                     [-r.y * arm_m for r in geometry.rotors],
                     [r.x * arm_m for r in geometry.rotors],
                     [r.spin * yaw_k_m for r in geometry.rotors]])


class FrameMixer:
    """X motor commands → this frame's motor thrusts (reported) → the X thrusts given to the plant."""

    def __init__(self, name: str, arm_m: float, yaw_k_m: float, thrust_max_n: float) -> None:
        self.name = name
        self.geometry = FRAMES[name]
        self.arm_m = arm_m
        self.thrust_max_n = thrust_max_n
        b_x = _allocation(frames.QUAD_X, arm_m, yaw_k_m)
        b_f = _allocation(self.geometry, arm_m, yaw_k_m)
        self._x_to_frame = np.linalg.solve(b_f, b_x)
        self._frame_to_x = np.linalg.solve(b_x, b_f)
        self.identity = name == "x"

    def frame_thrusts(self, x_cmd_n) -> tuple:
        if self.identity:
            return tuple(x_cmd_n)
        t = np.clip(self._x_to_frame @ np.asarray(x_cmd_n, dtype=float), 0.0, self.thrust_max_n)
        return tuple(float(v) for v in t)

    def plant_thrusts(self, frame_n) -> tuple:
        if self.identity:
            return tuple(frame_n)
        return tuple(float(v) for v in self._frame_to_x @ np.asarray(frame_n, dtype=float))

    def params(self, autopilot: str) -> dict[str, tuple[float, int]]:
        """name -> (value, MAV_PARAM_TYPE) of the frame parameters this autopilot has."""
        if autopilot == "ardupilot":
            return {"FRAME_CLASS": (1.0, mavlink.MAV_PARAM_TYPE_INT8),
                    "FRAME_TYPE": (float(ARDUPILOT_FRAME_TYPE[self.name]), mavlink.MAV_PARAM_TYPE_INT8)}
        out = {"CA_ROTOR_COUNT": (4.0, mavlink.MAV_PARAM_TYPE_INT32)}
        for i, r in enumerate(self.geometry.rotors):
            out[f"CA_ROTOR{i}_PX"] = (r.x * self.arm_m, mavlink.MAV_PARAM_TYPE_REAL32)
            out[f"CA_ROTOR{i}_PY"] = (r.y * self.arm_m, mavlink.MAV_PARAM_TYPE_REAL32)
            out[f"CA_ROTOR{i}_KM"] = (r.spin * PX4_KM, mavlink.MAV_PARAM_TYPE_REAL32)
        return out

    def param_value_message(self, autopilot: str, pid: str) -> Optional[object]:
        """PARAM_VALUE for a frame parameter (PX4 int32 bytewise-encoded, as PX4 sends it); None if not ours."""
        p = self.params(autopilot)
        if pid not in p:
            return None
        value, ptype = p[pid]
        return param_value_message(autopilot, pid, value, ptype)


def param_value_message(autopilot: str, pid: str, value: float, ptype: int):
    """PARAM_VALUE of one of the autopilot's own parameters (PX4 int32 bytewise-encoded, as PX4 sends it;
    index 65535: not part of a list)."""
    if autopilot == "px4" and ptype == mavlink.MAV_PARAM_TYPE_INT32:
        value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return mavlink.MAVLink_param_value_message(pid.encode(), value, ptype, 65535, 65535)
