"""``gustguard sweep``: the command line of the Monte Carlo sweep (app/sweep/)."""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Callable

from sim.wind import WIND_MODELS

from app import wind_spec
from app.control.params import SPEC_BY_NAME, STUDY_RANGE_FACTOR, default_gains, study_gains
from app.flight_options import RATE_HZ
from app.headless.fly import FLY_DURATION, SETTLE_S
from app.limits import Limit, _parse_number
from app.cli.plant_options import add_plant_arguments, plant_from_args
from app.tune.gain_options import add_gain_arguments, gain_set_from_args


def list_of(item: Callable[[str], object], name: str) -> Callable[[str], tuple]:
    """An argparse ``type=`` for a comma-separated list, each item checked by ``item``."""
    def parse(text: str) -> tuple:
        parts = [p.strip() for p in text.split(",")]
        if not parts or any(not p for p in parts):
            raise argparse.ArgumentTypeError(f"expected a comma-separated list, got {text!r}")
        values = tuple(item(p) for p in parts)
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"repeated value in {text!r}")
        return values
    parse.__name__ = name
    return parse


def _limit_item(limit: Limit) -> Callable[[str], float]:
    return limit.arg_type()


def _study_item(param: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        value = _parse_number(text)
        try:
            study_gains(default_gains(), {param: value})
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value
    return parse


def _choice_item(choices: tuple[str, ...], what: str) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"unknown {what} {text!r} (choose from {', '.join(choices)})")
        return text
    return parse


def _workers(text: str) -> int:
    value = _parse_number(text)
    if value != int(value) or not 1 <= value <= 256:
        raise argparse.ArgumentTypeError(f"expected a whole number of workers 1..256, got {text!r}")
    return int(value)


