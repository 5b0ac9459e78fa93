"""MAVLink link benchmark: ``gustguard vehicle`` (a subprocess, real UDP on loopback) → the dashboard.

Measures, in one run:
  0. each stream's rate (Hz) at a plain pymavlink ground station, at the vehicle's default rates: the
     absolute rates that tests/vehicles/test_mavlink_vehicle.py judges only against a twin stream;
  1. telemetry messages/s and ATTITUDE rate at the ground (``MavlinkSource``), at the vehicle's
     default rates and with ATTITUDE (and the GG_ DEBUG_VECTs that follow it) raised to 200 Hz;
  2. latency vehicle → snapshot: the vehicle stamps each sample with its boot time; SYSTEM_TIME gives
     its clock's Unix epoch (same host clock), so latency = arrival in ``snapshot()`` − (epoch + t);
     it includes the vehicle's tick lateness, its writer queue, UDP, parsing and publishing;
  3. the same to ``WS /api/stream`` of a real ``gustguard serve --source mavlink`` (frames at its
     fixed stream rate, so the stream's sampling period is part of that latency);
  4. link-loss detection time after killing the vehicle and reconnection time after restarting it.

    python bench/bench_mavlink.py [--duration 8] [--cycles 3] [--json]
"""
from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from app.vehicles.mavlink_link.source import MavlinkSource  # noqa: E402
from tests.support.mavlink_support import Gcs, VehicleProcess, free_udp_port  # noqa: E402


def pct(values, q):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q / 100.0 * (len(v) - 1))))]


def summary_ms(lat_s):
    ms = [x * 1000.0 for x in lat_s]
    return {"n": len(ms), "p50_ms": pct(ms, 50), "p99_ms": pct(ms, 99), "max_ms": max(ms) if ms else None,
            "mean_ms": statistics.fmean(ms) if ms else None}


def measure_streams(seconds: float) -> dict:
    """Messages/s of each type (DEBUG_VECT by name) over ``seconds`` at a pymavlink GCS, from a vehicle
    of its own on the ground, as in tests/vehicles/test_mavlink_vehicle.py."""
    import collections

    port = free_udp_port()
    vehicle = VehicleProcess(port, "--quiet").start()
    gcs = Gcs(port)
    try:
        if gcs.wait_heartbeat(timeout=30.0) is None:
            raise SystemExit(f"no heartbeat from the vehicle:\n{vehicle.log()}")
        counts: collections.Counter = collections.Counter()

        def tally(m):
            counts["DEBUG_VECT:" + m.name if m.get_type() == "DEBUG_VECT" else m.get_type()] += 1
            return False
        gcs.drain()
        t0 = time.monotonic()
        gcs.pump(seconds, until=tally)
        dt = time.monotonic() - t0
    finally:
        gcs.close()
        vehicle.kill()
    return {k: v / dt for k, v in sorted(counts.items())}


def measure_source(src: MavlinkSource, seconds: float) -> dict:
    rx0, t0 = src.io.rx_messages, time.monotonic()
    lat, last = [], None
    while time.monotonic() - t0 < seconds:
        s = src.snapshot()
        now = time.time()
        if s.t_s != last:
            last = s.t_s
            epoch = s.link.get("vehicle_epoch_unix_s")
            if epoch is not None:
                lat.append(now - (epoch + s.t_s))
        time.sleep(0.0005)
    dt = time.monotonic() - t0
    s = src.snapshot()
    return {"telemetry_msgs_per_s": (src.io.rx_messages - rx0) / dt, "attitude_hz": s.link["attitude_hz"],
            "packet_loss_pct": s.link["packet_loss_pct"], "latency": summary_ms(lat)}


async def measure_stream(url: str, seconds: float) -> dict:
    import websockets

    lat, frames = [], 0
    async with websockets.connect(url, max_size=None) as ws:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            text = await asyncio.wait_for(ws.recv(), 5.0)
            now = time.time()
            d = json.loads(text)
            frames += 1
            epoch = (d.get("link") or {}).get("vehicle_epoch_unix_s")
            if epoch is not None and d.get("t"):
                lat.append(now - (epoch + d["t"]))
    return {"frames_per_s": frames / seconds, "latency": summary_ms(lat)}


