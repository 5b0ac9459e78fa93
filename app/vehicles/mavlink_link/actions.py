"""Vehicle actions over the link — arm/disarm, flight mode, takeoff, land, return — done the way
the followed autopilot needs them (``app.vehicles.modes`` names its flavour), each waiting
briefly for the vehicle to *show* the new state in its HEARTBEAT (or telemetry) after it
accepted the command.

- mode: MAV_CMD_DO_SET_MODE with that autopilot's own numbers (PX4 main/sub, ArduCopter mode number).
- takeoff to ``altitude_m`` above home (finite, TAKEOFF_MIN_M..TAKEOFF_MAX_M; checked before anything
  is sent), armed only:
  - ArduPilot: GUIDED first (switched to, as QGroundControl does, if the vehicle is in another
    mode), then MAV_CMD_NAV_TAKEOFF with param7 = the altitude (m above home) and every other
    param 0 (ArduCopter reads param7 as its target; a NaN there aborted the SITL);
  - PX4: MAV_CMD_NAV_TAKEOFF with param7 = home altitude AMSL + altitude_m (PX4 reads param7
    as AMSL; NaN in params 1-6 = its defaults: current yaw, here).
- land / return: PX4 MAV_CMD_NAV_LAND / NAV_RETURN_TO_LAUNCH; ArduPilot the LAND / RTL modes
  (what QGroundControl sends it).

A refusal raises ``Refused`` with the reason (the vehicle's STATUSTEXT when it gave one). Commands
follow MAVLink's command protocol (``MavlinkSource.command_long``: sent again with the confirmation
field incremented, QGroundControl's 3 tries of 3 s); when no COMMAND_ACK comes but the telemetry shows
the action happening (armed, the mode, climbing), the action answers ``acknowledged=False`` with the note
"sent, not acknowledged yet; <what it shows>" instead of a failure.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, Optional

from app.live.source import SourceUnavailable
from app.vehicles import modes
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_link.host import SourceHost

CONFIRM_TIMEOUT_S = 2.5  # how long an accepted action waits to see the new state
REASON_GRACE_S = 0.3  # a refusal's STATUSTEXT may follow its COMMAND_ACK
TAKEOFF_DEFAULT_M = 10.0
TAKEOFF_MIN_M, TAKEOFF_MAX_M = 1.0, 500.0
MAV_RESULT_NAMES = {mavlink.MAV_RESULT_ACCEPTED: "accepted", mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
                    mavlink.MAV_RESULT_DENIED: "denied", mavlink.MAV_RESULT_UNSUPPORTED: "unsupported",
                    mavlink.MAV_RESULT_FAILED: "failed", mavlink.MAV_RESULT_IN_PROGRESS: "in progress",
                    6: "cancelled"}  # (6: common.xml's MAV_RESULT_CANCELLED, which pymavlink's dialect lacks)

CMD_ARM, CMD_SET_MODE = mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_DO_SET_MODE
CMD_TAKEOFF, CMD_LAND, CMD_RTL = mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH


class Refused(Exception):
    """The vehicle (or the link, before sending) will not do it: the reason is the message; ``result`` the
    MAV_RESULT it answered (None when nothing was sent)."""

    def __init__(self, text: str, result: Optional[int] = None) -> None:
        super().__init__(text)
        self.result = result


class NotAcknowledged(SourceUnavailable):
    """No COMMAND_ACK after every try of the command protocol (and nothing in the telemetry shows it done)."""


@dataclasses.dataclass(frozen=True)
class ActionResult:
    confirmed: bool  # the vehicle showed the new state within CONFIRM_TIMEOUT_S
    note: str = ""  # what was done on the way (e.g. "switched to GUIDED first")
    acknowledged: bool = True  # False: no COMMAND_ACK yet, but the telemetry shows the action happening


def check_takeoff_altitude(altitude_m: float) -> float:
    """The takeoff altitude (m above home), or ValueError naming the limits."""
    try:
        alt = float(altitude_m)
    except (TypeError, ValueError):
        raise ValueError(f"altitude_m must be a number, got {altitude_m!r}") from None
    if not (math.isfinite(alt) and TAKEOFF_MIN_M <= alt <= TAKEOFF_MAX_M):
        raise ValueError(f"altitude_m must be a finite number within {TAKEOFF_MIN_M:g}..{TAKEOFF_MAX_M:g} m "
                         f"above home, got {altitude_m!r}")
    return alt


def _kind(src: SourceHost) -> str:
    kind = src.autopilot_kind
    if kind is None:
        hb = src.link.heartbeat
        what = "no heartbeat yet" if hb is None else f"autopilot {hb.autopilot}"
        raise Refused(f"the vehicle is neither PX4 nor ArduPilot ({what}): gustguard does not know its commands")
    return kind


def _heartbeat_armed(src: SourceHost) -> Optional[bool]:
    hb = src.link.heartbeat
    return None if hb is None else bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def _mode_now(src: SourceHost) -> Optional[str]:
    hb = src.link.heartbeat
    return None if hb is None else modes.mode_name(src.autopilot_kind, hb.custom_mode)


def _shows_armed(src: SourceHost, armed: bool) -> bool:
    """The vehicle's heartbeat says ``armed``, and so does the state the source publishes (which lags the
    heartbeat by up to a frame): a confirmed action's answer and the dashboard never contradict it."""
    return _heartbeat_armed(src) is armed and src.snapshot().armed is armed


