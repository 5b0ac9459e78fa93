"""Replay a recorded flight as a read-only FlightSource: the dashboard shows it with the same
plots and 3D view as a live flight, at an adjustable speed."""
from __future__ import annotations

import bisect
import dataclasses
import threading
import time
from pathlib import Path
from typing import Mapping

from app.control.params import Gains
from app.recorder import read_telemetry
from app.snapshot import Snapshot
from app.source import NotSupported, WindSettings

MAX_SPEED = 20.0


class ReplaySource:
    source = "replay"

    def __init__(self, session_dir: Path | str, speed: float = 1.0) -> None:
        self.session_dir = Path(session_dir)
        self.frames = list(read_telemetry(self.session_dir / "telemetry.csv"))
        if not self.frames:
            raise ValueError(f"{self.session_dir.name}: the log holds no telemetry")
        self._times = [f.t_s for f in self.frames]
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
        return dataclasses.replace(self.frames[i], source="replay", paused=self._paused)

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
