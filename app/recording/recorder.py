"""Flight recorder: every session's telemetry and events on disk, written incrementally.

One folder per session under the log directory (``gustguard-YYYYmmdd-HHMMSS/``):
- ``telemetry.csv`` — one row per published snapshot (UTF-8 CSV with a header; SI units,
  angles in rad, disturbances in rad/s²; empty cell = unknown). Columns: ``COLUMNS``.
  The gains are not columns: they are events (below). ``t_s`` is the flight time, as the
  source reports it: it goes back to 0 when the flight is reset (``POST /api/reset`` on the
  simulator) and to the vehicle's boot time when a MAVLink vehicle reboots. ``session_t_s``
  (format 3 on; the last column, so a reader that picks its columns by name or takes the
  first ones reads a format-3 file as before) is the session time: the flight time made to
  increase across those restarts — ``t_s`` itself until the first one, then on from the time
  already recorded (``SessionClock`` has the rule). It orders the session's rows and events.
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
``telemetry.csv`` (``telemetry_parts``; ``read_telemetry(session_dir)`` reads them all, as the
replay and the download do). ``session_disk_bytes`` is what a session takes on disk.
"""
from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
import queue
import re
import shutil
import threading
import time
from pathlib import Path
from typing import Callable, Iterator, Mapping

from app.live.snapshot import Snapshot, WindEstimateInfo, WindInfo
from app.survey.live_status import MissionStatus

FORMAT_VERSION = 3  # 2: session_start and gains_in_force events; 3: session time, flight_restart, alerts_cleared
FLUSH_INTERVAL_S = 0.25
QUEUE_LIMIT = 10000
EVENT_AHEAD_S = 1.0  # an event's flight time this far past the latest recorded snapshot's is that far on (see above)
SEGMENT_BYTES = 32 * 2**20  # ~7 min of telemetry at the simulator's rate; a segment gzips to ~1/6 of it
TELEMETRY = "telemetry.csv"
_SEGMENT = re.compile(r"telemetry-(\d{4,})\.csv(\.gz)?")


def _vec(name: str, n: int, get: Callable[[Snapshot], object]) -> list[tuple[str, Callable[[Snapshot], object]]]:
    def item(i: int):
        return lambda s: None if get(s) is None else get(s)[i]
    return [(f"{name}_{i}", item(i)) for i in range(n)]


COLUMN_GETTERS: list[tuple[str, Callable[[Snapshot], object]]] = [
    ("t_s", lambda s: s.t_s),
    ("compensation", lambda s: int(s.compensation)),
    ("armed", lambda s: int(s.armed)),
    ("mode", lambda s: s.mode),
    ("loop_hz", lambda s: s.loop_hz),
    *_vec("attitude_rad", 3, lambda s: s.attitude_rad),
    *_vec("attitude_ref_rad", 3, lambda s: s.attitude_ref_rad),
    *_vec("q_wxyz", 4, lambda s: s.q_wxyz),
    *_vec("position_ned_m", 3, lambda s: s.position_ned_m),
    *_vec("setpoint_ned_m", 3, lambda s: s.setpoint_ned_m),
    *_vec("true_position_ned_m", 3, lambda s: s.true_position_ned_m),
    *_vec("velocity_ned_m_s", 3, lambda s: s.velocity_ned_m_s),
    *_vec("disturbance_rad_s2", 3, lambda s: s.disturbance),
    *_vec("estimate_rad_s2", 3, lambda s: s.estimate),
    ("estimate_origin", lambda s: s.estimate_origin),
    *_vec("wind_true_ned_m_s", 3, lambda s: s.wind.true_ned_m_s),
    ("wind_model", lambda s: s.wind.model),
    ("wind_speed_m_s", lambda s: s.wind.speed_m_s),
    ("wind_gust_m_s", lambda s: s.wind.gust_m_s),
    ("wind_from_deg", lambda s: s.wind.from_deg),
    *_vec("motor_thrust_n", 4, lambda s: s.motor_thrust_n if len(s.motor_thrust_n) == 4 else None),
]


