"""The flight process: the built-in simulator's loop (app/live/flight.py ``SimFlightLoop``) in a
process of its own, with its own GIL, so that nothing the server does for its clients (parsing
bodies, encoding JSON, the 3D view) can hold the loop up between two ticks.

The server's side is app/live/loop_process.py ``ProcessFlightLoop``. Two pipes join them:

- **commands** (duplex): the server sends ``(call id, method, args, kwargs)``; a small pool of
  threads here calls the loop's method and answers ``(call id, ok, value or error, order, snapshot)``
  with the snapshot published after it (what ``snapshot()`` must show once a command returns);
- **stream** (to the server): one message per published snapshot (``STREAM``, 100 Hz): its order
  (publishes so far, 0), the snapshot, the ticks' lateness since the last message, the tick and overrun counts, and
  what the live survey added (``MissionCursor``); first a ``HELLO`` with how this process scheduled
  its threads, then ``READY`` once the flight code is warm.

The loop's thread and the stream's sender run under SCHED_FIFO where allowed (app/live/realtime.py);
the heap built while warming up is frozen. Ctrl-C is the server's to handle: this process ignores
SIGINT (the server stops it) and exits when the server's end of a pipe closes (the server is gone).
"""
from __future__ import annotations

import concurrent.futures
import logging
import os
import queue
import signal
import sys
import threading
import time
from typing import Any

from app.live.flight import LoopConfig, SimFlightLoop
from app.live.realtime import freeze_heap, raise_loop_policy, raise_loop_priority, threads_by_setting

log = logging.getLogger(__name__)

HELLO, READY, STREAM = "hello", "ready", "stream"
SENDER_THREAD = "gustguard-loop-out"
QUEUE_MAX = 500  # snapshots waiting for the sender (5 s at 100 Hz): a stalled server loses the oldest
SWITCH_INTERVAL_S = 0.0005  # as the server's (app/cli/serve.py): the sender hands the GIL back quickly
COMMANDS = frozenset({"set_gains", "set_compensation", "set_wind", "reset", "set_paused", "set_speedup",
                      "inject_sensor_fault", "use_mission_ground", "start_mission", "abort_mission",
                      "mission_status", "mission_detail"})


class MissionCursor:
    """What of the loop's live survey the server has been sent: the mission (by identity), its photos and
    its track. ``update`` answers what to send now (None: nothing new)."""

    def __init__(self) -> None:
        self.mission = None
        self.photos = 0
        self.track_list = None
        self.track = 0

    def update(self, mission) -> dict | None:
        if mission is None:
            return None
        msg: dict[str, Any] = {}
        if mission is not self.mission:
            self.mission, self.photos, self.track_list, self.track = mission, 0, None, 0
            msg["new"] = {"plan": mission.plan, "config": mission.config, "end_action": mission.end_action,
                          "start_ned": mission.start_ned, "trajectory": mission.trajectory,
                          "planned_time_s": mission.planned_time_s}
        n_photos = len(mission.mission_photos)  # the loop appends the Photo first, then its MissionPhoto
        if n_photos > self.photos:
            msg["photos"] = (list(mission.photos[self.photos:n_photos]), list(mission.mission_photos[self.photos:n_photos]))
            self.photos = n_photos
        track = mission.track  # thinned: a new list, sent whole
        if track is not self.track_list:
            self.track_list, self.track = track, 0
            msg["track_reset"] = True
        n_track = len(track)
        if n_track > self.track or msg.get("track_reset"):
            msg["track"] = list(track[self.track:n_track])
            self.track = n_track
        return msg or None


def _error(exc: BaseException) -> tuple:
    """An exception as the server rebuilds it (app/live/loop_process.py ``rebuilt_error``): its class,
    message and, for a ParamError, its reasons (pickling it whole would lose them)."""
    return (type(exc).__module__, type(exc).__qualname__, str(exc), getattr(exc, "reasons", None))


