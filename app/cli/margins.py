"""``gustguard margins``: the attitude loop's stability margins for a gain set and controller, and
the margins each ``gustguard fly`` run reports (``app/control/margins_report.py``).

The loop is the one ``app/control/margins.py`` linearises; the plant it is computed against is the
simulator's airframe as flown (``--plant-*`` deviations included) by default, or with
``--plant-model nominal`` the controller's own model (what an operator of a real vehicle has).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from app.control.margins import AXES, LINEARISATIONS
from app.control.margins_indi import MARGIN_OBSERVERS
from app.control.margins_report import margins_report, nominal_plant_view, sim_plant_view
from app.control.nominal import NominalModel
from app.control.params import DEFAULT_OBSERVER, SPEC_BY_NAME, default_gains, outside_operator_range, study_gains
from app.cli.plant_options import add_plant_arguments, plant_from_args, plant_summary

COMPENSATION_RUNS = {"on": (True,), "off": (False,), "both": (False, True)}


def parse_gain(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of a gain in the parameter spec."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or name not in SPEC_BY_NAME:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with NAME one of {', '.join(SPEC_BY_NAME)}, "
                                         f"got {text!r}")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: not a number: {value!r}") from None


def add_margins_command(sub) -> None:
    p = sub.add_parser("margins", help="stability margins of the attitude loop (per axis) for a gain set",
                       description="Gain, phase, delay and disk margins of the linearised attitude loop with the "
                                   "motor lag and the observer in it, per axis, plus the extra airframe delay and "
                                   "the motor lag at which it goes unstable.")
    p.add_argument("--observer", default=DEFAULT_OBSERVER, choices=MARGIN_OBSERVERS,
                   help=f"disturbance observer (default {DEFAULT_OBSERVER})")
    p.add_argument("--compensation", default="both", choices=tuple(COMPENSATION_RUNS),
                   help="compensation on, off (PID baseline) or both (default both)")
    p.add_argument("--h", type=float, default=None, help="observer high gain h (same as --gain obs_h=H)")
    p.add_argument("--c", type=float, default=None, help="DHGO gain c (same as --gain obs_c=C)")
    p.add_argument("--gain", type=parse_gain, action="append", default=[], metavar="NAME=VALUE",
                   help="any parameter of the spec, e.g. --gain rate_ki=300 (repeatable)")
    p.add_argument("--plant-model", choices=("sim", "nominal"), default="sim",
                   help="compute against the simulator's airframe as flown (default) or the controller's own model")
    p.add_argument("--linearisation", choices=LINEARISATIONS, default="describing-function",
                   help="how the DHGO's sign() is linearised (default describing-function)")
    add_plant_arguments(p)
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=run_margins_command)


def _fmt(v, fmt: str, scale: float = 1.0) -> str:
    return "—" if v is None else format(v * scale, fmt)


def run_margins_command(args) -> int:
    changes = dict(args.gain)
    if args.h is not None:
        changes["obs_h"] = args.h
    if args.c is not None:
        changes["obs_c"] = args.c
    gains = study_gains(default_gains(), changes)  # ParamError (a ValueError) → one line, exit 2
    plant = plant_from_args(args)
    if args.plant_model == "nominal" and not plant.is_nominal:
        raise ValueError("--plant-model nominal takes no --plant-* options (they change the simulated airframe)")
    view = sim_plant_view(plant) if args.plant_model == "sim" else nominal_plant_view()
    runs = [{"compensation": comp, "observer": args.observer,
             "margins": margins_report(gains, args.observer, comp, view, linearisation=args.linearisation)}
            for comp in COMPENSATION_RUNS[args.compensation]]
    for reason in outside_operator_range(changes):  # a study may look past what an operator may set
        print(f"gustguard margins: note: {reason} (the operator's range; computed anyway)", file=sys.stderr)
    if args.json:
        print(json.dumps({"config": {"gains": dict(gains), "observer": args.observer, "plant_model": args.plant_model,
                                     "plant": dataclasses.asdict(plant), "linearisation": args.linearisation},
                          "runs": runs}))
        return 0
    tuning = (f"cutoff {gains['indi_fc_hz']:g} Hz, sync {gains['indi_sync_ms']:g} ms" if args.observer == "indi"
              else f"h={gains['obs_h']:g} c={gains['obs_c']:g}")
    print(f"attitude-loop margins: observer {args.observer} {tuning}, "
          f"K_p {gains['att_kp']:g} K_d {gains['rate_kd']:g} K_i {gains['rate_ki']:g}; "
          f"{'controller model' if args.plant_model == 'nominal' else plant_summary(plant)} "
          f"(motor lag {view.motor_tau_s * 1e3:g} ms, controller assumes {NominalModel().motor_tau_s * 1e3:g} ms)")
    print(f"{'compensation':>12} {'axis':>5} {'stable':>6} {'GM dB':>6} {'PM °':>6} {'ωc r/s':>7} {'DM ms':>6} "
          f"{'airframe DM ms':>14} {'lag limit ms':>12} {'disk α':>6} {'disk GM dB':>10} {'disk PM °':>9}")
    for run in runs:
        for axis in AXES:
            m = run["margins"][axis]
            print(f"{'on' if run['compensation'] else 'off (PID)':>12} {axis:>5} {'yes' if m['stable'] else 'NO':>6} "
                  f"{_fmt(m['gain_margin_db'], '.1f'):>6} {_fmt(m['phase_margin_deg'], '.1f'):>6} "
                  f"{_fmt(m['crossover_rad_s'], '.1f'):>7} {_fmt(m['loop_delay_margin_s'], '.1f', 1e3):>6} "
                  f"{_fmt(m['delay_margin_s'], '.1f', 1e3):>14} {_fmt(m['motor_lag_limit_s'], '.1f', 1e3):>12} "
                  f"{m['disk_alpha']:6.2f} {_fmt(m['disk_gain_margin_db'], '.1f'):>10} "
                  f"{m['disk_phase_margin_deg']:9.1f}")
    print(f"position loop (horizontal, the attitude loop inside it; gains pos_kp {gains['pos_kp']:g} "
          f"pos_kd {gains['pos_kd']:g} pos_ki {gains['pos_ki']:g}, {'compensation' if gains['comp_pos'] else 'PID'}):")
    print(f"{'attitude':>12} {'stable':>6} {'GM dB':>6} {'PM °':>6} {'ωc r/s':>7} {'DM ms':>6} "
          f"{'nav-delay DM ms':>15}")
    for run in runs:
        m = run["margins"]["position"]
        print(f"{'on' if run['compensation'] else 'off (PID)':>12} {'yes' if m['stable'] else 'NO':>6} "
              f"{_fmt(m['gain_margin_db'], '.1f'):>6} {_fmt(m['phase_margin_deg'], '.1f'):>6} "
              f"{_fmt(m['crossover_rad_s'], '.2f'):>7} {_fmt(m['loop_delay_margin_s'], '.0f', 1e3):>6} "
              f"{_fmt(m['delay_margin_s'], '.0f', 1e3):>15}")
    print("nav-delay DM: extra delay of the navigation solution (GNSS/EKF latency) that destabilises the position "
          "loop (— : beyond 2 s); with --gain comp_pos=1 for position compensation")
    print("DM: classic PM/ωc; airframe DM: extra sensor/ESC delay that destabilises the loop (with compensation "
          "the two differ: the observer's input model is not delayed); lag limit: the motor lag at which it goes "
          "unstable (— : beyond 300 ms)")
    return 0
