"""The dashboard process: FastAPI (API + static page) on uvicorn, the viser 3D view on its own
port, and the flight source, all started in the FastAPI lifespan and stopped on shutdown
(uvicorn turns SIGINT/SIGTERM into a graceful shutdown)."""
from __future__ import annotations

import asyncio
import contextlib
import logging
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
from app.live.realtime import freeze_heap, raise_loop_policy, raise_loop_priority, threads_by_setting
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
            for job in app.state.background:  # e.g. the demo survey: it asks the source, so it ends first
                await run_in_threadpool(job.stop)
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
    app.state.background = []  # things with a stop() that use the source: stopped before it (lifespan)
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
