"""The built-in simulator flown in a process of its own (app/live/loop_child.py), as the server sees it.

``ProcessFlightLoop`` is the same source as ``SimFlightLoop`` (the Protocols of app/live/source.py:
FlightSource, Simulated, Missions, LoopTiming, SnapshotListeners) with the loop behind two pipes. The
loop then has a GIL of its own: a request's thread that holds the server's GIL, or loses its core
to another process while it holds it, no longer delays a tick (bench/bench_load.py, bench/RESULTS.md).

Commands are calls answered with the snapshot published after them, so ``snapshot()`` right after a
command shows it, as in-process. Snapshots, tick lateness and the live survey's photos and track
arrive on the stream at the publish rate; listeners (the flight recorder) are called from the
stream's reader thread. If the flight process ends, commands are refused with SourceUnavailable
saying how it ended, and the snapshot's loop rate is 0.
"""
from __future__ import annotations

import collections
import dataclasses
import importlib
import itertools
import logging
import multiprocessing
import os
import signal
import threading
import types
from typing import Any, Callable, Mapping

from app.control.gain_change import note_outcome
from app.control.params import Gains, ParamError
from app.live.flight import COMMAND_TIMEOUT_S, LoopConfig, SimFlightLoop
from app.live.loop_child import HELLO, READY, STREAM, main as child_main
from app.live.mission_mirror import MissionMirror
from app.live.sim_mission import mission_ground_key
from app.live.snapshot import Snapshot
from app.live.source import SourceUnavailable, WindSettings
from app.live.speedup import SPEEDUP
from app.survey.live_status import MissionPhoto, MissionStatus

log = logging.getLogger(__name__)

CALL_TIMEOUT_S = 3 * COMMAND_TIMEOUT_S + 1.0  # the loop's own waits (start, the gain pacing) and the pipe
STOP_TIMEOUT_S = 5.0


def rebuilt_error(module: str, qualname: str, message: str, reasons) -> BaseException:
    """The flight process's exception (loop_child ``_error``) as the caller's: the same class where it
    can be rebuilt from its message (ValueError, NotSupported, MissionBusy, ...), else RuntimeError."""
    if reasons is not None:
        return ParamError(list(reasons))
    try:
        cls = getattr(importlib.import_module(module), qualname)
        if isinstance(cls, type) and issubclass(cls, BaseException):
            return cls(message)
    except Exception:
        pass
    return RuntimeError(f"{qualname}: {message}")