def _shows_mode(src: SourceHost, key: str) -> bool:
    """The heartbeat says mode ``key``, and so does the published state."""
    return _mode_now(src) == key and src.snapshot().mode == key


def _wait(pred: Callable[[], bool], timeout_s: float = CONFIRM_TIMEOUT_S) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(0.02)
    return bool(pred())


def _command(src: SourceHost, what: str, command: int, params, shows: Optional[Callable[[], bool]] = None) -> bool:
    """COMMAND_LONG by MAVLink's command protocol (``command_long``); True once accepted, False when no
    COMMAND_ACK came but ``shows()`` (the telemetry) says the vehicle is doing it; Refused with the
    vehicle's reason unless accepted; NotAcknowledged when neither."""
    mark = src.alert_mark()
    result = src.command_long(command, params, shows=shows)
    if result is None:
        return False
    if result == mavlink.MAV_RESULT_ACCEPTED:
        return True
    time.sleep(REASON_GRACE_S)
    said = [t for t in src.alerts_since(mark) if t.startswith("vehicle ")]
    reason = "; ".join(said[-2:]) if said else "it gave no reason"
    raise Refused(f"the vehicle refused {what} ({MAV_RESULT_NAMES.get(result, result)}): {reason}", result)


def _unacknowledged(doing: str) -> str:
    return f"sent, not acknowledged yet; {doing}"


def arm(src: SourceHost, armed: bool, force: bool = False) -> ActionResult:
    _kind(src)
    shows = lambda: _shows_armed(src, armed)  # noqa: E731
    acked = _command(src, "to arm" if armed else "to disarm", CMD_ARM,
                     (1.0 if armed else 0.0, 21196.0 if force else 0.0), shows)
    if not acked:
        return ActionResult(True, _unacknowledged("armed" if armed else "disarmed"), acknowledged=False)
    return ActionResult(_wait(shows))


def set_mode(src: SourceHost, name: str, confirm_timeout_s: float = CONFIRM_TIMEOUT_S) -> ActionResult:
    kind = _kind(src)
    key = modes.canonical(kind, name)  # ValueError (422) for a name this autopilot does not have
    shows = lambda: _shows_mode(src, key)  # noqa: E731
    if not _command(src, f"mode {key}", CMD_SET_MODE, modes.set_mode_params(kind, key), shows):
        return ActionResult(True, _unacknowledged(f"in {key}"), acknowledged=False)
    return ActionResult(_wait(shows, confirm_timeout_s))


def shows_mode(src: SourceHost, name: str, timeout_s: float = CONFIRM_TIMEOUT_S) -> bool:
    """Does the vehicle show mode ``name`` (heartbeat and published state) within ``timeout_s``?"""
    key = modes.canonical(_kind(src), name)
    return _wait(lambda: _shows_mode(src, key), timeout_s)


def takeoff(src: SourceHost, altitude_m: float = TAKEOFF_DEFAULT_M) -> ActionResult:
    alt = check_takeoff_altitude(altitude_m)
    kind = _kind(src)
    if not _heartbeat_armed(src):
        raise Refused("takeoff needs an armed vehicle: arm it first")
    note = ""
    if kind == modes.ARDUPILOT:
        if _mode_now(src) != "GUIDED":
            before = _mode_now(src)
            if not set_mode(src, "GUIDED").confirmed:
                raise Refused("ArduPilot takes off only in GUIDED: it accepted the switch but its heartbeat "
                              f"still says {_mode_now(src)}")
            note = f"switched {before} -> GUIDED first (ArduPilot takes off only in GUIDED)"
        params = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt)
    else:
        home_amsl = src.home_altitude_amsl_m()
        if home_amsl is None:
            raise Refused("PX4 takes its takeoff altitude above mean sea level: the home altitude is not known yet "
                          "(no GLOBAL_POSITION_INT or HOME_POSITION)")
        params = (math.nan, 0.0, 0.0, math.nan, math.nan, math.nan, home_amsl + alt)
    start_alt = src.altitude_m()
    climbing = lambda: (src.altitude_m() is not None and start_alt is not None  # noqa: E731
                        and src.altitude_m() > start_alt + 0.3)
    if not _command(src, f"takeoff to {alt:g} m", CMD_TAKEOFF, params, climbing):
        return ActionResult(True, "; ".join(x for x in (note, _unacknowledged("climbing")) if x), acknowledged=False)
    return ActionResult(_wait(climbing, CONFIRM_TIMEOUT_S * 2), note)


def land(src: SourceHost) -> ActionResult:
    kind = _kind(src)
    if kind == modes.ARDUPILOT:
        return set_mode(src, "LAND")
    shows = lambda: _shows_mode(src, modes.LAND_MODE[kind])  # noqa: E731
    if not _command(src, "to land", CMD_LAND, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan), shows):
        return ActionResult(True, _unacknowledged("landing"), acknowledged=False)
    return ActionResult(_wait(shows))


def return_to_launch(src: SourceHost) -> ActionResult:
    kind = _kind(src)
    if kind == modes.ARDUPILOT:
        return set_mode(src, "RTL")
    shows = lambda: _shows_mode(src, modes.RTL_MODE[kind])  # noqa: E731
    if not _command(src, "to return", CMD_RTL, (), shows):
        return ActionResult(True, _unacknowledged("returning"), acknowledged=False)
    return ActionResult(_wait(shows))
