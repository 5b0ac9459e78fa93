"""Work a request causes that costs more than a millisecond of CPU (a survey plan's preview, a
candidate gain set's margins, a recording's parse, a mission's terrain) runs here: in spawned
worker processes at a lower CPU priority, never in the server's process. In a thread of the
server it would hold the GIL for tens to hundreds of milliseconds at a time, and the flight loop,
a thread of the same process, would wait for it (a 0.6 s plan refusal dropped the 1 kHz loop to
~200 Hz).

Two lanes, one worker process each: the jobs anyone may cause (a viewer's plan preview) and the
operator's (margins, replays, missions, the operator's plans). An operator's job never waits
behind a viewer's: with one shared worker, margins (~50 ms of work) waited up to 2 s behind
queued 10 000-photo previews.

``CostlyWork.run(fn, *args)`` submits ``fn(*args)`` (a module-level function; arguments and
result pickled) and awaits it without blocking the event loop. At most ``max_pending`` jobs are
queued or running in the operator's lane and ``max_pending // 2`` in the viewers'; one more is
refused with ``WorkBusy`` (HTTP 429 with Retry-After, errors.py).
A job not done in ``timeout_s`` (queue time included) is answered with ``TimeoutError`` (HTTP 503);
it is not killed, since every job is bounded before it starts (a plan's photo count, a file's
size) and killing the worker would lose the other jobs in it. A worker that dies is replaced.

Memory: a worker whose resident memory is over ``rss_limit_mb`` once its lane is idle is
replaced by a fresh one (started and warmed first, so no job waits for its imports): Python
gives little of a large job's heap back to the system, so without this a worker keeps the
high-water mark of the largest job it ever ran.

Results meant for an HTTP answer are best encoded to JSON bytes in the worker (``as_json``):
FastAPI's encoder on a 10 000-photo plan is ~150 ms of the server's CPU.
"""
from __future__ import annotations

import asyncio
import concurrent.futures
import importlib
import json
import logging
import multiprocessing
import os
import signal
import threading
from pathlib import Path
from typing import Any, Callable

from app.api.admission import operator_request

log = logging.getLogger(__name__)
# each worker's nice value above the server's (app/server.py raises the server's where it may): a viewer's
# job yields the CPU to everything else; an operator's (margins: ~50 ms of work) yields to the flight loop
# but not to the machine's other processes, or it waited seconds behind them on a busy box
WORKER_NICE_ABOVE_SERVER = {"viewer": 20, "operator": 3, "bulk": 5}
BULK_IDLE_EXIT_S = 10.0  # the bulk worker (a replay's parse) ends once idle this long: its memory goes back
MAX_PENDING = 4
TIMEOUT_S = 30.0
WORKER_RSS_LIMIT_MB = 450.0  # a fresh worker with its modules loaded is ~150 MB
PRELOADED = ("app.survey.dashboard", "app.recording.replay_frames", "app.control.margins_report")
LANES = ("viewer", "operator")


class WorkBusy(RuntimeError):
    """Too many costly jobs are queued; ``retry_after_s``: when to try again."""

    def __init__(self, msg: str, retry_after_s: float = 1.0) -> None:
        super().__init__(msg)
        self.retry_after_s = retry_after_s