def wait_state(src: MavlinkSource, state: str, timeout: float) -> float | None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if src.snapshot().link["state"] == state:
            return time.monotonic() - t0
        time.sleep(0.005)
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=8.0, help="seconds per rate measurement")
    ap.add_argument("--cycles", type=int, default=3, help="kill/restart cycles for loss/reconnect times")
    ap.add_argument("--no-server", action="store_true", help="skip the /api/stream measurement")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict = {"stream_hz": measure_streams(args.duration)}
    port = free_udp_port()
    vehicle = VehicleProcess(port, "--start", "hover", "--quiet").start()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}")
    src.start()
    try:
        if not src.wait_connected(30.0):
            raise SystemExit(f"no link to the vehicle:\n{vehicle.log()}")
        time.sleep(1.5)  # SYSTEM_TIME (1 Hz) gives the vehicle's clock epoch
        out["default_rates"] = measure_source(src, args.duration)
        assert src.command_long(511, (30, 5000)) == 0  # ATTITUDE (and the GG_ DEBUG_VECTs) at 200 Hz
        time.sleep(1.0)
        out["attitude_200hz"] = measure_source(src, args.duration)
        src.command_long(511, (30, 0))
        # link loss and reconnection
        losses, reconnects = [], []
        for _ in range(args.cycles):
            vehicle.kill()
            losses.append(wait_state(src, "lost", 10.0))
            vehicle = VehicleProcess(port, "--start", "hover", "--quiet").start()
            reconnects.append(wait_state(src, "connected", 30.0))
            time.sleep(1.0)
        out["link_lost_after_kill_s"] = losses
        out["reconnected_after_restart_s"] = reconnects
        out["note_reconnect"] = "restart time includes starting the vehicle process (Python + numba cache load)"
    finally:
        src.stop()
    if not args.no_server:
        try:
            from tests.support.dashboard_proc import ServerProcess
        except ImportError:
            ServerProcess = None
        if ServerProcess is not None:
            time.sleep(1.0)
            server = ServerProcess("--source", "mavlink", "--mavlink", f"udpin:127.0.0.1:{port}")
            try:
                server.start(timeout_s=60.0)
                time.sleep(2.0)
                out["api_stream"] = asyncio.run(measure_stream(server.ws_base + "/api/stream", args.duration))
            finally:
                server.stop()
    vehicle.kill()
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print("streams (Hz):", ", ".join(f"{k} {v:.1f}" for k, v in out["stream_hz"].items()))
    for key in ("default_rates", "attitude_200hz"):
        r = out[key]
        la = r["latency"]
        print(f"{key:15s} telemetry {r['telemetry_msgs_per_s']:7.1f} msg/s, ATTITUDE {r['attitude_hz']:6.1f} Hz, "
              f"loss {r['packet_loss_pct']:.2f} %, vehicle→snapshot latency p50 {la['p50_ms']:.2f} ms "
              f"p99 {la['p99_ms']:.2f} ms max {la['max_ms']:.2f} ms (n={la['n']})")
    if "api_stream" in out:
        r = out["api_stream"]
        la = r["latency"]
        print(f"{'/api/stream':15s} {r['frames_per_s']:.1f} frames/s, vehicle→stream latency p50 {la['p50_ms']:.2f} ms "
              f"p99 {la['p99_ms']:.2f} ms max {la['max_ms']:.2f} ms (n={la['n']})")
    print("link lost after kill (s):", ", ".join(f"{x:.2f}" if x is not None else "never" for x in out["link_lost_after_kill_s"]))
    print("reconnected after restart (s):",
          ", ".join(f"{x:.2f}" if x is not None else "never" for x in out["reconnected_after_restart_s"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
