"""``gustguard survey``: plan a survey, fly it on the simulator in wind, measure the DEM.

``run_survey(SurveyConfig(...)) -> dict`` is the contract behind ``gustguard survey --json``::

    {"plan": {"gsd_cm", "photos", "lines", "trigger_distance_m", "line_spacing_m",
              "flight_time_s", "flight_time_includes", "path_time_at_speed_s", ...},
     "runs": [{"compensation", "dem_rmse_m", "dem_vertical_rmse_m", "dem_horizontal_rmse_m",
               "photo_tilt_rms_deg", "footprint_shift_rms_m", "blur_px_p95", "gaps",
               "dem_breakdown": {...}, ...}, ...],
     "improvement_pct": float | None, ...}

Besides the contract's fields each run has: ``dem_horizontal_rmse_m``,
``dem_vertical_bias_m``, ``check_points``, ``degenerate``, ``blur_translational_px_p95``,
``photos`` / ``missed_triggers`` (planned triggers that never fired), ``cross_track_rms_m`` /
``cross_track_max_m`` / ``altitude_rms_m`` (TRUE position vs the planned lines, over the
photographed part of each line), ``flight_tilt_max_deg`` / ``flight_rate_max_deg_s`` (whole
flight), ``lost_control`` (cross-track max > 10 m or tilt > 45°), ``logged_position_error_rms_m``
/ ``logged_attitude_error_rms_deg`` (logged minus true exposure pose, over the photos),
``body_rate_rms_deg_s`` (at the exposures), ``photo_tilt_max_deg``, ``dem_breakdown`` (below),
``alerts`` (the firmware's), ``sim_seconds``, ``wall_seconds`` (the whole run: flight, photo
quality and DEM), ``flight_wall_seconds`` (the flight alone), ``real_time_factor`` (simulated
seconds per second of flight wall time).

The plan's ``flight_time_s`` is the live survey's time from ``LIVE_START_NED`` (where the
dashboard's simulator hovers): climb and approach to the first run-in point, the settle hover,
the lines with their run-ins and the turns (``mission.planned_time_s``, the figure the live survey
reports as its ``planned_time_s``); ``path_time_at_speed_s`` is the planner's path (lines and the
moves between them) at survey speed, without run-ins, acceleration or climb.

One run per compensation setting (``"on"``, ``"off"``, or ``"both"`` = off then on).  Both
runs of ``"both"`` use the same seed: the same terrain, wind, sensor-noise streams,
shutter-lag draws, check points and pixel-noise draws; only the attitude control differs.

Scenario
--------
* Terrain: ``sim.terrain.Terrain(TerrainConfig(seed=seed))`` (the river basin; its extent
  grown if the area needs it), heights relative to home; the plan flies at
  ``altitude_m`` above home (``d = -altitude_m``) as the planner does.
* Flight: ``app.survey.mission`` (line following with the position controller, triggers
  on the navigation solution, logged pose at the trigger, exposure a shutter lag later).
* DEM: ``check_points`` check points on the terrain (224, like the paper), triangulated
  from every photo that sees them by direct georeferencing from the LOGGED poses
  (``triangulate.dem_check``; pixel noise 0.5 px + 0.3 × blur).

Rate
----
The survey flies the physics and the controller at 1 kHz, the dashboard's rate (SimConfig allows
500..10000). The flight runs in one compiled loop (app/survey/mission_loop.py): a few µs per tick,
so the default plan's ~1 M ticks take seconds.

Modules
-------
``app.survey.config`` (``SurveyConfig``, the terrain), ``app.survey.fly`` (one run flown and
assessed), ``app.survey.pool`` (the spawned workers); this module plans, flies the runs and reports.

Pipelines (``pipeline``)
------------------------
* ``"sfm"`` (default): the DEM as OpenDroneMap makes it — tie points seen through the
  rolling shutter (``readout_ms``, default 33) from the camera's TRUE motion (recorded every
  tick over the readout; ``mount`` fixed or a finite-bandwidth gimbal), COLMAP's bundle
  adjustment via pycolmap with the LOGGED positions as GPS priors (σ = ``nav_sigma_m``) and
  focal + k1 self-calibrated unless ``fixed_camera_params``, optional ``rs_correction``
  ``"translation"``, then a dense cloud triangulated with the adjusted cameras, gridded into
  a DEM and checked at the check points (``app.survey.pipeline``).  Extra run keys:
  ``dem_relative_vertical_rmse_m`` (after a best-fit similarity), ``reprojection_px``,
  ``focal_error_pct`` / ``focal_error_px`` / ``k1`` (self-calibration), ``tie_points``,
  ``tie_observations``, ``sfm_seconds``, ``dem_seconds``, ``dense_points``.
* ``"direct"``: the rays from the logged poses below, with the mechanism breakdown.
Both report ``pipeline``, ``camera_rate_rms_deg_s`` and ``rs_distortion_px_p95``
(``app.survey.pipeline.camera_motion_fields``); the photo-quality keys are the same.

Improvement
-----------
``improvement_pct = 100 · (rmse_off − rmse_on) / rmse_off`` on ``dem_vertical_rmse_m`` (the
DEM's vertical RMSE at the check points): positive when compensation made the DEM better,
negative when worse; ``None`` unless both runs were flown and both have an RMSE.
``improvement_vertical_pct`` is the same number (kept for older readers),
``improvement_3d_pct`` the same on ``dem_rmse_m``, ``improvement_relative_pct`` on
``dem_relative_vertical_rmse_m``, ``improvement_plane_removed_pct`` on ``dem_vertical_plane_removed_rmse_m``
(both pipelines: the vertical errors at the check points after their least-squares plane — offset and
tilt — is removed, ``dem.plane_removed_rmse``: the relative error ``survey --seeds`` reports beside the
absolute ``dem_vertical_rmse_m``).

Mechanism breakdown (``run["dem_breakdown"]``, direct pipeline only; ``{}`` for sfm)
---------------------------------------------------------------------------------
The same photos, the same pixel-noise draws, re-triangulated with parts of the logged pose
replaced by the truth, to show where the DEM error comes from:

* ``as_logged``       — the run's own numbers (logged position and attitude);
* ``true_position``   — logged position := true exposure position (a perfectly synchronised
  RTK/PPK position): what is left is the logged-attitude error (lag × body rate, estimate
  noise) plus pixel noise and blur;
* ``true_attitude``   — logged attitude := true exposure attitude: navigation error (and
  the distance flown during the lag) plus pixel noise and blur;
* ``true_pose``       — both true: pixel noise and blur only;
* ``true_pose_no_blur`` — both true and pixel noise without the blur term: the floor.

Each entry holds ``dem_rmse_m`` and ``dem_vertical_rmse_m``; the top level adds
``improvement_breakdown_pct`` (the improvement formula per entry) when both runs exist.
"""
from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np
from sim.terrain import Terrain

