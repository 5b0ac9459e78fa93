"""What the dashboard's survey worker computes (``survey_job``) and the plan preview: the
``gustguard survey --json`` result, each run's detail for display, the terrain mesh, the check-point
pictures and the adjusted point clouds, and both pipelines' DEM numbers side by side
(``compare_pipelines``; the shape is in ``app.survey.dashboard``'s docstring).
"""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .config import SurveyConfig
from .fly import direct_relative_rmse
from .run import fly_runs, improvement_pct, plan_summary, run_detail, summarize

__all__ = ["survey_job", "plan_preview", "plan_preview_json", "pipeline_numbers", "compare_pipelines",
           "adjusted_cloud"]

TERRAIN_STRIDE = 5
TRACK_STRIDE = 5          # 10 Hz track -> 2 Hz path for display
CLOUD_MAX_POINTS = 50_000  # adjusted tie points drawn per run (the default survey has ~8000)


def plan_preview(config: SurveyConfig) -> dict:
    from .advice import load_dem_evidence, processing_advice

    plan = config.plan()
    return {"plan": plan_summary(plan, config),
            # which processing the measured evidence supports for this GNSS and mount (app/survey/advice.py)
            "advice": processing_advice(config.nav_sigma_m, config.mount, load_dem_evidence()),
            "lines": [[list(a), list(b)] for a, b in plan.lines],
            "triggers": [{"index": t.index, "line": t.line_index, "ned": list(t.position_ned)}
                         for t in plan.triggers]}


def plan_preview_json(config: SurveyConfig) -> bytes:
    """``plan_preview`` as the JSON bytes of the HTTP answer (built and encoded in one go, in a
    worker process: a 20 000-photo preview is ~0.2 s of CPU)."""
    import json
    return json.dumps(plan_preview(config), allow_nan=False, separators=(",", ":")).encode("utf-8")


PIPELINE_NUMBERS = ("dem_vertical_rmse_m", "dem_horizontal_rmse_m", "dem_relative_vertical_rmse_m",
                    "dem_vertical_bias_m", "dem_rmse_m")


def pipeline_numbers(run, checks: np.ndarray) -> dict[str, dict | None]:
    """One flown run's DEM numbers per pipeline: ``sfm`` from its structure-from-motion
    assessment (None when it was not assessed that way), ``direct`` from the direct
    georeferencing every run computes (None without photos)."""
    sfm = None if run.sfm is None else {k: run.sfm.fields.get(k) for k in PIPELINE_NUMBERS}
    d = run.dem
    direct = None if d is None else {
        "dem_vertical_rmse_m": d.vertical_rmse_m, "dem_horizontal_rmse_m": d.horizontal_rmse_m,
        "dem_relative_vertical_rmse_m": direct_relative_rmse(d, checks), "dem_vertical_bias_m": d.vertical_bias_m,
        "dem_rmse_m": d.rmse_m}
    return {"sfm": sfm, "direct": direct}


def compare_pipelines(runs, checks: np.ndarray) -> dict:
    """``result["pipelines"]`` (module docstring): per pipeline the off/on numbers and the improvements."""
    per = {("on" if r.compensation else "off"): pipeline_numbers(r, checks) for r in runs}
    out = {}
    for name in ("sfm", "direct"):
        off, on = (per.get(m, {}).get(name) for m in ("off", "on"))
        out[name] = {"off": off, "on": on,
                     "improvement_pct": improvement_pct(off and off["dem_vertical_rmse_m"],
                                                        on and on["dem_vertical_rmse_m"]),
                     "improvement_relative_pct": improvement_pct(off and off["dem_relative_vertical_rmse_m"],
                                                                 on and on["dem_relative_vertical_rmse_m"])}
    return out


def adjusted_cloud(run, max_points: int = CLOUD_MAX_POINTS) -> dict | None:
    """The run's adjusted tie points (NED, float32) and their vertical error (m, up positive:
    adjusted − true height), evenly thinned to ``max_points``; None without an sfm assessment."""
    if run.sfm is None:
        return None
    adj = run.sfm.sfm
    ok = np.asarray(adj.point_valid, dtype=bool) & np.all(np.isfinite(adj.points_ned), axis=1)
    est, true = np.asarray(adj.points_ned)[ok], np.asarray(run.sfm.ties.points_ned)[ok]
    step = max(1, math.ceil(len(est) / max_points))
    est, true = est[::step], true[::step]
    return {"points_ned": est.astype(np.float32), "vertical_error_m": (true[:, 2] - est[:, 2]).astype(np.float32)}


def _checkpoint_pngs(config: SurveyConfig, runs, checks: np.ndarray) -> dict[str, bytes]:
    from .checkpoint_plot import checkpoint_errors, render_checkpoints_png
    out = {}
    for r in runs:
        mode = "on" if r.compensation else "off"
        label = "compensation on (DHGO)" if r.compensation else "compensation off (PID)"
        out[mode] = render_checkpoints_png(checkpoint_errors(r, checks),
                                           f"check-point errors, {label}, {len(checks)} check points, seed {config.seed}")
    return out


def survey_job(config: SurveyConfig) -> dict:
    """What the worker process computes: the JSON result plus per-run detail, the terrain mesh,
    the check-point pictures (PNG bytes per run) and the adjusted point clouds."""
    config = dataclasses.replace(config, parallel=False)
    wall0 = time.perf_counter()
    plan, terrain, checks, runs = fly_runs(config)
    result = summarize(config, plan, runs)
    result["pipelines"] = compare_pipelines(runs, checks)
    from .advice import load_dem_evidence, processing_advice

    result["advice"] = processing_advice(config.nav_sigma_m, config.mount, load_dem_evidence())
    result["wall_seconds"] = time.perf_counter() - wall0
    detail = {("on" if r.compensation else "off"): run_detail(r, plan, terrain, TRACK_STRIDE) for r in runs}
    V, F = terrain.mesh(stride=TERRAIN_STRIDE)
    clouds = {("on" if r.compensation else "off"): adjusted_cloud(r) for r in runs}
    return {"result": result, "detail": detail, "preview": plan_preview(config),
            "terrain": {"vertices_ned": V, "faces": F},
            "checkpoints_png": _checkpoint_pngs(config, runs, checks),
            "clouds": {m: c for m, c in clouds.items() if c is not None}}
