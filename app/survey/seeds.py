"""Surveys over several seeds, in parallel processes, and their paired statistics: the contract behind
``gustguard survey --seeds N``.

Every seed S..S+N−1 is flown with compensation off and on (the same terrain, wind, noise and check
points for both: ``fly.fly_survey``), each flight in its own spawned worker process. A flight can be
assessed with more than one camera model (``camera_variants``: focal + k1 self-calibrated and/or fixed):
the photos are the same, only the bundle adjustment differs, so the flight is flown once.

For each camera variant the two runs of a seed are a pair, compared per metric of ``METRICS`` with
``app.paired_stats.paired_comparison``: the ABSOLUTE vertical RMSE (``dem_vertical_rmse_m``, the DEM
against the true heights at the check points) and the RELATIVE one
(``dem_vertical_plane_removed_rmse_m``: the same errors after their least-squares plane, offset and
tilt, is removed — ``dem.plane_removed_rmse``), and the horizontal RMSE. ``verdict`` reads an interval:
the effect is shown when the 95 % interval of the median paired improvement excludes zero.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Mapping, Sequence

from app.paired_stats import json_safe, paired_comparison

from .config import SurveyConfig
from .fly import fly_survey
from .pool import pool_map

# (run key, label): compared seed by seed, lower is better
METRICS = (("dem_vertical_rmse_m", "absolute vertical RMSE m"),
           ("dem_vertical_plane_removed_rmse_m", "relative vertical RMSE m"),
           ("dem_horizontal_rmse_m", "horizontal RMSE m"))
KEPT = tuple(k for k, _ in METRICS) + ("dem_relative_vertical_rmse_m", "dem_vertical_bias_m", "focal_error_pct",
                                       "camera_rate_rms_deg_s", "photos", "lost_control", "alerts", "wall_seconds",
                                       "flight_wall_seconds", "sfm_seconds")
CAMERA_LABELS = {False: "self-calibrated", True: "fixed"}


def gnss_label(nav_sigma_m: float) -> str:
    """"rtk" for a navigation σ of 10 cm or less (RTK/PPK), else "standard"."""
    return "rtk" if nav_sigma_m <= 0.1 else "standard"


def _fly_job(args) -> list[dict]:
    """One seed and compensation: flown once, assessed per camera variant (kept fields of each)."""
    config, compensation, variants = args
    first = dataclasses.replace(config, fixed_camera_params=variants[0], parallel=False)
    run = fly_survey(first, compensation)
    out = [run.fields]
    for fixed in variants[1:]:
        again = fly_survey(dataclasses.replace(first, fixed_camera_params=fixed), compensation, mission=run.mission)
        out.append(again.fields)
    return [{k: f.get(k) for k in KEPT} for f in out]


def survey_over_seeds(config: SurveyConfig, seeds: Sequence[int], camera_variants: Sequence[bool] | None = None,
                      workers: int | None = None, done: Mapping[tuple[int, bool], list[dict]] | None = None,
                      on_result: Callable[[tuple[int, bool], list[dict]], None] | None = None) -> dict:
    """{(fixed_camera_params, compensation): [kept fields per seed]} for every seed and run of ``config``.

    ``done``: results already flown, {(seed, compensation): one kept-fields dict per camera variant}, not flown
    again; ``on_result(key, result)`` is called as each flight finishes (to keep them, e.g. across an
    interruption)."""
    import os

    variants = tuple(camera_variants) if camera_variants else (config.fixed_camera_params,)
    modes = config.runs()
    keys = [(int(s), comp) for s in seeds for comp in modes]
    got: dict = {k: v for k, v in (done or {}).items() if k in keys and len(v) == len(variants)}
    jobs = [(dataclasses.replace(config, seed=k[0]), k[1], variants) for k in keys if k not in got]
    workers = max(1, min(workers or os.cpu_count() or 1, max(1, len(jobs))))

    def take(job, result) -> None:
        key = (job[0].seed, job[1])
        got[key] = result
        if on_result is not None:
            on_result(key, result)

    results = None
    if workers > 1 and jobs:
        results = pool_map(workers, config.pipeline == "sfm", _fly_job, jobs,
                           on_each=lambda i, result: take(jobs[i], result))
    if results is None:
        for job in jobs:
            take(job, _fly_job(job))
    out: dict = {}
    for key in keys:
        for fixed, fields in zip(variants, got[key]):
            out.setdefault((fixed, key[1]), []).append(fields)
    return out


MIN_PAIRS_FOR_VERDICT = 6  # below this a percentile bootstrap's interval is too coarse to read


def verdict(stats: dict) -> str:
    """"better" / "worse" when the 95 % interval of the median improvement excludes zero, else "not shown";
    "too few seeds" with fewer than MIN_PAIRS_FOR_VERDICT defined pairs."""
    ci = stats.get("ci95_pct")
    if stats.get("n", 0) - stats.get("undefined", 0) < MIN_PAIRS_FOR_VERDICT:
        return "too few seeds"
    if not ci or ci[0] is None:
        return "not shown"
    if ci[0] > 0:
        return "better"
    if ci[1] < 0:
        return "worse"
    return "not shown"


def survey_seed_report(config: SurveyConfig, seeds: Sequence[int], camera_variants: Sequence[bool] | None = None,
                       workers: int | None = None, done: Mapping | None = None,
                       on_result: Callable | None = None) -> dict:
    """The ``survey --seeds N --json`` object: per camera variant the per-seed runs and, when both runs
    were flown, the paired comparison (compensation on vs off) of every metric and its verdict
    (``done``/``on_result``: as ``survey_over_seeds``)."""
    seeds = [int(s) for s in seeds]
    flown = survey_over_seeds(config, seeds, camera_variants, workers, done, on_result)
    variants = sorted({fixed for fixed, _ in flown})
    cases = []
    for fixed in variants:
        case = {"gnss": gnss_label(config.nav_sigma_m), "nav_sigma_m": config.nav_sigma_m, "mount": config.mount,
                "camera": CAMERA_LABELS[fixed], "fixed_camera_params": fixed, "pipeline": config.pipeline,
                "runs": {("on" if comp else "off"): flown[(fixed, comp)] for comp in config.runs()}}
        if (fixed, False) in flown and (fixed, True) in flown:
            off, on = flown[(fixed, False)], flown[(fixed, True)]
            case["comparison"] = {key: paired_comparison([r[key] for r in off], [r[key] for r in on], seeds)
                                  for key, _ in METRICS}
            case["verdict"] = {key: verdict(case["comparison"][key]) for key, _ in METRICS}
        cases.append(case)
    return json_safe({"config": config.as_dict(), "seeds": seeds, "cases": cases})