from .camera import footprint_corners
from .config import SurveyConfig, survey_terrain
from .fly import BREAKDOWN, SurveyRun, fly_survey
from .mission import TRACK_COLUMNS, planned_time_s
from .planner import SurveyPlan
from .pool import pool_map
from .triangulate import check_points

__all__ = ["run_survey", "fly_runs", "summarize", "plan_summary", "run_detail", "improvement_pct", "LIVE_START_NED"]

# the track columns a run's detail carries (run_detail): time, the TRUE and the navigation position
DETAIL_TRACK_COLUMNS = ("t_s", "true_n_m", "true_e_m", "true_d_m", "nav_n_m", "nav_e_m", "nav_d_m")
#: where the plan's ``flight_time_s`` starts: the dashboard simulator's hover, 10 m above home
#: (app.live.flight's default ``hover_altitude_m``), from where a live survey sets off
LIVE_START_NED = (0.0, 0.0, -10.0)


def improvement_pct(off: float | None, on: float | None) -> float | None:
    """``100 · (off − on) / off``; None if either is missing or ``off`` is not positive."""
    if off is None or on is None or not off > 0:
        return None
    return 100.0 * (off - on) / off


def plan_summary(plan: SurveyPlan, config: SurveyConfig | None = None,
                 from_ned: tuple[float, float, float] = LIVE_START_NED) -> dict:
    """The plan's numbers; ``flight_time_s`` flown with ``config``'s mission settings from
    ``from_ned`` (see the module docstring)."""
    mission = (config or SurveyConfig()).mission()
    return {"gsd_cm": plan.gsd_cm_per_px, "photos": plan.photo_count, "lines": plan.line_count,
            "trigger_distance_m": plan.trigger_distance_m, "line_spacing_m": plan.line_spacing_m,
            "flight_time_s": planned_time_s(plan, mission, from_ned),
            "flight_time_includes": "climb, run-ins, turns, lines",
            "flight_time_from_ned_m": list(from_ned),
            "path_time_at_speed_s": plan.flight_time_s, "altitude_m": plan.altitude_m,
            "footprint_across_m": plan.footprint_across_m, "footprint_along_m": plan.footprint_along_m,
            "speed_m_s": plan.speed_m_s, "line_axis": plan.line_axis,
            "area_ned_m": {"north_min": plan.area.north_min_m, "north_max": plan.area.north_max_m,
                           "east_min": plan.area.east_min_m, "east_max": plan.area.east_max_m}}


def _fly_worker(args) -> SurveyRun:
    config, comp = args
    return fly_survey(config, comp)


