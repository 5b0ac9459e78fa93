"""Flight recorder: every session's telemetry and events on disk, written incrementally.

One folder per session under the log directory (``gustguard-YYYYmmdd-HHMMSS/``):
- ``telemetry.csv`` — one row per published snapshot (UTF-8 CSV with a header; SI units,
  angles in rad, disturbances in rad/s²; empty cell = unknown). Columns: ``app.recording.columns.COLUMNS``.
  The gains are not columns: they are events (below). ``t_s`` is the flight time, as the
  source reports it: it goes back to 0 when the flight is reset (``POST /api/reset`` on the
  simulator) and to the vehicle's boot time when a MAVLink vehicle reboots. ``session_t_s``
  (format 3 on; the last column, so a reader that picks its columns by name or takes the
  first ones reads a format-3 file as before) is the session time: the flight time made to
  increase across those restarts — ``t_s`` itself until the first one, then on from the time
  already recorded (``app.recording.session_rules.SessionClock`` has the rule). It orders the session's rows and events.
  After it, the wind estimates: ``wind_estimate_*`` (ours: on board or ground-side) and
  ``vehicle_wind_*`` (the autopilot's own), each speed (m/s), ``from_deg``, ``valid`` (0/1) and
  ``origin``; all empty when there is none. Sessions recorded before these columns replay
  without a wind estimate.
- ``events.jsonl`` — one JSON object per line:
  ``{"wall_time", "t_s", "session_t_s", "who", "what", "old", "new"}`` for every operator
  action and every alert. ``t_s`` is the flight time (of the snapshot the operator's request
  saw); ``session_t_s`` (format 3 on) the session time of the moment in the record the event
  belongs to: for the recorder's own events that of the snapshot they are about; for an
  operator's, that of the latest snapshot recorded when it was journalled, plus how far its
  ``t_s`` is past that snapshot's, if it is (at most ``EVENT_AHEAD_S``) — so it stays on the
  right side of a reset whichever flight time its caller read; null when ``t_s`` is.
  Written by the recorder itself (``who`` = ``"system"``), from the snapshots it records:

  - ``"session_start"`` (format 2 on; once, with the session's first snapshot, whose ``t_s`` it
    carries): ``old`` null, ``new`` ``{"format_version": 3, "source": "sim" | "mavlink" | …,
    "gains": {name: value, …}, "compensation": bool}``: the gains in force at the start, every
    one the source reports (a MAVLink vehicle reports only those it has confirmed).
  - ``"gains_in_force"`` (format 2 on): the gains of a recorded snapshot differ from the
    previous one's, whoever changed them (an operator, the firmware's fault fallback turning
    ``comp_en`` off, a vehicle's parameter update): ``old``/``new`` ``{name: value}`` for the
    gains that changed only (null = not reported), ``t_s`` of the first snapshot showing them.
    So ``session_start`` + ``gains_in_force`` give the gains at any recorded moment; an
    operator's ``"gains"`` event says who asked for a change.
  - ``"flight_restart"`` (format 3 on): the flight time of a recorded snapshot is less than
    the previous one's (a reset, a reboot, or by a few ms an out-of-order ATTITUDE on a UDP
    link): ``old``/``new`` ``{"t_s", "session_t_s"}`` of the snapshot before and of this one.
    The operator's ``"reset"`` event says who asked; this one says where the record restarts.
  - ``"alerts_cleared"`` (format 3 on): the source's alert list no longer holds any of the
    alerts of the previous snapshot (a reset empties it — on the simulator, with a restart of
    the flight time; on a MAVLink link, without): ``old`` the list before, ``new`` ``[]``.
    Written before the ``"alert"`` events of the same snapshot.
  - ``"alert"``: ``new`` = the alert text, ``t_s`` of the first snapshot that carried it.

  So the alerts shown at any recorded moment are the ``"alert"`` events since the latest
  ``"alerts_cleared"`` (the latest 20, as live).
  Format 1 sessions (before ``session_start`` and ``gains_in_force`` existed) hold only the
  operator's ``"gains"`` events: their gains before the first change of each are not in the
  record. Format 1 and 2 sessions have no session time (column or field) and no
  ``flight_restart``/``alerts_cleared``: a replay infers them from where ``t_s`` drops and
  from the operator's ``"reset"`` events (``app/recording/replay.py``).
- ``session.json`` — source, start time, format version, columns.
A writer thread flushes both files to the OS at least every ``FLUSH_INTERVAL_S``, so a
process killed with SIGKILL loses at most that much. The loop only puts into a bounded queue.

Long sessions are rotated (the telemetry grows ~4.4 MB a minute): when ``telemetry.csv``
reaches ``segment_bytes`` (default ``SEGMENT_BYTES``) the writer closes it as segment N,
``telemetry-000N.csv``, gzips that to ``telemetry-000N.csv.gz`` (through a ``.part`` file, then
the plain one is removed) and starts a new ``telemetry.csv`` with the header. Every segment is
a whole CSV with its header; the session's telemetry is the segments in order, then
``telemetry.csv`` (``app.recording.reader.telemetry_parts``; ``read_telemetry(session_dir)`` reads them all, as the
replay and the download do). ``session_disk_bytes`` is what a session takes on disk.
"""
from __future__ import annotations

