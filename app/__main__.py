"""``python -m app`` is ``gustguard serve`` (any further arguments go to serve)."""
import sys

from app.console import main

sys.exit(main(["serve", *sys.argv[1:]]))
