"""Paired comparisons over seeds: the statistics behind every headline figure.

A *pair* is one seed flown twice, with the baseline and with the treatment (the same wind, the same
sensor noise; only the controller differs). For a metric where lower is better (an RMS error):

* ``improvement_pct`` of a pair: ``100 · (baseline − treatment) / baseline`` (positive: the
  treatment is better). A pair whose baseline is not positive and finite has no improvement (NaN,
  left out of the median and the interval, counted in ``undefined``).
* ``median_improvement_pct``: the median of the pairs' improvements.
* ``ci95_pct``: a 95 % interval of that median by the paired percentile bootstrap: the pairs are
  resampled with replacement (a pair stays a pair: its two values are drawn together), the median
  improvement of each resample taken, and the 2.5th and 97.5th percentiles of those medians reported
  (``scipy.stats.bootstrap``, ``method="percentile"``, ``n_resamples`` resamples, a fixed seed, so
  the same numbers give the same interval). Fewer than 2 defined pairs: no interval (None).
* ``wins`` / ``losses`` / ``ties``: pairs where the treatment is lower / higher / equal (non-finite
  values lose: a diverged run is a loss for the side that diverged; both non-finite: a tie).
* ``pooled``: the root mean square of each side's per-seed values, √(mean(x²)) — for equal-length
  runs the RMS over all samples of all seeds — and the improvement of the pooled values. Non-finite
  values are left out of the pooled RMS and counted in ``non_finite``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

CONFIDENCE = 0.95
N_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20231225


def improvement_pct(baseline: float, treatment: float) -> float:
    """``100 · (baseline − treatment) / baseline``; NaN unless both are finite and baseline > 0."""
    if not (math.isfinite(baseline) and math.isfinite(treatment)) or not baseline > 0:
        return math.nan
    return 100.0 * (baseline - treatment) / baseline


def pooled_rms(values: Sequence[float]) -> float | None:
    """√(mean(x²)) over the finite values (None when there are none)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return float(np.sqrt(np.mean(v * v))) if len(v) else None


def bootstrap_median_ci(values: Sequence[float], confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES,
                        seed: int = BOOTSTRAP_SEED) -> tuple[float, float] | None:
    """Percentile-bootstrap interval of the median of ``values`` (finite ones); None for fewer than 2."""
    from scipy.stats import bootstrap

    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) < 2:
        return None
    if np.all(v == v[0]):
        return float(v[0]), float(v[0])
    res = bootstrap((v,), np.median, confidence_level=confidence, n_resamples=n_resamples, method="percentile",
                    vectorized=True, axis=-1, rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _outcome(b: float, t: float) -> int:
    """+1 the treatment wins, −1 it loses, 0 a tie (non-finite loses)."""
    fb, ft = _finite(b), _finite(t)
    if not fb and not ft:
        return 0
    if not ft:
        return -1
    if not fb:
        return 1
    return (t < b) - (t > b)


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def _median(values: Sequence[float]) -> float | None:
    v = [x for x in values if _finite(x)]
    return float(np.median(v)) if v else None


def paired_comparison(baseline: Sequence[float], treatment: Sequence[float], seeds: Sequence[int] | None = None,
                      confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES) -> dict:
    """The paired statistics of the module docstring for one metric (lower is better).

    ``baseline[i]`` and ``treatment[i]`` are the same seed (``seeds[i]``, default 0..n−1). ValueError
    when the two lists differ in length or are empty."""
    b = [math.nan if x is None else float(x) for x in baseline]
    t = [math.nan if x is None else float(x) for x in treatment]
    if len(b) != len(t):
        raise ValueError(f"paired comparison needs as many baseline as treatment values, got {len(b)} and {len(t)}")
    if not b:
        raise ValueError("paired comparison needs at least one pair")
    seeds = list(range(len(b))) if seeds is None else [int(s) for s in seeds]
    if len(seeds) != len(b):
        raise ValueError(f"{len(seeds)} seeds for {len(b)} pairs")
    imp = [improvement_pct(x, y) for x, y in zip(b, t)]
    outcomes = [_outcome(x, y) for x, y in zip(b, t)]
    ci = bootstrap_median_ci(imp, confidence, n_resamples)
    pb, pt = pooled_rms(b), pooled_rms(t)
    return {"n": len(b), "seeds": seeds,
            "baseline": {"median": _median(b), "pooled_rms": pb, "values": b},
            "treatment": {"median": _median(t), "pooled_rms": pt, "values": t},
            "improvement_pct": imp,
            "median_improvement_pct": _median(imp),
            "ci95_pct": None if ci is None else list(ci),
            "confidence": confidence,
            "wins": outcomes.count(1), "losses": outcomes.count(-1), "ties": outcomes.count(0),
            "undefined": sum(not math.isfinite(x) for x in imp),
            "non_finite": sum(not _finite(x) for x in b + t),
            "pooled_improvement_pct": None if pb is None or pt is None else improvement_pct(pb, pt)}


def json_safe(x):
    """``x`` with every non-finite float replaced by None (JSON has no NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x


def format_ci(stats: dict, fmt: str = "+.1f") -> str:
    """``"+41.2 % [+30.1, +52.3]"`` (median improvement and its interval), "—" parts when missing."""
    med, ci = stats.get("median_improvement_pct"), stats.get("ci95_pct")
    m = "—" if med is None or not math.isfinite(med) else format(med, fmt)
    c = "—" if not ci or ci[0] is None else f"[{format(ci[0], fmt)}, {format(ci[1], fmt)}]"
    return f"{m} % {c}"
