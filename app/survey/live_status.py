"""What a live survey mission looks like to the API, the page and the recorder.

One vocabulary for both sources: the built-in simulator flying the plan in its live loop, and a
MAVLink vehicle flying it as an uploaded mission.  A source that can fly a survey implements
``start_mission`` / ``abort_mission`` / ``mission_photos`` (``app.live.source.FlightSource``) and puts a
``MissionStatus`` in its snapshot's ``mission``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

MISSION_STATES = ("idle", "uploading", "flying", "done", "aborted")
END_ACTIONS = ("hold", "return")  # at the end of the last line: hold there, or fly back to the start


class MissionBusy(RuntimeError):
    """A mission is already being uploaded or flown (HTTP 409)."""


@dataclass(frozen=True)
class MissionStatus:
    """Progress of the live survey.  ``line`` is 1-based (0 before the first line starts);
    ``progress`` 0…1 of the planned path length; ``eta_s`` the time left on the plan (None when
    not flying)."""

    state: str = "idle"
    line: int = 0
    lines: int = 0
    photos_taken: int = 0
    photos_planned: int = 0
    eta_s: Optional[float] = None
    progress: float = 0.0
    distance_flown_m: float = 0.0
    end_action: str = "hold"

    def __post_init__(self) -> None:
        if self.state not in MISSION_STATES:
            raise ValueError(f"mission state must be one of {MISSION_STATES}, got {self.state!r}")
        if self.end_action not in END_ACTIONS:
            raise ValueError(f"end action must be one of {END_ACTIONS}, got {self.end_action!r}")
        if not (0.0 <= self.progress <= 1.0) or not math.isfinite(self.progress):
            raise ValueError(f"progress must be within 0…1, got {self.progress!r}")

    @property
    def active(self) -> bool:
        return self.state in ("uploading", "flying")

    def to_api(self) -> dict:
        return {"state": self.state, "line": self.line, "lines": self.lines, "photos_taken": self.photos_taken,
                "photos_planned": self.photos_planned, "eta_s": self.eta_s, "progress": self.progress,
                "distance_flown_m": self.distance_flown_m, "end_action": self.end_action}


@dataclass(frozen=True)
class MissionPhoto:
    """One photo the live mission took: where and how the camera was when it fired.
    ``rotation_deg`` is the camera's rotation during the exposure where known (simulator), None
    where the source cannot tell (a stock vehicle's CAMERA_FEEDBACK)."""

    index: int
    line: int  # 1-based
    t_s: float
    position_ned_m: tuple[float, float, float]
    attitude_rad: tuple[float, float, float]  # roll, pitch, yaw
    tilt_deg: float
    rotation_deg: Optional[float]
    compensation: bool  # attitude compensation on when it fired

    def to_api(self) -> dict:
        p = self.position_ned_m
        return {"index": self.index, "line": self.line, "t": self.t_s, "ned": [p[0], p[1], p[2]],
                "attitude_deg": [math.degrees(a) for a in self.attitude_rad], "tilt_deg": self.tilt_deg,
                "rotation_deg": self.rotation_deg, "compensation": self.compensation}
