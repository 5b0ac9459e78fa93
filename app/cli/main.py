"""``gustguard`` command line: fly (headless hover), serve (dashboard), vehicle (MAVLink), survey, margins
(stability margins of a gain set), sweep (Monte Carlo hover flights)."""
from __future__ import annotations

import argparse
import json
import sys

from app.flight_options import add_flight_arguments, flight_options_from
from app.cli.margins import add_margins_command
from app.cli.plant_options import add_plant_arguments, plant_from_args, plant_summary
from app.cli.serve import add_serve_command
from app.survey.cli import add_survey_command
from app.sweep.cli import add_sweep_command
from app.vehicles.mavlink_vehicle.cli import add_vehicle_command


class OneLineParser(argparse.ArgumentParser):
    """Bad options: one line on stderr with the reason (``--help`` still shows the usage)."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _add_fly(sub) -> None:
    from app.flight_options import RATE_HZ
    from app.headless.fly import DURATION_MAX_S, FLY_DURATION, SETTLE_S, TICKS_MAX

    p = sub.add_parser("fly", help="headless hover flight(s) in wind; metrics as a table or JSON")
    p.add_argument("--duration", type=FLY_DURATION.arg_type(), default=60.0, metavar="S",
                   help=f"simulated seconds, more than {SETTLE_S:g} and at most {DURATION_MAX_S:g}, and at most "
                        f"{TICKS_MAX:.3g} ticks (duration × rate) (default 60)")
    p.add_argument("--rate", type=RATE_HZ.arg_type(), default=1000.0, metavar="HZ",
                   help=f"physics/control rate, {RATE_HZ.min:g}..{RATE_HZ.max:g} (default 1000)")
    add_flight_arguments(p)
    p.add_argument("--position-compensation", default="off", choices=("on", "off", "both"),
                   help="translational compensation (comp_pos) on, off (position PID) or both; with "
                        "--compensation both, both gives the four combinations (default off)")
    add_plant_arguments(p)
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=_run_fly)


def _run_fly(args) -> int:
    from app.headless.fly import FlyConfig, fly

    config = FlyConfig(duration_s=args.duration, rate_hz=args.rate, position_compensation=args.position_compensation,
                       plant=plant_from_args(args),
                       **flight_options_from(args))
    result = fly(config)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"hover {config.duration_s:g} s at {config.rate_hz:g} Hz, wind {config.wind_speed_m_s:g} m/s "
          f"from {config.wind_from_deg:g}°, gust {config.gust_m_s:g} m/s ({config.turbulence}), "
          f"observer {config.observer} h={config.h:g} c={config.c:g}, seed {config.seed}, {plant_summary(config.plant)}")
    header = f"{'compensation':>12} {'pos comp':>8} {'att RMS °':>10} {'pos RMS m':>10} {'pos max m':>10} " \
             f"{'true pos RMS m':>15} {'NRMSE r/p/y':>18} {'tilt °':>7} {'rate °/s':>8} {'wind err m/s, °':>16} " \
             f"{'wall s':>7} {'delay margin ms':>15}"
    print(header)
    for r in result["runs"]:
        e = r["estimate_nrmse"]
        w = r["wind_estimate_error"]
        wind = "—" if w["speed_error_rms_m_s"] is None else f"{w['speed_error_rms_m_s']:.2f}, {w['bearing_error_rms_deg']:.1f}"
        print(f"{'on' if r['compensation'] else 'off (PID)':>12} {'on' if r['position_compensation'] else 'off':>8} "
              f"{r['attitude_rms_deg']:10.2f} {r['position_rms_m']:10.2f} "
              f"{r['position_max_m']:10.2f} {r['true_position_rms_m']:15.2f} "
              f"{e['roll']:6.3f}/{e['pitch']:.3f}/{e['yaw']:.3f} {r['tilt_rms_deg']:7.2f} {r['body_rate_rms_deg_s']:8.2f} "
              f"{wind:>16} {r['wall_seconds']:7.2f} {_margin_cell(r['margins']):>15}")
        for alert in r["alerts"]:
            print(f"  alert: {alert}")
    return 0


def _margin_cell(margins: dict | None) -> str:
    """The worst roll/pitch airframe delay margin of a run, or UNSTABLE (``gustguard margins`` has the rest)."""
    if not margins:
        return "—"
    w = margins["worst_roll_pitch"]
    return f"{1e3 * w['delay_margin_s']:.1f}" if w["stable"] else "UNSTABLE"


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="gustguard", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    _add_fly(sub)
    add_serve_command(sub)
    add_survey_command(sub)
    add_vehicle_command(sub)
    add_margins_command(sub)
    add_sweep_command(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:  # invalid options: one line on stderr, non-zero exit
        print(f"gustguard {args.command}: {exc}", file=sys.stderr)
        return 2
    except ConnectionError as exc:  # a port or link that cannot be opened: one line, non-zero exit
        print(f"gustguard {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C before or outside a command's own handling: no traceback
        print(f"gustguard {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
