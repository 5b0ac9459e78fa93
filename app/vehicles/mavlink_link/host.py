"""``SourceHost``: what the link's component modules need of the MAVLink source they serve.

``actions`` (vehicle actions), ``mission`` and its bases ``mission_progress`` and ``mission_transfer``
(the live survey), ``camera`` (the camera check) and ``snapshot`` (the dashboard's Snapshot) take
the source as an argument and annotate it with this Protocol, not with the concrete
``source.MavlinkSource`` (which imports them): they depend on an interface, and the import graph
has no cycle (``tests/test_import_graph.py``). ``MavlinkSource`` satisfies it structurally (it does not
subclass it); ``tests/vehicles/test_mavlink_hosts.py`` checks that the components use exactly the members
declared here and that a real source has each of them, with the declared type or parameters.

This module imports only leaf modules (none of them imports ``source`` or a component). The source's
mission client belongs to the component ``mission``: it is declared here as a small Protocol of what
``snapshot`` uses of it.

Threads: the attributes are written by the source's I/O thread (``snapshot`` and the mission's
following, ``mission_progress``, run there); ``actions`` and ``mission``'s start/abort run on a
caller's thread and only read them or call the thread-safe methods (``command_long``, ``alert_mark``,
``alerts_since``, ``io.send``).
"""
from __future__ import annotations

import collections
from typing import Any, Callable, Optional, Protocol, Sequence, runtime_checkable

from app.live.snapshot import Snapshot
from app.survey.live_status import MissionStatus
from app.vehicles import frames
from app.vehicles.mavlink_common import MavlinkIO
from app.vehicles.mavlink_link.ground_estimator import GroundEstimator
from app.vehicles.mavlink_link.ground_wind import GroundWindEstimator
from app.vehicles.mavlink_link.link_state import LinkState, PacketStats
from app.vehicles.mavlink_link.params import VehicleParams


class MissionStatusPart(Protocol):
    """The source's live mission (``mission.MissionClient``): what ``snapshot`` uses of it."""

    def status(self, position_ned: Optional[Sequence[float]] = None) -> Optional[MissionStatus]:
        """The mission's status now at the vehicle's position (NED, m); None before any mission."""
        ...


