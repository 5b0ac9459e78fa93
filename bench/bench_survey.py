"""Benchmark: the default survey (400 x 300 m at 80 m, 189 photos, 9 lines) flown headless,
PID baseline and compensation, in the paper's wind.

Prints, per run, the simulated seconds, the wall time of the flight, the real-time factor and
µs per tick, and the wall time of the assessment (photo quality, DEM at 224 check points and
its four-way breakdown).  Target: each run under a minute, the flight ≤ 10 s at 1 kHz.

    python bench/bench_survey.py [--rate 500] [--rate 1000] [--turbulence sines|dryden] [--parallel]

Each run is flown in this process, one after the other (nothing else competes for the core),
at every ``--rate`` given (default: 1000 Hz, the survey's default, and 500 Hz), with the direct
pipeline.  ``--parallel`` also times ``run_survey`` with the two runs in two processes, as
``gustguard survey`` does.

``--sfm`` times one run of the structure-from-motion pipeline (target: flight + tie
points + bundle adjustment + DEM ≤ 60 s) stage by stage; ``--sfm-only`` skips the rest.
The process's CPU time is printed next to the wall time, and the load average beside them:
on a shared machine the wall time is the CPU time stretched by the other jobs.
"""
from __future__ import annotations

import argparse
import time

from app.headless.fly import FlyConfig, build_vehicle
from app.survey.config import SurveyConfig
from app.survey.fly import fly_survey
from app.survey.run import run_survey


def bare_tick_us(rate_hz: float, ticks: int = 20000) -> float:
    """µs per bare ``SimVehicle.tick()`` (hover, same wind): the floor the survey loop adds to."""
    v = build_vehicle(FlyConfig(rate_hz=rate_hz), True)
    for _ in range(200):
        v.tick()
    t0 = time.perf_counter()
    for _ in range(ticks):
        v.tick()
    return (time.perf_counter() - t0) / ticks * 1e6


def _stage(name: str, fn, rows: list):
    """Run ``fn()``; record its wall and CPU (this process) seconds under ``name``."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    rows.append((name, time.perf_counter() - w0, time.process_time() - c0))
    return out


def bench_sfm(seed: int) -> None:
    """One default sfm run (compensation on), stage by stage, as ``fly_survey`` chains them:
    the flight, the photo quality + direct DEM every run computes, the camera motion, the tie
    points, COLMAP's bundle adjustment, the dense DEM + check.  The 1-minute load average is
    printed before and after (on a shared machine the wall time is the CPU time stretched by
    the other jobs)."""
    import os

    from app.survey.mission import build_trajectory, fly_mission
    from app.survey.pipeline import photo_motions
    from app.survey.quality import assess_survey
    from app.survey.config import survey_terrain
    from app.survey.fly import build_vehicle
    from app.survey.dem import sfm_dem_check
    from app.survey.sfm import adjust_block
    from app.survey.tie_points import make_tie_points
    from app.survey.triangulate import check_points

    fly_survey(SurveyConfig(area_north_m=20, area_east_m=10, altitude_m=40, check_points=20, pipeline="direct"), True)
    load0 = os.getloadavg()
    cfg = SurveyConfig(seed=seed, pipeline="sfm")
    rows: list = []
    plan = cfg.plan()
    terrain = _stage("terrain + check points", lambda: survey_terrain(cfg, plan), rows)
    checks = check_points(terrain, plan.area, n=cfg.check_points, seed=seed)
    mcfg = cfg.mission()
    traj = build_trajectory(plan, mcfg)
    mission = _stage(f"flight (simulator + controller, {cfg.rate_hz:g} Hz)",
                     lambda: fly_mission(plan, build_vehicle(cfg, True, traj.start_ned), mcfg, traj), rows)
    photos, cam, opt = mission.photos, plan.camera, cfg.sfm_options()
    _stage("photo quality + direct DEM", lambda: assess_survey(photos, terrain, cam, checks, seed=seed,
                                                               noise=cfg.pixel_noise()), rows)
    motions = _stage("camera motion (rolling shutter)", lambda: photo_motions(photos, cam, opt.gimbal, seed), rows)
    ties = _stage("tie points", lambda: make_tie_points(motions, cam, terrain, opt.ties, seed=seed), rows)
    adj = _stage("bundle adjustment (pycolmap)", lambda: adjust_block(photos, cam, ties, opt.sfm), rows)
    a = plan.area
    bounds = (a.north_min_m, a.north_max_m, a.east_min_m, a.east_max_m)
    dem = _stage("dense DEM + check", lambda: sfm_dem_check(motions, cam, adj, terrain, bounds, checks, opt.dem,
                                                           seed=seed), rows)
    load1 = os.getloadavg()
    print(f"sfm survey run (default survey, {len(photos)} photos, readout {cfg.readout_ms:g} ms, compensation on, "
          f"seed {seed}; {len(ties.points_ned)} tie points, {ties.n_observations} observations, "
          f"{adj.iterations} adjustment iterations; DEM vertical RMSE {dem.vertical_rmse_m:.3f} m)")
    print(f"  {'stage':<42}{'wall s':>9}{'CPU s':>9}")
    for name, w, c in rows:
        print(f"  {name:<42}{w:9.1f}{c:9.1f}")
    tw, tc = sum(r[1] for r in rows), sum(r[2] for r in rows)
    print(f"  {'total (goal: <= 60 s on a quiet box)':<42}{tw:9.1f}{tc:9.1f}")
    print(f"  load average (1, 5, 15 min) before {load0[0]:.1f} {load0[1]:.1f} {load0[2]:.1f}, "
          f"after {load1[0]:.1f} {load1[1]:.1f} {load1[2]:.1f} on {os.cpu_count()} cores")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, action="append", help="physics rate, Hz (repeatable)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--turbulence", default="sines", choices=("sines", "dryden"),
                    help="wind model (dryden: the loop steps the filter at the altitude flown)")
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
          f"wind 6.1 m/s + 5.6 m/s gusts ({args.turbulence}); 224 check points")
    print(f"{'rate Hz':>8} {'run':<12}{'sim s':>7}{'flight s':>9}{'× real time':>12}{'µs/tick':>9}"
          f"{'assess s':>9}{'total s':>8}{'total cpu s':>12}")
    for rate in rates:
        print(f"{rate:8.0f} bare SimVehicle.tick() (hover): {bare_tick_us(rate):.1f} µs/tick")
        cfg = SurveyConfig(rate_hz=rate, seed=args.seed, pipeline="direct", turbulence=args.turbulence)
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
            flights = ", ".join(f"{x['flight_wall_seconds']:.1f}" for x in r["runs"])
            print(f"run_survey(compensation='both', parallel) at {rate:g} Hz: {time.perf_counter() - t0:.1f} s wall "
                  f"(flights {flights} s)")


if __name__ == "__main__":
    main()