def add_sweep_command(sub) -> None:
    from app.control.observer_registry import OBSERVERS
    from app.sweep.grid import SEEDS, SweepOptions

    p = sub.add_parser("sweep", help="Monte Carlo hover flights over wind, gust, turbulence, seeds, h, c, "
                                     "compensation and PID gains; JSON and pictures",
                       description="Fly every combination of the lists given, once per seed (0..N-1, the same "
                                   "seeds for every case), on a local process pool or Ray; per case the median "
                                   "and p90 of attitude and position RMS over the seeds and how many diverged.")
    d = default_gains()
    p.add_argument("--wind-speed", type=list_of(_limit_item(wind_spec.WIND_SPEED), "wind_speed"),
                   default=(0.0, 2.0, 4.0, 6.0, 8.0, 10.0), metavar="M_S,...",
                   help=f"mean wind speeds, m/s, 0..{wind_spec.WIND_SPEED_MAX_M_S:g} (default 0,2,4,6,8,10)")
    p.add_argument("--gust", type=list_of(_limit_item(wind_spec.GUST), "gust"), default=(5.6,), metavar="M_S,...",
                   help=f"gust amplitudes, m/s, 0..{wind_spec.GUST_MAX_M_S:g} (default 5.6)")
    p.add_argument("--wind-from", type=wind_spec.FROM_DEG.arg_type(), default=0.0, metavar="DEG",
                   help="bearing the wind comes from, degrees (default 0)")
    p.add_argument("--turbulence", type=list_of(_choice_item(WIND_MODELS, "turbulence model"), "turbulence"),
                   default=("sines", "dryden"), metavar="MODEL,...",
                   help=f"wind models, of {', '.join(WIND_MODELS)} (default sines,dryden)")
    p.add_argument("--seeds", type=SEEDS.arg_type(), default=16, metavar="N",
                   help=f"seeds per case, {SEEDS.min:g}..{SEEDS.max:g} (default 16)")
    h, c = SPEC_BY_NAME["obs_h"], SPEC_BY_NAME["obs_c"]
    p.add_argument("--h", type=list_of(_study_item("obs_h"), "h"), default=(10.0, 20.0, 30.0, 45.0, 60.0),
                   metavar="H,...", help=f"observer gains h, 1/s (operator range {h.min:g}..{h.max:g}; a sweep may "
                                         f"go to {STUDY_RANGE_FACTOR:g}× that) (default 10,20,30,45,60)")
    p.add_argument("--c", type=list_of(_study_item("obs_c"), "c"), default=(0.5, 1.0, 1.5), metavar="C,...",
                   help=f"DHGO gains c (operator range {c.min:g}..{c.max:g}; a sweep may go to "
                        f"{STUDY_RANGE_FACTOR:g}× that) (default 0.5,1,1.5)")
    p.add_argument("--compensation", type=list_of(_choice_item(("off", "on"), "compensation mode"), "compensation"),
                   default=("off", "on"), metavar="off,on",
                   help="off (PID baseline) and/or on (DHGO compensation) (default off,on)")
    p.add_argument("--observer", default=None, choices=tuple(OBSERVERS),
                   help="disturbance observer of the compensated cases (default: a --gains file's, else "
                        f"{SweepOptions.observer})")
    for name, flag in (("att_kp", "--att-kp"), ("rate_kd", "--rate-kd"), ("rate_ki", "--rate-ki")):
        spec = SPEC_BY_NAME[name]
        p.add_argument(flag, type=list_of(_study_item(name), name), default=(), metavar="X,...",
                       help=f"{spec.description}, {spec.unit}: values to sweep (default {d[name]:g} only; operator "
                            f"range {spec.min:g}..{spec.max:g}, a sweep may go to {STUDY_RANGE_FACTOR:g}× that)"
                            + ("; PID cases only" if name == "rate_ki" else ""))
    p.add_argument("--duration", type=FLY_DURATION.arg_type(), default=30.0, metavar="S",
                   help=f"simulated seconds per run, more than the {SETTLE_S:g} s settling time (default 30)")
    p.add_argument("--rate", type=RATE_HZ.arg_type(), default=1000.0, metavar="HZ",
                   help=f"physics/control rate, {RATE_HZ.min:g}..{RATE_HZ.max:g} (default 1000)")
    add_plant_arguments(p)
    add_gain_arguments(p)
    p.add_argument("--workers", type=_workers, default=None, metavar="N",
                   help="local worker processes (default: all cores)")
    p.add_argument("--ray", default=None, metavar="auto|ADDRESS|local",
                   help="run the chunks as Ray tasks: auto (the running cluster), host:port, or local (a Ray "
                        "started for this sweep); needs the ray extra")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write sweep.json and the pictures (envelope, stability map, PID robustness) here")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    p.add_argument("--progress", action="store_true", help="progress bar on stderr even when it is not a terminal")
    p.set_defaults(func=run_sweep_command)


