"""The dashboard process: FastAPI (API + static page) on uvicorn, the viser 3D view on its own
port, and the flight source, all started in the FastAPI lifespan and stopped on shutdown
(uvicorn turns SIGINT/SIGTERM into a graceful shutdown)."""
from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import os
import threading
from pathlib import Path

from fastapi import FastAPI
from fastapi.concurrency import run_in_threadpool
from fastapi.staticfiles import StaticFiles

from app.api import helping, margins_route, mission_routes, ops, routes, stream, sweep_routes, vehicle_routes
from app.api.docs_offline import install_favicon, offline_docs_app
from app.api.admission import Admission, AdmissionLimits
from app.api.body_guard import JsonBodyGuard
from app.api.costly import CostlyWork
from app.api.errors import install_error_handlers
from app.api.stream import STREAM_HZ, StreamHub
from app.auth import AccessPolicy, OperatorOnly, document_security
from app.live.capabilities import SIMULATED
from app.live.cpu_latency import hold_cpu_latency
from app.live.holder import SourceHolder
from app.recording.service import RecordingService
from app.live.source import FlightSource
from app.survey.dashboard import SurveyService, survey_router

log = logging.getLogger(__name__)
STATIC_DIR = Path(__file__).resolve().parent.parent / "static"


def create_app(source: FlightSource, viser_port: int | None = 8080, viser_host: str = "127.0.0.1",
               stream_hz: float = STREAM_HZ, static_dir: Path | None = STATIC_DIR, *,
               policy: AccessPolicy | None = None, log_dir: Path | None = None, record: bool = True,
               fault_injection: bool = False, log_segment_bytes: int | None = None,
               sweep_dir: Path | None = None, limits: AdmissionLimits | None = None) -> FastAPI:
    """The ASGI app. ``viser_port=None`` runs without the 3D view; 0 picks a free port.

    ``policy``: who may act (app/auth.py). Without one, a random token nobody knows is made:
    fail-closed, every operator action is refused. ``log_dir``: the flight recorder's folder
    (None: no recorder, no /api/logs); ``record``: start writing a session at start-up.
    ``fault_injection``: enable POST /api/debug/inject (drills and tests only).
    ``log_segment_bytes``: rotate and gzip the telemetry at this size (None: app.recording.recorder.SEGMENT_BYTES).
    ``sweep_dir``: the folder of the latest ``gustguard sweep --out`` the page's sweep card shows.
    ``limits``: the anonymous callers' request budgets (app/api/admission.py; default AdmissionLimits())."""
    if policy is None:
        policy = AccessPolicy.from_options("127.0.0.1", None, False, environ={})
    live = source
    segment = {} if log_segment_bytes is None else {"segment_bytes": log_segment_bytes}
    recording = RecordingService(log_dir, live, enabled=record, **segment) if log_dir is not None else None
    source = SourceHolder(live, journal=recording.event if recording is not None else None)
    survey = SurveyService()
    costly = CostlyWork()  # plans, margins and recordings are computed in its worker process
    view_cls = None
    if viser_port is not None:
        from app.view import DashboardView as view_cls  # viser is only needed with the view

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        view = None
        hub_task = None
        cpu_latency = None
        try:
            if view_cls is not None:  # before the loop starts: building the scene would make it stumble
                view = view_cls(source, host=viser_host, port=viser_port, policy=policy, survey=survey)
                await run_in_threadpool(view.start)
                app.state.viser_port = view.port
                app.state.view = view
            if recording is not None:  # before the loop starts, so the log begins at t = 0
                await run_in_threadpool(recording.open)
            costly.warm()
            freeze_heap()
            sim = source.live_capabilities.get(SIMULATED)  # a loop that warms up in its thread (first start)
            if sim is not None and not sim.ready:
                sim.ready_hooks.append(freeze_heap)  # what it built while warming joins the frozen start-up heap
            source.start()
            scheduling = threads_by_setting(raise_loop_priority()) + raise_loop_policy()
            if sim is not None:  # the simulator's 1 kHz loop: idle CPUs must wake it on time (app/live/cpu_latency.py)
                cpu_latency, line = hold_cpu_latency()
                scheduling.append(line)
            app.state.loop_scheduling = scheduling  # GET /api/debug/loop says it
            hub_task = asyncio.create_task(app.state.hub.run(), name="gustguard-stream")
            yield
        finally:
            if hub_task is not None:
                hub_task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await hub_task
            if view is not None:
                await run_in_threadpool(view.stop)
            await run_in_threadpool(source.stop)
            if cpu_latency is not None:
                cpu_latency.release()
            if recording is not None:
                await run_in_threadpool(recording.close)
            survey.close()
            costly.close()
            log.info("gustguard stopped: view, flight source and recorder closed")

    app = offline_docs_app(title="gustguard", version="0.1.0", lifespan=lifespan,  # /docs without a CDN
                  description="Operator dashboard API: flight state, gains, compensation switch, simulator wind, "
                              "and a WebSocket stream of the state (WS /api/stream).")
    app.state.source = source  # the SourceHolder: live flight, or a replay
    app.state.live_source = live
    app.state.policy = policy
    app.state.recording = recording
    app.state.viser_port = None
    app.state.loop_scheduling = []
    app.state.sweep_dir = sweep_dir
    app.state.hub = StreamHub(source, stream_hz)
    app.state.costly = costly
    app.state.helping = helping.HelpingTally()  # compensation on vs off, fed by the stream (GET /api/helping)
    app.state.hub.observers.append(app.state.helping.feed)
    install_error_handlers(app)
    app.include_router(routes.router)
    app.include_router(ops.router)
    if fault_injection:
        app.include_router(ops.inject_router)
    app.include_router(stream.router)
    app.include_router(helping.router)
    install_favicon(app, STATIC_DIR / "favicon.ico")
    app.include_router(vehicle_routes.router)
    app.include_router(margins_route.router)
    app.include_router(sweep_routes.router)
    app.include_router(mission_routes.router)  # the live survey (issue 12)
    app.include_router(survey_router(survey, costly))  # before the static mount at "/", which would shadow it
    if viser_port is not None:  # the 3D view behind this port too (/viser/…), before the static mount
        from app.view.proxy import viser_proxy_router
        app.include_router(viser_proxy_router())
    app.add_middleware(JsonBodyGuard)  # inside the access control: a viewer is refused for the token first
    app.add_middleware(OperatorOnly, policy=policy, on_refused=_refusal_logger(source))
    app.add_middleware(Admission, policy=policy, limits=limits)  # outermost: a 429 costs next to nothing
    document_security(app, policy)
    if static_dir is not None:
        if not (static_dir / "index.html").is_file():
            raise FileNotFoundError(f"the dashboard page is missing: {static_dir / 'index.html'}")
        app.mount("/", StaticFiles(directory=static_dir, html=True), name="static")
    return app