@runtime_checkable
class SourceHost(Protocol):
    """A dashboard source on a MAVLink link as its components see it (``source.MavlinkSource`` implements it).

    Properties are what the components only read; the plain attribute at the top is what they also set.
    Times called ``*_time`` / ``*_at`` are monotonic seconds (``time.monotonic()``).
    """

    # -- set by the component modules ------------------------------------------------------------
    home_latlon: Optional[tuple[float, float, float]]
    """Home (latitude deg, longitude deg, altitude AMSL m); ``snapshot`` sets it from the first
    GLOBAL_POSITION_INT when the vehicle has not sent HOME_POSITION."""

    # -- identity ----------------------------------------------------------------------------------
    @property
    def source(self) -> str:
        """The Snapshot's ``source`` (``"mavlink"``)."""

    @property
    def connection(self) -> str:
        """The pymavlink connection string (for messages)."""

    # -- the link ----------------------------------------------------------------------------------
    @property
    def io(self) -> MavlinkIO:
        """The connection: ``send`` (thread-safe) and its ``rx_bad`` count."""

    @property
    def link(self) -> LinkState:
        """Which vehicle is followed, its last HEARTBEAT, lost / reconnecting / connected."""

    @property
    def packets(self) -> PacketStats:
        """Packets received and lost, message rates."""

    # -- the vehicle's latest telemetry ------------------------------------------------------------
    @property
    def msg(self) -> dict[str, Any]:
        """The latest message of each type from the followed vehicle."""

    @property
    def msg_time(self) -> dict[str, float]:
        """When each of those arrived, monotonic s."""

    @property
    def last_boot_ms(self) -> Optional[int]:
        """The vehicle's time since boot in its latest ATTITUDE, ms; None before any."""

    @property
    def link_kind(self) -> str:
        """``radio`` or ``network``: which telemetry budget applies (``link_budget``)."""

    @property
    def requested_intervals_us(self) -> dict[int, int]:
        """The telemetry intervals asked of the vehicle (µs by message id)."""

    @property
    def radio_status(self) -> Optional[Any]:
        """The latest RADIO_STATUS of the link's telemetry radio, None without one."""

    @property
    def radio_status_time(self) -> float:
        """When it came, monotonic s."""

    @property
    def camera_values(self) -> dict[str, float]:
        """The camera parameters the vehicle reported (CAM1_TYPE / TRIG_MODE)."""

    @property
    def params(self) -> VehicleParams:
        """The vehicle's GG_* parameters as confirmed."""

    @property
    def gustguard_onboard(self) -> Optional[bool]:
        """gustguard runs on board (GG_* parameters answered); False: a stock autopilot; None: not known yet."""

    @property
    def frame(self) -> Optional[frames.Frame]:
        """The vehicle's motor layout, None until known."""

    @property
    def dhat(self) -> Optional[tuple[float, float, float]]:
        """The on-board disturbance estimate (DEBUG_VECT GG_DHAT: roll, pitch, yaw), rad/s²."""

    @property
    def dhat_time(self) -> float:
        """When ``dhat`` arrived, monotonic s."""

    @property
    def dtrue(self) -> Optional[tuple[float, float, float]]:
        """The simulated vehicle's true disturbance (DEBUG_VECT GG_DTRUE), rad/s²."""

    @property
    def dtrue_time(self) -> float:
        """When ``dtrue`` arrived, monotonic s."""

    @property
    def epoch_unix_s(self) -> Optional[float]:
        """Unix time of the vehicle's boot (from SYSTEM_TIME), s."""

    @property
    def home_from_vehicle(self) -> bool:
        """``home_latlon`` is the vehicle's HOME_POSITION (not the first fix)."""

    # -- the ground-side estimates (stock vehicles) ------------------------------------------------
    @property
    def ground_estimator(self) -> GroundEstimator:
        """The ground-side DHGO on the telemetry stream."""

    @property
    def ground_wind(self) -> GroundWindEstimator:
        """The ground-side wind estimate from the telemetry."""

    @property
    def ground_wind_time(self) -> float:
        """When the last velocity sample went into ``ground_wind``, monotonic s."""

    # -- the parts owned by component modules ------------------------------------------------------
    @property
    def mission(self) -> MissionStatusPart:
        """The live mission (``mission``)."""

    # -- alerts ------------------------------------------------------------------------------------
    @property
    def alerts(self) -> collections.deque[str]:
        """The latest alerts shown on the dashboard (oldest first)."""

    def alert(self, text: str) -> None:
        """Raise an alert on the dashboard."""
        ...

    def alert_mark(self) -> int:
        """A mark for ``alerts_since``."""
        ...

    def alerts_since(self, mark: int) -> list[str]:
        """The alerts raised after ``alert_mark()`` returned ``mark``."""
        ...

    # -- state and requests ------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        """Between ``start()`` and ``stop()``: the I/O thread runs."""

    @property
    def autopilot_kind(self) -> Optional[str]:
        """``px4`` / ``ardupilot`` from the followed vehicle's HEARTBEAT, None for another or none."""

    def snapshot(self) -> Snapshot:
        """The last published Snapshot (never blocks)."""
        ...

    def altitude_m(self) -> Optional[float]:
        """Height above home from the latest position telemetry, m; None without any."""
        ...

    def home_altitude_amsl_m(self) -> Optional[float]:
        """Home altitude above mean sea level, m; None while not known."""
        ...

    def command_long(self, command: int, params: Sequence[float] = ..., timeout_s: Optional[float] = ...,
                     shows: Optional[Callable[[], bool]] = ...) -> Optional[int]:
        """Send COMMAND_LONG by the command protocol and return the MAV_RESULT of its COMMAND_ACK; None when
        no ACK came but ``shows()`` says the vehicle is doing it (blocks up to ``timeout_s``)."""
        ...
