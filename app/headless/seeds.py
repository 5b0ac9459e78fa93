"""Hover flights over several seeds, in parallel processes, and their paired statistics: the contract
behind ``gustguard fly --seeds N``.

``fly_over_seeds(runs, seeds)`` flies every run (a ``FlyConfig`` and its two compensation switches) once
per seed — the run's config with ``seed`` replaced, so all runs of a seed share the wind and the sensor
noise — on a process pool, each process flying whole seeds (``fly_hover_batch``: the runs of a seed
share their drawn inputs). ``seed_report`` then compares every run with the first (the baseline) seed by
seed (``app.paired_stats.paired_comparison``) for each metric of ``METRICS``.
"""
from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Sequence

from app.headless.fly import FlyConfig, fly_hover_batch, run_margins
from app.paired_stats import json_safe, paired_comparison
from app.limits import PAIRED_SEEDS

Run = tuple[FlyConfig, bool, bool]  # (config, attitude compensation, position compensation)
SEEDS = PAIRED_SEEDS
# (key of a fly run, label): the metrics compared seed by seed (lower is better for each)
METRICS = (("attitude_rms_deg", "attitude RMS °"), ("position_rms_m", "nav position RMS m"),
           ("true_position_rms_m", "true position RMS m"), ("position_max_m", "nav position max m"),
           ("tilt_rms_deg", "tilt RMS °"), ("body_rate_rms_deg_s", "body rate RMS °/s"))
KEPT = tuple(k for k, _ in METRICS) + ("alerts", "wall_seconds")


def _fly_seed(runs: Sequence[Run], seed: int) -> list[dict]:
    """Every run with ``seed``: the kept metrics of each (margins are computed once, elsewhere)."""
    batch = [(dataclasses.replace(c, seed=seed), comp, pos) for c, comp, pos in runs]
    return [{k: m[k] for k in KEPT} for m in fly_hover_batch(batch, workers=1, with_margins=False)]


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def fly_over_seeds(runs: Sequence[Run], seeds: Sequence[int], workers: int | None = None) -> list[list[dict]]:
    """``out[i][j]``: run i flown with seeds[j] (the kept metrics), seeds spread over ``workers`` processes."""
    runs, seeds = list(runs), [int(s) for s in seeds]
    workers = max(1, min(workers or default_workers(), len(seeds)))
    if workers == 1:
        per_seed = [_fly_seed(runs, s) for s in seeds]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            per_seed = list(pool.map(_fly_seed, [runs] * len(seeds), seeds))
    return [[per_seed[j][i] for j in range(len(seeds))] for i in range(len(runs))]


def run_label(compensation: bool, position_compensation: bool, observer: str) -> str:
    att = f"{observer} compensation" if compensation else "PID"
    return att + (" + position compensation" if position_compensation else "")


def compare(baseline: Sequence[dict], treatment: Sequence[dict], seeds: Sequence[int],
            metrics: Sequence[tuple[str, str]] = METRICS) -> dict:
    """{metric: paired_comparison} of two runs' per-seed metrics (the same seeds, in order)."""
    return {key: paired_comparison([b[key] for b in baseline], [t[key] for t in treatment], seeds)
            for key, _ in metrics}


def seed_report(config: FlyConfig, seeds: Sequence[int], workers: int | None = None) -> dict:
    """The ``fly --seeds N --json`` object: per run its per-seed metrics and margins, and every run
    compared with the first (the PID baseline when it is flown) over the seeds."""
    flags = config.run_flags()
    runs = [(config, comp, pos) for comp, pos in flags]
    flown = fly_over_seeds(runs, seeds, workers)
    out_runs = []
    for (comp, pos), per_seed in zip(flags, flown):
        fc = config.flight_controller(comp)
        out_runs.append({"compensation": comp, "position_compensation": pos,
                         "label": run_label(comp, pos, config.observer_for(comp)),
                         "margins": run_margins(config, fc.gains, comp, config.observer_for(comp)),
                         "per_seed": {k: [r[k] for r in per_seed] for k in KEPT}})
    comparisons = [{"baseline": out_runs[0]["label"], "treatment": out_runs[i]["label"],
                    "metrics": compare(flown[0], flown[i], seeds)} for i in range(1, len(flown))]
    return json_safe({"config": config.as_dict(), "seeds": list(seeds), "runs": out_runs,
                      "comparisons": comparisons})
