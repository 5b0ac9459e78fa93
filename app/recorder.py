"""Flight recorder: every session's telemetry and events on disk, written incrementally.

One folder per session under the log directory (``gustguard-YYYYmmdd-HHMMSS/``):
- ``telemetry.csv`` — one row per published snapshot (UTF-8 CSV with a header; SI units,
  angles in rad, disturbances in rad/s²; empty cell = unknown). Columns: ``COLUMNS``.
  The gains are not columns: they are events (below).
- ``events.jsonl`` — one JSON object per line: ``{"wall_time", "t_s", "who", "what", "old", "new"}``
  for every operator action and every alert. ``t_s`` is the flight time. Written by the
  recorder itself (``who`` = ``"system"``), from the snapshots it records:

  - ``"session_start"`` (format 2 on; once, with the session's first snapshot, whose ``t_s`` it
    carries): ``old`` null, ``new`` ``{"format_version": 2, "source": "sim" | "mavlink" | …,
    "gains": {name: value, …}, "compensation": bool}``: the gains in force at the start, every
    one the source reports (a MAVLink vehicle reports only those it has confirmed).
  - ``"gains_in_force"`` (format 2 on): the gains of a recorded snapshot differ from the
    previous one's, whoever changed them (an operator, the firmware's fault fallback turning
    ``comp_en`` off, a vehicle's parameter update): ``old``/``new`` ``{name: value}`` for the
    gains that changed only (null = not reported), ``t_s`` of the first snapshot showing them.
    So ``session_start`` + ``gains_in_force`` give the gains at any recorded moment; an
    operator's ``"gains"`` event says who asked for a change.
  - ``"alert"``: ``new`` = the alert text, ``t_s`` of the first snapshot that carried it.

  Format 1 sessions (before these two events existed) hold only the operator's ``"gains"``
  events: their gains before the first change of each are not in the record.
- ``session.json`` — source, start time, format version, columns.
A writer thread flushes both files to the OS at least every ``FLUSH_INTERVAL_S``, so a
process killed with SIGKILL loses at most that much. The loop only puts into a bounded queue.
"""
from __future__ import annotations

import csv
import json
import math
import queue
import threading
import time
from pathlib import Path
from typing import Callable, Iterator, Mapping

from app.snapshot import Snapshot, WindInfo

FORMAT_VERSION = 2  # 2: session_start and gains_in_force events (see above)
FLUSH_INTERVAL_S = 0.25
QUEUE_LIMIT = 10000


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
COLUMNS = [name for name, _ in COLUMN_GETTERS]


def snapshot_row(s: Snapshot) -> list[object]:
    row = []
    for _, get in COLUMN_GETTERS:
        v = get(s)
        row.append("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v)
    return row


def new_alerts(prev: tuple[str, ...], cur: tuple[str, ...]) -> tuple[str, ...]:
    """The alerts in ``cur`` that were not in ``prev``: sources keep their latest alerts in a
    bounded list (oldest dropped first, cleared on reset), so ``cur`` is some tail of ``prev``
    followed by the new ones. A repeated alert text is a new alert, not a duplicate."""
    if cur == prev:
        return ()
    for k in range(min(len(prev), len(cur)), 0, -1):
        if prev[-k:] == cur[:k]:
            return cur[k:]
    return cur


def _same(a: object, b: object) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))


def changed_gains(prev: Mapping[str, object], cur: Mapping[str, object]) -> tuple[dict, dict]:
    """``(old, new)``: the gains that differ between two snapshots, by name (None = not reported);
    both empty when nothing changed."""
    names = [k for k in cur if k not in prev or not _same(prev[k], cur[k])] + [k for k in prev if k not in cur]
    return {k: prev.get(k) for k in names}, {k: cur.get(k) for k in names}


class Recorder:
    """Writes one session; ``record`` and ``event`` are safe from any thread and never block."""

    def __init__(self, log_dir: Path | str, source: str) -> None:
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
        self._put(("e", {"wall_time": time.time(), "t_s": t_s, "who": who, "what": what, "old": old, "new": new}))

    def _put(self, item) -> None:
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    # -- writer thread -------------------------------------------------------------
    def _run(self) -> None:
        with open(self.session_dir / "telemetry.csv", "w", newline="", encoding="utf-8") as tf, \
                open(self.session_dir / "events.jsonl", "w", encoding="utf-8") as ef:
            writer = csv.writer(tf)
            writer.writerow(COLUMNS)
            tf.flush()
            last_flush = time.monotonic()
            prev_alerts: tuple[str, ...] = ()
            prev_gains: Mapping[str, object] | None = None  # None: no snapshot yet
            while not (self._stop.is_set() and self._queue.empty()):
                try:
                    kind, item = self._queue.get(timeout=FLUSH_INTERVAL_S / 2)
                except queue.Empty:
                    kind = None
                if kind == "t":
                    writer.writerow(snapshot_row(item))
                    gains = dict(item.gains)
                    if prev_gains is None:  # the first snapshot: what is in force at the start
                        self._system_event(ef, item.t_s, "session_start", None, {
                            "format_version": FORMAT_VERSION, "source": self.source, "gains": gains,
                            "compensation": bool(item.compensation)})
                    else:
                        old, new = changed_gains(prev_gains, gains)
                        if new:
                            self._system_event(ef, item.t_s, "gains_in_force", old, new)
                    prev_gains = gains
                    alerts = tuple(item.alerts)
                    for alert in new_alerts(prev_alerts, alerts):  # each alert becomes one event
                        self._system_event(ef, item.t_s, "alert", None, alert)
                    prev_alerts = alerts
                elif kind == "e":
                    ef.write(json.dumps(item, default=str) + "\n")
                if time.monotonic() - last_flush >= FLUSH_INTERVAL_S:
                    tf.flush()
                    ef.flush()
                    last_flush = time.monotonic()

    @staticmethod
    def _system_event(ef, t_s: float, what: str, old: object, new: object) -> None:
        ef.write(json.dumps({"wall_time": time.time(), "t_s": t_s, "who": "system", "what": what,
                             "old": old, "new": new}, default=str) + "\n")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


# -- reading logs back ------------------------------------------------------------
def list_sessions(log_dir: Path | str) -> list[dict]:
    out = []
    for d in sorted(Path(log_dir).glob("gustguard-*")):
        telemetry = d / "telemetry.csv"
        if d.is_dir() and telemetry.exists():
            out.append({"name": d.name, "telemetry_bytes": telemetry.stat().st_size,
                        "events_bytes": (d / "events.jsonl").stat().st_size if (d / "events.jsonl").exists() else 0})
    return out


def _num(text: str) -> float | None:
    return None if text == "" else float(text)


def read_telemetry(path: Path | str) -> Iterator[Snapshot]:
    """Snapshots back from a telemetry.csv (a torn last line from a killed writer is skipped)."""
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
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
    )


def read_events(path: Path | str) -> list[dict]:
    out = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


