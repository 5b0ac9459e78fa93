"""A client that stops reading must never stall the others: against a real ``gustguard serve``,
one stream client and one viser client that never read, alongside fast stream clients and a
reading viser client. The fast ones keep their rate, the loop keeps its rate, and the stalled
stream client is disconnected by the server (ping timeout, app/api/stream.py)."""
from __future__ import annotations

import pytest
import json
import socket
import threading
import time

import httpx
import numpy as np
from websockets.sync.client import connect

from tests.support.viser_client import RawViserClient

pytestmark = [pytest.mark.slow]

FAST_CLIENTS = 6
SECONDS = 4.0


def stalled_stream_client(port: int) -> socket.socket:
    """Completes the WebSocket handshake, then never reads (nor answers pings)."""
    s = socket.create_connection(("127.0.0.1", port))
    s.sendall(b"GET /api/stream HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
              b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
    return s


def fast_client(url: str, seconds: float, out: list) -> None:
    frames = 0
    with connect(url, open_timeout=10) as ws:
        ws.recv(timeout=5)
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            json.loads(ws.recv(timeout=5))
            frames += 1
        out.append(frames / (time.monotonic() - t0))


def fast_round(server, viser_tab: RawViserClient) -> tuple[list[float], float]:
    """FAST_CLIENTS stream clients reading for SECONDS side by side: their frame rates (Hz) and
    the reading viser tab's pose updates per second over the same window."""
    rates: list[float] = []
    threads = [threading.Thread(target=fast_client, args=(server.ws_base + "/api/stream", SECONDS, rates))
               for _ in range(FAST_CLIENTS)]
    n0, t0 = viser_tab.position_updates, time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join(SECONDS + 20)
    return rates, (viser_tab.position_updates - n0) / (time.monotonic() - t0)


def test_stalled_clients_do_not_stall_the_others_and_are_dropped(server):
    viser_tab = RawViserClient(f"ws://127.0.0.1:{server.viser_port}")
    stalled = stalled_viser = None
    try:
        # the same clients without the stalled ones first: the rates this box gives now (a loaded
        # box slows every client alike; a stall costs a client its frames for the 5 s ping timeout)
        base_rates, base_viser = fast_round(server, viser_tab)
        stalled = stalled_stream_client(server.port)
        t_connect = time.monotonic()
        stalled_viser = RawViserClient(f"ws://127.0.0.1:{server.viser_port}", read=False)
        time.sleep(1.0)  # both stalled clients are connected and piling up
        rates, viser_rate = fast_round(server, viser_tab)
        stats = httpx.get(server.base + "/api/debug/stream", timeout=10).json()
        loop = httpx.get(server.base + "/api/debug/loop", params={"last": int(SECONDS * 1000)}, timeout=10).json()
        print(f"fast stream clients: alone {[round(r, 1) for r in base_rates]} Hz, beside the stalled ones "
              f"{[round(r, 1) for r in rates]} Hz; viser tab pose updates {base_viser:.0f}/s, {viser_rate:.0f}/s; "
              f"loop {loop['loop_hz']:.0f} Hz, lateness p99 {loop['lateness_ms']['p99']:.2f} ms; stream {stats}")
        assert len(base_rates) == len(rates) == FAST_CLIENTS, (base_rates, rates)
        assert min(base_rates) >= 5.0, base_rates  # the stream runs at all (30 Hz on a quiet box)
        assert min(rates) >= 0.5 * np.median(base_rates), (base_rates, rates)
        # the 3D view kept moving for the reading tab (pose at 40 Hz on a quiet box)
        assert viser_rate >= 0.5 * base_viser and base_viser >= 5.0, (base_viser, viser_rate)
        assert loop["loop_hz"] > 0  # the loop kept running; its rate under load is bench/bench_load.py's
        # the stalled stream client is disconnected by the server (no pong within 5 s of a ping) ...
        deadline = time.monotonic() + 30
        while httpx.get(server.base + "/api/debug/stream", timeout=10).json()["clients"] and \
                time.monotonic() < deadline:
            time.sleep(0.2)
        print(f"stalled stream client dropped {time.monotonic() - t_connect:.1f} s after it connected")
        # ... and its socket ends (after what the kernel had buffered)
        t_drop = time.monotonic()
        stalled.settimeout(1.0)
        ended = False
        while time.monotonic() - t_drop < 30 and not ended:
            try:
                ended = stalled.recv(1 << 20) == b""  # drains what was buffered, then EOF
            except socket.timeout:
                continue
            except OSError:  # reset
                ended = True
        assert ended, "the stalled client was never disconnected"
        stats = httpx.get(server.base + "/api/debug/stream", timeout=10).json()
        print(f"stalled client's socket closed after {time.monotonic() - t_connect:.1f} s: {stats}")
        assert stats["clients"] == 0
        assert sum(stats["disconnects"].values()) == 2 * FAST_CLIENTS + 1
    finally:
        for client in (stalled, stalled_viser, viser_tab):
            if client is not None:
                client.close()
