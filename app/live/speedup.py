"""The built-in simulator's pace, like a SITL's speed-up: simulated seconds per real second.

One limit for ``gustguard serve --speedup N`` and ``PUT /api/sim/speedup`` (the page's 1× 2× 5×
10×). At N× the loop runs its ticks N times as often in real time; the control rate in simulated
time stays the same, so the flight is the same flight, only watched faster.
"""
from __future__ import annotations

from app.limits import Limit

SPEEDUP = Limit("speedup", "x", 1.0, 10.0, description="simulated seconds per real second (the built-in simulator only)")
