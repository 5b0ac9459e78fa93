"""Limits of the simulator wind an operator may set, declared once for the API, the 3D panel and
the command lines (``serve``, ``fly``, ``survey``, ``vehicle``: ``--wind-speed``, ``--gust``,
``--wind-from``). The API takes m/s; its refusals quote km/h too (the page's form is in km/h)."""
from __future__ import annotations

from sim.wind import WIND_MODELS

from app.limits import Limit

WIND_SPEED_MAX_M_S = 25.0  # 90 km/h: far beyond what a 450-size survey quad should fly in
GUST_MAX_M_S = 20.0
FROM_DEG_MIN = 0.0
FROM_DEG_MAX = 360.0
MODELS: tuple[str, ...] = WIND_MODELS
KMH_PER_M_S = 3.6

WIND_SPEED = Limit("speed_m_s", "m/s", 0.0, WIND_SPEED_MAX_M_S, also=("km/h", KMH_PER_M_S),
                   description="mean wind speed, m/s")
GUST = Limit("gust_m_s", "m/s", 0.0, GUST_MAX_M_S, also=("km/h", KMH_PER_M_S),
             description="gust amplitude, m/s (ignored by dryden and constant)")
FROM_DEG = Limit("from_deg", "deg", FROM_DEG_MIN, FROM_DEG_MAX,
                 description="bearing the wind comes FROM, degrees (0 = north, 90 = east)")
