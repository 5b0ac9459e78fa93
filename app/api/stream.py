"""WS /api/stream: the /api/state object as JSON frames at a fixed rate.

One hub task encodes each frame once; every client has its own send coroutine that always
sends the newest frame (latest-value semantics). A slow client skips frames and, if one send
stays blocked for SEND_TIMEOUT_S, is dropped; it never delays the loop or the other clients.
A client that stops reading altogether is first absorbed by the kernel's socket buffers
(megabytes on a LAN: a send does not block for a long time), so ``gustguard serve`` also pings
every client (uvicorn ``ws_ping_interval``/``ws_ping_timeout``, 5 s each): one that does not
answer is disconnected within about 10 s.
"""
from __future__ import annotations

import asyncio
import logging

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from app.api.state_json import state_text
from app.live.source import FlightSource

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
        self.dropped = 0  # clients disconnected because a send stayed blocked for SEND_TIMEOUT_S
        self.disconnects: dict[str, int] = {}  # why clients went away
        self.observers: list = []  # called with each published Snapshot (e.g. app/api/helping.py's tally)
        self._next: asyncio.Future | None = None

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        self._next = loop.create_future()
        period = 1.0 / self.rate_hz
        deadline = loop.time()
        while True:
            try:
                snap = self.source.snapshot()
                text = state_text(snap)
            except Exception:  # a bad snapshot must not end the stream
                log.exception("could not encode the state")
                snap, text = None, self.latest
            for observe in self.observers if snap is not None else ():
                try:
                    observe(snap)
                except Exception:  # nor a failing observer
                    log.exception("a stream observer failed")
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
    reason = "server stopped"
    try:
        await ws.send_text(hub.latest)
        while True:
            text = await hub.next_frame()
            await asyncio.wait_for(ws.send_text(text), SEND_TIMEOUT_S)
    except asyncio.TimeoutError:  # the client stopped reading: its buffers are full
        hub.dropped += 1
        reason = "send blocked"
        log.info("stream client dropped: a send was blocked for %.0f s", SEND_TIMEOUT_S)
    except WebSocketDisconnect as exc:
        reason = f"closed {exc.code}"  # 1006 also when the ping timed out (uvicorn aborts the connection)
    except Exception as exc:  # the client went away mid-send (the exact type depends on the server)
        reason = type(exc).__name__
        log.debug("stream client dropped: %r", exc)
    finally:
        hub.disconnects[reason] = hub.disconnects.get(reason, 0) + 1
        hub.clients -= 1
        try:
            await asyncio.wait_for(ws.close(), 1.0)
        except Exception:  # already closed, or too stalled to take a close frame
            pass
