"""Reading recorded sessions back: a session's telemetry files in order (``telemetry_parts``: the
gzipped segments, then ``telemetry.csv``), its snapshots (``read_telemetry``) and events
(``read_events``), and the sessions of a log directory with their sizes (``list_sessions``)."""
from __future__ import annotations

import csv
import gzip
import io
import json
import os
import re
from pathlib import Path
from typing import Iterator

from app.live.snapshot import Snapshot
from app.recording.columns import snapshot_from

__all__ = ["TELEMETRY", "segment_name", "telemetry_parts", "session_disk_bytes", "list_sessions", "open_part",
           "read_telemetry", "read_events"]

TELEMETRY = "telemetry.csv"
_SEGMENT = re.compile(r"telemetry-(\d{4,})\.csv(\.gz)?")


def segment_name(n: int) -> str:
    """The plain file name of closed telemetry segment ``n`` (gzipped to this name + ``.gz``)."""
    return f"telemetry-{n:04d}.csv"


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
                    yield snapshot_from(dict(zip(header, row)))
                except ValueError:
                    continue


def read_events(path: Path | str) -> list[dict]:
    out = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out
