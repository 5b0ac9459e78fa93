"""Which optional capabilities a flight source has, resolved once when it is installed.

``Capabilities.of(source)`` checks the source against each capability's Protocol
(``app.live.source``; ``ALL``, what the API's routes need, or another set such as the flight
recorder's ``RECORDER``) and keeps the answer; ``need`` then hands back the source typed as that
Protocol, or raises ``NotSupported`` (409 in the API) with a one-line reason naming what was asked,
what the source is and which source can do it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Generic, Optional, TypeVar

from app.live.source import (AirframeProfile, FlightSource, LoopTiming, Missions, NotSupported, Simulated,
                             SnapshotListeners, TelemetryLog, VehicleActions)

T = TypeVar("T")

SOURCE_WORDS = {"sim": "the built-in simulator", "mavlink": "a MAVLink vehicle",
                "replay": "a replay of a recorded flight (read-only; POST /api/replay/stop goes back to live)"}


@dataclass(frozen=True)
class Capability(Generic[T]):
    name: str  # as listed by GET /api/health
    protocol: type[T]
    who: str  # which source has it, for the refusal


SIMULATED: Capability[Simulated] = Capability("simulated", Simulated,
                                              "only the built-in simulator can (serve --source sim)")
VEHICLE_ACTIONS: Capability[VehicleActions] = Capability("vehicle_actions", VehicleActions,
                                                         "only a MAVLink vehicle can (serve --source mavlink)")
AIRFRAME: Capability[AirframeProfile] = Capability("airframe", AirframeProfile,
                                                   "only a MAVLink vehicle's ground-side wind estimate can")
MISSIONS: Capability[Missions] = Capability("missions", Missions,
                                            "the built-in simulator and a MAVLink vehicle can")
LOOP_TIMING: Capability[LoopTiming] = Capability("loop_timing", LoopTiming,
                                                 "only the built-in simulator's fixed-rate loop has one")
ALL = (SIMULATED, VEHICLE_ACTIONS, AIRFRAME, MISSIONS, LOOP_TIMING)

# what the flight recorder uses of its source (app/recording/service.py resolves these itself: no route
# needs them, so GET /api/health does not list them)
SNAPSHOT_LISTENERS: Capability[SnapshotListeners] = Capability(
    "snapshot_listeners", SnapshotListeners, "only the built-in simulator's loop hands its snapshots over")
TELEMETRY_LOG: Capability[TelemetryLog] = Capability("telemetry_log", TelemetryLog,
                                                     "only a MAVLink link logs its raw telemetry")
RECORDER = (SNAPSHOT_LISTENERS, TELEMETRY_LOG)


def describe(source: str) -> str:
    return SOURCE_WORDS.get(source, f"a {source} source")


def refusal(action: str, source: str, who: str = "") -> NotSupported:
    """``this source cannot <action>: it is <what>; <who can>``."""
    return NotSupported(f"this source cannot {action}: it is {describe(source)}" + (f"; {who}" if who else ""))


@dataclass(frozen=True)
class Capabilities:
    """The capabilities one source has (``names``), resolved by ``of`` once."""

    source: FlightSource
    names: frozenset[str]

    @classmethod
    def of(cls, source: FlightSource, capabilities: tuple[Capability, ...] = ALL) -> "Capabilities":
        """Which of ``capabilities`` (default: those the API's routes need) ``source`` has."""
        return cls(source, frozenset(c.name for c in capabilities if isinstance(source, c.protocol)))

    def has(self, cap: Capability) -> bool:
        return cap.name in self.names

    def get(self, cap: Capability[T]) -> Optional[T]:
        """The source as ``cap``'s Protocol, or None when it lacks it."""
        return self.source if cap.name in self.names else None  # type: ignore[return-value]

    def need(self, cap: Capability[T], action: str) -> T:
        """The source as ``cap``'s Protocol; NotSupported ("this source cannot <action>: ...") when it lacks it."""
        if cap.name not in self.names:
            raise refusal(action, self.source.source, cap.who)
        return self.source  # type: ignore[return-value]
