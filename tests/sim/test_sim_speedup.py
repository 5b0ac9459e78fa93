"""The built-in simulator at N× real time (``serve --speedup N``, ``PUT /api/sim/speedup``): simulated
time runs N times as fast as real time (asserted loosely: this 2-core box is shared), the control
rate in simulated time stays the loop's, the loop's timing is measured against the asked pace,
the operator alone may change it, out-of-range values are refused, and a MAVLink vehicle (which
flies in real time) answers 409."""
from __future__ import annotations

import threading
import time

import httpx
import pytest

from app.live.flight import LoopConfig, SimFlightLoop
from app.live.holder import SourceHolder
from app.live.source import NotSupported

pytestmark = pytest.mark.slow


def _rate(read, wait_s: float) -> float:
    """Simulated seconds per real second over ``wait_s`` (read() → (simulated t, real t))."""
    s0, r0 = read()
    time.sleep(wait_s)
    s1, r1 = read()
    return (s1 - s0) / (r1 - r0)


def test_speedup_five_runs_simulated_time_several_times_faster_than_real_time():
    loop = SimFlightLoop(LoopConfig(speedup=5.0))
    loop.start()
    try:
        deadline = time.monotonic() + 120
        while not loop.ready and time.monotonic() < deadline:
            time.sleep(0.1)
        assert loop.ready
        time.sleep(1.0)
        fast = _rate(lambda: (loop.snapshot().t_s, time.monotonic()), 4.0)
        assert fast > 2.0, fast
        snap = loop.snapshot()
        assert snap.speedup == 5.0 and snap.status == "ok"
        # the loop's rate is quoted at the asked pace: ticks per real second / speedup
        assert snap.loop_hz == pytest.approx(snap.achieved_speedup * loop.config.rate_hz / 5.0, rel=0.05)
        assert snap.real_time_s > 0 and snap.t_s > snap.real_time_s * 2.0

        assert loop.set_speedup(1.0) == 1.0
        time.sleep(1.0)
        slow = _rate(lambda: (loop.snapshot().t_s, time.monotonic()), 3.0)
        assert slow < 1.3 and fast > 1.8 * slow, (fast, slow)
        with pytest.raises(ValueError, match="speedup"):
            loop.set_speedup(11)
        with pytest.raises(ValueError, match="speedup"):
            loop.set_speedup(float("nan"))
        assert loop.snapshot().speedup == 1.0
    finally:
        loop.stop()


def test_a_mavlink_vehicle_has_no_speedup():
    from tests.support.dashboard_proc import free_port
    from app.vehicles.mavlink_link.source import MavlinkSource

    holder = SourceHolder(MavlinkSource(f"udpin:127.0.0.1:{free_port()}"))
    with pytest.raises(NotSupported, match="real time"):
        holder.set_speedup(5.0)


def test_the_speedup_route_is_for_the_operator_and_checks_its_value(server, http):
    anon = httpx.put(server.base + "/api/sim/speedup", json={"speedup": 5}, timeout=30)
    assert anon.status_code == 401
    for bad in ({"speedup": 11}, {"speedup": 0.5}, {"speedup": True}, {"speedup": "fast"}, {}, {"speedup": 5, "x": 1}):
        r = http.put("/api/sim/speedup", json=bad)
        assert r.status_code == 422, (bad, r.text)
    r = http.put("/api/sim/speedup", json={"speedup": 5})
    assert r.status_code == 200 and r.json()["speedup"] == 5.0, r.text
    try:
        state = lambda: (lambda s: (s["sim_time_s"], s["real_time_s"]))(http.get("/api/state").json())  # noqa: E731
        time.sleep(1.0)
        assert _rate(state, 4.0) > 2.0
        s = http.get("/api/state").json()
        assert s["speedup"] == 5.0 and s["status"] == "ok" and s["starting_reason"] is None
        assert http.get("/api/health").json()["speedup"] == 5.0
        assert http.get("/api/debug/loop").json()["speedup"] == 5.0
    finally:
        assert http.put("/api/sim/speedup", json={"speedup": 1}).status_code == 200


def test_a_loop_that_cannot_keep_up_still_rests_so_it_never_holds_a_core(monkeypatch):
    """At a pace the box cannot fly (each tick made to take 2 ms at 10× = 10 000 ticks a second due),
    the loop is always behind; it still sleeps at least every MAX_BUSY_S (it runs real-time where
    allowed, app/live/realtime.py raise_loop_policy, and would otherwise keep its core from every normal
    thread and process)."""
    import app.live.flight as flight

    loop = SimFlightLoop(LoopConfig(speedup=10.0))
    slow_tick = loop._tick

    def tick_taking_2_ms() -> None:
        slow_tick()
        end = time.perf_counter() + 0.002
        while time.perf_counter() < end:
            pass
    loop._tick = tick_taking_2_ms
    rests = []
    real_sleep = time.sleep

    def counting_sleep(s: float) -> None:
        if threading.current_thread().name == "gustguard-loop" and loop.ready:
            rests.append(s)
        real_sleep(s)
    monkeypatch.setattr(flight.time, "sleep", counting_sleep)
    loop.start()
    try:
        deadline = time.monotonic() + 120
        while not loop.ready and time.monotonic() < deadline:
            real_sleep(0.1)
        assert loop.ready
        real_sleep(2.0)
        assert loop.overruns > 0  # it really is behind
        assert rests.count(flight.BUSY_REST_S) >= 10, rests  # ~40 in 2 s; without the rest: none (a
        # 2 s burst of due ticks, then a slip of the schedule and a short wait for the next tick)
    finally:
        loop.stop()
