"""Load: does the simulator loop keep its rate with 20 page/WebSocket clients + 3 viser clients?

Starts a real ``gustguard serve`` and measures, in the same run:
  phase A: no client at all;
  phase B: N stream clients on WS /api/stream (default 20, real WebSocket clients that decode
           every JSON frame) + M viser clients (default 3);
  phase C: no client again (drift check).
The viser clients are raw viser WebSocket clients: they receive and count every scene, GUI and
chart message a browser would get, but render nothing. Three software-WebGL Chromium tabs
would need ~3 cores of their own on this 2-core box and measure the browser, not the server.

Per phase: loop rate (ticks / wall time, and the loop's own measured rate), overruns, tick
lateness percentiles (SimFlightLoop.lateness_s via /api/debug/loop), server and machine CPU,
stream rate per client (min/mean) and viser bytes per client.

``--anonymous 20`` adds phase D: 20 anonymous clients (bench/hostile_clients.py) calling every
route a viewer may call, as fast as they are answered, with costly and refused bodies (deep
nesting, 5000-digit integers, lone surrogates, duplicate keys, NaN, a 229887-photo plan, a
10540-photo plan) for ``--anonymous-duration`` s, while an operator acts every 0.5 s: the loop's
rate, its tick lateness (the worst and the median p99 of 10 s windows) and the operator's answer
latency p99 are printed. ``--only-anonymous`` skips phases B and C.

``--repeat N`` runs everything N times, each in a fresh server, and ends with the distribution of
phase D over the runs (median and range of the worst 10 s window's lateness p99, the lowest loop
rate, the operator's p99), with the machine's load average. ``--loop-policy fifo,normal`` compares
the loop thread's real-time policy (the default where allowed) with the normal one
(``GUSTGUARD_LOOP_POLICY``, app/live/realtime.py); ``--cpu-latency default,off`` the server's CPU wake-up
latency request (0 µs, app/live/cpu_latency.py) with none (``GUSTGUARD_CPU_LATENCY_US``);
``--loop-process on,off`` the loop in its own process (the default, app/live/loop_process.py) with the
loop in the server's (``GUSTGUARD_LOOP_PROCESS=0``). ``--outside-load N`` runs N busy processes (nice 0,
a loop of pure Python each) beside every run, as another program on the machine would. Each run
prints how the server scheduled its loop (GET /api/debug/loop ``scheduling``); a request another
process holds on /dev/cpu_dma_latency is said first, since it makes "off" runs look like "default" ones.

``--switch-interval 0.005,0.0005`` runs the phases once per value of ``sys.setswitchinterval``
(the GIL hand-off interval; Python's default is 5 ms), each in its own server process;
``--gc-freeze on,off`` likewise with and without the server's start-up ``gc.freeze()``.

    python bench/bench_load.py [--duration 10] [--clients 20] [--viser 3] [--switch-interval S,...]
                               [--gc-freeze on,off] [--anonymous 20 [--anonymous-duration 60] [--only-anonymous]]
                               [--repeat N] [--loop-policy fifo,normal] [--cpu-latency default,off]
                               [--loop-process on,off] [--outside-load N] [--json]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from bench_dashboard import RawViserClient, StreamClients, measure  # noqa: E402
from tests.support.dashboard_proc import ServerProcess  # noqa: E402
from hostile_clients import HostileClients, Operator, percentile  # noqa: E402
from app.live.cpu_latency import MAX_CPU_LATENCY_US, current_cpu_latency_us  # noqa: E402


def run_once(args, switch_interval: str | None, gc_freeze: str | None = None, loop_policy: str | None = None,
             cpu_latency: str | None = None, loop_process: str | None = None) -> dict:
    env = {"GUSTGUARD_SWITCH_INTERVAL_S": switch_interval} if switch_interval else {}
    if gc_freeze is not None:
        env["GUSTGUARD_GC_FREEZE"] = "0" if gc_freeze == "off" else "1"
    if loop_policy is not None:
        env["GUSTGUARD_LOOP_POLICY"] = loop_policy
    if cpu_latency not in (None, "default"):
        env["GUSTGUARD_CPU_LATENCY_US"] = cpu_latency
    if loop_process is not None:
        env["GUSTGUARD_LOOP_PROCESS"] = "0" if loop_process == "off" else "1"
    srv = ServerProcess(env=env).start(timeout_s=args.start_timeout)
    results: dict = {}
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.outside_load)]
    try:
        time.sleep(3.0)  # past start-up and the loop's rate window
        results["0 clients"] = measure(srv, args.duration)
        if args.anonymous:
            results[f"{args.anonymous} anonymous + operator"] = anonymous_phase(srv, args)
        if args.only_anonymous:
            return results
        clients = StreamClients(srv.ws_base + "/api/stream", args.clients)
        clients.start()
        vis = [RawViserClient(f"ws://127.0.0.1:{srv.viser_port}") for _ in range(args.viser)]
        for v in vis:
            v.start()
        time.sleep(3.0)  # every client has its initial scene
        b0 = [v.bytes for v in vis]
        label = f"{args.clients} ws + {args.viser} viser"
        r = measure(srv, args.duration, clients)
        r["viser_kib_s"] = [(v.bytes - b) / 1024 / r["wall_s"] for v, b in zip(vis, b0)]
        r["stream_clients_connected"] = srv.get("/api/debug/stream")["clients"]
        results[label] = r
        for v in vis:
            v.stop()
        clients.stop()
        time.sleep(2.0)
        results["0 clients (after)"] = measure(srv, args.duration)
    finally:
        for p in spinners:
            p.kill()
            p.wait()
        srv.stop()
    return results


def anonymous_phase(srv: ServerProcess, args) -> dict:
    """Phase D (module docstring): measured in 10 s windows (the loop keeps its last 20000 ticks)."""
    # the bench's own readings carry the token: the hostile clients share its address and budget
    srv.get = lambda path, timeout_s=10.0: httpx.get(srv.base + path, headers=srv.auth, timeout=timeout_s).json()
    hostile = HostileClients(srv.base, args.anonymous)
    operator = Operator(srv.base, srv.auth)
    hostile.start()
    operator.start()
    time.sleep(2.0)  # every client is sending
    hostile.reset_counts()
    windows = []
    scheduling = srv.get("/api/debug/loop")["scheduling"]
    load0 = os.getloadavg()[0]
    t_end = time.monotonic() + args.anonymous_duration
    while time.monotonic() < t_end - 1.0:
        windows.append(measure(srv, min(10.0, t_end - time.monotonic())))
    operator.stop()
    hostile.stop()
    wall = sum(w["wall_s"] for w in windows)
    p99s = sorted(w["lateness_ms"]["p99"] for w in windows)
    out = dict(windows[-1])
    out.update(wall_s=wall, achieved_hz=sum(w["achieved_hz"] * w["wall_s"] for w in windows) / wall,
               loop_hz=min(w["loop_hz"] for w in windows), overruns=sum(w["overruns"] for w in windows),
               lateness_ms={k: max(w["lateness_ms"][k] for w in windows) for k in ("p50", "p99", "p999", "max")},
               lateness_p99_median_ms=p99s[len(p99s) // 2], windows=len(windows),
               server_cpu_pct=sum(w["server_cpu_pct"] * w["wall_s"] for w in windows) / wall,
               machine_busy_pct=sum(w["machine_busy_pct"] * w["wall_s"] for w in windows) / wall,
               load_avg_1min=(load0, os.getloadavg()[0]), requests_per_s=hostile.requests / wall, codes=dict(sorted(hostile.codes.items())),
               client_errors=hostile.errors, operator_p99_ms=1e3 * percentile(operator.latencies, 0.99),
               operator_max_ms=1e3 * max(operator.latencies, default=float("nan")),
               operator_actions=len(operator.latencies), operator_failures=operator.failures[:5], scheduling=scheduling,
               operator_p99_by_action_ms={k: 1e3 * percentile(v, 0.99) for k, v in operator.by_action.items()})
    return out


def print_table(title: str, results: dict, duration: float) -> None:
    print(f"\n{title}: simulator loop at 1000 Hz, {duration:g} s per phase, {os.cpu_count()} cores")
    print(f"{'phase':<22} {'achieved Hz':>11} {'loop Hz':>8} {'overruns':>8} {'late p50 ms':>11} {'p99 ms':>7} "
          f"{'p99.9 ms':>8} {'max ms':>7} {'server CPU %':>12} {'machine %':>9} {'stream Hz min/mean':>18}")
    for name, r in results.items():
        lat = r["lateness_ms"]
        stream = f"{r['stream_hz_min']:.1f}/{r['stream_hz_mean']:.1f}" if "stream_hz_min" in r else "-"
        print(f"{name:<22} {r['achieved_hz']:11.1f} {r['loop_hz']:8.1f} {r['overruns']:8d} {lat['p50']:11.2f} "
              f"{lat['p99']:7.2f} {lat['p999']:8.2f} {lat['max']:7.1f} {r['server_cpu_pct']:12.0f} "
              f"{r['machine_busy_pct']:9.0f} {stream:>18}")
        if "codes" in r:
            print(f"{'':<22} {r['windows']} windows of 10 s: lateness p99 worst {lat['p99']:.2f} ms, median "
                  f"{r['lateness_p99_median_ms']:.2f} ms; {r['requests_per_s']:.0f} anonymous requests/s answered "
                  f"{r['codes']} ({r['client_errors']} failed); load average "
                  f"{r['load_avg_1min'][0]:.1f} → {r['load_avg_1min'][1]:.1f}")
            print(f"{'':<22} operator: {r['operator_actions']} actions, answer p99 {r['operator_p99_ms']:.1f} ms, max "
                  f"{r['operator_max_ms']:.1f} ms; failures {r['operator_failures'] or 'none'}")
            print(f"{'':<22} operator p99 by action: " + ", ".join(
                f"{k} {v:.0f} ms" for k, v in r["operator_p99_by_action_ms"].items()))
            print(f"{'':<22} loop scheduling: {'; '.join(r['scheduling']) or 'not said'}")
        if "viser_kib_s" in r:
            print(f"{'':<22} viser clients receiving {', '.join(f'{k:.0f}' for k in r['viser_kib_s'])} KiB/s; "
                  f"{r['stream_clients_connected']} stream clients connected")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds measured per phase")
    ap.add_argument("--clients", type=int, default=20, help="WebSocket stream clients in phase B")
    ap.add_argument("--viser", type=int, default=3, help="raw viser clients in phase B")
    ap.add_argument("--switch-interval", default="",
                    help="comma-separated sys.setswitchinterval values to compare (default: the server's own)")
    ap.add_argument("--gc-freeze", default="", help="on,off: compare with and without the start-up gc.freeze()")
    ap.add_argument("--anonymous", type=int, default=0, help="anonymous hostile clients in phase D (0: no phase D)")
    ap.add_argument("--anonymous-duration", type=float, default=60.0, help="seconds of phase D")
    ap.add_argument("--only-anonymous", action="store_true", help="phases A and D only")
    ap.add_argument("--start-timeout", type=float, default=180.0,
                    help="s to wait for the server (the first start after a flight-code change compiles it)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of everything, each in a fresh server")
    ap.add_argument("--loop-policy", default="", help="fifo,normal: compare the loop thread's scheduling policies")
    ap.add_argument("--cpu-latency", default="",
                    help="default,off: compare the server's CPU wake-up latency request with none (or µs values)")
    ap.add_argument("--loop-process", default="", help="on,off: compare the loop in its own process with in the server's")
    ap.add_argument("--outside-load", type=int, default=0, help="busy processes beside each run (another program)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat must be at least 1, got {args.repeat}")

    def listed(text: str) -> list:
        return [v.strip() for v in text.split(",") if v.strip()] or [None]
    held = current_cpu_latency_us()
    if held is not None and held < MAX_CPU_LATENCY_US and not args.json:
        print(f"note: another process holds a CPU wake-up latency request of {held} µs on this machine")
    all_results: dict[str, list[dict]] = {}
    for run in range(args.repeat):
        for f in listed(args.gc_freeze):
            for v in listed(args.switch_interval):
                for policy in listed(args.loop_policy):
                    for cpu in listed(args.cpu_latency):
                        for proc in listed(args.loop_process):
                            title = ", ".join(x for x in (
                                f"switchinterval {v} s" if v else "", f"gc.freeze {f}" if f else "",
                                f"loop policy {policy}" if policy else "", f"CPU latency {cpu}" if cpu else "",
                                f"loop process {proc}" if proc else "") if x)
                            all_results.setdefault(title or "server defaults", []).append(
                                run_once(args, v, f, policy, cpu, proc))
    if args.json:
        print(json.dumps(all_results))
        return 0
    for title, runs in all_results.items():
        for i, results in enumerate(runs):
            print_table(title + (f" (run {i + 1} of {len(runs)})" if len(runs) > 1 else ""), results, args.duration)
    if args.anonymous and args.repeat > 1:
        print_distribution(all_results, args.anonymous)
    return 0


def print_distribution(all_results: dict[str, list[dict]], anonymous: int) -> None:
    """Phase D over the runs: median [min, max]."""
    def spread(values: list[float]) -> str:
        return f"{statistics.median(values):.2f} [{min(values):.2f}, {max(values):.2f}]"
    print(f"\nphase D ({anonymous} anonymous + operator) over the runs, median [min, max]:")
    for title, runs in all_results.items():
        d = [r[f"{anonymous} anonymous + operator"] for r in runs]
        print(f"  {title} ({len(d)} runs): worst-window lateness p99 {spread([r['lateness_ms']['p99'] for r in d])} ms; "
              f"p99.9 {spread([r['lateness_ms']['p999'] for r in d])} ms; lowest loop rate "
              f"{spread([r['loop_hz'] for r in d])} Hz; operator p99 {spread([r['operator_p99_ms'] for r in d])} ms; "
              f"load average {spread([r['load_avg_1min'][1] for r in d])}")


if __name__ == "__main__":
    sys.exit(main())
