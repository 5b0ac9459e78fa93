"""The simulator's loop alone (no server, no client), with and without the CPU wake-up latency request.

What is left of a tick's lateness when nothing else runs: the machine's own. On a virtual machine an
idle vCPU is halted and the host must schedule it again before the woken loop thread runs; the
server's request on /dev/cpu_dma_latency (app/live/cpu_latency.py) keeps idle CPUs polling instead.

Per setting, a fresh ``SimFlightLoop`` flies ``--duration`` s under the server's priorities (nice −10,
SCHED_FIFO where allowed, app/live/realtime.py) with ``GUSTGUARD_CPU_LATENCY_US``'s request held or
not; printed: the tick lateness p99 of each 1 s window (median, worst), the p99.9 and the max over
the run, and the idle state the CPUs used (cpuidle's usage counters, where the kernel shows them).

    python bench/bench_loop_alone.py [--duration 20] [--repeat 2]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from app.live.cpu_latency import current_cpu_latency_us, hold_cpu_latency  # noqa: E402
from app.live.flight import SimFlightLoop  # noqa: E402
from app.live.realtime import freeze_heap, raise_loop_policy, raise_loop_priority  # noqa: E402

CPUIDLE = Path("/sys/devices/system/cpu/cpu0/cpuidle")


def idle_usage() -> dict[str, int]:
    """cpu0's entries into each idle state so far (empty where the kernel does not show them)."""
    out = {}
    for state in sorted(CPUIDLE.glob("state*")):
        try:
            out[(state / "name").read_text().strip()] = int((state / "usage").read_text())
        except OSError:
            pass
    return out


def fly(duration_s: float, request: bool) -> dict:
    held, line = hold_cpu_latency("0" if request else "off")
    loop = SimFlightLoop(build_now=False)
    loop.start()
    try:
        while not loop.ready:
            time.sleep(0.05)
        raise_loop_priority(scope="loop")
        raise_loop_policy()
        freeze_heap()
        time.sleep(1.0)  # past the start
        loop.lateness_s.clear()
        idle0 = idle_usage()
        windows, samples = [], []
        t_end = time.monotonic() + duration_s
        while time.monotonic() < t_end:
            time.sleep(1.0)
            n = len(loop.lateness_s)
            w = np.array([loop.lateness_s.popleft() for _ in range(n)]) * 1e3
            if len(w):
                windows.append(float(np.percentile(w, 99)))
                samples.append(w)
        idle1 = idle_usage()
    finally:
        loop.stop()
        if held is not None:
            held.release()
    every = np.concatenate(samples)
    return {"request": line, "p99_median_ms": statistics.median(windows), "p99_worst_ms": max(windows),
            "p999_ms": float(np.percentile(every, 99.9)), "max_ms": float(every.max()),
            "idle_entries": {k: idle1.get(k, 0) - idle0.get(k, 0) for k in idle1}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="seconds flown per run")
    ap.add_argument("--repeat", type=int, default=2, help="runs per setting, interleaved")
    args = ap.parse_args()
    held = current_cpu_latency_us()
    if held is not None and held < 2_000_000_000:
        print(f"note: another process holds a CPU wake-up latency request of {held} µs: 'off' runs are not off")
    for run in range(args.repeat):
        for request in (True, False):
            r = fly(args.duration, request)
            print(f"run {run + 1}, {'request 0 µs' if request else 'no request'}: 1 s windows' lateness p99 median "
                  f"{r['p99_median_ms']:.2f} ms, worst {r['p99_worst_ms']:.2f} ms; p99.9 {r['p999_ms']:.2f} ms, "
                  f"max {r['max_ms']:.2f} ms; cpu0 idle entries {r['idle_entries']} ({r['request']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
