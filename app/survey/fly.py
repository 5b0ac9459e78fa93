"""One survey run flown and assessed (``fly_survey``): the flight, the photos' quality, the DEM
check (SfM or direct georeferencing) with its mechanism breakdown, and the flight's own figures
(tracking, tilt and rates, lost control, logged-pose errors). The run's fields are listed in
``app.survey.run``'s docstring."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from sim.terrain import Terrain

from app.vehicles.sim_vehicle import SimVehicle

from .camera import Photo
from .config import SurveyConfig, survey_terrain
from .dem import apply_similarity, plane_removed_rmse, similarity_fit
from .mission import MissionResult, build_trajectory, fly_mission
from .pipeline import assess_sfm, camera_motion_fields, photo_motions
from .planner import SurveyPlan
from .quality import assess_survey
from .triangulate import PixelNoise, check_points, dem_check

__all__ = ["SurveyRun", "fly_survey", "build_vehicle", "direct_relative_rmse", "BREAKDOWN"]

BREAKDOWN = ("as_logged", "true_position", "true_attitude", "true_pose", "true_pose_no_blur")
#: ``run["lost_control"]``: the vehicle left a line by more than this while photographing it ...
LOST_CROSS_TRACK_M = 10.0
#: ... or tilted beyond this at any time of the flight
LOST_TILT_DEG = 45.0


@dataclass
class SurveyRun:
    """One flown and assessed run: the JSON fields plus everything behind them."""

    compensation: bool
    mission: MissionResult
    fields: dict          # the run dict of the JSON
    dem: Any              # triangulate.DemCheck of the as-logged photos (direct georeferencing)
    per_photo: tuple      # quality.PhotoQuality per photo
    sfm: Any = None       # pipeline.SfmAssessment (pipeline "sfm")


def _with_pose(photos: list[Photo], position: bool, attitude: bool) -> list[Photo]:
    """Copies of the photos with the logged position and/or attitude replaced by the truth."""
    out = []
    for ph in photos:
        out.append(replace(ph, logged_position_ned=ph.true_position_ned if position else ph.logged_position_ned,
                           logged_euler_rad=ph.true_euler_rad if attitude else ph.logged_euler_rad))
    return out


def _rms(x) -> float | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def _angle_diff(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def build_vehicle(config: SurveyConfig, compensation: bool, start_ned) -> SimVehicle:
    return SimVehicle(config.sim_config(start_ned), config.flight_controller(compensation))


def fly_survey(config: SurveyConfig, compensation: bool, plan: SurveyPlan | None = None,
               terrain: Terrain | None = None, checks: np.ndarray | None = None,
               mission: MissionResult | None = None) -> SurveyRun:
    """Fly one run and assess it (photo quality, DEM check, breakdown). ``mission``: a flight already
    flown with this config's flight (the same seed, compensation, sensors and mission settings), assessed
    again, e.g. with other camera parameters, instead of flying it once more."""
    wall0 = time.perf_counter()
    plan = plan or config.plan()
    terrain = terrain or survey_terrain(config, plan)
    camera = plan.camera
    if checks is None:
        checks = check_points(terrain, plan.area, n=config.check_points, seed=config.seed)
    mcfg = config.mission()
    if mission is None:
        traj = build_trajectory(plan, mcfg)
        vehicle = build_vehicle(config, compensation, traj.start_ned)
        mission = fly_mission(plan, vehicle, mcfg, traj)
    photos = mission.photos
    noise = config.pixel_noise()
    fields: dict[str, Any] = {"compensation": compensation}
    if photos:
        q = assess_survey(photos, terrain, camera, checks, seed=config.seed, noise=noise)
        fields.update(q.run_fields())
        dem, per = q.dem, q.per_photo
        fields["blur_translational_px_p95"] = q.blur_translational_px_p95
    else:
        fields.update({"dem_rmse_m": None, "dem_vertical_rmse_m": None, "dem_horizontal_rmse_m": None,
                       "photo_tilt_rms_deg": None, "footprint_shift_rms_m": None, "blur_px_p95": None,
                       "gaps": int(len(checks)), "blur_translational_px_p95": None})
        dem, per = None, ()
    fields["check_points"] = int(len(checks))
    fields["dem_vertical_bias_m"] = None if dem is None else dem.vertical_bias_m
    fields["degenerate"] = 0 if dem is None else int(dem.degenerate)
    fields["pipeline"] = config.pipeline
    a = plan.area
    bounds = (a.north_min_m, a.north_max_m, a.east_min_m, a.east_max_m)
    sfm = None
    if config.pipeline == "sfm" and len(photos) >= 2:
        sfm = assess_sfm(photos, camera, terrain, bounds, checks, config.sfm_options())
        fields.update(sfm.fields)
    else:
        fields.update({k: None for k in ("reprojection_px", "focal_error_pct", "focal_error_px", "k1")})
        fields["dem_relative_vertical_rmse_m"] = direct_relative_rmse(dem, checks)
        fields.update(camera_motion_fields(photo_motions(photos, camera, config.sfm_options().gimbal, config.seed),
                                           camera, terrain) if photos else camera_motion_fields([], camera, terrain))
    # relative vertical error: offset and tilt removed at the check points (dem.plane_removed_rmse)
    errors = sfm.dem.vertical_error_m if sfm is not None else (None if dem is None else
                                                                np.where(dem.valid, dem.vertical_error_m, np.nan))
    fields["dem_vertical_plane_removed_rmse_m"] = None if errors is None else plane_removed_rmse(checks, errors)

    # --- where the DEM error comes from (direct georeferencing only) ------------------------
    bd: dict[str, dict] = {}
    if photos and config.pipeline == "direct":
        bd["as_logged"] = {"dem_rmse_m": fields["dem_rmse_m"], "dem_vertical_rmse_m": fields["dem_vertical_rmse_m"]}
        variants = {"true_position": (_with_pose(photos, True, False), noise),
                    "true_attitude": (_with_pose(photos, False, True), noise),
                    "true_pose": (_with_pose(photos, True, True), noise),
                    "true_pose_no_blur": (_with_pose(photos, True, True), PixelNoise(noise.base_px, 0.0))}
        for name, (phs, nz) in variants.items():
            d = dem_check(phs, camera, checks, seed=config.seed, noise=nz, terrain=terrain)
            bd[name] = {"dem_rmse_m": d.rmse_m, "dem_vertical_rmse_m": d.vertical_rmse_m}
    fields["dem_breakdown"] = bd

    # --- what the flight did to the photos' logged poses ------------------------------------
    if photos:
        tp = np.array([p.true_position_ned for p in photos])
        lp = np.array([p.logged_position_ned for p in photos])
        te = np.array([p.true_euler_rad for p in photos])
        le = np.array([p.logged_euler_rad for p in photos])
        w = np.array([p.body_rate_rad_s for p in photos])
        de = np.degrees(_angle_diff(le - te))
        fields["logged_position_error_rms_m"] = {"horizontal": _rms(np.hypot(*(lp - tp)[:, :2].T)),
                                                 "vertical": _rms((lp - tp)[:, 2])}
        fields["logged_attitude_error_rms_deg"] = {"roll": _rms(de[:, 0]), "pitch": _rms(de[:, 1]),
                                                   "yaw": _rms(de[:, 2])}
        fields["body_rate_rms_deg_s"] = {"p": _rms(np.degrees(w[:, 0])), "q": _rms(np.degrees(w[:, 1])),
                                         "r": _rms(np.degrees(w[:, 2]))}
        tilt = np.array([pq.tilt_deg for pq in per])
        fields["photo_tilt_max_deg"] = float(np.max(tilt))
    fields["photos"] = len(photos)
    fields["missed_triggers"] = len(mission.missed_triggers)
    fields.update(mission.line_tracking(plan))
    # the whole flight (track samples): did the vehicle stay in control?
    if len(mission.track):
        ph, th = mission.track_column("roll_rad"), mission.track_column("pitch_rad")
        rates = np.column_stack([mission.track_column(c) for c in ("p_rad_s", "q_rad_s", "r_rad_s")])
        fields["flight_tilt_max_deg"] = float(np.degrees(np.max(np.arccos(np.clip(np.cos(ph) * np.cos(th), -1, 1)))))
        fields["flight_rate_max_deg_s"] = float(np.degrees(np.max(np.linalg.norm(rates, axis=1))))
    xt = fields.get("cross_track_max_m")
    fields["lost_control"] = bool((xt is not None and xt > LOST_CROSS_TRACK_M)
                                  or fields.get("flight_tilt_max_deg", 0.0) > LOST_TILT_DEG)
    fields["alerts"] = list(mission.alerts)
    fields["sim_seconds"] = mission.sim_seconds
    fields["flight_wall_seconds"] = mission.wall_seconds
    fields["wall_seconds"] = time.perf_counter() - wall0
    fields["real_time_factor"] = mission.sim_seconds / mission.wall_seconds if mission.wall_seconds > 0 else None
    return SurveyRun(compensation, mission, fields, dem, tuple(per), sfm)


def direct_relative_rmse(dem, checks: np.ndarray) -> float | None:
    """Vertical RMSE of the triangulated check points after their best-fit similarity onto the truth."""
    if dem is None or int(np.sum(dem.valid)) < 4:
        return None
    est, true = dem.estimated_ned[dem.valid], np.asarray(checks)[dem.valid]
    fit = apply_similarity(similarity_fit(est, true), est)
    return _rms((fit - true)[:, 2])
