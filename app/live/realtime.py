"""How the flight loop is kept on time in its process: the threads' CPU priority (nice), the loop
thread's real-time policy (SCHED_FIFO), and the start-up heap frozen out of the garbage collector's
reach. Used by the server (app/server.py) for the loop in its own process, and by the flight process
(app/live/loop_child.py) for its own threads. Linux; elsewhere each is a no-op that says so."""
from __future__ import annotations

import gc
import logging
import os
import threading

log = logging.getLogger(__name__)


def freeze_heap() -> None:
    """Move everything built at start-up (~200k objects: FastAPI, viser, numba, the scene) out of
    the cyclic garbage collector's reach. Without it, each full (gen-2) collection walks them
    all, holding the GIL for 20–100 ms: the loop's worst ticks under load (bench/bench_load.py:
    p99.9 tick lateness 87 ms → 3 ms with 20 stream + 3 viser clients).
    ``GUSTGUARD_GC_FREEZE=0`` skips it (to measure the difference)."""
    if os.environ.get("GUSTGUARD_GC_FREEZE", "1") == "0":
        return
    gc.collect()
    gc.freeze()
    log.info("gc: %d start-up objects frozen", gc.get_freeze_count())


LOOP_THREADS = ("gustguard-loop", "gustguard-mavlink-io")  # the flight loop; the MAVLink link's I/O
LOOP_NICE = -10  # ~9x the CPU share of a nice-0 thread when both want it
LOOP_POLICY = "fifo"  # the simulator's loop thread: real-time, above every normal thread (raise_loop_policy)
REALTIME_THREADS = ("gustguard-loop",)  # not the MAVLink I/O thread: a flood of datagrams would keep it busy
LOOP_RT_PRIORITY = 1  # the lowest real-time priority: above all normal threads, below the kernel's own


def raise_loop_priority(nice: int | None = None, scope: str | None = None) -> list[str]:
    """Give the flight loop a higher CPU priority than the machine's other processes: on a busy
    2-core box it otherwise waits its turn behind them (tick lateness p99 of several ms).
    ``scope="process"`` (default): every thread of the server's process, since a request's
    thread that holds the GIL when it is descheduled holds up the loop too (the loop waits for
    the GIL); the costly work runs in worker processes at their own lower priority
    (app/api/costly.py). ``"loop"``: only ``LOOP_THREADS``. Needs CAP_SYS_NICE (root, or
    ``docker run --cap-add SYS_NICE``); without it the process keeps the normal priority and a
    log line says so. ``GUSTGUARD_LOOP_NICE`` (0: leave it) and ``GUSTGUARD_LOOP_PRIORITY_SCOPE``
    override the defaults. Returns what was done, one line per thread."""
    if nice is None:
        try:
            nice = int(os.environ.get("GUSTGUARD_LOOP_NICE", LOOP_NICE))
        except ValueError:
            log.warning("GUSTGUARD_LOOP_NICE=%r is not an integer: using %d", os.environ["GUSTGUARD_LOOP_NICE"], LOOP_NICE)
            nice = LOOP_NICE
    scope = scope or os.environ.get("GUSTGUARD_LOOP_PRIORITY_SCOPE", "process")
    done: list[str] = []
    if nice == 0 or not hasattr(os, "setpriority"):
        return done
    threads = [(t.name, t.native_id) for t in threading.enumerate()
               if t.native_id is not None and (scope == "process" or t.name in LOOP_THREADS)]
    if scope == "process":  # threads Python does not know (viser's, uvicorn's) too; new ones inherit it
        known = {tid for _name, tid in threads}
        try:
            threads += [("thread", int(tid)) for tid in os.listdir("/proc/self/task") if int(tid) not in known]
        except OSError:
            pass
    for name, tid in threads:
        try:  # Linux: a thread's nice value is its own (PRIO_PROCESS with the thread id)
            os.setpriority(os.PRIO_PROCESS, tid, nice)
            done.append(f"{name}: nice {nice}")
        except OSError as exc:
            done.append(f"{name}: normal priority ({exc.strerror}; needs CAP_SYS_NICE)")
            break
    if done:
        log.info("flight priority: %s", "; ".join(done[:3]) + (f" and {len(done) - 3} more" if len(done) > 3 else ""))
    return done


def threads_by_setting(lines: list[str]) -> list[str]:
    """``["name: setting", ...]`` (one per thread) as one line per setting, with its threads' count."""
    counts: dict[str, int] = {}
    for line in lines:
        setting = line.split(": ", 1)[-1]
        counts[setting] = counts.get(setting, 0) + 1
    return [f"{setting} ({n} thread{'s' if n > 1 else ''})" for setting, n in counts.items()]


def raise_loop_policy(policy: str | None = None, threads: tuple[str, ...] | None = None) -> list[str]:
    """Put the simulator's loop thread (``REALTIME_THREADS``) under the real-time policy SCHED_FIFO, priority
    ``LOOP_RT_PRIORITY``: woken from its sleep, the loop then runs at once instead of waiting
    for the scheduler to give its core back (bench/bench_load.py with 20 hostile clients: tick
    lateness p99 ~2.0 ms with nice −10 alone, ~1.1 ms with it). The loop sleeps between ticks and
    shares the GIL, so it takes ~a third of one core; behind, it still rests (app/live/flight.py
    MAX_BUSY_S), so it never keeps a core from the rest. Needs CAP_SYS_NICE (or an
    RLIMIT_RTPRIO); without it the threads keep the normal policy and a line says so.
    ``GUSTGUARD_LOOP_POLICY=normal`` (or ``policy="normal"``) leaves them under the normal one.
    ``threads``: the names to raise instead (the flight process adds its snapshot sender's)."""
    policy = policy or os.environ.get("GUSTGUARD_LOOP_POLICY", LOOP_POLICY)
    if policy not in ("fifo", "normal"):
        log.warning("GUSTGUARD_LOOP_POLICY=%r is neither fifo nor normal: using %s", policy, LOOP_POLICY)
        policy = LOOP_POLICY
    if policy == "normal" or not hasattr(os, "sched_setscheduler"):
        return []
    done = []
    for t in threading.enumerate():
        if t.name in (threads or REALTIME_THREADS) and t.native_id is not None:
            try:
                # RESET_ON_FORK: a thread the loop starts (a survey's report) is a normal one again
                os.sched_setscheduler(t.native_id, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK,
                                      os.sched_param(LOOP_RT_PRIORITY))
                done.append(f"{t.name}: SCHED_FIFO {LOOP_RT_PRIORITY}")
            except OSError as exc:
                done.append(f"{t.name}: normal policy ({exc.strerror}; SCHED_FIFO needs CAP_SYS_NICE)")
    if done:
        log.info("flight scheduling: %s", "; ".join(done))
    return done
