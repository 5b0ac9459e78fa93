"""The dashboard's ASGI app in the test's own process, for route tests that need no real server.

``in_process_dashboard`` builds the app as ``gustguard serve`` does (``app.server.create_app`` on the
built-in simulator's real-time loop, the operator token, the flight recorder when ``log_dir`` is
given) without the 3D view and the page, and yields a FastAPI ``TestClient`` that sends the
operator's token. The lifespan runs (loop, recorder, stream hub start and stop) as in a server;
only the socket and uvicorn are left out. Tests of what a user's HTTP client or browser sees
over a socket (streams, slow clients, the page, the 3D view) keep a real ``ServerProcess``.
"""
from __future__ import annotations

import contextlib
import secrets
from pathlib import Path
from typing import Iterator

from fastapi.testclient import TestClient

from app.api.admission import AdmissionLimits
from app.auth import AccessPolicy
from app.live.flight import SimFlightLoop
from app.server import create_app


@contextlib.contextmanager
def in_process_dashboard(*, log_dir: Path | None = None, log_segment_bytes: int | None = None,
                         source=None, fault_injection: bool = False,
                         limits: AdmissionLimits | None = None) -> Iterator[TestClient]:
    """A TestClient on a freshly built app; ``client.log_dir`` is the recorder's folder (or None);
    ``fault_injection``: POST /api/debug/inject is served (``serve --fault-injection``);
    ``limits``: the anonymous callers' budgets (default: the server's ``AdmissionLimits()``)."""
    token = secrets.token_urlsafe(24)
    policy = AccessPolicy.from_options("127.0.0.1", token, False, environ={})
    app = create_app(source if source is not None else SimFlightLoop(), viser_port=None, static_dir=None,
                     policy=policy, log_dir=log_dir, log_segment_bytes=log_segment_bytes,
                     fault_injection=fault_injection, limits=limits)
    with TestClient(app, headers={"Authorization": f"Bearer {token}"}) as client:
        client.log_dir = log_dir
        yield client
