"""The 3D view behind the dashboard's own HTTP port: ``/viser/…`` on the API's port serves the
viser client page and relays its WebSocket to the viser server (which listens on its own port,
notes/viser.md §2 "single public port"). So the page embeds ``/viser/…`` (same origin), one
published port is enough (Docker with any ``-p HOST:8000``), and the 3D panel can share the
page's operator login:

* ``POST /api/view/session`` (operator: the bearer token, enforced by ``app.auth.OperatorOnly``
  like every POST) ``{"tab": "<id>"}`` sets an HttpOnly, SameSite=Strict cookie scoped to
  ``/viser/t/<id>`` holding a random view-session id; ``DELETE /api/view/session`` ends it.
  ``<id>`` is the page tab's own random id, so only that tab's iframe carries the cookie
  (a viewer tab of the same browser does not, as the page's token is per tab too).
* ``POST /api/view/camera`` ``{"tab", "mode"}`` (anyone: it only points that tab's own view)
  sets the camera mode of the views embedded in tab ``<id>``; ``GET /api/view/camera?tab=<id>``
  reads their cameras as the browsers report them;
* ``WS /viser/t/<id>`` (the client's default WebSocket URL for the page ``/viser/t/<id>/``)
  relays to viser, naming the tab in ``X-Gustguard-Tab``; a valid session cookie of that tab, from the page's own origin, makes the
  relay add ``X-Gustguard-Operator: <token>`` to its upstream handshake. The panel of that viser
  client (``DashboardView``) starts unlocked when that header passes the access policy: a
  direct connection to viser's port would need the token itself, exactly as typing it would.
"""
from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import secrets
import threading
from collections import OrderedDict
from pathlib import Path
from urllib.parse import urlsplit

from fastapi import APIRouter, HTTPException, Request, Response, WebSocket
from fastapi.responses import FileResponse
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

log = logging.getLogger(__name__)

OPERATOR_HEADER = "X-Gustguard-Operator"
TAB_HEADER = "X-Gustguard-Tab"  # the page tab a relayed view belongs to (its camera mode is set by that tab)
FORWARDED_HEADER = "X-Forwarded-For"  # the browser's address, for the journal's "who"
COOKIE = "gustguard_view"
TAB_PATTERN = r"^[A-Za-z0-9_-]{8,64}$"
MAX_SESSIONS = 256  # the oldest are forgotten beyond this (a tab whose session is gone is a viewer)
_TAB_RE = re.compile(TAB_PATTERN)


def client_page() -> Path:
    import viser

    return Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


class ViewSessions:
    """Random view-session ids → the tab they were made for (thread-safe, bounded)."""

    def __init__(self, limit: int = MAX_SESSIONS) -> None:
        self._by_id: OrderedDict[str, str] = OrderedDict()
        self._lock = threading.Lock()
        self._limit = limit

    def open(self, tab: str) -> str:
        sid = secrets.token_urlsafe(24)
        with self._lock:
            for old in [k for k, v in self._by_id.items() if v == tab]:
                del self._by_id[old]
            self._by_id[sid] = tab
            while len(self._by_id) > self._limit:
                self._by_id.popitem(last=False)
        return sid

    def close(self, tab: str) -> None:
        with self._lock:
            for old in [k for k, v in self._by_id.items() if v == tab]:
                del self._by_id[old]

    def valid(self, sid: str | None, tab: str) -> bool:
        if not sid:
            return False
        with self._lock:
            return self._by_id.get(sid) == tab


class CameraModeRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    tab: str = Field(pattern=TAB_PATTERN, description="the page tab whose embedded 3D view it is")
    mode: Literal["follow", "map", "free"] = Field(
        description="follow: chase the aircraft · map: the whole survey from above · free: left to the operator")


class ViewSessionRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    tab: str = Field(pattern=TAB_PATTERN, description="the page tab's random id (8–64 of A–Z a–z 0–9 _ -)")


def _same_origin(origin: str | None, host: str | None) -> bool:
    """A browser's WebSocket handshake names its page's origin: it must be this server's."""
    if not origin or not host:
        return False
    return urlsplit(origin).netloc.lower() == host.lower()


