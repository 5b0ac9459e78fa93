"""``gustguard`` command line: fly (headless hover), serve (dashboard), vehicle (MAVLink), survey, margins
(stability margins of a gain set), sweep (Monte Carlo hover flights), tune (gains at a minimum margin)."""
from __future__ import annotations

import argparse
import sys

from app.cli.margins import add_margins_command
from app.cli.serve import add_serve_command
from app.headless.cli import add_fly_command
from app.survey.cli import add_survey_command
from app.sweep.cli import add_sweep_command
from app.tune.cli import add_tune_command
from app.vehicles.mavlink_vehicle.cli import add_vehicle_command


class OneLineParser(argparse.ArgumentParser):
    """Bad options: one line on stderr with the reason (``--help`` still shows the usage)."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="gustguard", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    add_fly_command(sub)
    add_serve_command(sub)
    add_survey_command(sub)
    add_vehicle_command(sub)
    add_margins_command(sub)
    add_sweep_command(sub)
    add_tune_command(sub)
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
