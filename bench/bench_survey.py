"""Benchmark: the default survey (400 x 300 m at 80 m, 189 photos, 9 lines) flown headless,
PID baseline and compensation, in the paper's wind.

Prints, per run, the simulated seconds, the wall time of the flight, the real-time factor and
µs per tick, and the wall time of the assessment (photo quality, DEM at 224 check points and
its four-way breakdown).  Target (issue 5): each run under a minute.

    python bench/bench_survey.py [--rate 500] [--rate 1000] [--parallel]

Each run is flown in this process, one after the other (nothing else competes for the core),
at every ``--rate`` given (default: 500 Hz, the survey's default, and 1000 Hz).  ``--parallel``
also times ``run_survey`` with the two runs in two processes, as ``gustguard survey`` does.
"""
from __future__ import annotations

import argparse
import time

from app.headless import FlyConfig, build_vehicle
from app.survey.run import SurveyConfig, fly_survey, run_survey


def bare_tick_us(rate_hz: float, ticks: int = 20000) -> float:
    """µs per bare ``SimVehicle.tick()`` (hover, same wind): the floor the survey loop adds to."""
    v = build_vehicle(FlyConfig(rate_hz=rate_hz), True)
    for _ in range(200):
        v.tick()
    t0 = time.perf_counter()
    for _ in range(ticks):
        v.tick()
    return (time.perf_counter() - t0) / ticks * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, action="append", help="physics rate, Hz (repeatable)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--parallel", action="store_true", help="also time run_survey with two processes")
    args = ap.parse_args()
    rates = args.rate or [500.0, 1000.0]
    # warm up: numba cache load, imports
    fly_survey(SurveyConfig(area_north_m=20, area_east_m=10, altitude_m=40, check_points=20), True)
    print("default survey: 400 x 300 m at 80 m, 189 photos on 9 lines, planned 787 s; "
          "wind 6.1 m/s + 5.6 m/s gusts (sines); 224 check points")
    print(f"{'rate Hz':>8} {'run':<12}{'sim s':>7}{'flight s':>9}{'× real time':>12}{'µs/tick':>9}"
          f"{'assess s':>9}{'total s':>8}")
    for rate in rates:
        print(f"{rate:8.0f} bare SimVehicle.tick() (hover): {bare_tick_us(rate):.1f} µs/tick")
        cfg = SurveyConfig(rate_hz=rate, seed=args.seed)
        for comp in (False, True):
            t0 = time.perf_counter()
            run = fly_survey(cfg, comp)
            total = time.perf_counter() - t0
            m = run.mission
            label = "on" if comp else "off (PID)"
            print(f"{rate:8.0f} {label:<12}{m.sim_seconds:7.0f}{m.wall_seconds:9.1f}"
                  f"{m.sim_seconds / m.wall_seconds:12.1f}{m.wall_seconds / m.ticks * 1e6:9.1f}"
                  f"{total - m.wall_seconds:9.1f}{total:8.1f}")
    if args.parallel:
        for rate in rates:
            t0 = time.perf_counter()
            r = run_survey(SurveyConfig(rate_hz=rate, seed=args.seed, parallel=True))
            flights = ", ".join(f"{x['wall_seconds']:.1f}" for x in r["runs"])
            print(f"run_survey(compensation='both', parallel) at {rate:g} Hz: {time.perf_counter() - t0:.1f} s wall "
                  f"(flights {flights} s)")


if __name__ == "__main__":
    main()
