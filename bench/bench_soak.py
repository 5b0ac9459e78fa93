"""Soak: does a long dashboard session stay under a memory ceiling, and does a replay start answer
at once while the loop flies?

Starts a real ``gustguard serve`` and, for ``--duration`` seconds (default 3600), keeps busy:
  * ``--clients`` anonymous clients (bench/hostile_clients.py: every viewer route, costly and
    refused bodies, as fast as answered) and ``--stream`` WebSocket stream clients;
  * ``--replays`` replays (default 10), evenly spread, alternating between a short recorded session
    and a long one (``--big-rows`` rows, default 174 000 = 29 min at 100 Hz, written from a recorded
    session's rows), each started with ``wait: false`` and stopped once it plays;
  * ``--plans`` survey plan previews (default 100; operator, so never rate-limited), ``--surveys``
    survey jobs (default 5, small and direct, one at a time).
Every 5 s the resident memory (RSS) of the server process and of its worker processes is sampled (the
flight process, where the loop flies in its own, is one of them and is also printed alone).
Printed: RSS at start, ceiling, final (server, and server + workers); each replay start's answer
time; the slowest GET /api/state answered while a replay was loading; loop rate and lateness.

    python bench/bench_soak.py [--duration 3600] [--clients 5] [--stream 5] [--replays 10] [--plans 100]
                               [--surveys 5] [--big-rows 174000] [--json]
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import threading
import time
from pathlib import Path

import httpx

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))
from bench_dashboard import StreamClients  # noqa: E402
from tests.support.dashboard_proc import ServerProcess, wait_for  # noqa: E402
from hostile_clients import HostileClients, percentile  # noqa: E402

SURVEY = {"area_north_m": 120.0, "area_east_m": 80.0, "altitude_m": 60.0, "check_points": 40, "pipeline": "direct"}


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def children(pid: int) -> list[int]:
    try:
        return [int(c) for t in os.listdir(f"/proc/{pid}/task")
                for c in Path(f"/proc/{pid}/task/{t}/children").read_text().split()]
    except OSError:
        return []


def write_big_session(log_dir: Path, source_session: str, rows: int) -> str:
    """A session folder whose telemetry.csv repeats a recorded session's rows with the time going
    on (a long flight without a reset), ``rows`` rows in all."""
    src = log_dir / source_session
    with open(src / "telemetry.csv", newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        body = [r for r in reader if len(r) == len(header)]
    it, isess = header.index("t_s"), header.index("session_t_s")
    name = "gustguard-20000101-000000"
    dst = log_dir / name
    dst.mkdir(exist_ok=True)
    (dst / "session.json").write_text((src / "session.json").read_text())
    (dst / "events.jsonl").write_text((src / "events.jsonl").read_text())
    dt = 0.01
    with open(dst / "telemetry.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for k in range(rows):
            row = list(body[k % len(body)])
            row[it] = row[isess] = repr(round(0.01 + k * dt, 6))
            w.writerow(row)
    return name


class Sampler:
    def __init__(self, pid: int, period_s: float = 5.0, flight_pid: int | None = None) -> None:
        self.pid, self.period_s = pid, period_s
        self.flight_pid = flight_pid if flight_pid != pid else None  # the loop's own process (a child), if any
        self.samples: list[tuple[float, float, float, float]] = []  # (t, server, server + workers, flight) MB
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def sample(self) -> None:
        own = rss_mb(self.pid)
        flight = rss_mb(self.flight_pid) if self.flight_pid else 0.0
        self.samples.append((time.monotonic(), own, own + sum(rss_mb(c) for c in children(self.pid)), flight))

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.sample()

    def start(self) -> None:
        self.sample()
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)
        self.sample()


class StateProbe:
    """GET /api/state every 20 ms; the slowest answers while a flag is up (a replay loading)."""

    def __init__(self, base: str) -> None:
        self.base = base
        self.loading = False
        self.during_load: list[float] = []
        self.all: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with httpx.Client(base_url=self.base, timeout=30.0) as http:
            while not self._stop.wait(0.02):
                t0 = time.perf_counter()
                try:
                    r = http.get("/api/state")
                except httpx.HTTPError:
                    continue
                if r.status_code != 200:
                    continue  # a 429 (the viewers' budget, shared with the hostile clients) is no answer time
                dt = time.perf_counter() - t0
                self.all.append(dt)
                if self.loading:
                    self.during_load.append(dt)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="seconds of the soak")
    ap.add_argument("--clients", type=int, default=5, help="anonymous hostile HTTP clients")
    ap.add_argument("--stream", type=int, default=5, help="WebSocket stream clients")
    ap.add_argument("--replays", type=int, default=10)
    ap.add_argument("--plans", type=int, default=100)
    ap.add_argument("--surveys", type=int, default=5)
    ap.add_argument("--big-rows", type=int, default=174_000, help="rows of the long session replayed")
    ap.add_argument("--start-timeout", type=float, default=180.0, help="s to wait for the server (a loaded box)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    srv = ServerProcess().start(timeout_s=args.start_timeout)
    out: dict = {"duration_s": args.duration}
    try:
        op = httpx.Client(base_url=srv.base, headers=srv.auth, timeout=120.0)
        first = op.get("/api/recording").json()["session"]
        time.sleep(20.0)  # a short recorded session to replay (and to grow the long one from)
        op.put("/api/recording", json={"enabled": False})
        op.put("/api/recording", json={"enabled": True})
        t0 = time.perf_counter()
        big = write_big_session(srv.log_dir, first, args.big_rows)
        out["big_session_mb"] = (srv.log_dir / big / "telemetry.csv").stat().st_size / 2**20
        print(f"long session: {args.big_rows} rows, {out['big_session_mb']:.0f} MB "
              f"(written in {time.perf_counter() - t0:.0f} s)", file=sys.stderr)
        sampler = Sampler(srv.proc.pid, flight_pid=op.get("/api/debug/loop?last=10").json().get("process_id"))
        sampler.start()
        probe = StateProbe(srv.base)
        probe.start()
        hostile = HostileClients(srv.base, args.clients)
        hostile.start()
        stream = StreamClients(srv.ws_base + "/api/stream", args.stream) if args.stream else None
        if stream:
            stream.start()
        # the bench reads as the operator: the anonymous clients share its address and use up the viewer budget
        loop0 = op.get("/api/debug/loop?last=10").json()
        start = time.monotonic()
        events = sorted([(args.duration * (i + 0.5) / args.replays, "replay", i) for i in range(args.replays)]
                        + [(args.duration * (i + 0.5) / args.plans, "plan", i) for i in range(args.plans)]
                        + [(args.duration * (i + 0.3) / args.surveys, "survey", i) for i in range(args.surveys)])
        replay_start_ms, replay_load_s, plan_ms, surveys, plan_codes = [], [], [], [], {}
        for at, kind, i in events:
            time.sleep(max(0.0, start + at - time.monotonic()))
            if kind == "plan":
                t = time.perf_counter()
                r = op.post("/api/survey/plan", json={"altitude_m": 20.0 + (i % 40)})
                plan_ms.append(1e3 * (time.perf_counter() - t))
                plan_codes[r.status_code] = plan_codes.get(r.status_code, 0) + 1
                assert r.status_code in (200, 429, 503), r.text[:200]  # busy: said so, with Retry-After
            elif kind == "survey":
                r = op.post("/api/survey", json={**SURVEY, "seed": i})
                surveys.append(r.status_code)
            else:
                name = big if i % 2 == 0 else first
                probe.loading = True
                t = time.perf_counter()
                r = op.post("/api/replay", json={"name": name, "speed": 4.0, "wait": False})
                replay_start_ms.append(1e3 * (time.perf_counter() - t))
                assert r.status_code in (200, 202), r.text[:300]
                def loaded() -> bool:
                    st = op.get("/api/replay").json()
                    if (st.get("loading") or {}).get("error"):
                        raise RuntimeError(f"replay {name}: {st['loading']['error']}")
                    return st["active"]
                wait_for(loaded, timeout_s=600, interval_s=0.2)
                replay_load_s.append(time.perf_counter() - t)
                probe.loading = False
                time.sleep(5.0)  # it plays
                op.post("/api/replay/stop")
            elapsed = time.monotonic() - start
            said = (f"; start answered in {replay_start_ms[-1]:.0f} ms, loaded in {replay_load_s[-1]:.1f} s"
                    if kind == "replay" else "")
            print(f"{elapsed:7.0f} s {kind} {i}: RSS {sampler.samples[-1][1]:.0f} MB (with workers "
                  f"{sampler.samples[-1][2]:.0f} MB){said}", file=sys.stderr, flush=True)
        time.sleep(max(0.0, start + args.duration - time.monotonic()))
        loop1 = op.get("/api/debug/loop?last=20000").json()
        wall = time.monotonic() - start
        hostile.stop()
        if stream:
            stream.stop()
        probe.stop()
        sampler.stop()
        s = sampler.samples
        out.update(
            ran_s=wall, rss_start_mb=s[0][1], rss_ceiling_mb=max(x[1] for x in s), rss_final_mb=s[-1][1],
            rss_with_workers_ceiling_mb=max(x[2] for x in s), rss_with_workers_final_mb=s[-1][2],
            rss_flight_start_mb=s[0][3], rss_flight_ceiling_mb=max(x[3] for x in s), rss_flight_final_mb=s[-1][3],
            replay_start_ms=replay_start_ms, replay_start_max_ms=max(replay_start_ms, default=float("nan")),
            replay_load_s=replay_load_s, plan_p50_ms=percentile(plan_ms, 0.5), plan_max_ms=max(plan_ms, default=0),
            surveys=surveys, plan_codes=plan_codes, state_during_load_max_ms=1e3 * max(probe.during_load, default=float("nan")),
            state_during_load_p99_ms=1e3 * percentile(probe.during_load, 0.99),
            state_p99_ms=1e3 * percentile(probe.all, 0.99), anonymous_codes=dict(sorted(hostile.codes.items())),
            loop_achieved_hz=(loop1["ticks"] - loop0["ticks"]) / wall, loop_lateness_last_20000_ms=loop1["lateness_ms"])
        op.close()
    finally:
        srv.stop()
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"soak: ran {out['ran_s']:.0f} s ({args.clients} anonymous + {args.stream} stream clients, "
          f"{len(out['replay_start_ms'])} replays, {args.plans} plans, {len(out['surveys'])} surveys); "
          f"long session {out['big_session_mb']:.0f} MB")
    print(f"server RSS: start {out['rss_start_mb']:.0f} MB, ceiling {out['rss_ceiling_mb']:.0f} MB, final "
          f"{out['rss_final_mb']:.0f} MB; with its workers: ceiling {out['rss_with_workers_ceiling_mb']:.0f} MB, final "
          f"{out['rss_with_workers_final_mb']:.0f} MB")
    if out["rss_flight_ceiling_mb"]:
        print(f"flight process RSS (one of the workers above): start {out['rss_flight_start_mb']:.0f} MB, ceiling "
              f"{out['rss_flight_ceiling_mb']:.0f} MB, final {out['rss_flight_final_mb']:.0f} MB")
    print(f"replay start answered in {', '.join(f'{x:.0f}' for x in out['replay_start_ms'])} ms (max "
          f"{out['replay_start_max_ms']:.0f}); loaded in {', '.join(f'{x:.1f}' for x in out['replay_load_s'])} s")
    print(f"GET /api/state while a replay loaded: p99 {out['state_during_load_p99_ms']:.0f} ms, max "
          f"{out['state_during_load_max_ms']:.0f} ms (all: p99 {out['state_p99_ms']:.0f} ms); plans p50 "
          f"{out['plan_p50_ms']:.0f} ms, max {out['plan_max_ms']:.0f} ms {out['plan_codes']}; surveys {out['surveys']}")
    print(f"loop {out['loop_achieved_hz']:.1f} Hz; lateness of the last 20000 ticks {out['loop_lateness_last_20000_ms']}; "
          f"anonymous answers {out['anonymous_codes']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
