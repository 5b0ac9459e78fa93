"""``VehicleHost``: what the protocol modules of this package need of the vehicle they run on.

The component modules (``guidance``, ``params``, ``failsafe``, ``telemetry``, ``mission``,
``commands``, ``flavour``, ``inbound``) take the vehicle as an argument and annotate it with this
Protocol, not with the concrete ``vehicle.MavlinkVehicle`` (which imports them): so they depend on
an interface, and the import graph has no cycle (``tests/test_import_graph.py``).
``MavlinkVehicle`` satisfies it structurally (it does not subclass it); ``tests/vehicles/test_mavlink_hosts.py``
checks that the components use exactly the members declared here and that a real vehicle has each
of them, with the declared type or parameters.

What the components only read is a read-only property here, what they also set a plain attribute:
so a type checker accepts the vehicle's own (narrower) types for the read-only ones.

This module imports only leaf modules (none of them imports ``vehicle`` or a component). The parts
of the vehicle that belong to a component module (its mission, the parameter list under way, the
GCS link state) are declared here as small Protocols of what the *other* modules use of them.

Threads: everything here is used on the vehicle's flight thread only (see ``vehicle``).
"""
from __future__ import annotations

from typing import Any, Iterable, Optional, Protocol, runtime_checkable

from sim.sensors import Measurement
from sim.simulator import Simulator

from app.control.firmware import FlightController
from app.control.params import Gains
from app.vehicles import mission_items as mi
from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_common import MavlinkIO
from app.vehicles.mavlink_vehicle.battery import Battery
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.frame import FrameMixer
from app.vehicles.mavlink_vehicle.streams import StreamSchedule

PositionNed = tuple[float, float, float]  # m, NED about home


class GcsLinkState(Protocol):
    """The ground station as the vehicle hears it (``failsafe.GcsLink``)."""

    seen: bool
    """A GCS HEARTBEAT arrived at least once."""
    last_heartbeat_s: float
    """Monotonic time of the last GCS HEARTBEAT, s."""
    lost: bool
    """No GCS HEARTBEAT for ``VehicleConfig.gcs_timeout_s``: the link counts as lost now."""


class ParamListState(Protocol):
    """The answer to PARAM_REQUEST_LIST under way (``params.ParamList``)."""

    def restart(self) -> None:
        """(Re)start sending the whole parameter list."""
        ...


class MissionState(Protocol):
    """The vehicle's mission (``mission.VehicleMission``): what the other modules use of it."""

    @property
    def items(self) -> tuple[mi.MissionItem, ...]:
        """The mission as uploaded (item 0 is home on ArduPilot)."""

    def first(self, v: VehicleHost) -> int:
        """The first item flown (0 on PX4, 1 on ArduPilot)."""
        ...

    def has_mission(self, v: VehicleHost) -> bool:
        """A mission with at least one item to fly is loaded."""
        ...

    def set_current(self, v: VehicleHost, seq: Any) -> tuple[bool, str]:
        """Fly from item ``seq`` on: (done, reason when not)."""
        ...

    def current_message(self, v: VehicleHost) -> Any:
        """MISSION_CURRENT now (the stream's)."""
        ...

    def switch_refusal(self, v: VehicleHost) -> Optional[tuple[int, str]]:
        """(MAV_RESULT, reason) while the mission mode is not available yet after an upload (PX4); else None."""
        ...

    def guide(self, v: VehicleHost, m: Measurement) -> None:
        """The firmware's setpoint for this tick in the mission mode."""
        ...

    def handle(self, v: VehicleHost, msg: Any, src: tuple[int, int]) -> None:
        """One mission-protocol message from ``src`` (system, component)."""
        ...


