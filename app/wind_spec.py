"""Limits of the simulator wind an operator may set, declared once for the API and the 3D panel."""
from __future__ import annotations

from sim.wind import WIND_MODELS

WIND_SPEED_MAX_M_S = 25.0  # 90 km/h: far beyond what a 450-size survey quad should fly in
GUST_MAX_M_S = 20.0
FROM_DEG_MIN = 0.0
FROM_DEG_MAX = 360.0
MODELS: tuple[str, ...] = WIND_MODELS