def _wind_estimate_columns(name: str, get: Callable[[Snapshot], object]) -> list[tuple[str, Callable[[Snapshot], object]]]:
    """A WindEstimateInfo as four cells (speed m/s, bearing FROM °, valid 0/1, origin); all empty when None."""
    def field(attr: str, conv=lambda v: v):
        return lambda s: None if get(s) is None else conv(getattr(get(s), attr))
    return [(f"{name}_speed_m_s", field("speed_m_s")), (f"{name}_from_deg", field("from_deg")),
            (f"{name}_valid", field("valid", int)), (f"{name}_origin", field("origin"))]


# after session_t_s (so a reader taking the first columns reads the file as before); absent in older
# sessions, whose replay has no wind estimate
WIND_ESTIMATE_COLUMN_GETTERS: list[tuple[str, Callable[[Snapshot], object]]] = [
    *_wind_estimate_columns("wind_estimate", lambda s: s.wind_estimate),
    *_wind_estimate_columns("vehicle_wind", lambda s: s.vehicle_wind),
]
# the live survey (issue 12): appended after session_t_s; a recording without them replays with no mission
MISSION_GETTERS: list[tuple[str, Callable[[Snapshot], object]]] = [
    ("mission_state", lambda s: None if s.mission is None else s.mission.state),
    ("mission_line", lambda s: None if s.mission is None else s.mission.line),
    ("mission_lines", lambda s: None if s.mission is None else s.mission.lines),
    ("mission_photos_taken", lambda s: None if s.mission is None else s.mission.photos_taken),
    ("mission_photos_planned", lambda s: None if s.mission is None else s.mission.photos_planned),
    ("mission_eta_s", lambda s: None if s.mission is None else s.mission.eta_s),
    ("mission_progress", lambda s: None if s.mission is None else s.mission.progress),
    ("mission_distance_flown_m", lambda s: None if s.mission is None else s.mission.distance_flown_m),
    ("mission_end_action", lambda s: None if s.mission is None else s.mission.end_action),
]
COLUMNS = ([name for name, _ in COLUMN_GETTERS] + ["session_t_s"]  # format 3 appended session_t_s
           + [name for name, _ in WIND_ESTIMATE_COLUMN_GETTERS] + [name for name, _ in MISSION_GETTERS])


def _cell(v: object) -> object:
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def snapshot_row(s: Snapshot, session_t_s: float | None = None) -> list[object]:
    """The CSV row of a snapshot (``COLUMNS``); ``session_t_s`` from the recorder's SessionClock."""
    return ([_cell(get(s)) for _, get in COLUMN_GETTERS] + [_cell(session_t_s)]
            + [_cell(get(s)) for _, get in WIND_ESTIMATE_COLUMN_GETTERS]
            + [_cell(get(s)) for _, get in MISSION_GETTERS])


