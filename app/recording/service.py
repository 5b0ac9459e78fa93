"""The dashboard's flight recorder service: which session is being written, start/stop, and
how snapshots reach it.

What the service uses of its source is resolved once (``RECORDER`` capabilities,
app/live/capabilities.py): a source with snapshot listeners (the simulator loop) hands every
published snapshot to the recorder from its own thread (a non-blocking queue put); a source
without (a MAVLink link) is polled at ``POLL_HZ`` by a small thread, which records each new
snapshot once. A source with a telemetry log of its own (a MAVLink link's .tlog) writes it into
the session too.
The format is documented in ``app/recording/recorder.py``; logs are listed and served by ``app/api/ops.py``.
"""
from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Any, Optional

from app.live.capabilities import RECORDER, SNAPSHOT_LISTENERS, TELEMETRY_LOG, Capabilities
from app.live.snapshot import Snapshot
from app.recording.reader import session_disk_bytes
from app.recording.recorder import SEGMENT_BYTES, Recorder

log = logging.getLogger(__name__)
POLL_HZ = 50.0


class RecordingService:
    def __init__(self, log_dir: Path | str, source, enabled: bool = True, segment_bytes: int = SEGMENT_BYTES) -> None:
        self.log_dir = Path(log_dir)
        self.segment_bytes = segment_bytes  # telemetry.csv is rotated and gzipped at this size (app/recording/recorder.py)
        self.source = source  # the LIVE source (a replay is never recorded)
        self.capabilities = Capabilities.of(source, RECORDER)
        self.enabled_at_start = enabled
        self.recorder: Optional[Recorder] = None
        self._lock = threading.Lock()
        self._attached = False
        self._poll_stop = threading.Event()
        self._poll_thread: Optional[threading.Thread] = None

    # -- lifecycle --------------------------------------------------------------------
    def open(self) -> None:
        """Called once at server start: attach to the source; start a session if enabled."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        listeners = self.capabilities.get(SNAPSHOT_LISTENERS)
        if listeners is not None:
            listeners.add_listener(self._on_snapshot)
        else:
            self._poll_stop.clear()
            self._poll_thread = threading.Thread(target=self._poll, name="gustguard-recorder-poll", daemon=True)
            self._poll_thread.start()
        self._attached = True
        if self.enabled_at_start:
            self.start()

    def close(self) -> None:
        self._poll_stop.set()
        if self._poll_thread is not None:
            self._poll_thread.join(timeout=2.0)
            self._poll_thread = None
        self.stop()

    # -- recording control ---------------------------------------------------------------
    def start(self) -> str:
        """Start a new session (if none is being written); returns its name."""
        with self._lock:
            if self.recorder is None:
                self.recorder = Recorder(self.log_dir, getattr(self.source, "source", "unknown"),
                                         segment_bytes=self.segment_bytes)
                log.info("flight recorder: writing %s", self.recorder.session_dir)
                tlog = self.capabilities.get(TELEMETRY_LOG)
                if tlog is not None:  # a MAVLink link: its raw telemetry too
                    tlog.set_tlog(self.recorder.session_dir / "mavlink.tlog")
            return self.recorder.session_dir.name

    def stop(self) -> Optional[str]:
        with self._lock:
            rec, self.recorder = self.recorder, None
        if rec is None:
            return None
        tlog = self.capabilities.get(TELEMETRY_LOG)
        if tlog is not None:
            tlog.set_tlog(None)
        rec.close()
        log.info("flight recorder: closed %s", rec.session_dir)
        return rec.session_dir.name

    @property
    def recording(self) -> bool:
        return self.recorder is not None

    def status(self) -> dict:
        rec = self.recorder
        return {"recording": rec is not None, "session": None if rec is None else rec.session_dir.name,
                "log_dir": str(self.log_dir), "dropped": 0 if rec is None else rec.dropped,
                "session_bytes": None if rec is None else session_disk_bytes(rec.session_dir),
                "segments": None if rec is None else rec.segments, "segment_bytes": self.segment_bytes}

    # -- producers ---------------------------------------------------------------------
    def _on_snapshot(self, snap: Snapshot) -> None:
        rec = self.recorder
        if rec is not None:
            rec.record(snap)

    def event(self, who: str, what: str, old: Any = None, new: Any = None, t_s: Optional[float] = None) -> None:
        rec = self.recorder
        if rec is not None:
            rec.event(who, what, old, new, t_s=t_s)

    def _poll(self) -> None:
        period = 1.0 / POLL_HZ
        last = None
        while not self._poll_stop.wait(period):
            try:
                snap = self.source.snapshot()
            except Exception:
                continue
            if snap is not last:
                last = snap
                self._on_snapshot(snap)
