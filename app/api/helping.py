"""GET /api/helping: "is compensation helping?" — the flight's errors with compensation on vs off.

``HelpingTally`` is fed every snapshot the stream hub publishes (30 Hz, whatever the source:
simulator, MAVLink vehicle or a replay) and integrates, separately for the time compensation
was on and the time it was off, the squared attitude error (roll and pitch against their
reference, degrees), the squared horizontal position error (navigation solution against the
setpoint, and the simulator's true position against it) and the wind speed at the vehicle
(true in the simulator, else the estimate), over simulated time. Each interval between two
snapshots counts for the state of the first. A new flight (the time goes back: a reset, a
replay restarted) or another source starts the tally again; a gap longer than ``MAX_GAP_S``
(a stalled stream) is not counted; a paused flight's time does not advance, so adds nothing.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

from fastapi import APIRouter, Request

from app.live.snapshot import Snapshot

MAX_GAP_S = 2.0  # simulated seconds between two snapshots; more is a gap, not flight time
router = APIRouter(prefix="/api")


def _wrap_deg(d: float) -> float:
    return (d + 180.0) % 360.0 - 180.0


def tilt_error_deg(snap: Snapshot) -> float:
    """Roll and pitch error against their reference, combined: √(Δφ² + Δθ²), degrees."""
    d_roll = _wrap_deg(math.degrees(snap.attitude_rad[0] - snap.attitude_ref_rad[0]))
    d_pitch = _wrap_deg(math.degrees(snap.attitude_rad[1] - snap.attitude_ref_rad[1]))
    return math.hypot(d_roll, d_pitch)


def _horizontal(a, b) -> Optional[float]:
    if a is None or b is None:
        return None
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _wind_speed_m_s(snap: Snapshot) -> Optional[float]:
    v = snap.wind.true_ned_m_s
    if v is not None:
        return math.hypot(v[0], v[1])
    est = snap.wind_estimate
    return est.speed_m_s if est is not None and est.valid else None


@dataclasses.dataclass
class _Period:
    """Integrals over the time with one compensation state (value² · s, value · s, s)."""

    seconds: float = 0.0
    tilt_sq: float = 0.0
    pos_sq: float = 0.0
    pos_s: float = 0.0
    true_pos_sq: float = 0.0
    true_pos_s: float = 0.0
    wind_sum: float = 0.0
    wind_s: float = 0.0

    def add(self, dt: float, tilt: float, pos: Optional[float], true_pos: Optional[float],
            wind: Optional[float]) -> None:
        self.seconds += dt
        self.tilt_sq += tilt * tilt * dt
        if pos is not None:
            self.pos_sq += pos * pos * dt
            self.pos_s += dt
        if true_pos is not None:
            self.true_pos_sq += true_pos * true_pos * dt
            self.true_pos_s += dt
        if wind is not None:
            self.wind_sum += wind * dt
            self.wind_s += dt

    def to_api(self) -> dict:
        def rms(sq: float, s: float) -> Optional[float]:
            return math.sqrt(sq / s) if s > 0 else None
        return {"seconds": self.seconds, "tilt_error_rms_deg": rms(self.tilt_sq, self.seconds),
                "position_error_rms_m": rms(self.pos_sq, self.pos_s),
                "true_position_error_rms_m": rms(self.true_pos_sq, self.true_pos_s),
                "wind_mean_m_s": self.wind_sum / self.wind_s if self.wind_s > 0 else None}


def _finite(*values) -> bool:
    return all(v is None or math.isfinite(v) for v in values)


class HelpingTally:
    """The running on/off comparison of one flight (see the module docstring)."""

    def __init__(self) -> None:
        self._restart(None)

    def _restart(self, snap: Optional[Snapshot]) -> None:
        self.on, self.off = _Period(), _Period()
        self.switches = 0
        self.source = None if snap is None else snap.source
        self.since_t_s = None if snap is None else snap.t_s
        self._last: Optional[Snapshot] = snap
        self._last_values = None if snap is None else self._values(snap)

    @staticmethod
    def _values(snap: Snapshot):
        values = (tilt_error_deg(snap), _horizontal(snap.position_ned_m, snap.setpoint_ned_m),
                  _horizontal(snap.true_position_ned_m, snap.setpoint_ned_m), _wind_speed_m_s(snap))
        return values if _finite(*values) else None  # a vehicle not reporting yet: not counted

    def feed(self, snap: Snapshot) -> None:
        last = self._last
        if last is None or snap.source != self.source or snap.t_s < last.t_s - 1e-9:
            self._restart(snap)
            return
        if snap is last:
            return
        dt = snap.t_s - last.t_s
        if 0.0 < dt <= MAX_GAP_S and self._last_values is not None:
            (self.on if last.compensation else self.off).add(dt, *self._last_values)
        if snap.compensation != last.compensation:
            self.switches += 1
        self._last, self._last_values = snap, self._values(snap)

    def to_api(self) -> dict:
        last = self._last
        return {"source": self.source, "since_t": self.since_t_s, "t": None if last is None else last.t_s,
                "compensation": None if last is None else last.compensation, "switches": self.switches,
                "on": self.on.to_api(), "off": self.off.to_api()}


@router.get("/helping", summary="This flight's errors with compensation on vs off (RMS, seconds of each)")
async def helping(request: Request) -> dict:
    """Since the flight began (or the source changed): for the time compensation was on and the
    time it was off, the seconds, the RMS roll/pitch error (deg), the RMS horizontal position
    error (m; navigation, and true in the simulator) and the mean wind speed (m/s)."""
    return request.app.state.helping.to_api()