class SessionClock:
    """The session time: the flight time made to increase across the restarts of a session.

    Within one run of the flight (no reset) it is the flight time plus a constant offset, 0 in the
    first run: a session without a restart has ``session_t_s == t_s``. Where the flight time goes
    back (the simulator's reset, a vehicle's reboot, an ATTITUDE received out of order on a UDP
    link) the session time goes on from the last one by the new flight time — the time the
    restarted flight has run — but by no more than the last forward step of the flight time
    (one publish period): a restart costs no dead time in a replay, and a reordered or
    rebooted vehicle's clock is not a jump. The same rule infers the session time of an older
    record (``app/recording/replay.py``)."""

    def __init__(self) -> None:
        self.t_s: float | None = None  # the latest flight time
        self.session_t_s: float | None = None
        self.offset_s = 0.0  # session time − flight time, in the current run
        self.step_s = 0.0  # the latest forward step of the flight time
        self.restarts = 0

    def advance(self, t_s: float) -> tuple[float | None, bool]:
        """The session time of the next snapshot, of flight time ``t_s``, and whether the flight
        time went back there (a restart). A non-finite ``t_s`` leaves the clock as it is (and has
        the latest session time, None before any)."""
        if not math.isfinite(t_s):
            return self.session_t_s, False
        if self.t_s is None:
            self.t_s = self.session_t_s = t_s
            return t_s, False
        restarted = t_s < self.t_s
        if restarted:
            session = self.session_t_s + min(max(t_s, 0.0), self.step_s)
            self.offset_s = session - t_s
            self.restarts += 1
        else:
            if t_s > self.t_s:
                self.step_s = t_s - self.t_s
            session = self.offset_s + t_s
        self.t_s, self.session_t_s = t_s, session
        return session, restarted

    def event_time(self, t_s: object) -> float | None:
        """The session time of an event journalled now with flight time ``t_s`` (the flight time
        of the snapshot its caller read, which may be a snapshot or two away from the latest one
        recorded, on either side of a restart): the latest recorded snapshot's session time,
        plus how far ``t_s`` is past that snapshot's flight time, if it is (by at most
        ``EVENT_AHEAD_S``: a snapshot published but not yet recorded). None: no flight time."""
        if isinstance(t_s, bool) or not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            return None
        if self.t_s is None:
            return float(t_s)
        ahead = t_s - self.t_s
        return self.session_t_s + (ahead if 0.0 <= ahead <= EVENT_AHEAD_S else 0.0)


def _retains(prev: tuple[str, ...], cur: tuple[str, ...]) -> int:
    """How many of ``prev``'s last alerts ``cur`` begins with (0: none)."""
    for k in range(min(len(prev), len(cur)), 0, -1):
        if prev[-k:] == cur[:k]:
            return k
    return 0


def alerts_cleared(prev: tuple[str, ...], cur: tuple[str, ...]) -> bool:
    """The source's alert list was emptied between two snapshots (a reset): ``cur`` keeps none
    of ``prev``. (Indistinguishable, and equivalent for a reader of the list: every earlier alert
    pushed out by new ones at once.)"""
    return bool(prev) and cur != prev and _retains(prev, cur) == 0


