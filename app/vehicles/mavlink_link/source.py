"""``MavlinkSource``: the dashboard's FlightSource on a MAVLink link (see the package doc).

One I/O thread (``MavlinkIO``) owns the connection: it parses telemetry, keeps the link
state and publishes an immutable ``Snapshot`` after every batch of messages. Callers only
read that snapshot (never blocking) or queue requests. ``set_gains``/``set_compensation``
send PARAM_SET and return only what the vehicle *confirmed* with PARAM_VALUE.

This module holds the source's state and what callers call; the I/O thread's two jobs are its
parts: the incoming messages (``inbound.SourceInbound``, a handler per message id) and the
periodic housekeeping (``upkeep.SourceUpkeep``: heartbeat, sync, telemetry requests).
"""
from __future__ import annotations

import collections
import threading
import time
from types import MappingProxyType
from typing import Callable, Mapping, Optional

from app.control.gain_change import WallClockGainPacer
from app.control.nominal import NominalModel
from app.control.params import DEFAULT_OBSERVER, SPEC_BY_NAME, Gains, ParamError, updated_gains
from app.live.snapshot import Snapshot
from app.live.source import NotSupported, SourceUnavailable, WindSettings
from app.survey.live_status import MissionPhoto, MissionStatus
from app.vehicles import frames, modes
from app.vehicles.mavlink_common import MavlinkIO, mavlink
from app.vehicles.mavlink_signing import SigningPolicy
from app.vehicles.mavlink_link import actions
from app.vehicles.mavlink_link.camera import CameraCheck, camera_check
from app.vehicles.mavlink_link.ground_estimator import GROUND_OBSERVER_GAINS, GroundEstimator
from app.vehicles.mavlink_link.ground_wind import GroundWindEstimator
from app.vehicles.mavlink_link.inbound import SourceInbound
from app.vehicles.mavlink_link.link_state import LinkState, PacketStats
from app.vehicles.mavlink_link.mission import MissionClient
from app.vehicles.mavlink_link.params import PARAM_TIMEOUT_S, NotConfirmed, VehicleParams, f32
from app.vehicles.mavlink_link.replies import Replies
from app.vehicles.mavlink_link.snapshot import make_snapshot
from app.vehicles.mavlink_link.telemetry import StatusTextAssembler
from app.vehicles.mavlink_link.upkeep import SourceUpkeep

LOST_AFTER_S = 3.0
COMMAND_ACK_TIMEOUT_S = 3.0  # per try (QGroundControl's _mavCommandAckTimeoutMSecs)
COMMAND_TRIES = 3  # QGroundControl's _mavCommandMaxRetryCount


def _command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return f"{entry.name} ({command})" if entry is not None else f"command {command}"


