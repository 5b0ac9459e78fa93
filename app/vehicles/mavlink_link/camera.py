"""Can the vehicle take photos? Asked before a survey starts (``camera_check``), from what its
autopilot says of itself:

- ArduPilot: ``CAM1_TYPE`` (0 = none, its default; any other value a camera: servo, relay, MAVLink ...);
- PX4: ``TRIG_MODE`` (0 = the camera trigger disabled, its default; 1-4 a trigger mode), or a
  CAMERA_INFORMATION from a MAVLink camera on the vehicle's system.

``present`` is True / False, or None when the vehicle did not answer within CAMERA_QUERY_S (then the
dashboard cannot promise photos either). Without a camera a distance trigger in the mission takes no
photos, as the firmware does: the survey needs the operator's confirmation to fly without them.
"""
from __future__ import annotations

import dataclasses
import time
from typing import Optional

from app.vehicles import modes
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.host import SourceHost

CAMERA_PARAM = {modes.ARDUPILOT: "CAM1_TYPE", modes.PX4: "TRIG_MODE"}
CAMERA_QUERY_S = 3.0
ASK_EVERY_S = 0.5


@dataclasses.dataclass(frozen=True)
class CameraCheck:
    present: Optional[bool]
    text: str  # what the vehicle said, for the operator
    param: Optional[str] = None
    value: Optional[float] = None

    def to_api(self) -> dict:
        return {"present": self.present, "text": self.text, "param": self.param, "value": self.value}


class CameraNotConfirmed(Exception):
    """The vehicle has no camera (or did not say): the survey starts only when the operator confirms
    flying it without photos."""

    def __init__(self, check: CameraCheck) -> None:
        super().__init__(check.text)
        self.check = check


def camera_params() -> tuple[str, ...]:
    return tuple(CAMERA_PARAM.values())


def _from_value(pid: str, value: float) -> CameraCheck:
    if value != 0:
        return CameraCheck(True, f"camera configured ({pid} = {value:g})", pid, value)
    return CameraCheck(False, f"no camera configured ({pid} = 0): the survey's distance trigger will take no photos",
                       pid, value)


def camera_check(src: SourceHost, timeout_s: float = CAMERA_QUERY_S) -> CameraCheck:
    """Ask the vehicle (PARAM_REQUEST_READ every ASK_EVERY_S) until its camera parameter is known."""
    kind = src.autopilot_kind
    pid = CAMERA_PARAM.get(kind) if kind is not None else None
    if pid is None:
        return CameraCheck(None, "the autopilot is neither PX4 nor ArduPilot: its camera is not known")
    t_end = time.monotonic() + timeout_s
    asked = 0.0
    while True:
        if "CAMERA_INFORMATION" in src.msg:
            return CameraCheck(True, "a MAVLink camera on the vehicle (CAMERA_INFORMATION)")
        value = src.camera_values.get(pid)
        if value is not None:
            return _from_value(pid, value)
        now = time.monotonic()
        if now >= t_end or not src.started:
            return CameraCheck(None, f"the vehicle did not report {pid} within {timeout_s:g} s: whether it "
                                     "can take photos is not known", pid)
        target = src.link.target
        if target is not None and now - asked >= ASK_EVERY_S:
            asked = now
            src.io.send(mavlink.MAVLink_param_request_read_message(target[0], target[1], pid.encode(), -1))
        time.sleep(0.02)
