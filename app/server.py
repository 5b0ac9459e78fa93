"""The dashboard process: FastAPI (API + static page) on uvicorn, the viser 3D view on its own
port, and the flight source, all started in the FastAPI lifespan and stopped on shutdown
(uvicorn turns SIGINT/SIGTERM into a graceful shutdown)."""
from __future__ import annotations

import asyncio
import contextlib
import logging
from pathlib import Path

from fastapi import FastAPI
from fastapi.concurrency import run_in_threadpool
from fastapi.staticfiles import StaticFiles

from app.api import routes, stream
from app.api.errors import install_error_handlers
from app.api.stream import STREAM_HZ, StreamHub
from app.source import FlightSource

log = logging.getLogger(__name__)
STATIC_DIR = Path(__file__).resolve().parent.parent / "static"


def create_app(source: FlightSource, viser_port: int | None = 8080, viser_host: str = "127.0.0.1",
               stream_hz: float = STREAM_HZ, static_dir: Path | None = STATIC_DIR) -> FastAPI:
    """The ASGI app. ``viser_port=None`` runs without the 3D view; 0 picks a free port."""
    view_cls = None
    if viser_port is not None:
        from app.view import DashboardView as view_cls  # viser is only needed with the view

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        view = None
        hub_task = None
        try:
            if view_cls is not None:  # before the loop starts: building the scene would make it stumble
                view = view_cls(source, host=viser_host, port=viser_port)
                await run_in_threadpool(view.start)
                app.state.viser_port = view.port
                app.state.view = view
            source.start()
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
            log.info("gustguard stopped: view and flight source closed")

    app = FastAPI(title="gustguard", version="0.1.0", lifespan=lifespan,
                  description="Operator dashboard API: flight state, gains, compensation switch, simulator wind, "
                              "and a WebSocket stream of the state (WS /api/stream).")
    app.state.source = source
    app.state.viser_port = None
    app.state.hub = StreamHub(source, stream_hz)
    install_error_handlers(app)
    app.include_router(routes.router)
    app.include_router(stream.router)
    if static_dir is not None:
        if not (static_dir / "index.html").is_file():
            raise FileNotFoundError(f"the dashboard page is missing: {static_dir / 'index.html'}")
        app.mount("/", StaticFiles(directory=static_dir, html=True), name="static")
    return app
