"""The /api/state object as strict JSON: non-finite numbers (a vehicle not reporting yet) become null.

Besides the flight (Snapshot.to_api), the object says how the source is doing, for the page's
status bar and starting banner (the same in every WS /api/stream frame):

* ``status``: ``"starting"`` until the flight loop runs (the built-in simulator warming its compiled
  flight code up: on a first start it compiles it, tens of seconds; every action is refused with
  the reason meanwhile), then ``"ok"``; ``starting_reason``: what it is doing, for the operator
  (null once it runs). GET /api/health says the same, and before the API itself is loaded the
  HTTP port already answers health with ``status: "starting"`` (app/cli/early_health.py);
* ``speedup``: simulated seconds per real second asked for (1 to 10, PUT /api/sim/speedup, the
  built-in simulator only); ``achieved_speedup``: what the loop delivers over the last ~2 s;
* ``sim_time_s``: this flight's simulated time (= ``t``); ``real_time_s``: the real time it has
  flown (not paused), both restarting at a reset.
"""
from __future__ import annotations

import json
import math

from app.live.snapshot import Snapshot


def _finite(value):
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def state_dict(snap: Snapshot) -> dict:
    return _finite(snap.to_api())


def state_text(snap: Snapshot) -> str:
    return json.dumps(state_dict(snap), separators=(",", ":"), allow_nan=False)
