"""Benchmark: the default survey (400 x 300 m at 80 m, 189 photos, 9 lines) flown headless,
PID baseline and compensation, in the paper's wind.

Prints, per run, the simulated seconds, the wall time of the flight, the real-time factor and
µs per tick, and the wall time of the assessment (photo quality, DEM at 224 check points and
its four-way breakdown).  Target (issue 5): each run under a minute; issue 14: the flight ≤ 10 s at 1 kHz.

    python bench/bench_survey.py [--rate 500] [--rate 1000] [--parallel]

Each run is flown in this process, one after the other (nothing else competes for the core),
at every ``--rate`` given (default: 1000 Hz, the survey's default since issue 14, and 500 Hz), with the direct
pipeline.  ``--parallel`` also times ``run_survey`` with the two runs in two processes, as
``gustguard survey`` does.

``--sfm`` times one run of the structure-from-motion pipeline (issue 11's goal: flight + tie
points + bundle adjustment + DEM ≤ 60 s) and prints its parts; ``--sfm-only`` skips the rest.
The process's CPU time is printed next to the wall time: on a shared machine the wall time
is the CPU time stretched by the other jobs.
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


def bench_sfm(seed: int) -> None:
    """One default sfm run (compensation on): the flight, tie points + adjustment, DEM."""
    fly_survey(SurveyConfig(area_north_m=20, area_east_m=10, altitude_m=40, check_points=20, pipeline="direct"), True)
    cfg = SurveyConfig(seed=seed, pipeline="sfm")
    w0, c0 = time.perf_counter(), time.process_time()
    run = fly_survey(cfg, True)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    f = run.fields
    print(f"sfm survey run (default survey, 189 photos, readout {cfg.readout_ms:g} ms, compensation on, seed {seed}):")
    print(f"  flight {run.mission.wall_seconds:.1f} s, tie points + bundle adjustment {f['sfm_seconds']:.1f} s "
          f"({f['tie_points']} points, {f['tie_observations']} observations), dense DEM + check {f['dem_seconds']:.1f} s")
    print(f"  total {wall:.1f} s wall, {cpu:.1f} s CPU of this process (goal: <= 60 s)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, action="append", help="physics rate, Hz (repeatable)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--parallel", action="store_true", help="also time run_survey with two processes")
    ap.add_argument("--sfm", action="store_true", help="also time one sfm survey run")
    ap.add_argument("--sfm-only", action="store_true", help="time only one sfm survey run")
    args = ap.parse_args()
    if args.sfm or args.sfm_only:
        bench_sfm(args.seed)
        if args.sfm_only:
            return
    rates = args.rate or [1000.0, 500.0]
    # warm up: numba cache load, imports
    fly_survey(SurveyConfig(area_north_m=20, area_east_m=10, altitude_m=40, check_points=20), True)
    print("default survey: 400 x 300 m at 80 m, 189 photos on 9 lines, planned 787 s; "
          "wind 6.1 m/s + 5.6 m/s gusts (sines); 224 check points")
    print(f"{'rate Hz':>8} {'run':<12}{'sim s':>7}{'flight s':>9}{'× real time':>12}{'µs/tick':>9}"
          f"{'assess s':>9}{'total s':>8}{'total cpu s':>12}")
    for rate in rates:
        print(f"{rate:8.0f} bare SimVehicle.tick() (hover): {bare_tick_us(rate):.1f} µs/tick")
        cfg = SurveyConfig(rate_hz=rate, seed=args.seed, pipeline="direct")
        for comp in (False, True):
            t0, c0 = time.perf_counter(), time.process_time()
            run = fly_survey(cfg, comp)
            total, cpu = time.perf_counter() - t0, time.process_time() - c0
            m = run.mission
            label = "on" if comp else "off (PID)"
            print(f"{rate:8.0f} {label:<12}{m.sim_seconds:7.0f}{m.wall_seconds:9.1f}"
                  f"{m.sim_seconds / m.wall_seconds:12.1f}{m.wall_seconds / m.ticks * 1e6:9.1f}"
                  f"{total - m.wall_seconds:9.1f}{total:8.1f}{cpu:12.1f}")
    if args.parallel:
        for rate in rates:
            t0 = time.perf_counter()
            r = run_survey(SurveyConfig(rate_hz=rate, seed=args.seed, parallel=True, pipeline="direct"))
            flights = ", ".join(f"{x['wall_seconds']:.1f}" for x in r["runs"])
            print(f"run_survey(compensation='both', parallel) at {rate:g} Hz: {time.perf_counter() - t0:.1f} s wall "
                  f"(flights {flights} s)")


if __name__ == "__main__":
    main()
