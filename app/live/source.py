"""What the API and the 3D view talk to: a flight source (built-in simulator or MAVLink link)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Protocol

from app.control.params import Gains
from app.live.snapshot import Snapshot
from app.survey.live_status import MissionPhoto, MissionStatus


class NotSupported(RuntimeError):
    """The operation does not exist for this source (e.g. setting the wind of a real vehicle)."""


class SourceUnavailable(RuntimeError):
    """The source cannot do it right now (e.g. the vehicle did not confirm a parameter in time)."""


@dataclass(frozen=True)
class WindSettings:
    speed_m_s: float
    gust_m_s: float
    from_deg: float
    model: str


class FlightSource(Protocol):
    source: str  # "sim" | "mavlink"

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def snapshot(self) -> Snapshot: ...
    def set_gains(self, changes: Mapping[str, object]) -> Gains: ...  # ParamError on a bad request
    def set_compensation(self, enabled: bool) -> bool: ...  # the state the vehicle confirmed
    def set_wind(self, wind: WindSettings) -> None: ...  # NotSupported unless simulator
    def reset(self) -> None: ...
    def set_paused(self, paused: bool) -> None: ...
    # the live survey (app/survey/live_status.py): MissionBusy while one is active, NotSupported
    # where the source cannot fly one; ``plan`` is an ``app.survey.planner.SurveyPlan``
    def start_mission(self, plan: object, end_action: str = "hold") -> MissionStatus: ...
    def abort_mission(self) -> MissionStatus: ...  # hold where it is
    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]: ...
