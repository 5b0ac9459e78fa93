"""WS /api/stream: the /api/state object as JSON frames at a fixed rate.

One hub task encodes each frame once; every client has its own send coroutine that always
sends the newest frame (latest-value semantics). A slow client skips frames and, if one send
stays blocked for SEND_TIMEOUT_S, is dropped; it never delays the loop or the other clients.
"""
from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.api.state_json import state_text
from app.source import FlightSource

log = logging.getLogger(__name__)
STREAM_HZ = 30.0
SEND_TIMEOUT_S = 5.0

router = APIRouter()


class StreamHub:
    def __init__(self, source: FlightSource, rate_hz: float = STREAM_HZ) -> None:
        self.source = source
        self.rate_hz = rate_hz
        self.latest: str = state_text(source.snapshot())
        self.frames = 0
        self.clients = 0
        self._next: asyncio.Future | None = None

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        self._next = loop.create_future()
        period = 1.0 / self.rate_hz
        deadline = loop.time()
        while True:
            try:
                text = state_text(self.source.snapshot())
            except Exception:  # a bad snapshot must not end the stream
                log.exception("could not encode the state")
                text = self.latest
            self.latest = text
            self.frames += 1
            fut, self._next = self._next, loop.create_future()
            fut.set_result(text)
            deadline += period
            delay = deadline - loop.time()
            if delay < -period:
                deadline = loop.time()
                delay = 0.0
            await asyncio.sleep(max(delay, 0.0))

    async def next_frame(self) -> str:
        if self._next is None:
            raise RuntimeError("the stream hub is not running")
        return await asyncio.shield(self._next)


@router.websocket("/api/stream")
async def stream(ws: WebSocket) -> None:
    hub: StreamHub = ws.app.state.hub
    await ws.accept()
    hub.clients += 1
    try:
        await ws.send_text(hub.latest)
        while True:
            text = await hub.next_frame()
            await asyncio.wait_for(ws.send_text(text), SEND_TIMEOUT_S)
    except (WebSocketDisconnect, asyncio.TimeoutError):
        pass
    except Exception as exc:  # the client went away mid-send (the exact type depends on the server)
        log.debug("stream client dropped: %r", exc)
    finally:
        hub.clients -= 1
        try:
            await asyncio.wait_for(ws.close(), 1.0)
        except Exception:  # already closed, or too stalled to take a close frame
            pass
