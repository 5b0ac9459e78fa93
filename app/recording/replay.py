"""Replay a recorded flight as a read-only FlightSource: the dashboard shows it with the same
plots and 3D view as a live flight, at an adjustable speed.

The replay plays, orders and seeks by session time (``app/recording/recorder.py``: the flight time made to
increase across the resets of a session), and each frame shows its flight time ``t_s`` as
recorded — so across a reset the flight time goes back to 0, as it did live. Each replayed frame
is a telemetry.csv row (compensation is a column) with the gains in force and the alerts raised
up to its moment, rebuilt from the session's events.jsonl by ``RecordedSettings`` (the event
format is in ``app/recording/recorder.py``):
- gains: the ``session_start`` event's, updated by every ``gains_in_force`` event up to the
  row's time. A format-1 session (no ``session_start``) has only the operator's ``"gains"``
  events: a gain is known from its first journalled change on and left out of the gains
  before it (as a live MAVLink source leaves out a gain it has not confirmed); on the
  simulator ``comp_en`` follows the recorded compensation column (they are one setting there).
  Nothing is filled in from defaults.
- alerts: the ``"alert"`` events since the latest ``"alerts_cleared"`` up to the row's time, the
  latest ``ALERTS_KEPT`` (as live: a reset empties the list).

A session recorded before format 3 has no session time: it is inferred (``infer_session_times``)
by the recorder's own rule from where the flight time drops, and each event is placed in the run
of the flight it belongs to by ``_place_old_events``; its alerts are cleared at the operator's
resets (the live list was). The replay's status says so (``record_note``) when it matters: the
record has a restart.
"""
from __future__ import annotations

import bisect
import dataclasses
import json
import math
import threading
import time
from pathlib import Path
from types import MappingProxyType
from typing import Iterable, Mapping, Optional, Sequence

import numpy as np

from app.control.params import Gains
from app.recording.reader import read_events
from app.recording.session_rules import SessionClock
from app.recording.replay_frames import FrameStore, TelemetryPart, concat_times, load_parts, recorded_times_usable
from app.live.snapshot import Snapshot
from app.live.source import NotSupported, WindSettings

MAX_SPEED = 20.0
ALERTS_KEPT = 20  # the live sources keep their latest 20 alerts (app/live/flight.py, app/vehicles/mavlink_link/)
FORMAT_1_NOTE = ("recorded before the session-start event existed (format 1): a gain is shown from its "
                 "first journalled change on, and is not in the record before it")
INFERRED_NOTE = ("recorded before the session time existed (format 1 or 2): the order across its {restarts} "
                 "reset{s} is inferred from where the flight time went back, and the alerts are cleared at the "
                 "operator's resets")
OLD_EVENT_TOLERANCE_S = 0.5  # an older event's flight time this far outside its run's frames is in another run