@runtime_checkable
class VehicleHost(Protocol):
    """The simulated vehicle as its protocol modules see it (``vehicle.MavlinkVehicle`` implements it).

    Properties are what the modules only read; the plain attributes at the top are what they also set.
    """

    # -- set by the component modules ------------------------------------------------------------
    gains: Gains
    """The firmware's gains as the GG_* parameters report them (``params``, after ``fc.set_gains``)."""
    hold: tuple[PositionNed, float]
    """(position NED m, yaw rad) held in POSCTL / LOITER and by the land / return phases."""
    target_alt_m: float
    """Takeoff altitude above home, m (``commands``)."""
    sp_d: float
    """The vertical position setpoint of takeoff / land, m down (``guidance``)."""
    rtl_phase: str
    """``"return"`` or ``"descend"`` (``guidance``)."""
    carrot: Optional[PositionNed]
    """The moving position setpoint of offboard velocity control, m (``guidance``)."""
    offboard_sp: Optional[tuple[Any, ...]]
    """The offboard setpoint (``inbound``, from ``offboard``): ("position", pos m, vel m/s, yaw rad) |
    ("velocity", vel m/s, yaw rad) | ("attitude", (roll, pitch, yaw) rad, thrust fraction 0..1)."""
    offboard_last_s: float
    """Monotonic time of the last offboard setpoint, s (``inbound``)."""
    heartbeat_sent_s: float
    """Monotonic time of the last HEARTBEAT sent, s (``telemetry``)."""

    # -- identity and configuration ----------------------------------------------------------------
    @property
    def sysid(self) -> int:
        """MAVLink system id of the vehicle."""

    @property
    def compid(self) -> int:
        """MAVLink component id of the vehicle."""

    @property
    def config(self) -> VehicleConfig:
        """How the vehicle was started (home, limits, autopilot flavour, stock or gustguard)."""

    # -- the simulation and the firmware -----------------------------------------------------------
    @property
    def sim(self) -> Simulator:
        """The plant (``sim.simulator``); its ``config.sensors`` give the navigation accuracy shown."""

    @property
    def fc(self) -> FlightController:
        """The on-board firmware; the modules set its ``setpoint`` and its gains."""

    @property
    def measurement(self) -> Measurement:
        """This tick's sensor measurement (m, m/s, rad, rad/s; NED)."""

    @property
    def dt_s(self) -> float:
        """Physics tick, s."""

    @property
    def ticks(self) -> int:
        """Physics ticks done since boot."""

    @property
    def t_max_n(self) -> float:
        """Maximum thrust of one motor, N."""

    @property
    def motor_cmd(self) -> tuple[float, ...]:
        """This tick's thrust command of each motor, in the frame's order, N."""

    @property
    def disturbance(self) -> tuple[float, float, float]:
        """The true disturbance (roll, pitch, yaw angular acceleration), rad/s²; zero on the ground."""

    @property
    def battery(self) -> Battery:
        """The battery model (charge 0..1, voltage V, current A, used mAh)."""

    @property
    def mixer(self) -> FrameMixer:
        """The motor layout reported and mixed for."""

    # -- flight state ------------------------------------------------------------------------------
    @property
    def mode(self) -> px4.Px4Mode:
        """The behaviour flown (a ``px4_modes`` constant); change it with ``set_mode``."""

    @property
    def ap_mode(self) -> int:
        """The ArduCopter mode number shown (ardupilot flavour)."""

    @property
    def armed(self) -> bool:
        """Armed (``arm`` / ``disarm``)."""

    @property
    def flying(self) -> bool:
        """Armed and off the ground (the land detector clears it)."""

    @property
    def takeoff_ne(self) -> tuple[float, float]:
        """Where the takeoff started (north, east), m."""

    # -- the parts owned by component modules ------------------------------------------------------
    @property
    def mission(self) -> MissionState:
        """The mission (``mission``)."""

    @property
    def param_list(self) -> ParamListState:
        """The parameter list under way (``params``)."""

    @property
    def gcs(self) -> GcsLinkState:
        """The ground station link (``failsafe``)."""

    @property
    def streams(self) -> StreamSchedule:
        """Telemetry stream rates (SET_MESSAGE_INTERVAL)."""

    # -- link and load statistics (SYS_STATUS) -----------------------------------------------------
    @property
    def io(self) -> MavlinkIO:
        """The connection (its ``rx_bad`` count)."""

    @property
    def rx_dropped(self) -> int:
        """Incoming messages dropped in a flood."""

    @property
    def overruns(self) -> int:
        """Physics ticks skipped (CPU starved)."""

    @property
    def handler_errors(self) -> int:
        """Incoming messages whose handling failed."""

    @property
    def cpu_load(self) -> float:
        """Share of wall time the flight thread was busy, 0..1."""

    # -- clocks ------------------------------------------------------------------------------------
    @property
    def ekf_ready(self) -> bool:
        """Past the pre-arm delay: a position estimate, arming allowed."""

    @property
    def time_boot_ms(self) -> int:
        """Simulated time since boot, ms."""

    @property
    def time_usec(self) -> int:
        """Simulated time since boot, µs."""

    def epoch_unix_us(self) -> int:
        """Unix time of this tick on the vehicle's clock, µs."""
        ...

    # -- actions -----------------------------------------------------------------------------------
    def set_mode(self, mode: px4.Px4Mode, announce: bool = True, ap_mode: Optional[int] = None) -> None:
        """Fly behaviour ``mode``; ``ap_mode``: the ArduCopter mode number to show (derived when None)."""
        ...

    def arm(self) -> tuple[int, Optional[str]]:
        """(MAV_RESULT, reason for a refusal)."""
        ...

    def disarm(self, reason: str, force: bool = False) -> tuple[int, Optional[str]]:
        """(MAV_RESULT, reason for a refusal); in the air only with ``force``."""
        ...

    def start_mission_flight(self) -> None:
        """Armed on the ground in the mission mode: lift off into the mission."""
        ...

    # -- output ------------------------------------------------------------------------------------
    def queue_out(self, msgs: Iterable[Any]) -> None:
        """Send these MAVLink messages (after the COMMAND_ACK while output is held)."""
        ...

    def queue_late(self, msgs: Iterable[Any], delay_s: float) -> None:
        """Send these MAVLink messages ``delay_s`` from now."""
        ...

    def hold_output(self) -> None:
        """Keep what ``queue_out`` is given until ``release_output``."""
        ...

    def release_output(self) -> list:
        """The messages kept since ``hold_output``; output flows again."""
        ...

    def statustext(self, text: str, severity: int, key: Optional[str] = None, force: bool = False) -> None:
        """A STATUSTEXT; repeats of ``key`` at most every 5 s unless ``force``."""
        ...

    def log(self, text: str) -> None:
        """A line in the vehicle's log (stderr of ``gustguard vehicle``)."""
        ...
