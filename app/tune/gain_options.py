"""``--gain NAME=VALUE`` (repeatable) and ``--gains FILE`` for ``fly``, ``sweep`` and ``survey``.

``--gains FILE`` reads a gains file (``app.tune.gains_file``: the format ``gustguard tune`` writes);
``--gain`` sets one parameter for every run, over the file's values. Both check every value against
the operator's range of ``app/control/params.py``. An unknown name is refused while the options are
parsed (argparse: one line, exit 2); a value out of range or an unreadable or malformed file is a
ValueError of one line (the command line's exit 2).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from app.control.params import SPEC_BY_NAME
from app.tune.gains_file import PER_RUN_SWITCHES, GainSet, check_changes, read_gains_file


def parse_gain_option(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of a gain of the spec (argparse ``type=``)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    settable = [n for n in SPEC_BY_NAME if n not in PER_RUN_SWITCHES]
    if not sep or name not in settable:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with NAME one of {', '.join(settable)}, got {text!r}")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: not a number: {value!r}") from None


def add_gain_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gain", type=parse_gain_option, action="append", default=[], metavar="NAME=VALUE",
                   help="set a parameter of the spec for every run, e.g. --gain rate_ki=150 (repeatable; "
                        "the operator's range; over --gains and --h/--c)")
    p.add_argument("--gains", type=Path, default=None, metavar="FILE",
                   help="a gains file (the JSON gustguard tune writes): its pid gains for the baseline runs, its "
                        "compensated gains and observer for the compensated runs")


def gain_set_from_args(args: argparse.Namespace) -> GainSet:
    """The GainSet of ``--gains`` and ``--gain`` (ValueError of one line for a bad file or value)."""
    gains = GainSet()
    if getattr(args, "gains", None) is not None:
        gains, _meta = read_gains_file(args.gains)
    if getattr(args, "gain", None):
        gains = gains.with_every_run(check_changes(dict(args.gain), "--gain"))
    return gains
