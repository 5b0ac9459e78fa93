"""``gustguard survey``: the command-line face of ``app.survey.run``.

Registered in ``app/cli/main.py`` with ``add_survey_command(subparsers)``.  Invalid options end
with exit status 2 and one line on stderr (argparse errors through the parser's
``error``; ValueErrors of the config through ``app.cli.main.main``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from app.limits import PAIRED_SEEDS


def _number(text: str) -> float:
    """A float, or a fraction such as ``1/1000``."""
    try:
        if "/" in text:
            a, b = text.split("/", 1)
            v = float(a) / float(b)
        else:
            v = float(text)
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    return v


def parse_overlap(text: str) -> tuple[float, float]:
    """``"75/65"`` (percent, front/side) -> (0.75, 0.65)."""
    parts = text.replace(",", "/").split("/")
    if len(parts) != 2:
        raise ValueError(f"overlap must be FRONT/SIDE in percent, e.g. 75/65, got {text!r}")
    try:
        f, s = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"overlap must be FRONT/SIDE in percent, e.g. 75/65, got {text!r}") from None
    for name, v in (("front", f), ("side", s)):
        if not (math.isfinite(v) and 0.0 <= v <= 95.0):
            raise ValueError(f"{name} overlap must be within 0..95 %, got {v:g}")
        if 0.0 < v <= 1.0:   # 0.75 meant as a fraction would be planned as 0.75 %: refuse it
            raise ValueError(f"overlap is in percent: {name} {v:g} % looks like a fraction; "
                             f"write e.g. 75/65, got {text!r}")
    return f / 100.0, s / 100.0


def parse_area(text: str) -> tuple[float, float]:
    """``"400x300"`` (north x east metres, centred on home) -> (400.0, 300.0)."""
    parts = text.lower().replace("*", "x").split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        n, e = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"area must be NORTHxEAST in metres, e.g. 400x300, got {text!r}") from None
    if not (math.isfinite(n) and math.isfinite(e) and n > 0 and e > 0):
        raise ValueError(f"area sides must be positive, got {text!r}")
    return n, e


def parse_lag_ms(text: str) -> tuple[float, float]:
    """``"10-20"`` or ``"15"`` (milliseconds) -> (0.010, 0.020) / (0.015, 0.015)."""
    parts = text.replace(":", "-").split("-")
    try:
        if len(parts) == 1:
            lo = hi = float(parts[0])
        elif len(parts) == 2:
            lo, hi = float(parts[0]), float(parts[1])
        else:
            raise ValueError
    except ValueError:
        raise ValueError(f"trigger lag must be MS or MIN-MAX in milliseconds, e.g. 10-20, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi <= 1000):
        raise ValueError(f"trigger lag must satisfy 0 <= min <= max <= 1000 ms, got {text!r}")
    return lo / 1000.0, hi / 1000.0


def add_survey_command(sub) -> None:
    from app.flight_options import add_flight_arguments

    p = sub.add_parser(
        "survey", help="plan a lawnmower survey, fly it in wind, measure the DEM at check points",
        description="Plan a survey over a rectangle centred on home, fly it on the simulator with and/or "
                    "without disturbance compensation (same seed and wind), and measure the DEM made from the "
                    "photos at check points: by structure from motion (--pipeline sfm, the default, as "
                    "OpenDroneMap) and by direct georeferencing from the logged poses (--pipeline direct).")
    p.add_argument("--altitude", type=_number, default=80.0, metavar="M", help="flight altitude above home, m (default 80)")
    p.add_argument("--area", default="400x300", metavar="NxE", help="survey rectangle north x east, m, centred on home (default 400x300)")
    p.add_argument("--sensor-width-mm", type=_number, default=13.2, metavar="MM", help="sensor width, mm (default 13.2)")
    p.add_argument("--sensor-height-mm", type=_number, default=8.8, metavar="MM", help="sensor height, mm (default 8.8)")
    p.add_argument("--focal-mm", type=_number, default=8.8, metavar="MM", help="focal length, mm (default 8.8)")
    p.add_argument("--image-width-px", type=int, default=5472, metavar="PX", help="image width, px (default 5472)")
    p.add_argument("--image-height-px", type=int, default=3648, metavar="PX", help="image height, px (default 3648)")
    p.add_argument("--exposure-s", type=_number, default=0.001, metavar="S", help="exposure time, s; 1/1000 works (default 0.001)")
    p.add_argument("--mount", choices=("fixed", "gimbal"), default="fixed", help="hard-mounted or gimballed camera (default fixed)")
    p.add_argument("--overlap", default="75/65", metavar="F/S", help="front/side overlap, percent (default 75/65)")
    p.add_argument("--speed", type=_number, default=5.0, metavar="M_S", help="survey speed, m/s (default 5)")
    add_flight_arguments(p, seed_help="seed of terrain, wind, sensors, lags, check points (default 0)")
    p.set_defaults(observer=None)  # unset: a --gains file's compensated observer, else the default
    from app.cli.plant_options import add_plant_arguments
    from app.tune.gain_options import add_gain_arguments

    add_plant_arguments(p)
    add_gain_arguments(p)
    p.add_argument("--rate", type=_number, default=1000.0, metavar="HZ", help="physics/control rate (default 1000)")
    p.add_argument("--trigger-lag-ms", default="10-20", metavar="MIN-MAX",
                   help="shutter lag after the logged trigger, uniform, ms (default 10-20; 0 = none)")
    p.add_argument("--nav-sigma", type=_number, default=1.0, metavar="M",
                   help="σ of the navigation position error (GNSS/EKF), horizontal, m; vertical half of it "
                        "(default 1.0 = standard GNSS; about 0.02 for RTK)")
    p.add_argument("--pipeline", choices=("sfm", "direct"), default="sfm",
                   help="DEM pipeline: sfm = OpenDroneMap-like structure from motion (tie points, COLMAP bundle "
                        "adjustment with GPS priors, dense DEM); direct = rays from the logged poses (default sfm)")
    p.add_argument("--readout-ms", type=_number, default=33.0, metavar="MS",
                   help="rolling-shutter readout, ms (default 33 = Phantom 4 Pro; 0 = global shutter)")
    p.add_argument("--fixed-camera-params", action="store_true",
                   help="sfm: keep focal length and k1 fixed (ODM's --use-fixed-camera-params); default self-calibrates")
    p.add_argument("--rs-correction", choices=("none", "translation"), default="none",
                   help="sfm: rolling-shutter correction, none or translation-only as ODM >= 2.8.6 (default none)")
    p.add_argument("--tie-points-per-m2", type=_number, default=0.04, metavar="N",
                   help="sfm: tie-point density on the ground, per m² (default 0.04)")
    p.add_argument("--check-points", type=int, default=224, metavar="N", help="DEM check points (default 224)")
    p.add_argument("--sequential", action="store_true", help="fly the two runs of 'both' one after the other")
    p.add_argument("--plan-only", action="store_true", help="print the plan, fly nothing")
    p.add_argument("--seeds", type=PAIRED_SEEDS.arg_type(), default=None, metavar="N",
                   help="fly seeds S..S+N-1 (S = --seed) in parallel processes; per metric (absolute and relative "
                        "vertical RMSE, horizontal RMSE) the median, the paired bootstrap 95 %% CI of the "
                        "improvement, wins/losses and the pooled RMS")
    p.add_argument("--compare-camera-models", action="store_true",
                   help="with --seeds: assess every flight twice, camera parameters self-calibrated and fixed")
    p.add_argument("--workers", type=PAIRED_SEEDS.arg_type(), default=None, metavar="N", help="processes for --seeds (default: the CPUs)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run_survey_command)


def config_from_args(args):
    from app.flight_options import FlightOptions, flight_options_from
    from app.cli.plant_options import plant_from_args
    from app.survey.config import SurveyConfig

    options = flight_options_from(args)
    options["observer"] = args.observer or FlightOptions.__dataclass_fields__["observer"].default

    front, side = parse_overlap(args.overlap)
    north, east = parse_area(args.area)
    lag_lo, lag_hi = parse_lag_ms(args.trigger_lag_ms)
    return SurveyConfig(
        altitude_m=args.altitude, area_north_m=north, area_east_m=east,
        sensor_width_mm=args.sensor_width_mm, sensor_height_mm=args.sensor_height_mm, focal_mm=args.focal_mm,
        image_width_px=args.image_width_px, image_height_px=args.image_height_px, exposure_s=args.exposure_s,
        mount=args.mount, front_overlap=front, side_overlap=side, speed_m_s=args.speed,
        **options, rate_hz=args.rate,
        trigger_lag_min_s=lag_lo, trigger_lag_max_s=lag_hi, check_points=args.check_points,
        nav_sigma_m=args.nav_sigma, parallel=not args.sequential, plant=plant_from_args(args),
        pipeline=args.pipeline, readout_ms=args.readout_ms, fixed_camera_params=args.fixed_camera_params,
        rs_correction=args.rs_correction, tie_point_density_per_m2=args.tie_points_per_m2)


def _f(v, fmt: str = ".3f", width: int = 0) -> str:
    s = "—" if v is None else format(v, fmt)
    return s.rjust(width) if width else s


def print_table(result: dict) -> None:
    pl, cfg = result["plan"], result["config"]
    a = pl["area_ned_m"]
    print(f"survey {a['north_max'] - a['north_min']:g} x {a['east_max'] - a['east_min']:g} m at "
          f"{pl['altitude_m']:g} m: GSD {pl['gsd_cm']:.2f} cm, {pl['photos']} photos on {pl['lines']} lines "
          f"(trigger {pl['trigger_distance_m']:.1f} m, spacing {pl['line_spacing_m']:.1f} m), "
          f"planned {pl['flight_time_s'] / 60:.1f} min at {pl['speed_m_s']:g} m/s ({pl['flight_time_includes']})")
    lag = f"{cfg['trigger_lag_min_s'] * 1e3:g}–{cfg['trigger_lag_max_s'] * 1e3:g} ms"
    print(f"wind {cfg['wind_speed_m_s']:g} m/s from {cfg['wind_from_deg']:g}°, gust {cfg['gust_m_s']:g} m/s "
          f"({cfg['turbulence']}); {cfg['mount']} camera; shutter lag {lag}; {cfg['check_points']} check points; "
          f"nav σ {cfg['nav_sigma_m']:g} m; seed {cfg['seed']}; {cfg['rate_hz']:g} Hz")
    if cfg.get("pipeline") == "sfm":
        print(f"pipeline sfm: rolling shutter {cfg['readout_ms']:g} ms, "
              f"{'fixed camera parameters' if cfg['fixed_camera_params'] else 'focal + k1 self-calibrated'}, "
              f"rs correction {cfg['rs_correction']}, {cfg['tie_point_density_per_m2']:g} tie points/m²")
    else:
        print("pipeline direct: rays from the logged poses (direct georeferencing)")
    if not result["runs"]:
        return
    print(f"{'compensation':>12} {'DEM RMSE m':>10} {'vert m':>7} {'horiz m':>7} {'tilt RMS°':>9} "
          f"{'shift RMS m':>11} {'blur p95 px':>11} {'gaps':>5} {'photos':>6} {'missed':>6} "
          f"{'run wall s':>10} {'flight wall s':>13}")
    for r in result["runs"]:
        print(f"{'on' if r['compensation'] else 'off (PID)':>12} {_f(r['dem_rmse_m'], '.3f', 10)} "
              f"{_f(r['dem_vertical_rmse_m'], '.3f', 7)} {_f(r['dem_horizontal_rmse_m'], '.3f', 7)} "
              f"{_f(r['photo_tilt_rms_deg'], '.2f', 9)} {_f(r['footprint_shift_rms_m'], '.2f', 11)} "
              f"{_f(r['blur_px_p95'], '.2f', 11)} {r['gaps']:5d} {r['photos']:6d} {r['missed_triggers']:6d} "
              f"{r['wall_seconds']:10.1f} {_f(r.get('flight_wall_seconds'), '.1f', 13)}")
        for alert in r["alerts"]:
            print(f"  alert: {alert}")
        if r.get("pipeline") == "sfm":
            print(f"  sfm: relative vertical {_f(r.get('dem_relative_vertical_rmse_m'))} m, "
                  f"bias {_f(r.get('dem_vertical_bias_m'), '+.3f')} m, reprojection {_f(r.get('reprojection_px'), '.2f')} px, "
                  f"focal error {_f(r.get('focal_error_pct'), '+.2f')} %, camera rate RMS "
                  f"{_f(r.get('camera_rate_rms_deg_s'), '.2f')} °/s, RS distortion p95 "
                  f"{_f(r.get('rs_distortion_px_p95'), '.1f')} px, {r.get('tie_points')} tie points")
        if r.get("lost_control"):
            print(f"  lost control: {r['cross_track_max_m']:.0f} m off the line at worst, "
                  f"tilt up to {r['flight_tilt_max_deg']:.0f}°, {r['missed_triggers']} photos missed")
    if result.get("improvement_pct") is not None:
        print(f"DEM improvement with compensation (vertical RMSE): {result['improvement_pct']:+.1f} % "
              f"(3-D {_f(result.get('improvement_3d_pct'), '+.1f')} %, relative vertical "
              f"{_f(result.get('improvement_relative_pct'), '+.1f')} %)")
        if not result.get("improvement_breakdown_pct"):
            return
        runs = {r["compensation"]: r for r in result["runs"]}
        print("where the error comes from (DEM RMSE m, off -> on):")
        labels = {"as_logged": "logged poses (as flown)", "true_position": "true position, logged attitude",
                  "true_attitude": "logged position, true attitude", "true_pose": "true poses (pixel noise + blur)",
                  "true_pose_no_blur": "true poses, no blur"}
        for k, label in labels.items():
            off = runs[False]["dem_breakdown"].get(k, {}).get("dem_rmse_m")
            on = runs[True]["dem_breakdown"].get(k, {}).get("dem_rmse_m")
            imp = result.get("improvement_breakdown_pct", {}).get(k)
            print(f"  {label:<34} {_f(off, '.3f', 7)} -> {_f(on, '.3f', 7)}  ({_f(imp, '+.1f')} %)")


def run_survey_command(args) -> int:
    from app.survey.advice import load_dem_evidence, processing_advice
    from app.survey.run import plan_summary, run_survey

    config = config_from_args(args)
    if args.compare_camera_models and args.seeds is None:
        raise ValueError("--compare-camera-models needs --seeds N")
    try:
        if args.seeds is not None and not args.plan_only:
            from app.survey.seeds import survey_seed_report

            seeds = list(range(config.seed, config.seed + args.seeds))
            result = survey_seed_report(config, seeds, (False, True) if args.compare_camera_models else None,
                                        args.workers)
        elif args.plan_only:
            result = {"plan": plan_summary(config.plan(), config), "runs": [], "improvement_pct": None,
                      "config": config.as_dict()}
        else:
            result = run_survey(config)
    except KeyboardInterrupt:   # Ctrl-C: stop cleanly, no traceback
        print("gustguard survey: interrupted", file=sys.stderr)
        return 130
    result["advice"] = processing_advice(config.nav_sigma_m, config.mount, load_dem_evidence())
    if args.json:
        print(json.dumps(result))
    elif args.seeds is not None and not args.plan_only:
        print_seed_table(result)
    else:
        print_table(result)
        print_advice(result["advice"])
    return 0


def print_advice(advice: dict) -> None:
    print(f"processing the evidence supports ({advice['gnss']} GNSS, {advice['mount']} camera): "
          f"{advice['camera'] + ' camera parameters' if advice['supported'] else 'not measured'}")
    for line in advice["why"]:
        print(f"  {line}")


def print_seed_table(result: dict) -> None:
    from app.paired_stats import format_ci
    from app.survey.seeds import METRICS

    cfg, seeds = result["config"], result["seeds"]
    print(f"survey over seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}, paired: compensation off vs on), "
          f"pipeline {cfg['pipeline']}, nav σ {cfg['nav_sigma_m']:g} m, {cfg['mount']} camera, "
          f"readout {cfg['readout_ms']:g} ms")
    for case in result["cases"]:
        print(f"{case['gnss']} GNSS, camera parameters {case['camera']}:")
        if "comparison" not in case:
            for mode, runs in case["runs"].items():
                vals = [r["dem_vertical_rmse_m"] for r in runs]
                print(f"  compensation {mode}: absolute vertical RMSE per seed "
                      f"{', '.join('—' if v is None else f'{v:.3f}' for v in vals)} m")
            continue
        print(f"  {'metric':<26} {'median off':>10} {'median on':>10} {'improvement, 95 % CI':>26} "
              f"{'wins/losses':>11} {'pooled off → on':>17} {'verdict':>10}")
        for key, label in METRICS:
            st = case["comparison"][key]
            pooled = f"{_f(st['baseline']['pooled_rms'])} → {_f(st['treatment']['pooled_rms'])}"
            print(f"  {label:<26} {_f(st['baseline']['median'], '.3f', 10)} {_f(st['treatment']['median'], '.3f', 10)} "
                  f"{format_ci(st):>26} {str(st['wins']) + '/' + str(st['losses']):>11} {pooled:>17} "
                  f"{case['verdict'][key]:>10}")
    print("relative vertical RMSE: the check-point errors after their least-squares plane (offset and tilt) is "
          "removed; absolute: against the true heights")
    print_advice(result["advice"])