def _worker_init(parent_pid: int, nice_above: int, preload: tuple[str, ...]) -> None:
    """In the worker: a nice value ``nice_above`` the server's (a lower priority; at most 19),
    leave Ctrl-C to the server (it ends the worker), exit when the server is gone, import
    ``preload``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:  # a spawned process starts with the nice value of the server's thread that started it
        os.setpriority(os.PRIO_PROCESS, 0, min(19, os.getpriority(os.PRIO_PROCESS, os.getppid()) + nice_above))
    except (OSError, AttributeError):
        pass
    from app.survey.dashboard import exit_with_parent

    exit_with_parent(parent_pid)
    for module in preload:  # a request's first job does not wait for its imports
        importlib.import_module(module)


def _ready() -> bool:
    return True


def as_json(fn: Callable[..., Any], *args: Any) -> bytes:
    """``fn(*args)`` encoded as JSON bytes (run it in the worker: ``run(as_json, fn, ...)``)."""
    return json.dumps(fn(*args), allow_nan=False, separators=(",", ":")).encode("utf-8")


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` (MB; 0 if unknown)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0.0


def _new_pool(nice_above: int, preload: tuple[str, ...]) -> concurrent.futures.ProcessPoolExecutor:
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                                  initializer=_worker_init, initargs=(os.getpid(), nice_above, preload))
    pool.submit(_ready)  # start the worker now (its imports take a second), so a job does not wait
    return pool


def worker_pids(pool: concurrent.futures.ProcessPoolExecutor | None) -> list[int]:
    return [p.pid for p in list(getattr(pool, "_processes", {}).values()) if p.pid is not None]


class _Lane:
    """One worker process and the count of its jobs queued or running."""

    def __init__(self, name: str, limit: int, rss_limit_mb: float, preload: tuple[str, ...],
                 idle_exit_s: float | None = None) -> None:
        """``idle_exit_s``: end the worker once idle this long (None: keep it, warm)."""
        self.name, self.limit, self.rss_limit_mb, self.preload = name, limit, rss_limit_mb, preload
        self.idle_exit_s = idle_exit_s
        self.exited = 0
        self.lock = threading.Lock()
        self.pool: concurrent.futures.ProcessPoolExecutor | None = None
        self.pending = 0
        self.recycled = 0
        self._recycling = False

    def executor(self) -> concurrent.futures.ProcessPoolExecutor:
        with self.lock:
            if self.pool is None:
                self.pool = _new_pool(WORKER_NICE_ABOVE_SERVER[self.name], self.preload)
            return self.pool

    def finished(self, _future) -> None:
        with self.lock:
            self.pending -= 1
            idle_and_big = (self.pending == 0 and self.idle_exit_s is None and not self._recycling and self.pool is not None
                            and sum(rss_mb(p) for p in worker_pids(self.pool)) > self.rss_limit_mb)
            if idle_and_big:
                self._recycling = True
            idle_pool = self.pool if self.pending == 0 and self.idle_exit_s is not None else None
        if idle_pool is not None:
            timer = threading.Timer(self.idle_exit_s, self._exit_if_idle, args=(idle_pool,))
            timer.daemon = True
            timer.start()
        elif idle_and_big:  # not in this thread: it is the pool's own manager
            threading.Thread(target=self._recycle, name=f"costly-{self.name}-recycle", daemon=True).start()

    def _exit_if_idle(self, pool) -> None:
        with self.lock:
            if self.pool is not pool or self.pending:
                return  # busy again (or already replaced)
            self.pool = None
            self.exited += 1
        pool.shutdown(wait=True)

    def _recycle(self) -> None:
        """A fresh, warm worker takes the jobs from now on; the old one ends once its jobs are done."""
        try:
            fresh = _new_pool(WORKER_NICE_ABOVE_SERVER[self.name], self.preload)
            try:
                fresh.submit(_ready).result(timeout=120)
            except Exception:
                fresh.shutdown(wait=False, cancel_futures=True)
                return
            with self.lock:
                old, self.pool = self.pool, fresh
                self.recycled += 1
            log.info("costly work (%s): worker over %.0f MB replaced by a fresh one", self.name, self.rss_limit_mb)
            if old is not None:
                old.shutdown(wait=True)
        finally:
            self._recycling = False

    def replace(self, wait: bool = False) -> None:
        """Kill the worker (a new one starts with the next job)."""
        with self.lock:
            pool, self.pool = self.pool, None
        if pool is not None:
            _kill_workers(pool)
            pool.shutdown(wait=wait, cancel_futures=True)


class CostlyWork:
    def __init__(self, max_pending: int = MAX_PENDING, timeout_s: float = TIMEOUT_S,
                 rss_limit_mb: float = WORKER_RSS_LIMIT_MB, preload: tuple[str, ...] = PRELOADED) -> None:
        """``preload``: modules each worker imports when it starts."""
        self.max_pending = max_pending
        self.timeout_s = timeout_s
        self.lanes = {"viewer": _Lane("viewer", max(1, max_pending // 2), rss_limit_mb, preload),
                      "operator": _Lane("operator", max_pending, rss_limit_mb, preload),
                      "bulk": _Lane("bulk", max_pending, rss_limit_mb, preload, idle_exit_s=BULK_IDLE_EXIT_S)}
        self._lock = threading.Lock()
        self.done = 0
        self.refused = 0

    def warm(self) -> None:
        """Start the kept workers now (their imports take a second), so the first request does not wait."""
        for lane in self.lanes.values():
            if lane.idle_exit_s is None:
                lane.executor()

    @property
    def pending(self) -> int:
        return sum(lane.pending for lane in self.lanes.values())

    def worker_pids(self) -> dict[str, list[int]]:
        return {name: worker_pids(lane.pool) for name, lane in self.lanes.items()}

    async def run(self, fn: Callable[..., Any], *args: Any, timeout_s: float | None = None,
                  operator: bool | None = None, bulk: bool = False) -> Any:
        """``fn(*args)`` in a worker; ``timeout_s``: this job's limit (default: the pool's).
        ``operator``: an operator's job (margins, a mission's ground) runs in the operator's lane,
        never behind the jobs anyone can cause (a viewer's plan preview); None: whether the
        request being handled carries the operator's token. ``bulk``: an operator's long job (a
        replay's parse, seconds to minutes) runs in a worker of its own, started for it and ended
        once idle for BULK_IDLE_EXIT_S, so the operator's short jobs do not queue behind it."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        if operator is None:
            operator = operator_request.get()
        lane = self.lanes["bulk" if bulk else "operator" if operator else "viewer"]
        with lane.lock:
            if lane.pending >= lane.limit:
                with self._lock:
                    self.refused += 1
                raise WorkBusy(f"the server is busy with {lane.pending} costly requests; try again shortly")
            lane.pending += 1
        try:
            future = lane.executor().submit(fn, *args)
        except BaseException:
            self._finished(lane, None)
            raise
        future.add_done_callback(lambda f: self._finished(lane, f))  # a job given up on holds its place until it ends
        try:
            return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(future)), timeout_s)
        except asyncio.TimeoutError:
            future.cancel()  # still queued: never run; running: it ends by itself (every job is bounded)
            raise TimeoutError(f"the request's computation took over {timeout_s:g} s (the server is busy)") from None
        except concurrent.futures.process.BrokenProcessPool:
            lane.replace()
            raise TimeoutError("the worker computing the request stopped; try again") from None

    def _finished(self, lane: _Lane, future) -> None:
        with self._lock:
            self.done += 1
        lane.finished(future)

    def close(self) -> None:
        for lane in self.lanes.values():
            lane.replace(wait=True)


def _kill_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    for proc in list(getattr(pool, "_processes", {}).values()):  # shutdown() waits for a running job
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass
