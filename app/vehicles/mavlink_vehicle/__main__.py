"""``python -m app.vehicles.mavlink_vehicle [options]`` is ``gustguard vehicle [options]``.

This lives here rather than in ``cli``: ``app.cli`` imports ``cli`` for the subcommand, so ``cli``
importing ``app.cli`` back would be an import cycle.
"""
import sys

from app.cli import main

sys.exit(main(["vehicle", *sys.argv[1:]]))