import csv
import gzip
import json
import os
import queue
import shutil
import threading
import time
from pathlib import Path
from typing import Mapping

from app.live.snapshot import Snapshot
from app.recording.columns import COLUMNS, snapshot_row
from app.recording.reader import TELEMETRY, segment_name
from app.recording.session_rules import SessionClock, alerts_cleared, changed_gains, new_alerts

__all__ = ["Recorder", "FORMAT_VERSION", "SEGMENT_BYTES"]

FORMAT_VERSION = 3  # 2: session_start and gains_in_force events; 3: session time, flight_restart, alerts_cleared
FLUSH_INTERVAL_S = 0.25
WAKE_INTERVAL_S = 0.1  # the writer drains the queue this often, not at every put (each wake-up takes the GIL
# from the flight loop in the middle of its ticks)
QUEUE_LIMIT = 10000
SEGMENT_BYTES = 32 * 2**20  # ~7 min of telemetry at the simulator's rate; a segment gzips to ~1/6 of it


class _Counting:
    """A text file's ``write`` that counts what went through (characters: ~bytes, the CSV is ASCII)."""

    def __init__(self, f) -> None:
        self.f = f
        self.chars = f.tell()

    def write(self, text: str) -> int:
        self.chars += len(text)
        return self.f.write(text)


class Recorder:
    """Writes one session; ``record`` and ``event`` are safe from any thread and never block."""

    def __init__(self, log_dir: Path | str, source: str, segment_bytes: int = SEGMENT_BYTES) -> None:
        if segment_bytes < 1024:
            raise ValueError(f"segment_bytes must be at least 1024, got {segment_bytes}")
        self.segment_bytes = int(segment_bytes)
        self.segments = 0  # telemetry segments closed (and compressed) so far
        self.log_dir = Path(log_dir)
        stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
        self.session_dir = self._unique_dir(self.log_dir / f"gustguard-{stamp}")
        self.session_dir.mkdir(parents=True)
        self.source = source
        (self.session_dir / "session.json").write_text(json.dumps(
            {"format_version": FORMAT_VERSION, "source": source, "started_utc": stamp, "columns": COLUMNS}, indent=1))
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_LIMIT)
        self.dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gustguard-recorder", daemon=True)
        self._thread.start()

    @staticmethod
    def _unique_dir(base: Path) -> Path:
        path, i = base, 1
        while path.exists():
            path = base.with_name(f"{base.name}-{i}")
            i += 1
        return path

    # -- producers -----------------------------------------------------------
    def record(self, snapshot: Snapshot) -> None:
        self._put(("t", snapshot))

    def event(self, who: str, what: str, old: object = None, new: object = None, t_s: float | None = None) -> None:
        """Journal an event; ``t_s``: the flight time of the snapshot the caller read (its
        session time is worked out by the writer, in order with the snapshots)."""
        self._put(("e", {"wall_time": time.time(), "t_s": t_s, "who": who, "what": what, "old": old, "new": new}))

    def _put(self, item) -> None:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    # -- writer thread -------------------------------------------------------------
    def _run(self) -> None:
        tf = self._open_segment()
        try:
            self._write(tf)
        finally:
            self._tf.close()

    def _open_segment(self):
        tf = open(self.session_dir / TELEMETRY, "w", newline="", encoding="utf-8")
        csv.writer(tf).writerow(COLUMNS)
        tf.flush()
        self._tf = tf
        return tf

    def _rotate(self):
        """Close telemetry.csv as the next segment, gzip it, start a new telemetry.csv."""
        self._tf.close()
        n = self.segments + 1
        plain = self.session_dir / segment_name(n)
        os.replace(self.session_dir / TELEMETRY, plain)
        tf = self._open_segment()
        self.segments = n
        packed = plain.with_name(plain.name + ".gz")
        part = packed.with_name(packed.name + ".part")
        with open(plain, "rb") as src, gzip.open(part, "wb", compresslevel=6) as dst:
            shutil.copyfileobj(src, dst, 1 << 20)  # zlib lets go of the GIL while it compresses
        os.replace(part, packed)
        plain.unlink()
        return tf

    def _write(self, tf) -> None:
        with open(self.session_dir / "events.jsonl", "w", encoding="utf-8") as ef:
            session = _SessionRows(self, tf, ef)
            last_flush = time.monotonic()
            while not (self._stop.is_set() and self._queue.empty()):
                self._stop.wait(WAKE_INTERVAL_S)  # the loop's puts wake nobody: one wake-up per batch
                for kind, item in self._drain():
                    if kind == "t":
                        session.snapshot(item)
                    else:
                        session.event(item)
                if time.monotonic() - last_flush >= FLUSH_INTERVAL_S:
                    session.flush()
                    last_flush = time.monotonic()

    def _drain(self):
        """Everything queued now, in order."""
        while True:
            try:
                yield self._queue.get_nowait()
            except queue.Empty:
                return

    @staticmethod
    def _system_event(ef, t_s: float, session_t_s: float, what: str, old: object, new: object) -> None:
        ef.write(json.dumps({"wall_time": time.time(), "t_s": t_s, "session_t_s": session_t_s, "who": "system",
                             "what": what, "old": old, "new": new}, default=str) + "\n")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


