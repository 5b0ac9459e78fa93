"""``gustguard fly``: the command line of the headless hover flights (``app.headless.fly``).

One seed (``--seed S``) prints each run's metrics; ``--seeds N`` flies seeds S..S+N−1 in parallel
processes and prints, per metric, each run's median, the paired improvement over the first run (the PID
baseline) with its bootstrap 95 % interval, wins/losses and the pooled RMS (``app.headless.seeds``).
``--gain NAME=VALUE`` and ``--gains FILE`` change the gains (``app.tune.gain_options``).
"""
from __future__ import annotations

import json

from app.cli.plant_options import add_plant_arguments, plant_from_args, plant_summary
from app.flight_options import FlightOptions, add_flight_arguments, flight_options_from
from app.paired_stats import format_ci
from app.tune.gain_options import add_gain_arguments


def add_fly_command(sub) -> None:
    from app.flight_options import RATE_HZ
    from app.headless.fly import DURATION_MAX_S, FLY_DURATION, SETTLE_S, TICKS_MAX
    from app.headless.seeds import SEEDS

    p = sub.add_parser("fly", help="headless hover flight(s) in wind; metrics as a table or JSON")
    p.add_argument("--duration", type=FLY_DURATION.arg_type(), default=60.0, metavar="S",
                   help=f"simulated seconds, more than {SETTLE_S:g} and at most {DURATION_MAX_S:g}, and at most "
                        f"{TICKS_MAX:.3g} ticks (duration × rate) (default 60)")
    p.add_argument("--rate", type=RATE_HZ.arg_type(), default=1000.0, metavar="HZ",
                   help=f"physics/control rate, {RATE_HZ.min:g}..{RATE_HZ.max:g} (default 1000)")
    add_flight_arguments(p)
    p.set_defaults(observer=None)  # unset: a --gains file's compensated observer, else the default
    p.add_argument("--position-compensation", default="off", choices=("on", "off", "both"),
                   help="translational compensation (comp_pos) on, off (position PID) or both; with "
                        "--compensation both, both gives the four combinations (default off)")
    add_plant_arguments(p)
    add_gain_arguments(p)
    p.add_argument("--seeds", type=SEEDS.arg_type(), default=None, metavar="N",
                   help=f"fly seeds S..S+N-1 (S = --seed) in parallel processes and report per metric the median, "
                        f"the paired bootstrap 95 %% CI of the improvement over the first run, wins/losses and the "
                        f"pooled RMS; {SEEDS.min:g}..{SEEDS.max:g}")
    p.add_argument("--workers", type=SEEDS.arg_type(), default=None, metavar="N",
                   help="processes for --seeds (default: the CPUs)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run_fly_command)


def config_from_args(args):
    from app.headless.fly import FlyConfig

    options = flight_options_from(args)
    options["observer"] = args.observer or FlightOptions.__dataclass_fields__["observer"].default
    return FlyConfig(duration_s=args.duration, rate_hz=args.rate, position_compensation=args.position_compensation,
                     plant=plant_from_args(args), **options)


def _banner(config) -> str:
    g = config.gains
    extra = "" if g.empty else (f", gains {'file + ' if (g.pid or g.compensated or g.observer) else ''}"
                                f"{len(g.every_run)} --gain")
    return (f"hover {config.duration_s:g} s at {config.rate_hz:g} Hz, wind {config.wind_speed_m_s:g} m/s "
            f"from {config.wind_from_deg:g}°, gust {config.gust_m_s:g} m/s ({config.turbulence}), "
            f"observer {config.observer_for(True)} h={config.h:g} c={config.c:g}, seed {config.seed}, "
            f"{plant_summary(config.plant)}{extra}")


def run_fly_command(args) -> int:
    from app.headless.fly import fly

    config = config_from_args(args)
    if args.seeds is not None:
        return _run_seeds(args, config)
    result = fly(config)
    if args.json:
        print(json.dumps(result))
        return 0
    print(_banner(config))
    header = f"{'compensation':>12} {'pos comp':>8} {'att RMS °':>10} {'pos RMS m':>10} {'true pos RMS m':>15} " \
             f"{'pos max m':>10} {'NRMSE r/p/y':>18} {'tilt °':>7} {'rate °/s':>8} {'wind err m/s, °':>16} " \
             f"{'wall s':>7} {'delay margin ms':>15}"
    print(header)
    for r in result["runs"]:
        e = r["estimate_nrmse"]
        w = r["wind_estimate_error"]
        wind = "—" if w["speed_error_rms_m_s"] is None else f"{w['speed_error_rms_m_s']:.2f}, {w['bearing_error_rms_deg']:.1f}"
        print(f"{'on' if r['compensation'] else 'off (PID)':>12} {'on' if r['position_compensation'] else 'off':>8} "
              f"{r['attitude_rms_deg']:10.2f} {r['position_rms_m']:10.2f} {r['true_position_rms_m']:15.2f} "
              f"{r['position_max_m']:10.2f} "
              f"{e['roll']:6.3f}/{e['pitch']:.3f}/{e['yaw']:.3f} {r['tilt_rms_deg']:7.2f} {r['body_rate_rms_deg_s']:8.2f} "
              f"{wind:>16} {r['wall_seconds']:7.2f} {margin_cell(r['margins']):>15}")
        for alert in r["alerts"]:
            print(f"  alert: {alert}")
    return 0


def margin_cell(margins: dict | None) -> str:
    """The worst roll/pitch airframe delay margin of a run, or UNSTABLE (``gustguard margins`` has the rest)."""
    if not margins:
        return "—"
    w = margins["worst_roll_pitch"]
    return f"{1e3 * w['delay_margin_s']:.1f}" if w["stable"] else "UNSTABLE"


def _fmt(v, f: str = ".3f") -> str:
    return "—" if v is None else format(v, f)


def _run_seeds(args, config) -> int:
    from app.headless.seeds import METRICS, seed_report

    seeds = list(range(config.seed, config.seed + args.seeds))
    report = seed_report(config, seeds, args.workers)
    if args.json:
        print(json.dumps(report))
        return 0
    print(_banner(config).replace(f"seed {config.seed}", f"seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}, paired)"))
    for r in report["runs"]:
        print(f"  {r['label']}: airframe delay margin {margin_cell(r['margins'])} ms")
    for comp in report["comparisons"]:
        print(f"{comp['treatment']} vs {comp['baseline']} (same seed):")
        print(f"  {'metric':<22} {'median base':>11} {'median comp':>11} {'improvement, 95 % CI':>26} "
              f"{'wins/losses':>11} {'pooled RMS base → comp':>23}")
        for key, label in METRICS:
            s = comp["metrics"][key]
            pooled = f"{_fmt(s['baseline']['pooled_rms'])} → {_fmt(s['treatment']['pooled_rms'])}"
            print(f"  {label:<22} {_fmt(s['baseline']['median']):>11} {_fmt(s['treatment']['median']):>11} "
                  f"{format_ci(s):>26} {str(s['wins']) + '/' + str(s['losses']):>11} {pooled:>23}")
    return 0