class FlightProcess:
    """This process's loop, its command pool and its stream sender."""

    def __init__(self, commands, stream, config: LoopConfig, gains) -> None:
        self.commands, self.stream = commands, stream
        self.loop = SimFlightLoop(config, gains, build_now=False)
        self.out: queue.Queue = queue.Queue(maxsize=QUEUE_MAX)
        self.seq = 0  # snapshots published so far (the loop thread counts them)
        self.replies = 0  # commands answered so far
        self.reply_lock = threading.Lock()
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=4, thread_name_prefix="gustguard-loop-cmd")
        self.loop.add_listener(self._on_snapshot)
        self.loop.ready_hooks.append(self._on_ready)

    # -- the loop thread --------------------------------------------------------------
    def _on_snapshot(self, snap) -> None:
        self.seq += 1
        self._put((STREAM, (self.seq, 0), snap, self.loop.ticks, self.loop.overruns))

    def _on_ready(self) -> None:
        freeze_heap()  # what warming up built: no full collection walks it while the loop flies
        self._put((READY,))

    def _put(self, item) -> None:
        try:
            self.out.put_nowait(item)
        except queue.Full:  # the server stopped reading: the oldest goes
            try:
                self.out.get_nowait()
                self.out.put_nowait(item)
            except (queue.Empty, queue.Full):
                pass

    # -- the sender thread ------------------------------------------------------------
    def _send_stream(self) -> None:
        cursor = MissionCursor()
        sent_ticks = 0
        while True:
            item = self.out.get()
            if item is None:
                return
            if item[0] == STREAM:
                _kind, seq, snap, ticks, overruns = item
                lateness = self.loop.lateness_s
                new = min(ticks - sent_ticks, len(lateness))
                late = [lateness[-i] for i in range(new, 0, -1)]  # the newest: indexing, not a copy of 20 000
                sent_ticks = ticks
                item = (STREAM, seq, snap, late, ticks, overruns, cursor.update(self.loop.live_mission))
            try:
                self.stream.send(item)
            except (OSError, ValueError):  # the server is gone
                os._exit(0)

    # -- commands (the pool's threads) ------------------------------------------------
    def _answer(self, call_id: int, method: str, args: tuple, kwargs: dict) -> None:
        try:
            if method not in COMMANDS:
                raise AttributeError(f"the flight process has no command {method!r}")
            value, ok = getattr(self.loop, method)(*args, **kwargs), True
            if method == "set_gains":
                from app.control.gain_change import take_outcome

                value = (dict(value), take_outcome())  # a plain dict (Gains is read-only); the Gain-Change header
        except BaseException as exc:  # handed back to the caller
            value, ok = _error(exc), False
        self._reply(call_id, ok, value)

    def _reply(self, call_id: int, ok: bool, value) -> None:
        """The answer, with the snapshot published after the command and its place in the order of
        snapshots: (publishes so far, answers so far), read before the snapshot, so a publish in between
        is newer and wins; a later answer is newer than an earlier one."""
        with self.reply_lock:
            self.replies += 1
            seq = (self.seq, self.replies)
            reply = (call_id, ok, value, seq, self.loop.snapshot())
            try:
                self.commands.send(reply)
            except (OSError, ValueError):  # the server is gone
                os._exit(0)
            except Exception as exc:  # a value that cannot cross the pipe: the caller still gets an answer
                self.commands.send((call_id, False, _error(TypeError(f"the answer cannot be sent: {exc}")), seq, reply[4]))

    def serve(self) -> None:
        """Start the loop and the sender, then take commands until the server says stop or is gone."""
        self.loop.start()
        sender = threading.Thread(target=self._send_stream, name=SENDER_THREAD, daemon=True)
        sender.start()
        lines = threads_by_setting(raise_loop_priority()) + raise_loop_policy(threads=("gustguard-loop", SENDER_THREAD))
        self._put((HELLO, os.getpid(), lines))
        while True:
            try:
                msg = self.commands.recv()
            except (EOFError, OSError):  # the server is gone: nothing may fly on without it
                break
            if msg is None:  # stop
                break
            self.pool.submit(self._answer, *msg).add_done_callback(_log_failure)
        self.loop.stop()
        self.out.put(None)
        sender.join(timeout=2.0)
        self.pool.shutdown(wait=False, cancel_futures=True)


def _log_failure(future: concurrent.futures.Future) -> None:
    if future.exception() is not None:
        log.error("a command could not be answered: %r", future.exception())


def main(commands, stream, config: LoopConfig, gains, parent_pid: int) -> None:
    """The flight process's entry (``multiprocessing`` spawn target)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the server's: it stops this process
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # blocked by the server while it started us
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    from app.survey.dashboard import exit_with_parent

    exit_with_parent(parent_pid)  # a server killed with SIGKILL: this process goes too
    logging.basicConfig(level=logging.WARNING, format="gustguard flight process: %(message)s")
    FlightProcess(commands, stream, config, gains).serve()
    time.sleep(0.05)  # the last reply's bytes leave before the process does
