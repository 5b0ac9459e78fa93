"""``python -m app`` is ``gustguard serve`` (any further arguments go to serve)."""
import sys

from app.cli.console import main

sys.exit(main(["serve", *sys.argv[1:]]))
