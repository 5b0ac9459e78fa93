"""What the API and the 3D view talk to: a flight source (built-in simulator, MAVLink link or replay),
and the Protocols of what a source can do beyond that.

``FlightSource`` is what every source does. A command (``set_gains``, ``set_compensation``, ``reset``,
``set_paused``, and the capabilities' commands) returns once the snapshot carrying its effect is
published: ``snapshot()`` right after it shows the change. A source refuses a command it has but
cannot carry out now or ever with ``NotSupported`` (409) or ``SourceUnavailable`` (503), saying why.

The other Protocols are optional capabilities. Which of them a source has is resolved once, when
the source is installed (``app.live.capabilities.Capabilities.of``), by checking it against each
``runtime_checkable`` Protocol here; the API asks for one through a FastAPI dependency that answers
409 with the reason when the source lacks it (``app/api/capabilities.py``). The flight recorder
resolves the two it uses (``SnapshotListeners``, ``TelemetryLog``) for itself (app/recording/service.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from os import PathLike
from typing import TYPE_CHECKING, Any, Callable, Mapping, Optional, Protocol, Sequence, runtime_checkable

from app.control.params import Gains
from app.live.snapshot import Snapshot
from app.survey.live_status import MissionPhoto, MissionStatus

if TYPE_CHECKING:
    from sim.plant_mismatch import PlantMismatch

    from app.control.nominal import NominalModel
    from app.live.baseline import Baseline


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
    """Every source: its kind, start/stop, the latest snapshot, and the commands every source answers."""

    source: str  # "sim" | "mavlink" | "replay"

    def start(self) -> None: ...
    def stop(self) -> None: ...
    def snapshot(self) -> Snapshot: ...
    def set_gains(self, changes: Mapping[str, object]) -> Gains: ...  # ParamError on a bad request
    def set_compensation(self, enabled: bool) -> bool: ...  # the state the vehicle confirmed
    def reset(self) -> None: ...  # simulator: back to the hold point; replay: its start; vehicle: NotSupported
    def set_paused(self, paused: bool) -> None: ...  # NotSupported for a vehicle


# -- capabilities ---------------------------------------------------------------------------------------
class SimulatorSettings(Protocol):
    """The built-in simulator's fixed settings the API reads (``app.live.flight.LoopConfig``)."""

    plant: PlantMismatch  # the airframe as flown (--plant-*)
    rate_hz: float
    observer: str


@runtime_checkable
class Simulated(Protocol):
    """The built-in simulator: its wind, pace, sensor faults (drills), airframe, PID baseline and survey track."""

    config: SimulatorSettings
    speedup: float  # simulated seconds per real second
    baseline: Baseline  # what the compensation switch flies when off (app/live/baseline.py)
    live_mission: Any  # the LiveMission flown last (app/survey/live_mission.py; its track and photos), or None
    ready: bool  # the flight code is warm and the loop flies
    ready_hooks: list[Callable[[], None]]  # run in the loop thread once it is ready

    def set_wind(self, wind: WindSettings) -> None: ...  # ValueError on bad values
    def set_speedup(self, speedup: float) -> float: ...  # ValueError outside app.live.speedup.SPEEDUP
    def inject_sensor_fault(self, field: str, value: float, duration_s: float = 0.05) -> None: ...
    # a survey's terrain and check points built elsewhere (app/survey/mission_ground.py): start_mission uses them
    def use_mission_ground(self, config: object, plan: object, terrain: object, checks: object) -> None: ...
    # the simulated survey (with Missions): flown from its SurveyConfig (shutter lag, seed, pixel noise, check
    # points); its per-line summary and quality report (None until done), its time flown and planned
    def start_mission(self, plan: object, end_action: str = "hold", config: object = None,
                      without_photos: bool = False) -> MissionStatus: ...
    def mission_detail(self) -> dict: ...


class ActionOutcome(Protocol):
    """What a vehicle action answers (``app.vehicles.mavlink_link.actions.ActionResult``)."""

    confirmed: bool
    note: str
    acknowledged: bool


@runtime_checkable
class VehicleActions(Protocol):
    """A real (MAVLink) vehicle's actions. Each returns an ActionOutcome, or raises
    ``actions.Refused`` with the reason (409), ValueError for a bad request (422, nothing sent),
    SourceUnavailable when the link is down (503)."""

    @property
    def autopilot_kind(self) -> Optional[str]: ...  # "px4" | "ardupilot" | None
    def snapshot(self) -> Snapshot: ...
    def arm(self, force: bool = False) -> ActionOutcome: ...
    def disarm(self, force: bool = False) -> ActionOutcome: ...
    def set_mode(self, name: str) -> ActionOutcome: ...
    def takeoff(self, altitude_m: float) -> ActionOutcome: ...
    def land(self) -> ActionOutcome: ...
    def return_to_launch(self) -> ActionOutcome: ...


class Calibration(Protocol):
    def to_api(self) -> dict: ...


class GroundWind(Protocol):
    @property
    def calibration(self) -> Calibration: ...  # the drag identification the ground-side estimate uses


@runtime_checkable
class AirframeProfile(Protocol):
    """A source with a ground-side wind estimate that can be given the flown airframe's mass and drag."""

    ground_wind: GroundWind

    def set_airframe(self, model: Optional[NominalModel]) -> None: ...  # None: identify the drag in flight


@runtime_checkable
class Missions(Protocol):
    """The live survey (app/survey/live_status.py): MissionBusy while one is active; ``plan`` is an
    ``app.survey.planner.SurveyPlan``, ``without_photos`` the operator's confirmation of a survey without a
    camera (the simulator, which always has one, ignores it). The simulator also takes the plan's
    SurveyConfig and reports a per-line summary (``Simulated``); a vehicle flies the mission on board."""

    def start_mission(self, plan: object, end_action: str = "hold", without_photos: bool = False) -> MissionStatus: ...
    def abort_mission(self) -> MissionStatus: ...  # hold where it is
    def mission_status(self) -> MissionStatus: ...  # now, not the last snapshot's
    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]: ...


@runtime_checkable
class LoopTiming(Protocol):
    """A source with its own fixed-rate loop: ticks flown, ticks slipped, each recent tick's lateness."""

    ticks: int
    overruns: int
    lateness_s: Sequence[float]  # the loop thread appends to it: copy before use
    scheduling: Sequence[str]  # how a flight process of its own scheduled the loop (empty in the server's)
    process_id: Optional[int]  # the process the loop flies in (the server's own, or its flight process)


@runtime_checkable
class SnapshotListeners(Protocol):
    """A source that hands every snapshot it publishes to its listeners, from its own thread (the
    simulator's loop); the flight recorder listens instead of polling."""

    def add_listener(self, callback: Callable[[Snapshot], None]) -> None: ...  # must return quickly


@runtime_checkable
class TelemetryLog(Protocol):
    """A source that can log its raw link traffic (a MAVLink link's .tlog); the flight recorder writes
    it beside its session."""

    def set_tlog(self, path: Optional[str | PathLike]) -> None: ...  # None: stop logging