class ProgressBar:
    """A one-line bar on stderr, redrawn in place."""

    def __init__(self, stream=None, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.width = width

    def __call__(self, done: int, total: int) -> None:
        n = int(self.width * done / max(1, total))
        self.stream.write(f"\rsweep [{'#' * n}{'.' * (self.width - n)}] {done}/{total} runs")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def sweep_options_from(args: argparse.Namespace):
    from app.sweep.grid import SweepOptions

    gains = gain_set_from_args(args)
    observer = args.observer or gains.observer or SweepOptions.__dataclass_fields__["observer"].default
    return SweepOptions(gains=gains, wind_speeds_m_s=args.wind_speed, gusts_m_s=args.gust, turbulences=args.turbulence,
                        seeds=args.seeds, hs=args.h, cs=args.c, compensations=args.compensation,
                        duration_s=args.duration, rate_hz=args.rate, observer=observer,
                        wind_from_deg=args.wind_from, att_kps=args.att_kp, rate_kds=args.rate_kd,
                        rate_kis=args.rate_ki, plant=plant_from_args(args))


def sweep_result(options, workers: int | None, ray: str | None, progress=None) -> dict:
    """Fly the sweep and build the ``--json`` object."""
    from app.sweep import aggregate
    from app.sweep.robustness import add_robustness
    from app.sweep.runner import default_workers, run_sweep

    plan, results, wall_s = run_sweep(options, workers=workers, ray_address=ray, progress=progress)
    cases = aggregate.aggregate(plan.cases, results, plan.seeds)
    add_robustness(cases, options)
    config = asdict(options)
    config.update(workers=None if ray else (workers or default_workers()), ray=ray, seed_values=list(range(options.seeds)),
                  diverged_when={"fault_alert": True, "attitude_rms_deg_above": aggregate.ATTITUDE_RMS_DIVERGED_DEG,
                                 "position_rms_m_above": aggregate.POSITION_RMS_DIVERGED_M})
    return {"config": config, "vehicle_steps": plan.vehicle_steps, "wall_seconds": wall_s, "cases": cases}


def write_out(result: dict, out_dir: Path, options) -> list[str]:
    from app.sweep.pictures import write_pictures

    out_dir.mkdir(parents=True, exist_ok=True)
    written = write_pictures(result["cases"], out_dir, options.plant, options.rate_hz, options.observer)
    from app.sweep.names import SWEEP_JSON

    tmp = out_dir / (SWEEP_JSON + ".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(out_dir / SWEEP_JSON)  # last: a reader never sees a sweep.json without its pictures
    return [SWEEP_JSON, *written]


def redraw(out_dir: Path, options) -> list[str]:
    """Recompute the robustness entries and the pictures of an existing ``out_dir/sweep.json``
    (after a change to the pictures, without flying again)."""
    from app.sweep.names import SWEEP_JSON
    from app.sweep.robustness import add_robustness

    result = json.loads((out_dir / SWEEP_JSON).read_text())
    add_robustness(result["cases"], options)
    return write_out(result, out_dir, options)


def _fmt(x, f: str) -> str:
    return "—" if x is None else format(x, f)


def run_sweep_command(args) -> int:
    options = sweep_options_from(args)
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out: {args.out} exists and is not a directory")
    progress = ProgressBar() if (args.progress or sys.stderr.isatty()) else None
    result = sweep_result(options, args.workers, args.ray, progress)
    written = write_out(result, args.out, options) if args.out is not None else []
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"sweep: {len(result['cases'])} cases × {options.seeds} seeds, {result['vehicle_steps']:,} vehicle-steps "
          f"in {result['wall_seconds']:.1f} s ({result['vehicle_steps'] / max(result['wall_seconds'], 1e-9):,.0f}/s)")
    print(f"{'wind':>5} {'gust':>5} {'turb':>7} {'comp':>4} {'h':>5} {'c':>5} {'kp/kd/ki':>14} "
          f"{'att RMS° med/p90':>17} {'pos RMS m med/p90':>18} {'div':>4} {'overshoot %':>11} {'delay mgn ms':>12}")
    for c in result["cases"]:
        g, r = c["gains"], c.get("robustness") or {}
        gains = f"{g['att_kp']:g}/{g['rate_kd']:g}/{g['rate_ki']:g}"
        att = f"{_fmt(c['attitude_rms_deg']['median'], '.2f')}/{_fmt(c['attitude_rms_deg']['p90'], '.2f')}"
        pos = f"{_fmt(c['position_rms_m']['median'], '.2f')}/{_fmt(c['position_rms_m']['p90'], '.2f')}"
        print(f"{c['wind_speed_m_s']:5g} {c['gust_m_s']:5g} {c['turbulence']:>7} {c['compensation']:>4} "
              f"{_fmt(c['h'], 'g'):>5} {_fmt(c['c'], 'g'):>5} {gains:>14} {att:>17} {pos:>18} {c['diverged']:>4} "
              f"{_fmt(r.get('step_overshoot_pct'), '.1f'):>11} {_fmt(r.get('delay_margin_ms'), '.1f'):>12}")
    if written:
        print(f"wrote {', '.join(written)} to {args.out}")
    return 0
