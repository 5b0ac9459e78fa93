"""``python -m app`` is ``gustguard serve`` (any further arguments go to serve)."""
import sys

from app.cli import main

sys.exit(main(["serve", *sys.argv[1:]]))
