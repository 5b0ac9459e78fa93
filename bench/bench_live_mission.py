"""What flying the live survey costs the real-time loop: CPU per tick of the survey
(``LiveMission.tick``: the trajectory, the camera, the statistics) against the hover
(``SimVehicle.tick``), and the loop's tick lateness over a few seconds of real time, hovering
and flying a small survey. Printed figures, no assertions (the box is shared).

    PYTHONPATH=. python bench/bench_live_mission.py [--ticks 20000] [--seconds 8]
"""
from __future__ import annotations

import argparse
import statistics
import time

from app.live.flight import SimFlightLoop
from app.survey.config import SurveyConfig

SMALL = SurveyConfig(altitude_m=30.0, area_north_m=40.0, area_east_m=20.0)


def per_tick_us(ticks: int) -> tuple[float, float]:
    loop = SimFlightLoop()
    v = loop.vehicle
    t0 = time.perf_counter()
    for _ in range(ticks):
        v.tick()
    hover = (time.perf_counter() - t0) / ticks
    loop.start_mission(SMALL.plan(), config=SMALL)
    m = loop.live_mission
    t0 = time.perf_counter()
    for _ in range(ticks):
        m.tick(v)
    survey = (time.perf_counter() - t0) / ticks
    return hover * 1e6, survey * 1e6


def lateness(seconds: float, survey: bool) -> dict:
    loop = SimFlightLoop()
    if survey:
        loop.start_mission(SMALL.plan(), config=SMALL)
    loop.start()
    time.sleep(0.5)
    loop.lateness_s.clear()
    ticks0, over0 = loop.ticks, loop.overruns
    time.sleep(seconds)
    late = sorted(loop.lateness_s)
    ticks, over = loop.ticks - ticks0, loop.overruns - over0
    loop.stop()
    q = lambda p: late[min(len(late) - 1, int(p * len(late)))] * 1e3  # noqa: E731
    return {"ticks": ticks, "overruns": over, "median_ms": statistics.median(late) * 1e3, "p99_ms": q(0.99),
            "p999_ms": q(0.999)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    ap.add_argument("--seconds", type=float, default=8.0)
    a = ap.parse_args()
    hover, survey = per_tick_us(a.ticks)
    print(f"CPU per tick: hover {hover:.0f} µs, survey {survey:.0f} µs (×{survey / hover:.2f}); budget 1000 µs at 1 kHz")
    for name, flag in (("hover", False), ("survey", True)):
        r = lateness(a.seconds, flag)
        print(f"real-time loop, {name}: {r['ticks']} ticks in {a.seconds:g} s, {r['overruns']} slipped; lateness "
              f"median {r['median_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms, p99.9 {r['p999_ms']:.2f} ms")


if __name__ == "__main__":
    main()
