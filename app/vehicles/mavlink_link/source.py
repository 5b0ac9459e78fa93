"""``MavlinkSource``: the dashboard's FlightSource on a MAVLink link (see the package doc).

One I/O thread (``MavlinkIO``) owns the connection: it parses telemetry, keeps the link
state and publishes an immutable ``Snapshot`` after every batch of messages. Callers only
read that snapshot (never blocking) or queue requests. ``set_gains``/``set_compensation``
send PARAM_SET and return only what the vehicle *confirmed* with PARAM_VALUE.
"""
from __future__ import annotations

import collections
import math
import struct
import threading
import time
from types import MappingProxyType
from typing import Callable, Mapping, Optional

from app.control.nominal import NominalModel
from app.control.params import DEFAULT_OBSERVER, PARAM_SPECS, SPEC_BY_NAME, Gains, ParamError, updated_gains
from app.live.snapshot import Snapshot
from app.live.source import NotSupported, SourceUnavailable, WindSettings
from app.survey.live_status import MissionPhoto, MissionStatus
from app.vehicles import frames, modes
from app.vehicles.mavlink_common import MavlinkIO, mavlink
from app.vehicles.mavlink_signing import SigningPolicy, setup_signing_message
from app.vehicles.mavlink_link import actions
from app.vehicles.mavlink_link.camera import CameraCheck, camera_check, camera_params
from app.vehicles.mavlink_link.ground_estimator import GROUND_OBSERVER_GAINS, GroundEstimator
from app.vehicles.mavlink_link.ground_wind import GroundWindEstimator
from app.vehicles.mavlink_link.link_budget import fitted_intervals, is_serial
from app.vehicles.mavlink_link.link_state import LinkState, PacketStats
from app.vehicles.mavlink_link.mission import FOLLOWED_MESSAGES, MissionClient
from app.vehicles.mavlink_link.params import PARAM_TIMEOUT_S, NotConfirmed, VehicleParams, decode_param_value, f32
from app.vehicles.mavlink_link.replies import Replies
from app.vehicles.mavlink_link.snapshot import make_snapshot
from app.vehicles.mavlink_link.telemetry import (SEVERITY_NAMES, StatusTextAssembler, attitude_ref_rad, mavlink_text,
                                                 motor_thrust_n)

LOST_AFTER_S = 3.0
SYNC_TIMEOUT_S = 1.5  # no GG_COMP_EN answer within this after the first heartbeat: a stock vehicle
COMMAND_ACK_TIMEOUT_S = 3.0  # per try (QGroundControl's _mavCommandAckTimeoutMSecs)
COMMAND_TRIES = 3  # QGroundControl's _mavCommandMaxRetryCount
FRAME_TIMEOUT_S = 6.0  # the frame parameters not reported within this after the first heartbeat: unknown
HOME_REQUEST_S = 5.0  # ask for HOME_POSITION again this often until it comes (ArduPilot sets home late)
SNAPSHOT_IDLE_S = 0.1

RATE_REQUEST_REPEATS, RATE_REQUEST_EVERY_S = 3, 1.5  # the telemetry requests, sent this many times this far apart
RADIO_STATUS_FRESH_S = 5.0  # a RADIO_STATUS this recent: the link is a telemetry radio


def _command_name(command: int) -> str:
    entry = mavlink.enums["MAV_CMD"].get(command)
    return f"{entry.name} ({command})" if entry is not None else f"command {command}"


