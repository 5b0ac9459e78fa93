"""The /api/state object as strict JSON: non-finite numbers (a vehicle not reporting yet) become null."""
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
