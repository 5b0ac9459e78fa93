"""``python -m app.vehicles.mavlink_vehicle [options]`` is ``gustguard vehicle [options]``."""
import sys

from app.vehicles.mavlink_vehicle.cli import main

sys.exit(main())