class ProcessFlightLoop:
    """A FlightSource running the in-process simulator's loop in its own process (module docstring)."""

    source = "sim"

    def __init__(self, config: LoopConfig | None = None, gains: Gains | None = None) -> None:
        self.config = config or LoopConfig()
        self._gains = gains
        self._snapshot: Snapshot = SimFlightLoop(self.config, gains, build_now=False).snapshot()  # "starting"
        self._seq: tuple[int, int] = (0, 0)  # the order of the snapshot shown (loop_child ``_reply``)
        self._speedup = self.config.speedup
        self.ready_hooks: list[Callable[[], None]] = []
        self.scheduling: list[str] = []  # how the flight process scheduled its threads (its HELLO)
        self.ticks = 0
        self.overruns = 0
        self.lateness_s: collections.deque[float] = collections.deque(maxlen=20000)
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._ready = threading.Event()
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._calls: dict[int, list] = {}  # call id -> [Event, reply]
        self._ids = itertools.count(1)
        self._proc = None
        self._commands = None
        self._ended: str | None = None  # how the flight process ended (None: it flies, or not started)
        self._stopping = False
        self._mission: MissionMirror | None = None
        self._ground = None  # (key, terrain, check points) of the latest plan, as sent to the flight process
        self.child_pid: int | None = None  # the flight process (LoopTiming's process_id)

    # -- FlightSource -----------------------------------------------------------------
    def start(self) -> None:
        """Start the flight process (again, after ``stop``: a fresh vehicle at the pace asked last)."""
        if self._proc is not None and self._ended is None:
            return
        self._ended, self._stopping = None, False
        self._ready.clear()
        ctx = multiprocessing.get_context("spawn")  # never fork a process with threads
        ours, theirs = ctx.Pipe(duplex=True)
        stream_in, stream_out = ctx.Pipe(duplex=False)
        config = dataclasses.replace(self.config, speedup=self._speedup)  # set_speedup before start
        proc = ctx.Process(target=child_main, args=(theirs, stream_out, config, self._gains, os.getpid()),
                           name="gustguard-flight", daemon=True)
        # the process starts with SIGINT blocked (it ignores it once running): a Ctrl-C while it imports
        # is the server's alone, never a traceback from here
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        theirs.close()
        stream_out.close()
        self._proc, self._commands = proc, ours
        self.child_pid = proc.pid
        threading.Thread(target=self._read_replies, args=(ours, proc), name="gustguard-loop-replies",
                         daemon=True).start()
        threading.Thread(target=self._read_stream, args=(stream_in, proc), name="gustguard-loop-stream",
                         daemon=True).start()

    def stop(self) -> None:
        proc = self._proc
        if proc is None:
            return
        self._stopping = True
        try:
            with self._send_lock:
                self._commands.send(None)
        except (OSError, ValueError):
            pass
        proc.join(STOP_TIMEOUT_S)
        if proc.is_alive():
            proc.kill()
            proc.join(STOP_TIMEOUT_S)
        self._end(proc, f"the flight process was stopped (exit code {proc.exitcode})")
        self._commands.close()

    def snapshot(self) -> Snapshot:
        return self._snapshot

    def add_listener(self, callback: Callable[[Snapshot], None]) -> None:
        """Called from the stream's reader thread for every published snapshot; it must return quickly."""
        self._listeners.append(callback)

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        gains, outcome = self._call("set_gains", dict(changes))
        if outcome is not None:
            note_outcome(*outcome)  # this thread's Gain-Change header
        return types.MappingProxyType(gains)

    def set_compensation(self, enabled: bool) -> bool:
        return self._call("set_compensation", bool(enabled))

    def set_wind(self, wind: WindSettings) -> None:
        self._call("set_wind", wind)

    def reset(self) -> None:
        self._call("reset")

    def set_paused(self, paused: bool) -> None:
        self._call("set_paused", bool(paused))

    def set_speedup(self, speedup: float) -> float:
        SPEEDUP.check(speedup)  # ValueError before anything is sent
        self._speedup = self._call("set_speedup", speedup) if self._proc is not None else speedup
        return self._speedup

    def inject_sensor_fault(self, field: str, value: float, duration_s: float = 0.05) -> None:
        self._call("inject_sensor_fault", field, value, duration_s)

    # -- Simulated --------------------------------------------------------------------
    @property
    def speedup(self) -> float:
        return self._speedup

    @property
    def process_id(self) -> int | None:
        return self.child_pid

    @property
    def ready(self) -> bool:
        return self._ready.is_set()

    @property
    def baseline(self):
        return self.config.baseline

    @property
    def gains(self) -> Gains:
        return types.MappingProxyType(dict(self._snapshot.gains))

    @property
    def live_mission(self) -> MissionMirror | None:
        return self._mission

    # -- Missions ---------------------------------------------------------------------
    def use_mission_ground(self, config, plan, terrain, checks) -> None:
        self._call("use_mission_ground", config, plan, terrain, checks)
        self._ground = (mission_ground_key(config, plan), terrain, checks)

    def start_mission(self, plan, end_action: str = "hold", config=None, without_photos: bool = False) -> MissionStatus:
        from app.survey.config import SurveyConfig
        from app.survey.mission_ground import mission_ground

        config = config or SurveyConfig()
        if self._ground is None or self._ground[0] != mission_ground_key(config, plan):  # built here, not there
            self.use_mission_ground(config, plan, *mission_ground(config, plan))
        return self._call("start_mission", plan, end_action, config, without_photos)

    def abort_mission(self) -> MissionStatus:
        return self._call("abort_mission")

    def mission_status(self) -> MissionStatus:
        return self._call("mission_status")

    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]:
        m = self._mission
        return [] if m is None else m.photos_since(since_index)

    def mission_detail(self) -> dict:
        return self._call("mission_detail")

    # -- the pipes --------------------------------------------------------------------
    def _call(self, method: str, *args: Any) -> Any:
        if self._proc is None:
            raise SourceUnavailable("the flight process is not started")
        if self._ended is not None:
            raise SourceUnavailable(self._ended)
        call_id = next(self._ids)
        slot = [threading.Event(), None]
        with self._lock:
            self._calls[call_id] = slot
        try:
            with self._send_lock:
                self._commands.send((call_id, method, args, {}))
            if not slot[0].wait(CALL_TIMEOUT_S):
                raise TimeoutError(f"the flight process did not answer {method} in time")
        except (OSError, ValueError) as exc:
            raise SourceUnavailable(f"the flight process cannot be reached ({exc})")
        finally:
            with self._lock:
                self._calls.pop(call_id, None)
        reply = slot[1]
        if reply is None:  # it ended meanwhile
            raise SourceUnavailable(self._ended or "the flight process ended")
        _id, ok, value, seq, snap = reply
        if not ok:
            raise rebuilt_error(*value)
        return value

    def _received(self, conn, proc):
        """What ``conn`` brings from the flight process ``proc``, until it closes (then: ``_end``)."""
        while True:
            try:
                yield conn.recv()
            except (EOFError, OSError, ValueError):
                self._end(proc, None)
                return

    def _read_replies(self, commands, proc) -> None:
        for reply in self._received(commands, proc):
            call_id, _ok, _value, seq, snap = reply
            self._accept(seq, snap)  # before the caller wakes: snapshot() shows the command's effect
            with self._lock:
                slot = self._calls.get(call_id)
            if slot is not None:
                slot[1] = reply
                slot[0].set()

    def _read_stream(self, stream, proc) -> None:
        for msg in self._received(stream, proc):
            kind = msg[0]
            if kind == STREAM:
                self._on_stream(*msg[1:])
            elif kind == HELLO:
                _kind, _pid, lines = msg
                self.scheduling.extend(f"flight process: {line}" for line in lines)
            elif kind == READY:
                self._ready.set()
                for hook in self.ready_hooks:
                    try:
                        hook()
                    except Exception:
                        log.exception("a loop-ready hook failed")

    def _on_stream(self, seq: tuple[int, int], snap: Snapshot, late: list, ticks: int, overruns: int, mission: dict | None) -> None:
        self.lateness_s.extend(late)
        self.ticks, self.overruns = ticks, overruns
        if mission is not None:
            if "new" in mission:
                ground = self._ground or (None, None, None)
                self._mission = MissionMirror(mission["new"], terrain=ground[1], check_points=ground[2])
            self._mission.update(mission)
        if self._mission is not None and snap.mission is not None:
            self._mission.set_status(snap.mission)
        if self._accept(seq, snap):
            for cb in self._listeners:
                try:
                    cb(snap)
                except Exception:  # a consumer must never stop the stream
                    pass

    def _accept(self, seq: tuple[int, int], snap: Snapshot) -> bool:
        with self._lock:
            if seq <= self._seq:
                return False
            self._seq, self._snapshot = seq, snap
            return True

    def _end(self, proc, why: str | None) -> None:
        """The flight process ``proc`` is gone (stopped, or ended on its own): refuse commands, say so
        (nothing, if a newer one flies already)."""
        with self._lock:
            if self._ended is not None or proc is not self._proc:
                return
            if why is None and self._stopping:
                why = "the flight process was stopped"
            elif why is None:
                if proc is not None:
                    proc.join(1.0)
                why = f"the flight process ended (exit code {proc.exitcode if proc is not None else None})"
                log.error("%s: the simulator no longer flies", why)
            self._ended = why
            self._snapshot = dataclasses.replace(self._snapshot, loop_hz=0.0)
            slots = list(self._calls.values())
        for event, _reply in slots:
            event.set()
