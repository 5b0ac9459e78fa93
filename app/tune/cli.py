"""``gustguard tune``: the command line of ``app.tune.run`` (the search is described in ``app.tune.search``)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from app.tune.gains_file import write_gains_file


def _floor(text: str) -> float | None:
    if text == "default":
        return None
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected milliseconds or 'default', got {text!r}") from None
    if not 0 <= v <= 300:
        raise argparse.ArgumentTypeError(f"expected 0..300 ms, got {text!r}")
    return v


def _names(choices: tuple[str, ...] | None, what: str):
    def parse(text: str) -> tuple[str, ...]:
        parts = tuple(p.strip() for p in text.split(","))
        if not parts or any(not p for p in parts):
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of {what}, got {text!r}")
        if choices is not None:
            for p in parts:
                if p not in choices:
                    raise argparse.ArgumentTypeError(f"unknown {what[:-1]} {p!r} (choose from {', '.join(choices)})")
        return parts
    return parse


def _positive(kind, lo: float, hi: float):
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number {lo:g}..{hi:g}, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected {lo:g}..{hi:g}, got {text!r}")
        return v
    return parse


def add_tune_command(sub) -> None:
    from sim.wind import WIND_MODELS

    from app.control.observer_registry import OBSERVERS

    p = sub.add_parser("tune", help="the PID and compensated gains with the lowest RMS at a given minimum margin",
                       description="Search the PID (att_kp, rate_kd, rate_ki, pos_kp, pos_kd, pos_ki) and the "
                                   "compensated configuration (observer kind, its parameters, att_kp, rate_kd, "
                                   "pos_kp, pos_kd) within the operator's ranges for the lowest pooled RMS over a "
                                   "set of winds and seeds, keeping the airframe delay margin (and the position "
                                   "loop's margin, where computed) at or above a floor; write a gains file.")
    p.add_argument("--margin-floor-ms", type=_floor, default=None, metavar="MS|default",
                   help="least worst roll/pitch airframe delay margin, ms (default: the compensated default's own, "
                        "so the PID is tuned at equal margin)")
    p.add_argument("--position-margin-floor-ms", type=_floor, default=None, metavar="MS|default",
                   help="least position-loop margin, ms, where the margins compute it (default: the compensated "
                        "default's own)")
    p.add_argument("--winds", type=_names(WIND_MODELS, "winds"), default=("sines", "dryden"), metavar="MODEL,...",
                   help="turbulence models to tune over, in the seed's wind speed and gust (default sines,dryden)")
    p.add_argument("--seeds", type=_positive(int, 1, 64), default=4, metavar="N", help="seeds 0..N-1 (default 4)")
    p.add_argument("--duration", type=_positive(float, 6, 120), default=20.0, metavar="S",
                   help="simulated seconds per flight (default 20)")
    p.add_argument("--budget-s", type=_positive(float, 1, 36000), default=300.0, metavar="S",
                   help="wall-clock budget of the search, shared by its stages (default 300)")
    p.add_argument("--tune", type=_names(("pid", "compensated"), "configurations"), default=("pid", "compensated"),
                   metavar="pid,compensated", help="what to tune (default both)")
    p.add_argument("--observers", type=_names(tuple(OBSERVERS), "observers"), default=None, metavar="KIND,...",
                   help=f"observer kinds for the compensated configuration (default all: {', '.join(OBSERVERS)})")
    p.add_argument("--workers", type=_positive(int, 1, 256), default=None, metavar="N",
                   help="worker processes (default: the CPUs)")
    p.add_argument("--out", type=Path, default=Path("tuned_gains.json"), metavar="FILE",
                   help="the gains file to write (default tuned_gains.json)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run_tune_command)


def default_floors() -> tuple[float, float | None]:
    """(airframe delay margin ms, position-loop margin ms or None) of the default compensated configuration."""
    from app.tune.run import default_candidate
    from app.tune.search import Candidate, candidate_margins

    from app.flight_options import FlightOptions

    d = default_candidate(FlightOptions().observer)
    att = candidate_margins(d)["delay_margin_ms"]
    pos = candidate_margins(Candidate(d.observer, d.changes, True))["position_margin_ms"]
    return att, pos


def options_from_args(args):
    from app.tune.search import TuneOptions

    floor, pos_floor = args.margin_floor_ms, args.position_margin_floor_ms
    if floor is None or pos_floor is None:
        d_att, d_pos = default_floors()
        floor = d_att if floor is None else floor
        pos_floor = d_pos if pos_floor is None else pos_floor
    return TuneOptions(margin_floor_ms=floor, position_margin_floor_ms=pos_floor, winds=args.winds, seeds=args.seeds,
                       duration_s=args.duration, budget_s=args.budget_s, tune=args.tune, observers=args.observers,
                       workers=args.workers)


def _g(v, f: str = ".3f") -> str:
    return "—" if v is None else format(v, f)


def run_tune_command(args) -> int:
    from app.tune.run import tune

    if args.out.exists() and args.out.is_dir():
        raise ValueError(f"--out: {args.out} is a directory")
    options = options_from_args(args)
    log = None if args.json else (lambda line: print(line, file=sys.stderr))
    result = tune(options, log)
    write_gains_file(args.out, result["document"])
    if args.json:
        print(json.dumps({k: v for k, v in result.items()}, default=str))
        return 0
    t = result["tuned_for"]
    print(f"tuned at airframe delay margin >= {t['margin_floor_ms']:.1f} ms"
          + (f", position-loop margin >= {t['position_margin_floor_ms']:.1f} ms"
             if t["position_margin_floor_ms"] is not None else "")
          + f"; winds {','.join(t['winds'])}, seeds 0..{len(t['seeds']) - 1}, {t['duration_s']:g} s; "
            f"{result['flights']} flights in {result['wall_seconds']:.0f} s")
    print(f"{'configuration':<22} {'att RMS ° default → tuned':>26} {'nav pos RMS m default → tuned':>30} "
          f"{'delay margin ms':>15} {'pos margin ms':>13}  gains")
    for name, c in result["configs"].items():
        if not c["feasible"]:
            print(f"{name:<22} {'no configuration meets the floor':>26}")
            continue
        d, tu = c["default"], c["tuned"]
        mark = " *" if name == result["best_compensated"] else ""
        print(f"{name + mark:<22} {_g(d['attitude_rms_deg']) + ' → ' + _g(tu['attitude_rms_deg']):>26} "
              f"{_g(d['position_rms_m']) + ' → ' + _g(tu['position_rms_m']):>30} {_g(tu['delay_margin_ms'], '.1f'):>15} "
              f"{_g(tu['position_margin_ms'], '.1f'):>13}  {', '.join(f'{k} {v:g}' for k, v in c['gains'].items())}")
    print(f"wrote {args.out} (pid gains, and the compensated configuration marked *)")
    return 0