class _SessionRows:
    """The writer thread's state while it writes one session: the telemetry segment and its CSV
    writer, the session clock, and the gains and alerts of the last snapshot (for the events
    that say what changed)."""

    def __init__(self, recorder: Recorder, tf, ef) -> None:
        self.recorder, self.ef = recorder, ef
        self._use_segment(tf)
        self.prev_alerts: tuple[str, ...] = ()
        self.prev_gains: Mapping[str, object] | None = None  # None: no snapshot yet
        self.clock = SessionClock()

    def _use_segment(self, tf) -> None:
        self.tf = tf
        self.counter = _Counting(tf)  # (a text file's tell() would flush it at every row)
        self.writer = csv.writer(self.counter)

    def flush(self) -> None:
        self.tf.flush()
        self.ef.flush()

    def snapshot(self, item: Snapshot) -> None:
        if self.counter.chars >= self.recorder.segment_bytes:
            self.ef.flush()
            self._use_segment(self.recorder._rotate())
        clock = self.clock
        before = (clock.t_s, clock.session_t_s)
        session_t, restarted = clock.advance(item.t_s)
        self.writer.writerow(snapshot_row(item, session_t))

        def system(what: str, old: object, new: object) -> None:
            Recorder._system_event(self.ef, item.t_s, session_t, what, old, new)
        if restarted:
            system("flight_restart", {"t_s": before[0], "session_t_s": before[1]},
                   {"t_s": item.t_s, "session_t_s": session_t})
        gains = dict(item.gains)
        if self.prev_gains is None:  # the first snapshot: what is in force at the start
            system("session_start", None, {
                "format_version": FORMAT_VERSION, "source": self.recorder.source, "gains": gains,
                "compensation": bool(item.compensation)})
        else:
            old, new = changed_gains(self.prev_gains, gains)
            if new:
                system("gains_in_force", old, new)
        self.prev_gains = gains
        alerts = tuple(item.alerts)
        if alerts_cleared(self.prev_alerts, alerts):
            system("alerts_cleared", list(self.prev_alerts), [])
            fresh = alerts
        else:
            fresh = new_alerts(self.prev_alerts, alerts)
        for alert in fresh:  # each alert becomes one event
            system("alert", None, alert)
        self.prev_alerts = alerts

    def event(self, item: dict) -> None:
        event = {"wall_time": item["wall_time"], "t_s": item["t_s"],
                 "session_t_s": self.clock.event_time(item["t_s"]),
                 **{k: v for k, v in item.items() if k not in ("wall_time", "t_s")}}
        self.ef.write(json.dumps(event, default=str) + "\n")
