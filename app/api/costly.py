"""Work a request causes that costs more than a millisecond of CPU (a survey plan's preview, a
candidate gain set's margins, a recording's parse) runs here: in ONE spawned worker process at a
lower CPU priority, never in the server's process. In a thread of the server it would hold the
GIL for tens to hundreds of milliseconds at a time, and the flight loop, a thread of the same
process, would wait for it (a 0.6 s plan refusal dropped the 1 kHz loop to ~200 Hz).

``CostlyWork.run(fn, *args)`` submits ``fn(*args)`` (a module-level function; arguments and
result pickled) and awaits it without blocking the event loop. At most ``max_pending`` jobs are
queued or running, half of them for the jobs anyone may cause, the rest kept for the operator's;
one more is refused with ``WorkBusy`` (HTTP 429 with Retry-After, errors.py).
A job not done in ``timeout_s`` (queue time included) is answered with ``TimeoutError`` (HTTP 503);
it is not killed, since every job is bounded before it starts (a plan's photo count, a file's
size) and killing the worker would lose the other jobs in it. A worker that dies is replaced.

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
from typing import Any, Callable

from app.api.admission import operator_request

log = logging.getLogger(__name__)
WORKER_NICE = 10  # the worker yields the CPU to the flight loop's process when both want it
MAX_PENDING = 4
TIMEOUT_S = 30.0
PRELOADED = ("app.survey.dashboard", "app.recording.replay_frames", "app.control.margins_report")


class WorkBusy(RuntimeError):
    """Too many costly jobs are queued; ``retry_after_s``: when to try again."""

    def __init__(self, msg: str, retry_after_s: float = 1.0) -> None:
        super().__init__(msg)
        self.retry_after_s = retry_after_s


def _worker_init(parent_pid: int) -> None:
    """In the worker: lower priority, leave Ctrl-C to the server (it ends the worker), and
    exit when the server is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.nice(WORKER_NICE)
    except OSError:
        pass
    from app.survey.dashboard import exit_with_parent

    exit_with_parent(parent_pid)
    for module in PRELOADED:  # a request's first job does not wait for its imports
        importlib.import_module(module)


def _ready() -> bool:
    return True


def as_json(fn: Callable[..., Any], *args: Any) -> bytes:
    """``fn(*args)`` encoded as JSON bytes (run it in the worker: ``run(as_json, fn, ...)``)."""
    return json.dumps(fn(*args), allow_nan=False, separators=(",", ":")).encode("utf-8")


class CostlyWork:
    def __init__(self, max_pending: int = MAX_PENDING, timeout_s: float = TIMEOUT_S) -> None:
        self.max_pending = max_pending
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._pending = 0
        self.done = 0
        self.refused = 0

    def _executor(self) -> concurrent.futures.ProcessPoolExecutor:
        with self._lock:
            if self._pool is None:
                self._pool = concurrent.futures.ProcessPoolExecutor(
                    max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                    initializer=_worker_init, initargs=(os.getpid(),))
            return self._pool

    def warm(self) -> None:
        """Start the worker now (its imports take a second), so the first request does not wait."""
        self._executor().submit(_ready)

    @property
    def pending(self) -> int:
        return self._pending

    async def run(self, fn: Callable[..., Any], *args: Any, timeout_s: float | None = None,
                  operator: bool | None = None) -> Any:
        """``fn(*args)`` in the worker; ``timeout_s``: this job's limit (default: the pool's).
        ``operator``: an operator's job (a replay, margins) may also take the places kept free
        of the jobs anyone can cause (a viewer's plan preview: at most ``max_pending // 2`` of
        those); None: whether the request being handled carries the operator's token."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        if operator is None:
            operator = operator_request.get()
        limit = self.max_pending if operator else max(1, self.max_pending // 2)
        with self._lock:
            if self._pending >= limit:
                self.refused += 1
                raise WorkBusy(f"the server is busy with {self._pending} costly requests; try again shortly")
            self._pending += 1
        try:
            future = self._executor().submit(fn, *args)
        except BaseException:
            self._finished(None)
            raise
        future.add_done_callback(self._finished)  # a job given up on still holds its place until it ends
        try:
            return await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(future)), timeout_s)
        except asyncio.TimeoutError:
            future.cancel()  # still queued: never run; running: it ends by itself (every job is bounded)
            raise TimeoutError(f"the request's computation took over {timeout_s:g} s (the server is busy)") from None
        except concurrent.futures.process.BrokenProcessPool:
            self._replace()
            raise TimeoutError("the worker computing the request stopped; try again") from None

    def _finished(self, _future) -> None:
        with self._lock:
            self._pending -= 1
            self.done += 1

    def _replace(self, wait: bool = False) -> None:
        """Kill the worker (a new one starts with the next job)."""
        with self._lock:
            pool, self._pool = self._pool, None
        if pool is not None:
            _kill_workers(pool)
            pool.shutdown(wait=wait, cancel_futures=True)

    def close(self) -> None:
        self._replace(wait=True)


def _kill_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    for proc in list(getattr(pool, "_processes", {}).values()):  # shutdown() waits for a running job
        try:
            proc.kill()
        except (OSError, AttributeError):
            pass
