"""Replay a recorded flight as a read-only FlightSource: the dashboard shows it with the same
plots and 3D view as a live flight, at an adjustable speed.

Each replayed frame is a telemetry.csv row (compensation is a column) with the gains in force
and the alerts raised up to its time, rebuilt from the session's events.jsonl by
``RecordedSettings`` (the event format is in ``app/recorder.py``):
- gains: the ``session_start`` event's, updated by every ``gains_in_force`` event up to the
  row's time. A format-1 session (no ``session_start``) has only the operator's ``"gains"``
  events: a gain is known from its first journalled change on and left out of the gains
  before it (as a live MAVLink source leaves out a gain it has not confirmed); on the
  simulator ``comp_en`` follows the recorded compensation column (they are one setting there).
  Nothing is filled in from defaults.
- alerts: the ``"alert"`` events up to the row's time, the latest ``ALERTS_KEPT`` (as live).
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
from typing import Iterable, Mapping, Optional

from app.control.params import Gains
from app.recorder import read_events, read_telemetry
from app.snapshot import Snapshot
from app.source import NotSupported, WindSettings

MAX_SPEED = 20.0
ALERTS_KEPT = 20  # the live sources keep their latest 20 alerts (app/flight.py, app/vehicles/mavlink_link.py)
FORMAT_1_NOTE = ("recorded before the session-start event existed (format 1): a gain is shown from its "
                 "first journalled change on, and is not in the record before it")


def _number(v: object) -> Optional[float]:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


class RecordedSettings:
    """The gains in force and the alerts raised, as functions of flight time, rebuilt from a
    session's events (dicts as ``read_events`` gives them, in file order)."""

    def __init__(self, events: Iterable[object], source: Optional[str] = None) -> None:
        events = [e for e in events if isinstance(e, dict)]
        start = next((e for e in events if e.get("what") == "session_start" and isinstance(e.get("new"), dict)), None)
        self.complete = start is not None  # the record holds every gain from the start on
        if start is not None and isinstance(start["new"].get("source"), str):
            source = start["new"]["source"]
        self.source = source  # "sim", "mavlink", … or None (unknown)
        self.note = None if self.complete else FORMAT_1_NOTE
        # format 1 on the simulator: comp_en is the recorded compensation column
        self.comp_en_from_compensation = not self.complete and source == "sim"

        timed = sorted((e for e in events if _number(e.get("t_s")) is not None), key=lambda e: e["t_s"])
        initial = start["new"].get("gains") if start is not None else None
        gains = {str(k): _number(v) for k, v in (initial.items() if isinstance(initial, dict) else ())
                 if _number(v) is not None}
        self._initial_gains: Mapping[str, float] = MappingProxyType(dict(gains))
        self._gain_times: list[float] = []
        self._gain_states: list[Mapping[str, float]] = []
        change = "gains_in_force" if self.complete else "gains"
        for e in timed:
            if e.get("what") != change or not isinstance(e.get("new"), dict):
                continue
            for k, v in e["new"].items():
                if _number(v) is not None:
                    gains[str(k)] = _number(v)
                elif v is None and self.complete:  # gains_in_force: the source stopped reporting it
                    gains.pop(str(k), None)
            self._gain_times.append(float(e["t_s"]))
            self._gain_states.append(MappingProxyType(dict(gains)))

        alerts: list[str] = []
        self._alert_times: list[float] = []
        self._alert_states: list[tuple[str, ...]] = []
        for e in timed:
            if e.get("what") == "alert" and isinstance(e.get("new"), str):
                alerts.append(e["new"])
                self._alert_times.append(float(e["t_s"]))
                self._alert_states.append(tuple(alerts[-ALERTS_KEPT:]))

    def gains_at(self, t_s: float, compensation: Optional[bool] = None) -> Mapping[str, float]:
        """The gains in force at flight time ``t_s`` (those the record holds); ``compensation``:
        the recorded compensation column at that time."""
        i = bisect.bisect_right(self._gain_times, t_s) - 1
        gains = self._gain_states[i] if i >= 0 else self._initial_gains
        if self.comp_en_from_compensation and compensation is not None:
            return MappingProxyType({**gains, "comp_en": 1.0 if compensation else 0.0})
        return gains

    def alerts_at(self, t_s: float) -> tuple[str, ...]:
        """The alerts raised up to flight time ``t_s`` (the latest ``ALERTS_KEPT``), oldest first."""
        i = bisect.bisect_right(self._alert_times, t_s) - 1
        return self._alert_states[i] if i >= 0 else ()


def read_settings(session_dir: Path | str) -> RecordedSettings:
    """A session folder's RecordedSettings (no events.jsonl: nothing but the source, if known)."""
    session_dir = Path(session_dir)
    source = None
    try:
        meta = json.loads((session_dir / "session.json").read_text(encoding="utf-8"))
        source = meta.get("source") if isinstance(meta, dict) and isinstance(meta.get("source"), str) else None
    except (OSError, ValueError):
        pass
    path = session_dir / "events.jsonl"
    return RecordedSettings(read_events(path) if path.is_file() else [], source=source)


class ReplaySource:
    source = "replay"

    def __init__(self, session_dir: Path | str, speed: float = 1.0) -> None:
        self.session_dir = Path(session_dir)
        self.frames = list(read_telemetry(self.session_dir / "telemetry.csv"))
        if not self.frames:
            raise ValueError(f"{self.session_dir.name}: the log holds no telemetry")
        self._times = [f.t_s for f in self.frames]
        self.settings = read_settings(self.session_dir)
        self._lock = threading.Lock()
        self._speed = 1.0
        self._paused = False
        self._anchor_wall = time.monotonic()
        self._anchor_t = self._times[0]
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
    def duration_s(self) -> float:
        return self._times[-1] - self._times[0]

    def _replay_time(self) -> float:
        if self._paused:
            return self._anchor_t
        t = self._anchor_t + (time.monotonic() - self._anchor_wall) * self._speed
        return min(t, self._times[-1])

    # -- FlightSource --------------------------------------------------------
    def start(self) -> None:
        self.reset()

    def stop(self) -> None:
        pass

    def snapshot(self) -> Snapshot:
        with self._lock:
            t = self._replay_time()
        i = max(0, bisect.bisect_right(self._times, t) - 1)
        frame = self.frames[i]
        return dataclasses.replace(frame, source="replay", paused=self._paused,
                                   gains=self.settings.gains_at(frame.t_s, frame.compensation),
                                   alerts=self.settings.alerts_at(frame.t_s))

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        raise NotSupported("a replay is read-only: gains are what was recorded")

    def set_compensation(self, enabled: bool) -> bool:
        raise NotSupported("a replay is read-only: compensation is what was recorded")

    def set_wind(self, wind: WindSettings) -> None:
        raise NotSupported("a replay is read-only: the wind is what was recorded")

    def reset(self) -> None:
        """Back to the start of the recording."""
        with self._lock:
            self._anchor_t = self._times[0]
            self._anchor_wall = time.monotonic()

    def set_paused(self, paused: bool) -> None:
        with self._lock:
            self._anchor_t = self._replay_time()
            self._anchor_wall = time.monotonic()
            self._paused = bool(paused)
