"""Does the simulator loop hold its real-time rate while the dashboard serves clients?

Starts a real ``gustguard serve`` and measures, in the same run:
  phase A: no client at all;
  phase B: N WebSocket clients on /api/stream (default 5) + one viser client (headless Debian
           Chromium rendering the 3D view and panel; with --raw-viser or without chromium, a raw
           viser WebSocket client that receives every scene/chart message but renders nothing).
For each phase: the loop's achieved rate (ticks / wall time), its own measured rate, ticks
dropped (overruns), tick lateness percentiles (from /api/debug/loop, i.e. SimFlightLoop.lateness_s),
the server's CPU use, the stream clients' frame rates, and the whole machine's CPU use (other
processes on a small box compete for the same cores; the figure says how busy it was).

    python bench/bench_dashboard.py [--duration 10] [--clients 5] [--raw-viser] [--json]
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import threading
import time
from pathlib import Path

import websockets

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from tests.support.dashboard_proc import ServerProcess  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
CLK_TCK = os.sysconf("SC_CLK_TCK")


def process_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


def machine_busy() -> tuple[float, float]:
    """(busy jiffies, total jiffies) over all cores."""
    v = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = v[3] + v[4]
    return sum(v) - idle, sum(v)


class StreamClients:
    """N asyncio WebSocket clients in a thread, each counting the frames it receives."""

    def __init__(self, url: str, n: int) -> None:
        self.url, self.n = url, n
        self.counts = [0] * n
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self.connected = threading.Event()

    def start(self) -> None:
        self._thread.start()
        if not self.connected.wait(20):
            raise RuntimeError("stream clients did not connect")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)

    async def _client(self, i: int, ready: asyncio.Event) -> None:
        async with websockets.connect(self.url, max_size=None) as ws:
            ready.set()
            while not self._stop.is_set():
                try:
                    json.loads(await asyncio.wait_for(ws.recv(), 1.0))
                    self.counts[i] += 1
                except asyncio.TimeoutError:
                    continue

    async def _main(self) -> None:
        readies = [asyncio.Event() for _ in range(self.n)]
        tasks = [asyncio.create_task(self._client(i, readies[i])) for i in range(self.n)]
        await asyncio.gather(*(r.wait() for r in readies))
        self.connected.set()
        await asyncio.gather(*tasks)


class RawViserClient:
    """Receives everything the viser server sends (scene, GUI, chart data) without rendering it."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.bytes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)

    async def _main(self) -> None:
        import viser
        proto = f"viser-v{viser.__version__}"
        async with websockets.connect(self.url, subprotocols=[proto], max_size=None, compression=None) as ws:
            while not self._stop.is_set():
                try:
                    self.bytes += len(await asyncio.wait_for(ws.recv(), 1.0))
                except asyncio.TimeoutError:
                    continue


def measure(srv: ServerProcess, duration_s: float, clients: StreamClients | None = None) -> dict:
    pid = srv.proc.pid
    d0 = srv.get("/api/debug/loop?last=10")
    cpu0, (busy0, total0) = process_cpu_s(pid), machine_busy()
    counts0 = list(clients.counts) if clients else []
    t0 = time.monotonic()
    time.sleep(duration_s)
    wall = time.monotonic() - t0
    d1 = srv.get("/api/debug/loop?last=10")
    ticks = d1["ticks"] - d0["ticks"]
    d = srv.get(f"/api/debug/loop?last={max(10, min(ticks, 20000))}")
    cpu1, (busy1, total1) = process_cpu_s(pid), machine_busy()
    out = {"wall_s": wall, "achieved_hz": ticks / wall, "loop_hz": d1["loop_hz"],
           "overruns": d1["overruns"] - d0["overruns"], "lateness_ms": d["lateness_ms"],
           "server_cpu_pct": 100.0 * (cpu1 - cpu0) / wall,
           "machine_busy_pct": 100.0 * (busy1 - busy0) / max(1, total1 - total0),
           "cores": os.cpu_count()}
    if clients:
        rates = [(c1 - c0) / wall for c0, c1 in zip(counts0, clients.counts)]
        out["stream_hz_min"], out["stream_hz_mean"] = min(rates), sum(rates) / len(rates)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds measured per phase")
    ap.add_argument("--clients", type=int, default=5, help="WebSocket stream clients in phase B")
    ap.add_argument("--raw-viser", action="store_true", help="a raw viser WebSocket client instead of Chromium")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--start-timeout", type=float, default=60.0, help="s to wait for the server (a loaded box)")
    args = ap.parse_args()

    srv = ServerProcess().start(timeout_s=args.start_timeout)
    results: dict = {}
    try:
        time.sleep(3.0)  # past start-up
        results["0 clients"] = measure(srv, args.duration)

        clients = StreamClients(srv.ws_base + "/api/stream", args.clients)
        clients.start()
        use_browser = not args.raw_viser and Path(CHROMIUM).exists()
        viser_kind = "headless chromium" if use_browser else "raw viser websocket"
        label = f"{args.clients} ws + 1 viser ({viser_kind})"
        if use_browser:
            from playwright.sync_api import sync_playwright
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
                page = browser.new_page(viewport={"width": 1280, "height": 800})
                page.goto(srv.viser_url, timeout=60_000)
                page.wait_for_function("() => window.__viserSceneTree && "
                                       "'/quad/body' in window.__viserSceneTree.getState()", timeout=90_000)
                time.sleep(3.0)
                f0 = page.evaluate("() => window.__viserTestpoints.rendererInfo.render.frame")
                results[label] = measure(srv, args.duration, clients)
                f1 = page.evaluate("() => window.__viserTestpoints.rendererInfo.render.frame")
                results[label]["viser_render_fps"] = (f1 - f0) / results[label]["wall_s"]
                browser.close()
        else:
            raw = RawViserClient(f"ws://127.0.0.1:{srv.viser_port}")
            raw.start()
            time.sleep(3.0)
            b0 = raw.bytes
            results[label] = measure(srv, args.duration, clients)
            results[label]["viser_kib_s"] = (raw.bytes - b0) / 1024 / results[label]["wall_s"]
            raw.stop()
        clients.stop()
    finally:
        srv.stop()

    if args.json:
        print(json.dumps(results))
        return 0
    print(f"gustguard serve, simulator loop at 1000 Hz, {args.duration:g} s per phase, {os.cpu_count()} cores")
    print(f"{'phase':<40} {'achieved Hz':>11} {'loop Hz':>8} {'overruns':>8} {'late p50 ms':>11} {'p99 ms':>7} "
          f"{'max ms':>7} {'server CPU %':>12} {'machine busy %':>14} {'stream Hz min/mean':>18}")
    for name, r in results.items():
        lat = r["lateness_ms"]
        stream = f"{r['stream_hz_min']:.1f}/{r['stream_hz_mean']:.1f}" if "stream_hz_min" in r else "-"
        print(f"{name:<40} {r['achieved_hz']:11.1f} {r['loop_hz']:8.1f} {r['overruns']:8d} {lat['p50']:11.2f} "
              f"{lat['p99']:7.2f} {lat['max']:7.1f} {r['server_cpu_pct']:12.0f} {r['machine_busy_pct']:14.0f} "
              f"{stream:>18}")
        if "viser_render_fps" in r:
            print(f"{'':<40} viser client rendering at {r['viser_render_fps']:.1f} fps (software WebGL)")
        if "viser_kib_s" in r:
            print(f"{'':<40} viser client receiving {r['viser_kib_s']:.0f} KiB/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