def freeze_heap() -> None:
    """Move everything built at start-up (~200k objects: FastAPI, viser, numba, the scene) out of
    the cyclic garbage collector's reach. Without it, each full (gen-2) collection walks them
    all, holding the GIL for 20–100 ms: the loop's worst ticks under load (bench/bench_load.py:
    p99.9 tick lateness 87 ms → 3 ms with 20 stream + 3 viser clients).
    ``GUSTGUARD_GC_FREEZE=0`` skips it (to measure the difference)."""
    if os.environ.get("GUSTGUARD_GC_FREEZE", "1") == "0":
        return
    gc.collect()
    gc.freeze()
    log.info("gc: %d start-up objects frozen", gc.get_freeze_count())


LOOP_THREADS = ("gustguard-loop", "gustguard-mavlink-io")  # the flight loop; the MAVLink link's I/O
LOOP_NICE = -10  # ~9x the CPU share of a nice-0 thread when both want it
LOOP_POLICY = "fifo"  # the simulator's loop thread: real-time, above every normal thread (raise_loop_policy)
REALTIME_THREADS = ("gustguard-loop",)  # not the MAVLink I/O thread: a flood of datagrams would keep it busy
LOOP_RT_PRIORITY = 1  # the lowest real-time priority: above all normal threads, below the kernel's own