def new_alerts(prev: tuple[str, ...], cur: tuple[str, ...]) -> tuple[str, ...]:
    """The alerts in ``cur`` that were not in ``prev``: sources keep their latest alerts in a
    bounded list (oldest dropped first, cleared on reset), so ``cur`` is some tail of ``prev``
    followed by the new ones. A repeated alert text is a new alert, not a duplicate."""
    if cur == prev:
        return ()
    return cur[_retains(prev, cur):]


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def changed_gains(prev: Mapping[str, object], cur: Mapping[str, object]) -> tuple[dict, dict]:
    """``(old, new)``: the gains that differ between two snapshots, by name (None = not reported);
    both empty when nothing changed."""
    names = [k for k in cur if k not in prev or not _same(prev[k], cur[k])] + [k for k in prev if k not in cur]
    return {k: prev.get(k) for k in names}, {k: cur.get(k) for k in names}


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
        plain = self.session_dir / f"telemetry-{n:04d}.csv"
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
            counter = _Counting(tf)  # (a text file's tell() would flush it at every row)
            writer = csv.writer(counter)
            last_flush = time.monotonic()
            prev_alerts: tuple[str, ...] = ()
            prev_gains: Mapping[str, object] | None = None  # None: no snapshot yet
            clock = SessionClock()
            while not (self._stop.is_set() and self._queue.empty()):
                try:
                    kind, item = self._queue.get(timeout=FLUSH_INTERVAL_S / 2)
                except queue.Empty:
                    kind = None
                if kind == "t":
                    if counter.chars >= self.segment_bytes:
                        ef.flush()
                        tf = self._rotate()
                        counter = _Counting(tf)
                        writer = csv.writer(counter)
                    before = (clock.t_s, clock.session_t_s)
                    session_t, restarted = clock.advance(item.t_s)
                    writer.writerow(snapshot_row(item, session_t))

                    def system(what: str, old: object, new: object) -> None:
                        self._system_event(ef, item.t_s, session_t, what, old, new)
                    if restarted:
                        system("flight_restart", {"t_s": before[0], "session_t_s": before[1]},
                               {"t_s": item.t_s, "session_t_s": session_t})
                    gains = dict(item.gains)
                    if prev_gains is None:  # the first snapshot: what is in force at the start
                        system("session_start", None, {
                            "format_version": FORMAT_VERSION, "source": self.source, "gains": gains,
                            "compensation": bool(item.compensation)})
                    else:
                        old, new = changed_gains(prev_gains, gains)
                        if new:
                            system("gains_in_force", old, new)
                    prev_gains = gains
                    alerts = tuple(item.alerts)
                    if alerts_cleared(prev_alerts, alerts):
                        system("alerts_cleared", list(prev_alerts), [])
                        fresh = alerts
                    else:
                        fresh = new_alerts(prev_alerts, alerts)
                    for alert in fresh:  # each alert becomes one event
                        system("alert", None, alert)
                    prev_alerts = alerts
                elif kind == "e":
                    event = {"wall_time": item["wall_time"], "t_s": item["t_s"],
                             "session_t_s": clock.event_time(item["t_s"]),
                             **{k: v for k, v in item.items() if k not in ("wall_time", "t_s")}}
                    ef.write(json.dumps(event, default=str) + "\n")
                if time.monotonic() - last_flush >= FLUSH_INTERVAL_S:
                    tf.flush()
                    ef.flush()
                    last_flush = time.monotonic()

    @staticmethod
    def _system_event(ef, t_s: float, session_t_s: float, what: str, old: object, new: object) -> None:
        ef.write(json.dumps({"wall_time": time.time(), "t_s": t_s, "session_t_s": session_t_s, "who": "system",
                             "what": what, "old": old, "new": new}, default=str) + "\n")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


# -- reading logs back ------------------------------------------------------------
def telemetry_parts(session_dir: Path | str) -> list[Path]:
    """A session's telemetry files in order: its closed segments (``telemetry-000N.csv.gz``,
    or the plain ``.csv`` while that one is being compressed), then ``telemetry.csv``."""
    d = Path(session_dir)
    segments: dict[int, Path] = {}
    try:
        names = os.listdir(d)
    except OSError:
        return []
    for name in names:
        m = _SEGMENT.fullmatch(name)
        if m is not None:
            n = int(m.group(1))
            if m.group(2) is None or n not in segments:  # the plain one, while both exist
                segments[n] = d / name
    parts = [segments[n] for n in sorted(segments)]
    if TELEMETRY in names:
        parts.append(d / TELEMETRY)
    return parts


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:  # a segment compressed and removed meanwhile
        return 0


def session_disk_bytes(session_dir: Path | str) -> int:
    """Bytes the session's files take (telemetry segments, events, tlog, session.json)."""
    d = Path(session_dir)
    try:
        return sum(_size(d / name) for name in os.listdir(d))
    except OSError:
        return 0


def list_sessions(log_dir: Path | str) -> list[dict]:
    out = []
    for d in sorted(Path(log_dir).glob("gustguard-*")):
        parts = telemetry_parts(d) if d.is_dir() else []
        if parts:
            out.append({"name": d.name, "telemetry_bytes": sum(_size(p) for p in parts),
                        "events_bytes": _size(d / "events.jsonl"),
                        "segments": sum(1 for p in parts if p.name != TELEMETRY),
                        "disk_bytes": session_disk_bytes(d)})
    return out


def open_part(path: Path):
    """A telemetry file as text (a ``.gz`` segment decompressed)."""
    if path.name.endswith(".gz"):
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8", newline="")
    return open(path, newline="", encoding="utf-8")


def _num(text: str) -> float | None:
    return None if text == "" else float(text)


