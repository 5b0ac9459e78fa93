"""``python -m app.vehicles.mavlink_vehicle [options]`` is ``gustguard vehicle [options]``.

This lives here rather than in ``cli``: ``app.cli.main`` imports ``cli`` for the subcommand, so ``cli``
importing ``app.cli.main`` back would be an import cycle.
"""
import sys

from app.cli.main import main

sys.exit(main(["vehicle", *sys.argv[1:]]))