def raise_loop_priority(nice: int | None = None, scope: str | None = None) -> list[str]:
    """Give the flight loop a higher CPU priority than the machine's other processes: on a busy
    2-core box it otherwise waits its turn behind them (tick lateness p99 of several ms).
    ``scope="process"`` (default): every thread of the server's process, since a request's
    thread that holds the GIL when it is descheduled holds up the loop too (the loop waits for
    the GIL); the costly work runs in worker processes at their own lower priority
    (app/api/costly.py). ``"loop"``: only ``LOOP_THREADS``. Needs CAP_SYS_NICE (root, or
    ``docker run --cap-add SYS_NICE``); without it the process keeps the normal priority and a
    log line says so. ``GUSTGUARD_LOOP_NICE`` (0: leave it) and ``GUSTGUARD_LOOP_PRIORITY_SCOPE``
    override the defaults. Returns what was done, one line per thread."""
    if nice is None:
        try:
            nice = int(os.environ.get("GUSTGUARD_LOOP_NICE", LOOP_NICE))
        except ValueError:
            log.warning("GUSTGUARD_LOOP_NICE=%r is not an integer: using %d", os.environ["GUSTGUARD_LOOP_NICE"], LOOP_NICE)
            nice = LOOP_NICE
    scope = scope or os.environ.get("GUSTGUARD_LOOP_PRIORITY_SCOPE", "process")
    done: list[str] = []
    if nice == 0 or not hasattr(os, "setpriority"):
        return done
    threads = [(t.name, t.native_id) for t in threading.enumerate()
               if t.native_id is not None and (scope == "process" or t.name in LOOP_THREADS)]
    if scope == "process":  # threads Python does not know (viser's, uvicorn's) too; new ones inherit it
        known = {tid for _name, tid in threads}
        try:
            threads += [("thread", int(tid)) for tid in os.listdir("/proc/self/task") if int(tid) not in known]
        except OSError:
            pass
    for name, tid in threads:
        try:  # Linux: a thread's nice value is its own (PRIO_PROCESS with the thread id)
            os.setpriority(os.PRIO_PROCESS, tid, nice)
            done.append(f"{name}: nice {nice}")
        except OSError as exc:
            done.append(f"{name}: normal priority ({exc.strerror}; needs CAP_SYS_NICE)")
            break
    if done:
        log.info("flight priority: %s", "; ".join(done[:3]) + (f" and {len(done) - 3} more" if len(done) > 3 else ""))
    return done


def threads_by_setting(lines: list[str]) -> list[str]:
    """``["name: setting", ...]`` (one per thread) as one line per setting, with its threads' count."""
    counts: dict[str, int] = {}
    for line in lines:
        setting = line.split(": ", 1)[-1]
        counts[setting] = counts.get(setting, 0) + 1
    return [f"{setting} ({n} thread{'s' if n > 1 else ''})" for setting, n in counts.items()]


def raise_loop_policy(policy: str | None = None) -> list[str]:
    """Put the simulator's loop thread (``REALTIME_THREADS``) under the real-time policy SCHED_FIFO, priority
    ``LOOP_RT_PRIORITY``: woken from its sleep, the loop then runs at once instead of waiting
    for the scheduler to give its core back (bench/bench_load.py with 20 hostile clients: tick
    lateness p99 ~2.0 ms with nice −10 alone, ~1.1 ms with it). The loop sleeps between ticks and
    shares the GIL, so it takes ~a third of one core; behind, it still rests (app/live/flight.py
    MAX_BUSY_S), so it never keeps a core from the rest. Needs CAP_SYS_NICE (or an
    RLIMIT_RTPRIO); without it the threads keep the normal policy and a line says so.
    ``GUSTGUARD_LOOP_POLICY=normal`` (or ``policy="normal"``) leaves them under the normal one."""
    policy = policy or os.environ.get("GUSTGUARD_LOOP_POLICY", LOOP_POLICY)
    if policy not in ("fifo", "normal"):
        log.warning("GUSTGUARD_LOOP_POLICY=%r is neither fifo nor normal: using %s", policy, LOOP_POLICY)
        policy = LOOP_POLICY
    if policy == "normal" or not hasattr(os, "sched_setscheduler"):
        return []
    done = []
    for t in threading.enumerate():
        if t.name in REALTIME_THREADS and t.native_id is not None:
            try:
                # RESET_ON_FORK: a thread the loop starts (a survey's report) is a normal one again
                os.sched_setscheduler(t.native_id, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK,
                                      os.sched_param(LOOP_RT_PRIORITY))
                done.append(f"{t.name}: SCHED_FIFO {LOOP_RT_PRIORITY}")
            except OSError as exc:
                done.append(f"{t.name}: normal policy ({exc.strerror}; SCHED_FIFO needs CAP_SYS_NICE)")
    if done:
        log.info("flight scheduling: %s", "; ".join(done))
    return done


def _refusal_logger(holder: SourceHolder, every_s: float = 5.0):
    """Journal refused operator requests, at most one event per client address per ``every_s``
    (with the count), so a client hammering the API cannot fill the disk."""
    import time

    lock = threading.Lock()
    last: dict[str, list] = {}  # ip -> [monotonic time logged, refused since]

    def on_refused(ip: str, method: str, path: str) -> None:
        now = time.monotonic()
        with lock:
            entry = last.setdefault(ip, [-1e9, 0])
            entry[1] += 1
            if now - entry[0] < every_s:
                return
            count, entry[0], entry[1] = entry[1], now, 0
            if len(last) > 1000:  # many addresses: forget the quiet ones
                for key in [k for k, v in last.items() if now - v[0] > every_s]:
                    del last[key]
        holder.note("refused", None, {"request": f"{method} {path}", "refused_since_last": count},
                    who=f"viewer@{ip}")
    return on_refused