def read_telemetry(path: Path | str) -> Iterator[Snapshot]:
    """Snapshots back from a telemetry file (``telemetry.csv`` or a ``.gz`` segment), or from a
    whole session when ``path`` is its folder: every segment in order (``telemetry_parts``).
    A torn last line from a killed writer is skipped."""
    path = Path(path)
    for part in (telemetry_parts(path) if path.is_dir() else [path]):
        with open_part(part) as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                continue
            for row in reader:
                if len(row) != len(header):
                    continue
                try:
                    yield _snapshot_from(dict(zip(header, row)))
                except ValueError:
                    continue


def _snapshot_from(r: dict[str, str]) -> Snapshot:
    def vec(name: str, n: int, optional: bool = True):
        # an empty cell is a non-finite value (a NaN sensor reading, as live): NaN in its place;
        # an optional vector with every cell empty was not reported (None, as live)
        vals = [_num(r[f"{name}_{i}"]) for i in range(n)]
        if optional and all(v is None for v in vals):
            return None
        return tuple(math.nan if v is None else v for v in vals)
    return Snapshot(
        t_s=float(r["t_s"]), source="replay", loop_hz=_num(r["loop_hz"]) or 0.0, compensation=r["compensation"] == "1",
        armed=r["armed"] == "1", mode=r["mode"], attitude_rad=vec("attitude_rad", 3, False),
        attitude_ref_rad=vec("attitude_ref_rad", 3, False), q_wxyz=vec("q_wxyz", 4, False),
        position_ned_m=vec("position_ned_m", 3, False), setpoint_ned_m=vec("setpoint_ned_m", 3, False),
        true_position_ned_m=vec("true_position_ned_m", 3), velocity_ned_m_s=vec("velocity_ned_m_s", 3, False),
        disturbance=vec("disturbance_rad_s2", 3), estimate=vec("estimate_rad_s2", 3), estimate_origin=r["estimate_origin"],
        wind=WindInfo(model=r["wind_model"] or None, speed_m_s=_num(r["wind_speed_m_s"]), gust_m_s=_num(r["wind_gust_m_s"]),
                      from_deg=_num(r["wind_from_deg"]), true_ned_m_s=vec("wind_true_ned_m_s", 3)),
        motor_thrust_n=vec("motor_thrust_n", 4) or (),
        session_t_s=_num(r.get("session_t_s") or ""),  # None before format 3 (no such column)
        wind_estimate=_wind_estimate_from(r, "wind_estimate"),
        vehicle_wind=_wind_estimate_from(r, "vehicle_wind"),
        mission=_mission_from(r),
    )


def _wind_estimate_from(r: dict[str, str], name: str) -> WindEstimateInfo | None:
    """The WindEstimateInfo of a row's four cells; None when not recorded (empty, or an older session)."""
    speed, from_deg = r.get(f"{name}_speed_m_s") or "", r.get(f"{name}_from_deg") or ""
    if speed == "" or from_deg == "":
        return None
    return WindEstimateInfo(float(speed), float(from_deg), r.get(f"{name}_valid") == "1",
                            origin=r.get(f"{name}_origin") or "onboard")


def _mission_from(r: dict[str, str]) -> "MissionStatus | None":
    """The recorded mission status; None where there was none (or the recording predates it)."""
    state = r.get("mission_state") or ""
    if not state:
        return None
    try:
        return MissionStatus(state=state, line=int(float(r["mission_line"])), lines=int(float(r["mission_lines"])),
                             photos_taken=int(float(r["mission_photos_taken"])),
                             photos_planned=int(float(r["mission_photos_planned"])),
                             eta_s=_num(r["mission_eta_s"]), progress=_num(r["mission_progress"]) or 0.0,
                             distance_flown_m=_num(r["mission_distance_flown_m"]) or 0.0,
                             end_action=r["mission_end_action"] or "hold")
    except (KeyError, ValueError):
        return None


def read_events(path: Path | str) -> list[dict]:
    out = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