def fly_runs(config: SurveyConfig) -> tuple[SurveyPlan, Terrain, np.ndarray, list[SurveyRun]]:
    """Plan, terrain, check points and the flown runs (in the order off, on)."""
    plan = config.plan()
    terrain = survey_terrain(config, plan)
    checks = check_points(terrain, plan.area, n=config.check_points, seed=config.seed)
    modes = config.runs()
    runs: list[SurveyRun] | None = None
    if len(modes) > 1 and config.parallel and (os.cpu_count() or 1) >= 2:
        runs = pool_map(len(modes), config.pipeline == "sfm", _fly_worker, [(config, m) for m in modes])
    if runs is None:
        runs = [fly_survey(config, m, plan, terrain, checks) for m in modes]
    return plan, terrain, checks, runs


def summarize(config: SurveyConfig, plan: SurveyPlan, runs: list[SurveyRun]) -> dict:
    out: dict[str, Any] = {"plan": plan_summary(plan, config), "runs": [r.fields for r in runs],
                           "improvement_pct": None, "improvement_vertical_pct": None}
    by = {r.compensation: r.fields for r in runs}
    if True in by and False in by:
        off, on = by[False], by[True]
        out["improvement_pct"] = improvement_pct(off["dem_vertical_rmse_m"], on["dem_vertical_rmse_m"])
        out["improvement_3d_pct"] = improvement_pct(off["dem_rmse_m"], on["dem_rmse_m"])
        out["improvement_relative_pct"] = improvement_pct(off.get("dem_relative_vertical_rmse_m"),
                                                          on.get("dem_relative_vertical_rmse_m"))
        out["improvement_vertical_pct"] = improvement_pct(off["dem_vertical_rmse_m"], on["dem_vertical_rmse_m"])
        out["improvement_plane_removed_pct"] = improvement_pct(off.get("dem_vertical_plane_removed_rmse_m"),
                                                               on.get("dem_vertical_plane_removed_rmse_m"))
        if off.get("dem_breakdown"):
            out["improvement_breakdown_pct"] = {
                k: improvement_pct(off["dem_breakdown"].get(k, {}).get("dem_rmse_m"),
                                   on["dem_breakdown"].get(k, {}).get("dem_rmse_m"))
                for k in BREAKDOWN}
    out["config"] = config.as_dict()
    return out


def run_survey(config: SurveyConfig | None = None) -> dict:
    """Plan, fly (per ``config.compensation``) and assess; the ``gustguard survey --json`` dict."""
    config = config or SurveyConfig()
    wall0 = time.perf_counter()
    plan, _terrain, _checks, runs = fly_runs(config)
    out = summarize(config, plan, runs)
    out["wall_seconds"] = time.perf_counter() - wall0
    return out


# --- detail for a display (path, footprints, check-point errors) -------------------------------

def run_detail(run: SurveyRun, plan: SurveyPlan, terrain: Terrain, track_stride: int = 1) -> dict:
    """JSON-ready detail of one run for a dashboard: the flown path (true and navigation),
    per-photo footprints (terrain corners from the TRUE pose) with their quality numbers,
    and the per-check-point errors.  NED metres."""
    cam = plan.camera
    tr = run.mission.track[::max(1, int(track_stride))]
    photos = []
    for ph, pq in zip(run.mission.photos, run.per_photo):
        corners = footprint_corners(ph.true_pose, cam, terrain)
        photos.append({"index": ph.index, "line": ph.line_index, "t_s": ph.time_s,
                       "true_ned": list(ph.true_position_ned), "logged_ned": list(ph.logged_position_ned),
                       "true_euler_rad": list(ph.true_euler_rad), "logged_euler_rad": list(ph.logged_euler_rad),
                       "tilt_deg": pq.tilt_deg, "blur_px": pq.blur_px,
                       "footprint_shift_m": None if not math.isfinite(pq.footprint_shift_m) else pq.footprint_shift_m,
                       "footprint_ned": [[None if not math.isfinite(x) else float(x) for x in c] for c in corners]})
    d = run.dem
    checks = []
    if d is not None:
        for i in range(len(d.check_points_ned)):
            checks.append({"ned": d.check_points_ned[i].tolist(), "n_views": int(d.n_views[i]),
                           "valid": bool(d.valid[i]),
                           "error_ned": d.error_ned[i].tolist() if d.valid[i] else None,
                           "vertical_error_m": float(d.vertical_error_m[i]) if d.valid[i] else None,
                           "horizontal_error_m": float(d.horizontal_error_m[i]) if d.valid[i] else None})
    return {"compensation": run.compensation,
            "track": {"columns": list(DETAIL_TRACK_COLUMNS),
                      "rows": tr[:, [TRACK_COLUMNS.index(c) for c in DETAIL_TRACK_COLUMNS]].tolist()},
            "photos": photos, "check_points": checks}
