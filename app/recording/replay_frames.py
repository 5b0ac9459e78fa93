"""A recording's telemetry held compactly for a replay, and loaded where it cannot slow the loop.

A replay used to hold every row as a ``Snapshot`` object (~1 KB each: a 29-minute session of
174 000 rows took ~190 MB and 13 s of the server's CPU, in the flight loop's process). Here each
telemetry file (``telemetry.csv`` or a gzipped segment) is read by ``load_part`` — meant to run
in a worker process (app/api/costly.py), one job per file so the caller can show progress — into
a ``TelemetryPart``: the valid rows, re-written as CSV and zlib-compressed in chunks of
``CHUNK_ROWS`` (~8× smaller than the text), plus their flight and session times as float64
arrays. ``FrameStore`` is the replay's list of frames over those parts: ``store[i]`` decompresses
the chunk holding row i (the latest ``CACHED_CHUNKS`` are kept decoded) and builds its Snapshot.
A row is kept exactly when ``read_telemetry`` would yield it (same length as the header, parses).
"""
from __future__ import annotations

import collections
import csv
import dataclasses
import io
import math
import threading
import zlib
from pathlib import Path
from typing import Sequence

import numpy as np

from app.live.snapshot import Snapshot
from app.recording.columns import snapshot_from
from app.recording.reader import open_part, telemetry_parts

CHUNK_ROWS = 1000
CACHED_CHUNKS = 2  # the frame shown and the one the replay moves into next


@dataclasses.dataclass(frozen=True)
class TelemetryPart:
    header: tuple[str, ...]
    chunks: tuple[bytes, ...]  # zlib(CSV text of CHUNK_ROWS rows), the last one shorter
    t_s: np.ndarray
    session_t_s: np.ndarray  # NaN where the row has none (recorded before format 3)

    @property
    def rows(self) -> int:
        return len(self.t_s)

    @property
    def nbytes(self) -> int:
        return sum(len(c) for c in self.chunks) + self.t_s.nbytes + self.session_t_s.nbytes


def _compress(rows: list[list[str]]) -> bytes:
    text = io.StringIO()
    csv.writer(text).writerows(rows)
    return zlib.compress(text.getvalue().encode("utf-8"), 6)


def load_part(path: Path | str) -> TelemetryPart:
    """One telemetry file's valid rows (module docstring); an empty part for a file without a header."""
    with open_part(Path(path)) as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return TelemetryPart((), (), np.zeros(0), np.zeros(0))
        chunks, rows, t_s, session = [], [], [], []
        for row in reader:
            if len(row) != len(header):
                continue  # a torn last line from a killed writer
            try:
                snap = snapshot_from(dict(zip(header, row)))
            except ValueError:
                continue
            rows.append(row)
            t_s.append(snap.t_s)
            session.append(math.nan if snap.session_t_s is None else snap.session_t_s)
            if len(rows) == CHUNK_ROWS:
                chunks.append(_compress(rows))
                rows = []
        if rows:
            chunks.append(_compress(rows))
    return TelemetryPart(tuple(header), tuple(chunks), np.asarray(t_s, dtype=float), np.asarray(session, dtype=float))


def load_parts(session_dir: Path | str) -> list[TelemetryPart]:
    """Every telemetry file of a session, in order, in this process."""
    return [load_part(p) for p in telemetry_parts(session_dir)]


class FrameStore(Sequence[Snapshot]):
    """The frames of a recording (a read-only sequence of Snapshots), built on demand from
    compressed parts. ``session_t_s``: the session time of every frame (recorded or inferred),
    which each frame is given."""

    def __init__(self, parts: Sequence[TelemetryPart], session_t_s: np.ndarray) -> None:
        self._parts = [p for p in parts if p.rows]
        self._starts = np.cumsum([0] + [p.rows for p in self._parts])
        self.session_t_s = np.asarray(session_t_s, dtype=float)
        if len(self.session_t_s) != self._starts[-1]:
            raise ValueError("one session time per frame")
        self._cache: collections.OrderedDict = collections.OrderedDict()
        self._lock = threading.Lock()  # the stream, the API and the 3D view read frames from their own threads

    @property
    def nbytes(self) -> int:
        return sum(p.nbytes for p in self._parts) + self.session_t_s.nbytes

    def __len__(self) -> int:
        return int(self._starts[-1])

    def _rows(self, part: int, chunk: int) -> list[list[str]]:
        with self._lock:
            return self._rows_locked(part, chunk)

    def _rows_locked(self, part: int, chunk: int) -> list[list[str]]:
        key = (part, chunk)
        rows = self._cache.get(key)
        if rows is None:
            text = zlib.decompress(self._parts[part].chunks[chunk]).decode("utf-8")
            rows = list(csv.reader(io.StringIO(text, newline="")))
            self._cache[key] = rows
            while len(self._cache) > CACHED_CHUNKS:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        return rows

    def _frame(self, i: int) -> Snapshot:
        part = int(np.searchsorted(self._starts, i, side="right")) - 1
        j = i - int(self._starts[part])
        row = self._rows(part, j // CHUNK_ROWS)[j % CHUNK_ROWS]
        snap = snapshot_from(dict(zip(self._parts[part].header, row)))
        return dataclasses.replace(snap, session_t_s=float(self.session_t_s[i]))

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._frame(k) for k in range(*i.indices(len(self)))]
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError("frame index out of range")
        return self._frame(i)


def concat_times(parts: Sequence[TelemetryPart]) -> tuple[np.ndarray, np.ndarray]:
    """(flight times, recorded session times) of every row, in order."""
    if not parts:
        return np.zeros(0), np.zeros(0)
    return np.concatenate([p.t_s for p in parts]), np.concatenate([p.session_t_s for p in parts])


def recorded_times_usable(session_t_s: np.ndarray) -> bool:
    """The recorded session times can be played through: all finite and never going back."""
    return bool(len(session_t_s)) and bool(np.all(np.isfinite(session_t_s))) and bool(
        np.all(np.diff(session_t_s) >= 0))
