"""Per case: median and 90th percentile of the attitude and position RMS over the seeds, and how
many seeds diverged.

**Diverged** (one run): the flight controller raised a fault alert — its observer diverged
(|δ̂| at the estimate limit or non-finite: the firmware resets the estimator and falls back to
the PID baseline), or a measurement was implausible (attitude, rate or position beyond the
firmware's limits, or non-finite) — or the run's attitude RMS exceeds
``ATTITUDE_RMS_DIVERGED_DEG`` or its position RMS ``POSITION_RMS_DIVERGED_M``, or either is not
finite. The bounds are far beyond any flight that holds its hover (the default PID in 10 m/s
sines: ~2° and ~0.5 m), so a run past them has lost the vehicle even without an alert.

The median and p90 are over all of a case's seeds (diverged runs included: they are what the
envelope's band should show); numpy's linear percentile.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from app.sweep.grid import Case

ATTITUDE_RMS_DIVERGED_DEG = 20.0
POSITION_RMS_DIVERGED_M = 10.0


def diverged(run: dict) -> bool:
    a, p = run["attitude_rms_deg"], run["position_rms_m"]
    if run["alerts"]:
        return True
    if not (math.isfinite(a) and math.isfinite(p)):
        return True
    return a > ATTITUDE_RMS_DIVERGED_DEG or p > POSITION_RMS_DIVERGED_M


def spread(values: Sequence[float]) -> dict:
    """{"median", "p90"} of the finite values (None when there are none)."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) == 0:
        return {"median": None, "p90": None}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90.0))}


def case_result(case: Case, runs: Sequence[dict]) -> dict:
    """The ``cases[]`` entry of ``sweep --json`` for one case and its seeds' runs."""
    return {"wind_speed_m_s": case.wind_speed_m_s, "gust_m_s": case.gust_m_s, "turbulence": case.turbulence,
            "h": case.h, "c": case.c, "compensation": case.compensation, "gains": dict(case.gains),
            "seeds": len(runs),
            "attitude_rms_deg": spread([r["attitude_rms_deg"] for r in runs]),
            "position_rms_m": spread([r["position_rms_m"] for r in runs]),
            "diverged": sum(diverged(r) for r in runs),
            "alerts": sorted({a for r in runs for a in r["alerts"]})[:5]}


def aggregate(cases: Sequence[Case], results: Sequence[dict], seeds: int) -> list[dict]:
    """Results in the grid's case-major order (``seeds`` per case) → one entry per case."""
    if len(results) != len(cases) * seeds:
        raise ValueError(f"{len(results)} results for {len(cases)} cases × {seeds} seeds")
    return [case_result(case, results[i * seeds:(i + 1) * seeds]) for i, case in enumerate(cases)]