def _number(v: object) -> Optional[float]:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the flight between two restarts, as a recording holds it: the flight time and
    session time of its first and last frame (session = flight time + a constant offset)."""
    t_first: float
    t_last: float
    session_first: float
    session_last: float

    @property
    def offset_s(self) -> float:
        return self.session_first - self.t_first


def infer_session_times(flight_times: Iterable[float]) -> list[float]:
    """The session time of each row of an older record (no session_t_s column), by the rule the
    recorder applies (``SessionClock``): so an older session replays as a format-3 one would."""
    clock = SessionClock()
    return [clock.advance(t)[0] for t in flight_times]


def _runs_from_times(flight_t: np.ndarray, session_t: np.ndarray) -> list[Run]:
    """The runs of the flight in a recording, split where the flight time goes back (from the
    frames' flight and session times)."""
    starts = [0, *(np.flatnonzero(np.diff(flight_t) < 0) + 1).tolist(), len(flight_t)]
    return [Run(float(flight_t[a]), float(flight_t[b - 1]), float(session_t[a]), float(session_t[b - 1]))
            for a, b in zip(starts, starts[1:])]


def _is_live_reset(e: dict) -> bool:
    """An operator's reset of the live flight (the holder journals a replay's restart as
    ``"reset"`` too, with ``new`` ``{"replay": "restart"}``)."""
    return e.get("what") == "reset" and e.get("who") != "system" and isinstance(e.get("new"), dict) \
        and "t_s" in e["new"]


def _place_old_events(events: list[dict], runs: list[Run], restarts_at_reset: bool) -> list[Optional[float]]:
    """The session time of each event of an older record, which has only its flight time: the
    events are in the order the recorder received them, so they go through the runs in order.
    An event moves on to a later run when its flight time drops below the previous event's, or
    falls outside the current run's frames (by ``OLD_EVENT_TOLERANCE_S``); an operator's reset
    of the live flight moves on to the next run if the source restarts its flight time at a
    reset (the simulator) — placed at that run's first frame, whatever flight time it read —
    and the events after it with it. An event is kept within its run: not before the run's first
    frame, not past the next run's first frame (so it is never shown in another run's past)."""
    out: list[Optional[float]] = []
    k, prev = 0, None
    tol = OLD_EVENT_TOLERANCE_S
    for e in events:
        x = _number(e.get("t_s"))
        if x is None:
            out.append(None)
            continue
        if _is_live_reset(e) and restarts_at_reset and k + 1 < len(runs):
            k, prev = k + 1, None
            out.append(runs[k].session_first)
            continue
        dropped = prev is not None and x < prev - tol
        if k + 1 < len(runs) and (dropped or x > runs[k].t_last + tol):
            later = [j for j in range(k + 1, len(runs)) if runs[j].t_first - tol <= x <= runs[j].t_last + tol]
            k = later[0] if later else (k + 1 if dropped else k)
        prev = x
        run = runs[k]
        end = runs[k + 1].session_first if k + 1 < len(runs) else math.inf
        out.append(min(max(run.offset_s + x, run.session_first), end))
    return out


class RecordedSettings:
    """The gains in force and the alerts raised, as functions of session time, rebuilt from a
    session's events (dicts as ``read_events`` gives them, in file order).

    ``runs``: the runs of the flight in the recording's telemetry, for an older record whose
    events have no session time (they are placed by ``_place_old_events``); without it such an
    event's session time is its flight time (right for a session without a restart)."""

    def __init__(self, events: Iterable[object], source: Optional[str] = None,
                 runs: Optional[list[Run]] = None) -> None:
        events = [e for e in events if isinstance(e, dict)]
        start = next((e for e in events if e.get("what") == "session_start" and isinstance(e.get("new"), dict)), None)
        self.complete = start is not None  # the record holds every gain from the start on
        if start is not None and isinstance(start["new"].get("source"), str):
            source = start["new"]["source"]
        self.source = source  # "sim", "mavlink", … or None (unknown)
        # format 3 on: every event has its session time, and the recorder wrote where the alerts were cleared
        self.session_times_recorded = any("session_t_s" in e for e in events)
        notes = [] if self.complete else [FORMAT_1_NOTE]
        if self.session_times_recorded:
            times = [_number(e.get("session_t_s")) for e in events]
        elif runs:
            times = _place_old_events(events, runs, restarts_at_reset=source == "sim")
            if len(runs) > 1:
                notes.append(INFERRED_NOTE.format(restarts=len(runs) - 1, s="" if len(runs) == 2 else "s"))
        else:
            times = [_number(e.get("t_s")) for e in events]
        self.note = "; ".join(notes) or None
        # format 1 on the simulator: comp_en is the recorded compensation column
        self.comp_en_from_compensation = not self.complete and source == "sim"

        # in session time, in file order where it is the same (the recorder writes in the order things happened)
        timed = sorted(((t, e) for t, e in zip(times, events) if t is not None), key=lambda te: te[0])
        initial = start["new"].get("gains") if start is not None else None
        gains = {str(k): _number(v) for k, v in (initial.items() if isinstance(initial, dict) else ())
                 if _number(v) is not None}
        self._initial_gains: Mapping[str, float] = MappingProxyType(dict(gains))
        self._gain_times: list[float] = []
        self._gain_states: list[Mapping[str, float]] = []
        change = "gains_in_force" if self.complete else "gains"
        for t, e in timed:
            if e.get("what") != change or not isinstance(e.get("new"), dict):
                continue
            for k, v in e["new"].items():
                if _number(v) is not None:
                    gains[str(k)] = _number(v)
                elif v is None and self.complete:  # gains_in_force: the source stopped reporting it
                    gains.pop(str(k), None)
            self._gain_times.append(t)
            self._gain_states.append(MappingProxyType(dict(gains)))

        alerts: list[str] = []
        self._alert_times: list[float] = []
        self._alert_states: list[tuple[str, ...]] = []
        for t, e in timed:
            # where the live list was emptied: written by the recorder (format 3), else the operator's resets
            cleared = e.get("what") == "alerts_cleared" if self.session_times_recorded else _is_live_reset(e)
            if cleared:
                alerts = []
            elif e.get("what") == "alert" and isinstance(e.get("new"), str):
                alerts.append(e["new"])
            else:
                continue
            self._alert_times.append(t)
            self._alert_states.append(tuple(alerts[-ALERTS_KEPT:]))

    def gains_at(self, session_t_s: float, compensation: Optional[bool] = None) -> Mapping[str, float]:
        """The gains in force at ``session_t_s`` (those the record holds); ``compensation``:
        the recorded compensation column at that time."""
        i = bisect.bisect_right(self._gain_times, session_t_s) - 1
        gains = self._gain_states[i] if i >= 0 else self._initial_gains
        if self.comp_en_from_compensation and compensation is not None:
            return MappingProxyType({**gains, "comp_en": 1.0 if compensation else 0.0})
        return gains

    def alerts_at(self, session_t_s: float) -> tuple[str, ...]:
        """The alerts shown at ``session_t_s``: raised up to it since the list was last cleared
        (the latest ``ALERTS_KEPT``), oldest first."""
        i = bisect.bisect_right(self._alert_times, session_t_s) - 1
        return self._alert_states[i] if i >= 0 else ()


def read_settings(session_dir: Path | str, runs: Optional[list[Run]] = None) -> RecordedSettings:
    """A session folder's RecordedSettings (no events.jsonl: nothing but the source, if known);
    ``runs``: see RecordedSettings."""
    session_dir = Path(session_dir)
    source = None
    try:
        meta = json.loads((session_dir / "session.json").read_text(encoding="utf-8"))
        source = meta.get("source") if isinstance(meta, dict) and isinstance(meta.get("source"), str) else None
    except (OSError, ValueError):
        pass
    path = session_dir / "events.jsonl"
    return RecordedSettings(read_events(path) if path.is_file() else [], source=source, runs=runs)


class ReplaySource:
    """``parts``: the session's telemetry as ``replay_frames.load_part`` read it (e.g. in a worker
    process); None: read here. The frames are held compressed (``replay_frames.FrameStore``)."""

    source = "replay"

    def __init__(self, session_dir: Path | str, speed: float = 1.0,
                 parts: Optional[Sequence[TelemetryPart]] = None) -> None:
        self.session_dir = Path(session_dir)
        parts = load_parts(self.session_dir) if parts is None else list(parts)  # every segment, in order
        flight_t, recorded = concat_times(parts)
        if not len(flight_t):
            raise ValueError(f"{self.session_dir.name}: the log holds no telemetry")
        # format 3 on: the recorder's session time; before (no such column), inferred from the flight times
        self.session_time_inferred = not recorded_times_usable(recorded)
        times = np.asarray(infer_session_times(flight_t.tolist()), dtype=float) if self.session_time_inferred \
            else recorded
        self.frames = FrameStore(parts, times)
        self._times = times  # non-decreasing: what the replay clock plays through and seeks in
        runs = _runs_from_times(flight_t, times)
        self.restarts = len(runs) - 1  # where the flight time went back (a reset, a reboot)
        self.settings = read_settings(self.session_dir, runs if self.session_time_inferred else None)
        self._lock = threading.Lock()
        self._speed = 1.0
        self._paused = False
        self._anchor_wall = time.monotonic()
        self._anchor_t = float(self._times[0])
        self.set_speed(speed)

    # -- replay controls -------------------------------------------------------
    def set_speed(self, speed: float) -> None:
        if not (isinstance(speed, (int, float)) and 0.0 < speed <= MAX_SPEED):
            raise ValueError(f"replay speed must be in (0, {MAX_SPEED:g}], got {speed!r}")
        with self._lock:
            self._anchor_t = self._replay_time()
            self._anchor_wall = time.monotonic()
            self._speed = float(speed)

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def start_s(self) -> float:
        """Session time of the first frame (its flight time too)."""
        return float(self._times[0])

    @property
    def end_s(self) -> float:
        """Session time of the last frame: the whole recording, across its resets."""
        return float(self._times[-1])

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def _replay_time(self) -> float:
        if self._paused:
            return self._anchor_t
        t = self._anchor_t + (time.monotonic() - self._anchor_wall) * self._speed
        return min(t, self.end_s)

    # -- FlightSource --------------------------------------------------------
    def start(self) -> None:
        self.reset()

    def stop(self) -> None:
        pass

    def snapshot(self) -> Snapshot:
        with self._lock:
            t = self._replay_time()
        i = max(0, int(np.searchsorted(self._times, t, side="right")) - 1)
        frame = self.frames[i]  # shows its flight time as recorded; frame.session_t_s is where it is
        gains = self.settings.gains_at(frame.session_t_s, frame.compensation)
        return dataclasses.replace(frame, source="replay", paused=self._paused, gains=gains,
                                   alerts=self.settings.alerts_at(frame.session_t_s),
                                   position_compensation=bool(gains.get("comp_pos", 0.0)))

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        raise NotSupported("a replay is read-only: gains are what was recorded")

    def set_compensation(self, enabled: bool) -> bool:
        raise NotSupported("a replay is read-only: compensation is what was recorded")

    def set_wind(self, wind: WindSettings) -> None:
        raise NotSupported("a replay is read-only: the wind is what was recorded")

    def start_mission(self, plan, end_action: str = "hold") -> None:
        raise NotSupported("a replay is read-only: the survey is what was recorded")

    def abort_mission(self) -> None:
        raise NotSupported("a replay is read-only: the survey is what was recorded")

    def mission_photos(self, since_index: int = 0) -> list:
        return []  # the recording holds the mission's progress, not its photos

    def reset(self) -> None:
        """Back to the start of the recording."""
        with self._lock:
            self._anchor_t = self.start_s
            self._anchor_wall = time.monotonic()

    def seek(self, session_t_s: float) -> None:
        """Go to this session time (clamped to the recording), paused or playing as before."""
        with self._lock:
            self._anchor_t = min(max(float(session_t_s), self.start_s), self.end_s)
            self._anchor_wall = time.monotonic()

    def set_paused(self, paused: bool) -> None:
        with self._lock:
            self._anchor_t = self._replay_time()
            self._anchor_wall = time.monotonic()
            self._paused = bool(paused)