def viser_proxy_router() -> APIRouter:
    router = APIRouter()
    sessions = ViewSessions()

    @router.post("/api/view/session", tags=["view"],
                 summary="Share this tab's operator login with its embedded 3D panel (an HttpOnly cookie)")
    def open_session(body: ViewSessionRequest, request: Request, response: Response) -> dict:
        sid = sessions.open(body.tab)
        response.set_cookie(COOKIE, sid, path=f"/viser/t/{body.tab}", httponly=True, samesite="strict",
                            secure=request.url.scheme == "https")
        return {"tab": body.tab, "operator": True}

    @router.delete("/api/view/session", tags=["view"], summary="End this tab's 3D-panel login")
    def close_session(body: ViewSessionRequest, response: Response) -> dict:
        sessions.close(body.tab)
        response.delete_cookie(COOKIE, path=f"/viser/t/{body.tab}")
        return {"tab": body.tab, "operator": False}

    def running_view(request: Request):
        view = getattr(request.app.state, "view", None)
        if view is None or view.server is None:
            raise HTTPException(409, "the 3D view is not running")
        return view

    # a viewer may point its own tab's camera (auth.VIEWER_POSTS): it changes nothing but that view
    @router.post("/api/view/camera", tags=["view"],
                 summary="Camera mode of a page tab's embedded 3D view: follow, map or free (anyone: it is their view)")
    def set_camera(body: CameraModeRequest, request: Request) -> dict:
        ids = running_view(request).set_camera_mode(body.tab, body.mode)
        return {"tab": body.tab, "mode": body.mode, "views": len(ids)}

    @router.get("/api/view/camera", tags=["view"],
                summary="The cameras of a page tab's embedded 3D views as their browsers report them (ENU)")
    def get_camera(request: Request, tab: str) -> dict:
        if not _TAB_RE.match(tab):
            raise HTTPException(422, "tab: 8-64 of A-Z a-z 0-9 _ -")
        return {"tab": tab, "views": running_view(request).camera_states(tab)}

    def page() -> FileResponse:
        return FileResponse(client_page(), media_type="text/html; charset=utf-8",
                            headers={"Cache-Control": "no-cache"})

    @router.get("/viser/", include_in_schema=False)
    def viser_page() -> FileResponse:
        return page()

    @router.get("/viser/t/{tab}/", include_in_schema=False)
    def viser_tab_page(tab: str) -> FileResponse:
        if not _TAB_RE.match(tab):
            raise HTTPException(404, "no such view")
        return page()

    async def relay(ws: WebSocket, tab: str | None) -> None:
        view = getattr(ws.app.state, "view", None)
        policy = ws.app.state.policy
        if view is None or view.server is None:
            await ws.close(code=1011, reason="the 3D view is not running")
            return
        headers = {FORWARDED_HEADER: ws.client.host} if ws.client else {}
        if tab is not None:
            headers[TAB_HEADER] = tab
        if (tab is not None and policy.enabled and sessions.valid(ws.cookies.get(COOKIE), tab)
                and _same_origin(ws.headers.get("origin"), ws.headers.get("host"))):
            headers[OPERATOR_HEADER] = policy.token
        host = view.host if view.host not in ("0.0.0.0", "::", "") else "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        import websockets

        offered = list(ws.scope.get("subprotocols") or [])
        try:
            upstream = await websockets.connect(f"ws://{host}:{view.port}/", subprotocols=offered or None,
                                                additional_headers=headers, max_size=None, compression=None,
                                                open_timeout=20, ping_interval=None)
        except (OSError, asyncio.TimeoutError, websockets.WebSocketException) as exc:
            log.warning("3D view relay: viser did not answer (%s)", exc)
            await ws.close(code=1011, reason="the 3D view did not answer")
            return
        await ws.accept(subprotocol=upstream.subprotocol)

        async def browser_to_viser() -> None:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                data = msg.get("bytes")
                await upstream.send(data if data is not None else msg.get("text") or "")

        async def viser_to_browser() -> None:
            async for data in upstream:
                if isinstance(data, bytes):
                    await ws.send_bytes(data)
                else:
                    await ws.send_text(data)

        tasks = [asyncio.create_task(browser_to_viser()), asyncio.create_task(viser_to_browser())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(BaseException):
                    await t
            await upstream.close()
            with contextlib.suppress(Exception):
                await ws.close()

    @router.websocket("/viser")
    async def viser_ws(ws: WebSocket) -> None:
        await relay(ws, None)

    @router.websocket("/viser/t/{tab}")
    async def viser_tab_ws(ws: WebSocket, tab: str) -> None:
        await relay(ws, tab if _TAB_RE.match(tab) else None)

    return router