class MavlinkSource(SourceInbound, SourceUpkeep):
    """FlightSource over a pymavlink connection (default ``udpin:127.0.0.1:14550``)."""

    source = "mavlink"

    def __init__(self, connection: str = "udpin:127.0.0.1:14550", *, lost_after_s: float = LOST_AFTER_S,
                 param_timeout_s: float = PARAM_TIMEOUT_S, observer: str = DEFAULT_OBSERVER, request_rates: bool = True,
                 system_id: int = 255, component_id: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
                 airframe: Optional[NominalModel] = None, signing_key: Optional[bytes] = None,
                 signing_setup: bool = False, link_kind: str = "auto") -> None:
        self.connection = connection
        self.lost_after_s = float(lost_after_s)
        self.param_timeout_s = float(param_timeout_s)
        self.request_rates = request_rates
        # MAVLink 2 signing (mavlink_signing): every message sent signed; the vehicle's unsigned ones taken only
        # until it has signed once; ``signing_setup``: give the vehicle the key (SETUP_SIGNING) on connect
        self.signing_key = signing_key
        self.signing_setup = signing_setup and signing_key is not None
        if link_kind not in ("auto", "network", "radio"):
            raise ValueError(f"link_kind must be auto, network or radio, got {link_kind!r}")
        self.link_kind_setting = link_kind
        self.radio_status = None  # the latest RADIO_STATUS (a telemetry radio's) and when it came
        self.radio_status_time = -1e9
        self.requested_intervals_us: dict[int, int] = {}
        self._requested_for: Optional[tuple[str, bool]] = None
        self._rate_requests_left, self._rate_request_at = 0, 0.0
        self.io = MavlinkIO(connection, system_id, component_id, on_messages=self._on_messages, on_tick=self._on_tick,
                            on_status=self._on_io_status, name="gustguard-mavlink-io", udp_timeout_s=5.0,
                            signing_key=signing_key, allow_unsigned=SigningPolicy(ground=True) if signing_key else None)
        self._cond = threading.Condition()
        self._gain_pacer = WallClockGainPacer(self._send_gains)  # how often gain changes reach the vehicle
        self._published = threading.Condition()  # notified at every snapshot published (``_publish_count``)
        self._publish_count = 0
        self._acks = Replies(self._cond)  # COMMAND_ACK by command
        self.ground_estimator = GroundEstimator(observer=observer)
        # a stock vehicle's wind, ground-side: with an airframe profile (mass, drag) its speed holds at once,
        # else the drag is identified in flight (drag_calibration)
        self.ground_wind = GroundWindEstimator(airframe or self.ground_estimator.model, profile=airframe is not None)
        self.alerts: collections.deque[str] = collections.deque(maxlen=20)
        self._alert_count = 0  # alerts ever raised (``alert_mark`` / ``alerts_since``)
        self._started = False
        self._pending_ground_gains: Optional[Gains] = None  # set by set_gains() on a stock vehicle
        self.mission = MissionClient(self)  # the live survey (mavlink_link/mission.py)
        self._init_state()
        self._snapshot = make_snapshot(self, time.monotonic())

    # -- state (written by the I/O thread only, except where locked) ----------------------------
    def _init_state(self) -> None:
        self.link = LinkState()
        self.params = VehicleParams(self._cond)
        self.gustguard_onboard: Optional[bool] = None
        self._param_reads_sent = 0.0
        self._last_gcs_hb = 0.0
        self._last_snapshot = 0.0
        self.packets = PacketStats()
        self.msg: dict[str, object] = {}  # latest message of each type from the vehicle
        self.msg_time: dict[str, float] = {}
        self.dhat = None
        self.dhat_time = -1e9
        self.dtrue = None
        self.dtrue_time = -1e9
        self.ground_wind_time = -1e9  # monotonic s of the last sample into ground_wind
        self.epoch_unix_s: Optional[float] = None
        self.last_boot_ms: Optional[int] = None
        self.home_latlon: Optional[tuple[float, float, float]] = None
        self.home_from_vehicle = False  # home_latlon is the vehicle's HOME_POSITION (not the first fix)
        self._home_requested = 0.0
        self._statustexts = StatusTextAssembler()
        self.frame_values: dict[str, float] = {}  # the frame parameters the vehicle reported
        self.camera_values: dict[str, float] = {}  # its camera parameters (``camera``)
        self.frame: Optional[frames.Frame] = None  # None until known (then geometry or UnknownFrame)
        self._frame_reads_sent = 0.0

    # -- FlightSource ---------------------------------------------------------------------------
    def set_tlog(self, path) -> None:
        """Log the link as a MAVLink .tlog at ``path`` (None stops): the flight recorder calls
        this with ``<session>/mavlink.tlog`` when a session starts on a MAVLink link
        (``TelemetryLog``, app/live/source.py)."""
        self.io.set_tlog(None if path is None else str(path))

    def start(self) -> None:
        if not self._started:
            self._started = True
            self.io.start()

    def stop(self) -> None:
        if self._started:
            self._started = False
            self.io.close()
        with self._cond:
            self._cond.notify_all()

    def snapshot(self) -> Snapshot:
        return self._snapshot

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        """Apply gain changes on the vehicle; the gains it confirmed (ParamError if it refused one).
        Paced as the simulator's are (gain_change.WallClockGainPacer): at most one change per
        GAIN_CHANGE_INTERVAL_S reaches the vehicle, what arrives meanwhile waits, merged."""
        if self.gustguard_onboard is False:
            return self._set_ground_gains(changes)
        updated_gains(self.params.confirmed_gains(fill_defaults=True), changes)  # ParamError before it waits
        return self._gain_pacer.set(changes)

    def _send_gains(self, changes: Mapping[str, object]) -> Gains:
        """PARAM_SETs for ``changes``, confirmed by the vehicle (set_gains paces the calls)."""
        current = self.params.confirmed_gains(fill_defaults=True)
        new = updated_gains(current, changes)  # ParamError before anything is sent
        if self.link.state == "lost" or self.link.target is None:
            raise SourceUnavailable(f"vehicle not connected ({self.connection}): link {self.link.state}")
        if self.gustguard_onboard is None:
            raise SourceUnavailable("vehicle still synchronising: its parameters are not known yet")
        wanted = {SPEC_BY_NAME[name].mavlink_id: f32(new[name]) for name in changes}
        try:
            confirmed = self.params.set_and_wait(wanted, self.param_timeout_s, self._send_param_sets,
                                                 keep_trying=lambda: self._started)
        except NotConfirmed as exc:
            raise SourceUnavailable(f"vehicle did not confirm {', '.join(exc.missing)} within "
                                    f"{self.param_timeout_s:g} s (link {self.link.state})") from None
        refused = [f"{pid}: vehicle kept {confirmed[pid]:g} (asked {wanted[pid]:g})" + self._reason_for(pid)
                   for pid in wanted if f32(confirmed[pid]) != wanted[pid]]
        self._wait_next_snapshot()  # the answer, and snapshot() after it, show what the vehicle confirmed
        if refused:
            raise ParamError(refused)
        return self.params.confirmed_gains(fill_defaults=False)

    def _wait_next_snapshot(self, timeout_s: float = 0.5) -> None:
        """Until the I/O thread publishes its next snapshot (made after everything it has handled so far)."""
        with self._published:
            seen = self._publish_count
            self._published.wait_for(lambda: self._publish_count > seen or not self._started, timeout_s)

    def set_compensation(self, enabled: bool) -> bool:
        if self.gustguard_onboard is False:
            raise NotSupported("the vehicle does not run gustguard on board (no GG_COMP_EN): nothing to switch")
        gains = self.set_gains({"comp_en": 1.0 if enabled else 0.0})
        return bool(gains.get("comp_en", 0.0))

    def set_wind(self, wind: WindSettings) -> None:
        raise NotSupported("the wind of a real MAVLink vehicle cannot be set")

    def reset(self) -> None:
        """Refused: a real vehicle cannot be put back to a start point from the dashboard."""
        raise NotSupported("a MAVLink vehicle cannot be reset from the dashboard: land it (or RTL) and disarm; "
                           "the ground-side estimate restarts by itself on every arming")

    def set_paused(self, paused: bool) -> None:
        raise NotSupported("a MAVLink vehicle cannot be paused")

    # the live survey as a MAVLink mission (mavlink_link/mission.py)
    def start_mission(self, plan, end_action: str = "hold", without_photos: bool = False) -> MissionStatus:
        """Upload ``plan`` as a mission, read it back, arm and fly it in the mission mode (blocks until it
        flies, a few seconds); MissionBusy while one is active, NotSupported / SourceUnavailable when the
        vehicle cannot or will not; camera.CameraNotConfirmed when it has no camera (or did not say) and
        ``without_photos`` is not set."""
        return self.mission.start(plan, end_action, without_photos)

    def abort_mission(self) -> MissionStatus:
        """The vehicle's position hold; the mission ``aborted``."""
        return self.mission.abort()

    def mission_status(self) -> MissionStatus:
        """The mission now (not the last published snapshot's): what a route answers right after a start."""
        return self.mission.status(self._snapshot.position_ned_m) or MissionStatus()

    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]:
        return self.mission.photos_since(since_index)

    def set_airframe(self, model: Optional[NominalModel]) -> None:
        """The airframe's profile (mass, drag) for the ground-side wind estimate; None: identify it in flight."""
        if model is None:
            self.ground_wind.set_model(self.ground_estimator.model, profile=False)
        else:
            self.ground_wind.set_model(model, profile=True)

    def camera_state(self) -> CameraCheck:
        """Can the vehicle take photos (its CAM1_TYPE / TRIG_MODE, asked now; blocks up to a few s)?"""
        return camera_check(self)

    # -- extras for ground stations and tests -----------------------------------------------------
    def wait_connected(self, timeout_s: float = 10.0) -> bool:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if self.link.state == "connected":
                return True
            time.sleep(0.02)
        return self.link.state == "connected"

    def command_long(self, command: int, params=(0, 0, 0, 0, 0, 0, 0), timeout_s: Optional[float] = None,
                     shows: Optional[Callable[[], bool]] = None) -> Optional[int]:
        """COMMAND_LONG by MAVLink's command protocol: sent, and again with the confirmation field
        incremented after each COMMAND_ACK_TIMEOUT_S without its COMMAND_ACK, COMMAND_TRIES times in all
        (QGroundControl's figures; ``timeout_s`` caps the whole). Returns the MAV_RESULT of the ACK; None
        when no ACK came but ``shows()`` says the vehicle is doing it (checked before every resend: a
        command already being carried out is not sent again); else actions.NotAcknowledged."""
        if self.link.target is None or self.link.state == "lost":
            raise SourceUnavailable(f"vehicle not connected ({self.connection})")
        p = list(params) + [0.0] * (7 - len(params))
        w = self._acks.expect(command)
        total_s = COMMAND_ACK_TIMEOUT_S * COMMAND_TRIES if timeout_s is None else float(timeout_s)
        try:
            t_end = time.monotonic() + total_s
            for confirmation in range(COMMAND_TRIES):
                sys_, comp = self.link.target
                self.io.send(mavlink.MAVLink_command_long_message(sys_, comp, command, confirmation, *p))
                left = max(0.0, t_end - time.monotonic())
                if self._acks.wait([w], min(COMMAND_ACK_TIMEOUT_S, left)):
                    return int(w.value)
                if shows is not None and shows():
                    return None
                if time.monotonic() >= t_end or not self._started:
                    break
            raise actions.NotAcknowledged(
                f"no COMMAND_ACK for {_command_name(command)} after {confirmation + 1} tries in "
                f"{min(total_s, COMMAND_ACK_TIMEOUT_S * (confirmation + 1)):g} s, and the telemetry does not "
                f"show it done (link {self.link.state})")
        finally:
            self._acks.forget(command, w)

    # vehicle actions (``actions``): each raises actions.Refused with the reason, or returns an ActionResult
    def arm(self, force: bool = False) -> actions.ActionResult:
        return actions.arm(self, True, force)

    def disarm(self, force: bool = False) -> actions.ActionResult:
        return actions.arm(self, False, force)

    def takeoff(self, altitude_m: float = actions.TAKEOFF_DEFAULT_M) -> actions.ActionResult:
        return actions.takeoff(self, altitude_m)

    def land(self) -> actions.ActionResult:
        return actions.land(self)

    def return_to_launch(self) -> actions.ActionResult:
        return actions.return_to_launch(self)

    def set_mode(self, name: str) -> actions.ActionResult:
        return actions.set_mode(self, name)

    @property
    def autopilot_kind(self) -> Optional[str]:
        """``px4`` / ``ardupilot`` (from the followed vehicle's HEARTBEAT), None for another or none."""
        hb = self.link.heartbeat
        return None if hb is None else modes.flavour(hb.autopilot)

    def mode_names(self) -> list[str]:
        return modes.mode_names(self.autopilot_kind)

    def altitude_m(self) -> Optional[float]:
        """Height above home (m) from the latest position telemetry, None without any."""
        lp = self.msg.get("LOCAL_POSITION_NED")
        if lp is not None:
            return -lp.z
        gp = self.msg.get("GLOBAL_POSITION_INT")
        return None if gp is None else gp.relative_alt * 1e-3

    def home_altitude_amsl_m(self) -> Optional[float]:
        """Home altitude AMSL (m): the vehicle's own, as its GLOBAL_POSITION_INT implies (alt − relative_alt),
        else HOME_POSITION's."""
        gp = self.msg.get("GLOBAL_POSITION_INT")
        if gp is not None:
            return (gp.alt - gp.relative_alt) * 1e-3
        return self.home_latlon[2] if self.home_latlon is not None and self.home_from_vehicle else None

    @property
    def started(self) -> bool:
        """Between start() and stop(): the I/O thread runs."""
        return self._started

    def alert(self, text: str) -> None:
        """Raise an alert on the dashboard (what the link's components report: the live mission's)."""
        self._alert(text)

    def alert_mark(self) -> int:
        return self._alert_count

    def alerts_since(self, mark: int) -> list[str]:
        """The alerts raised after ``alert_mark()`` returned ``mark`` (as far as the last 20 go back)."""
        n = self._alert_count - mark
        return list(self.alerts)[-n:] if n > 0 else []

    # -- parameters -----------------------------------------------------------------------------------
    def _set_ground_gains(self, changes: Mapping[str, object]) -> Gains:
        new = updated_gains(self.ground_estimator.gains, changes)  # ParamError (422) before anything else
        other = [name for name in changes if name not in GROUND_OBSERVER_GAINS]
        if other:
            raise NotSupported(f"the vehicle does not run gustguard on board: {', '.join(other)} cannot be set; "
                               f"only the ground-side observer's {', '.join(GROUND_OBSERVER_GAINS)}")
        self._pending_ground_gains = new
        t_end = time.monotonic() + 1.0  # applied by the I/O thread between samples
        while self._pending_ground_gains is not None and self._started and time.monotonic() < t_end:
            time.sleep(0.005)
        if self._pending_ground_gains is not None:  # I/O thread not running: apply here
            self.ground_estimator.set_gains(self._pending_ground_gains)
            self._pending_ground_gains = None
        return MappingProxyType({k: self.ground_estimator.gains[k] for k in GROUND_OBSERVER_GAINS})

    def _send_param_sets(self, values: dict[str, float]) -> None:
        sys_, comp = self.link.target or (1, 1)
        for pid, value in values.items():
            self.io.send(mavlink.MAVLink_param_set_message(sys_, comp, pid.encode(), value,
                                                          mavlink.MAV_PARAM_TYPE_REAL32))

    def _reason_for(self, pid: str) -> str:
        for text in reversed(self.alerts):
            if pid in text:
                return f" — {text}"
        return ""

    # -- the I/O thread ------------------------------------------------------------------------------
    def _on_io_status(self, text: str) -> None:
        self._alert(text)

    def _alert(self, text: str) -> None:
        self.alerts.append(text)
        self._alert_count += 1

    # -- snapshot ----------------------------------------------------------------------------------
    def _publish(self, now: float) -> None:
        try:
            self._snapshot = make_snapshot(self, now)
        except Exception as exc:  # never let a bad field stop publishing
            self._alert(f"snapshot error: {exc!r}")
        self._last_snapshot = now
        with self._published:
            self._publish_count += 1
            self._published.notify_all()