class MavlinkSource:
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
        this with ``<session>/mavlink.tlog`` when a session starts on a MAVLink link."""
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
        """Apply gain changes on the vehicle; the gains it confirmed (ParamError if it refused one)."""
        if self.gustguard_onboard is False:
            return self._set_ground_gains(changes)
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
        if refused:
            raise ParamError(refused)
        return self.params.confirmed_gains(fill_defaults=False)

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
        other = [name for name in changes if name not in GROUND_OBSERVER_GAINS]
        if other:
            raise NotSupported(f"the vehicle does not run gustguard on board: {', '.join(other)} cannot be set; "
                               f"only the ground-side observer's {', '.join(GROUND_OBSERVER_GAINS)}")
        new = updated_gains(self.ground_estimator.gains, changes)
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

    def _on_messages(self, batch: list, now: float) -> None:
        received = lost = att = 0
        for msg in batch:
            try:
                r, l_, a = self._handle(msg, now)
            except Exception as exc:  # a malformed message must never take the link down
                self._alert(f"ignored malformed {msg.get_type()}: {exc!r}")
                continue
            received += r
            lost += l_
            att += a
        if received:
            self.packets.add_batch(now, received, lost, att)
        self._publish(now)

    def _on_tick(self, now: float) -> None:
        if self._pending_ground_gains is not None:
            self.ground_estimator.set_gains(self._pending_ground_gains)
            self._publish(now)
            self._pending_ground_gains = None  # the caller waits for this, after the snapshot shows it
        if now - self._last_gcs_hb >= 1.0:
            self._last_gcs_hb = now
            self.io.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                           mavlink.MAV_STATE_ACTIVE, 3))
        if self.link.check_lost(now, self.lost_after_s):
            self._alert(f"link lost: no heartbeat from vehicle {self.link.target[0]}:{self.link.target[1]} "
                        f"for {self.lost_after_s:g} s")
            self.ground_estimator.reset()
            self.ground_wind.reset()
            with self._cond:
                self._cond.notify_all()
        if self.link.state == "reconnecting":
            self._sync(now)
        if self.link.state != "lost" and self.link.target is not None:
            self._read_frame(now)
            if self.request_rates and self.link.state != "lost":
                self._request_rates(self.link.target)  # (a radio found, gustguard found on board: refit)
            if self.request_rates and not self.home_from_vehicle and now - self._home_requested >= HOME_REQUEST_S:
                self._home_requested = now
                sys_, comp = self.link.target
                self.io.send(mavlink.MAVLink_command_long_message(sys_, comp, mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                                  mavlink.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0))
        self.mission.tick(now)
        if now - self._last_snapshot >= SNAPSHOT_IDLE_S:
            self._publish(now)

    def _sync(self, now: float) -> None:
        """Read the GG_ parameters back; decide whether gustguard runs on board."""
        if self.gustguard_onboard is None:
            if now - self._param_reads_sent >= 0.5:
                self._param_reads_sent = now
                sys_, comp = self.link.target
                missing = [p.mavlink_id for p in PARAM_SPECS if p.mavlink_id not in self.params.reported]
                for pid in missing:
                    self.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, pid.encode(), -1))
            if now - self.link.first_heartbeat_at > SYNC_TIMEOUT_S:
                self.gustguard_onboard = False
        if self.gustguard_onboard is not None:
            if self.gustguard_onboard and len(self.params.reported) < len(PARAM_SPECS) \
                    and now - self.link.first_heartbeat_at < 3.0 * SYNC_TIMEOUT_S:
                if now - self._param_reads_sent >= 0.5:  # keep asking for the rest, briefly
                    self._param_reads_sent = now
                    sys_, comp = self.link.target
                    for p in PARAM_SPECS:
                        if p.mavlink_id not in self.params.reported:
                            self.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, p.mavlink_id.encode(), -1))
                return
            down = self.link.connected(now)
            sys_, comp = self.link.target
            if down is not None:
                self._alert(f"link reconnected to vehicle {sys_}:{comp} after {down:.1f} s")
            else:
                self._alert(f"connected to vehicle {sys_}:{comp} "
                            f"({'gustguard on board' if self.gustguard_onboard else 'stock autopilot: ground-side estimate'})")

    def _read_frame(self, now: float) -> None:
        """Ask for the frame parameters (every 0.5 s) until the frame is known; unknown after FRAME_TIMEOUT_S."""
        if self.frame is not None:
            return
        kind = self.autopilot_kind
        frame = frames.frame_from_params(kind, self.frame_values)
        if frame is None and now - self.link.first_heartbeat_at > FRAME_TIMEOUT_S:
            frame = frames.UnknownFrame(f"the vehicle did not report {', '.join(frames.frame_params(kind))} "
                                        f"within {FRAME_TIMEOUT_S:g} s")
        if frame is not None:
            self.frame = frame
            self.ground_estimator.set_frame(frame)
            if isinstance(frame, frames.UnknownFrame):
                self._alert(f"frame {frame.label}: no ground-side estimate")
            return
        if now - self._frame_reads_sent >= 0.5:
            self._frame_reads_sent = now
            sys_, comp = self.link.target
            for pid in frames.frame_params(kind):
                if pid not in self.frame_values:
                    self.io.send(mavlink.MAVLink_param_request_read_message(sys_, comp, pid.encode(), -1))

    def _vehicle_heartbeat(self, msg, now: float) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        link = self.link
        if link.state == "lost" or link.target is None:
            if link.target != src and link.target is not None:
                self._alert(f"a different vehicle {src[0]}:{src[1]} replaces {link.target[0]}:{link.target[1]}")
            link.begin(src, now)
            self._param_reads_sent = 0.0
            self.params.clear()
            self.gustguard_onboard = None
            self.packets.restart_sequences()
            self.ground_estimator.reset()
            self.ground_wind.forget_airframe()  # another vehicle (or a reboot): its drag is identified anew
            self.last_boot_ms = None
            self.frame_values = {}
            self.camera_values = {}
            self.frame = None
            self.ground_estimator.set_frame(None)
            self._frame_reads_sent = 0.0
            self._home_requested = now
            self.home_from_vehicle = False
            if self.signing_setup:  # in the clear: only over a trusted link (serve --mavlink-signing-setup)
                self.io.send(setup_signing_message(src, self.signing_key))
                self._alert(f"gave vehicle {src[0]}:{src[1]} the signing key (SETUP_SIGNING)")
            if self.request_rates:
                self._requested_for = None
                self._request_rates(src)
                self.io.send(mavlink.MAVLink_command_long_message(src[0], src[1], mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                                                  mavlink.MAVLINK_MSG_ID_HOME_POSITION,
                                                                  0, 0, 0, 0, 0, 0))
            self._sync(now)
        link.heard(msg, now)

    @property
    def link_kind(self) -> str:
        """``radio`` (a serial device, a RADIO_STATUS lately, or forced) or ``network``: the telemetry budget."""
        if self.link_kind_setting != "auto":
            return self.link_kind_setting
        if is_serial(self.connection) or (self.radio_status is not None
                                          and time.monotonic() - self.radio_status_time < RADIO_STATUS_FRESH_S):
            return "radio"
        return "network"

    def _request_rates(self, target: tuple[int, int]) -> None:
        """Ask for the telemetry fitted to this link (``link_budget``); again when the link kind or what the
        vehicle runs changes."""
        key = (self.link_kind, bool(self.gustguard_onboard))
        now = time.monotonic()
        if key != self._requested_for:
            self._requested_for = key
            self.requested_intervals_us = fitted_intervals(key[0], self.signing_key is not None, key[1])
            self._rate_requests_left, self._rate_request_at = RATE_REQUEST_REPEATS, now
        if self._rate_requests_left <= 0 or now < self._rate_request_at:
            return
        # sent a few times over: on a lossy radio one request in twenty is lost, and a stream left at its
        # default rate would eat the budget
        self._rate_requests_left -= 1
        self._rate_request_at = now + RATE_REQUEST_EVERY_S
        off = {mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: -1}  # what ATTITUDE says already
        if key[0] == "radio":
            off[mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED] = 500000
        for msg_id, interval in {**self.requested_intervals_us, **off}.items():
            self.io.send(mavlink.MAVLink_command_long_message(target[0], target[1], mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                                              0, msg_id, interval, 0, 0, 0, 0, 0))

    def _handle(self, msg, now: float) -> tuple[int, int, int]:
        t = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if t == "RADIO_STATUS":  # the radio's own (SiK: system 51), whichever system it carries
            self.radio_status, self.radio_status_time = msg, now
            return 0, 0, 0
        if t == "HEARTBEAT":
            if msg.type != mavlink.MAV_TYPE_GCS and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID \
                    and self.link.follows(src):
                self._vehicle_heartbeat(msg, now)
        if self.link.target is None or src[0] != self.link.target[0]:
            return 0, 0, 0
        lost = self.packets.packet(src, msg.get_seq())  # from the sequence numbers of this vehicle's components
        if src != self.link.target:
            return 1, lost, 0
        self.msg[t] = msg
        self.msg_time[t] = now
        att = 0
        if t == "ATTITUDE":
            att = 1
            boot_ms = msg.time_boot_ms
            if self.last_boot_ms is not None and boot_ms + 5000 < self.last_boot_ms:
                self._alert("vehicle rebooted (its clock went back)")
                self.ground_estimator.reset()
                self.ground_wind.reset()
            self.last_boot_ms = boot_ms
            self._ground_update(msg, now)
        elif t == "LOCAL_POSITION_NED" or (t == "GLOBAL_POSITION_INT" and not self._local_position_fresh(now)):
            self._ground_wind_update(msg, now)
        elif t == "DEBUG_VECT":
            name = mavlink_text(msg.name)
            if name == "GG_DHAT":
                self.dhat, self.dhat_time = (msg.x, msg.y, msg.z), now
            elif name == "GG_DTRUE":
                self.dtrue, self.dtrue_time = (msg.x, msg.y, msg.z), now
        elif t == "PARAM_VALUE":
            self._param_value(msg)
        elif t == "COMMAND_ACK":
            self._acks.resolve(msg.command, msg.result)
        elif t == "STATUSTEXT":
            self._statustext(msg)
        elif t == "SYSTEM_TIME":
            if msg.time_unix_usec > 0:
                self.epoch_unix_s = msg.time_unix_usec * 1e-6 - msg.time_boot_ms * 1e-3
        elif t in FOLLOWED_MESSAGES:
            self.mission.on_message(msg, now)
        elif t == "HOME_POSITION":
            self.home_latlon = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
            self.home_from_vehicle = True
        return 1, lost, att

    def _param_value(self, msg) -> None:
        pid = mavlink_text(msg.param_id)
        if pid in frames.frame_params(self.autopilot_kind) or pid in camera_params():
            value = float(msg.param_value)
            if self.autopilot_kind == modes.PX4 and msg.param_type in (mavlink.MAV_PARAM_TYPE_INT32,
                                                                     mavlink.MAV_PARAM_TYPE_UINT32):
                value = float(struct.unpack("<i", struct.pack("<f", value))[0])  # PX4 bytewise int encoding
            (self.camera_values if pid in camera_params() else self.frame_values)[pid] = value
            return
        decoded = decode_param_value(msg, getattr(self.link.heartbeat, "autopilot", None))
        if decoded is None:
            return
        pid, spec, value = decoded
        self.params.received(pid, value)
        if self.gustguard_onboard is None:
            self.gustguard_onboard = True
        if spec.name in GROUND_OBSERVER_GAINS:
            self.ground_estimator.set_gains({**self.ground_estimator.gains, spec.name: value})

    def _statustext(self, msg) -> None:
        text = self._statustexts.add(msg)
        if text is not None:
            self._alert(f"vehicle {SEVERITY_NAMES.get(msg.severity, msg.severity)}: {text}")

    def _ground_update(self, att, now: float) -> None:
        eta = (att.roll, att.pitch, att.yaw)
        rates = (att.rollspeed, att.pitchspeed, att.yawspeed)
        if not all(math.isfinite(x) for x in eta + rates):
            self.ground_estimator.reset()
            return
        if self.link.heartbeat is not None and not self.link.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            self.ground_estimator.reset()  # on the ground, disarmed: nothing to estimate
            return
        thrust = motor_thrust_n(self.msg, self.msg_time, now, self.ground_estimator.model.motor_thrust_max_n)
        ref = attitude_ref_rad(self.msg, self.msg_time, now)
        self.ground_estimator.update(att.time_boot_ms * 1e-3, eta, rates, thrust, ref)

    def _local_position_fresh(self, now: float) -> bool:
        return "LOCAL_POSITION_NED" in self.msg and now - self.msg_time["LOCAL_POSITION_NED"] < 1.0

    def _ground_wind_update(self, pos, now: float) -> None:
        """One velocity sample (LOCAL_POSITION_NED, else GLOBAL_POSITION_INT) into the ground-side wind
        estimate, with the latest attitude; in the air only (armed, and not landed where the vehicle says)."""
        att = self.msg.get("ATTITUDE")
        if att is None or now - self.msg_time["ATTITUDE"] > 0.5:
            self.ground_wind.reset()
            return
        if pos.get_type() == "LOCAL_POSITION_NED":
            vel = (pos.vx, pos.vy, pos.vz)
        else:
            vel = (pos.vx * 0.01, pos.vy * 0.01, pos.vz * 0.01)
        hb = self.link.heartbeat
        armed = hb is not None and bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        ext = self.msg.get("EXTENDED_SYS_STATE")
        landed = ext is not None and now - self.msg_time["EXTENDED_SYS_STATE"] < 3.0 and ext.landed_state in (
            mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_TAKEOFF)
        thrust = motor_thrust_n(self.msg, self.msg_time, now, self.ground_wind.model.motor_thrust_max_n)
        self.ground_wind.update(pos.time_boot_ms * 1e-3, (att.roll, att.pitch, att.yaw), vel,
                                in_air=armed and not landed, motor_thrust_n=thrust)
        self.ground_wind_time = now

    # -- snapshot ----------------------------------------------------------------------------------
    def _publish(self, now: float) -> None:
        try:
            self._snapshot = make_snapshot(self, now)
        except Exception as exc:  # never let a bad field stop publishing
            self._alert(f"snapshot error: {exc!r}")
        self._last_snapshot = now
