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
500..10000). The flight runs in one compiled loop (app/survey/mission_loop.py, issue 14): a few
µs per tick, so the default plan's ~1 M ticks take seconds (it was ~45 µs/tick, ≈ 45 s, in the
per-tick Python loop, which is why the default had been dropped to 500 Hz).

Pipelines (``pipeline``, issue 11)
----------------------------------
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
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from sim.plant_mismatch import PlantMismatch
from sim.sensors import SensorConfig
from sim.simulator import SimConfig
from sim.terrain import Terrain, TerrainConfig

from app.flight_options import FlightOptions, finite_number
from app.vehicles.sim_vehicle import SimVehicle

from .camera import MOUNTS, Camera, Photo, footprint_corners
from .mission import TRACK_COLUMNS, MissionConfig, MissionResult, build_trajectory, fly_mission, planned_time_s
from .dem import DemConfig, apply_similarity, plane_removed_rmse, similarity_fit
from .pipeline import SfmOptions, assess_sfm, camera_motion_fields, photo_motions
from .planner import SurveyArea, SurveyPlan, plan_survey, planned_photo_count
from .quality import assess_survey
from .rolling_shutter import GimbalModel
from .sfm import RS_CORRECTIONS, SfmConfig
from .tie_points import TiePointConfig
from .triangulate import PixelNoise, check_points, dem_check

__all__ = ["SurveyConfig", "SurveyRun", "run_survey", "fly_survey", "fly_runs", "summarize", "plan_summary",
           "run_detail", "survey_terrain",
           "improvement_pct", "BREAKDOWN", "PIPELINES"]

PIPELINES = ("sfm", "direct")

BREAKDOWN = ("as_logged", "true_position", "true_attitude", "true_pose", "true_pose_no_blur")
TERRAIN_MARGIN_M = 150.0
#: ``run["lost_control"]``: the vehicle left a line by more than this while photographing it ...
LOST_CROSS_TRACK_M = 10.0
#: ... or tilted beyond this at any time of the flight
LOST_TILT_DEG = 45.0
# the track columns a run's detail carries (run_detail): time, the TRUE and the navigation position
DETAIL_TRACK_COLUMNS = ("t_s", "true_n_m", "true_e_m", "true_d_m", "nav_n_m", "nav_e_m", "nav_d_m")


MAX_PHOTOS = 20000  # the largest plan a survey flies (and the dashboard previews)
#: where the plan's ``flight_time_s`` starts: the dashboard simulator's hover, 10 m above home
#: (app.live.flight's default ``hover_altitude_m``), from where a live survey sets off
LIVE_START_NED = (0.0, 0.0, -10.0)


@dataclass(frozen=True)
class SurveyConfig(FlightOptions):
    """Everything ``run_survey`` needs.  SI units; overlaps as fractions (0.75 = 75 %).

    The area is a north x east rectangle centred on home (default 400 m x 300 m, the
    planner's default area).  ``trigger_lag_*`` is the shutter-lag model of
    ``app.survey.mission`` (default uniform 10–20 ms).  ``nav_sigma_m`` sets the simulated
    navigation error (1 m = the simulator's standard GNSS/EKF; ~0.02 m for RTK/PPK).
    ``parallel`` flies the two runs of ``"both"`` in two spawned processes (same numbers as
    one after the other; ``gustguard survey`` does it unless ``--sequential``).  A spawned
    child re-imports the caller's ``__main__``, so a script using it needs the usual
    ``if __name__ == "__main__":`` guard.
    """

    altitude_m: float = 80.0
    area_north_m: float = 400.0
    area_east_m: float = 300.0
    sensor_width_mm: float = 13.2
    sensor_height_mm: float = 8.8
    focal_mm: float = 8.8
    image_width_px: int = 5472
    image_height_px: int = 3648
    exposure_s: float = 1.0 / 1000.0
    mount: str = "fixed"
    front_overlap: float = 0.75
    side_overlap: float = 0.65
    speed_m_s: float = 5.0
    rate_hz: float = 1000.0             # physics/control rate; see the module docstring
    trigger_lag_min_s: float = 0.010
    trigger_lag_max_s: float = 0.020
    check_points: int = 224
    pixel_noise_px: float = 0.5
    blur_gain: float = 0.3
    nav_sigma_m: float = 1.0            # σ of the navigation position error, horizontal (GNSS/EKF)
    nav_vertical_sigma_m: float | None = None   # None: half the horizontal σ (the simulator's ratio)
    parallel: bool = False              # "both": fly the two runs in two processes (spawned)
    plant: PlantMismatch = field(default_factory=PlantMismatch)  # the airframe as flown (--plant-*)
    # --- the DEM pipeline (issue 11) ---------------------------------------------------
    pipeline: str = "sfm"               # sfm (OpenDroneMap-like) | direct (direct georeferencing)
    readout_ms: float = 33.0            # rolling-shutter readout (Phantom 4 Pro); 0 = global shutter
    fixed_camera_params: bool = False   # ODM --use-fixed-camera-params (default: f and k1 self-calibrated)
    rs_correction: str = "none"         # none | translation (ODM >= 2.8.6)
    tie_point_density_per_m2: float = 0.04
    outlier_fraction: float = 0.02      # wrong matches among the tie-point observations
    gimbal_bandwidth_hz: float = 10.0
    gimbal_residual_deg: float = 0.02
    dem_cell_m: float = 2.0

    def __post_init__(self) -> None:
        if self.pipeline not in PIPELINES:
            raise ValueError(f"pipeline must be one of {', '.join(PIPELINES)}, got {self.pipeline!r}")
        r = self.readout_ms
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or not 0 <= r <= 500:
            raise ValueError(f"readout must be within 0..500 ms, got {r!r}")
        if self.rs_correction not in RS_CORRECTIONS:
            raise ValueError(f"rs correction must be one of {', '.join(RS_CORRECTIONS)}, got {self.rs_correction!r}")
        self.sfm_options()
        self.check_flight_options()
        for name in ("altitude_m", "area_north_m", "area_east_m", "speed_m_s", "rate_hz", "front_overlap",
                     "side_overlap", "trigger_lag_min_s", "trigger_lag_max_s", "pixel_noise_px",
                     "blur_gain", "nav_sigma_m"):
            finite_number(name, getattr(self, name))
        if self.nav_vertical_sigma_m is not None:
            finite_number("nav_vertical_sigma_m", self.nav_vertical_sigma_m)
        for name in ("altitude_m", "area_north_m", "area_east_m", "speed_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name.removesuffix('_m').removesuffix('_m_s').replace('_', ' ')} "
                                 f"must be positive, got {getattr(self, name):g}")
        if self.altitude_m > 500:
            raise ValueError(f"altitude must be at most 500 m, got {self.altitude_m:g}")
        if not 0.5 <= self.speed_m_s <= 20.0:
            raise ValueError(f"speed must be within 0.5..20 m/s, got {self.speed_m_s:g}")
        if max(self.area_north_m, self.area_east_m) > 3000:
            raise ValueError("area sides must be at most 3000 m")
        if self.mount not in MOUNTS:
            raise ValueError(f"mount must be one of {', '.join(MOUNTS)}, got {self.mount!r}")
        if isinstance(self.check_points, bool) or int(self.check_points) != self.check_points \
                or not 1 <= self.check_points <= 10000:
            raise ValueError(f"check points must be an integer within 1..10000, got {self.check_points!r}")
        if not (500 <= self.rate_hz <= 10000):
            raise ValueError(f"rate must be within 500..10000 Hz, got {self.rate_hz:g}")
        # the parts validate themselves (camera, overlaps, wind, lag, pixel noise)
        self.camera()
        self.mission()
        self.pixel_noise()
        self.sensors()
        photos = self.photo_count()  # in closed form: a huge plan is refused before it is built
        if photos > MAX_PHOTOS:
            raise ValueError(f"the plan has {photos} photos; at most {MAX_PHOTOS} are flown")

    # --- the parts -------------------------------------------------------------------
    def camera(self) -> Camera:
        return Camera(self.sensor_width_mm, self.sensor_height_mm, self.focal_mm, self.image_width_px,
                      self.image_height_px, self.exposure_s, self.mount, self.readout_ms / 1000.0)

    def sfm_options(self) -> SfmOptions:
        v = 0.5 * self.nav_sigma_m if self.nav_vertical_sigma_m is None else self.nav_vertical_sigma_m
        return SfmOptions(
            ties=TiePointConfig(self.tie_point_density_per_m2, 3, self.outlier_fraction, self.pixel_noise_px,
                                self.blur_gain),
            sfm=SfmConfig(self.fixed_camera_params, self.rs_correction, gps_sigma_m=max(self.nav_sigma_m, 1e-3),
                          gps_vertical_sigma_m=max(v, 1e-3), seed=self.seed),
            dem=DemConfig(self.dem_cell_m, self.pixel_noise_px, self.blur_gain),
            gimbal=GimbalModel(self.gimbal_bandwidth_hz, self.gimbal_residual_deg), seed=self.seed)

    def area(self) -> SurveyArea:
        n, e = 0.5 * self.area_north_m, 0.5 * self.area_east_m
        return SurveyArea(-n, n, -e, e)

    def photo_count(self) -> int:
        """The photos ``plan()`` holds, computed without building it."""
        return planned_photo_count(self.area(), self.camera(), self.altitude_m, self.front_overlap,
                                   self.side_overlap)

    def plan(self) -> SurveyPlan:
        return plan_survey(self.area(), self.camera(), self.altitude_m, self.front_overlap,
                           self.side_overlap, self.speed_m_s)

    def mission(self) -> MissionConfig:
        window = self.readout_ms / 1000.0 + self.exposure_s + 4.0 / self.rate_hz if self.pipeline == "sfm" else 0.0
        return MissionConfig(trigger_lag_min_s=self.trigger_lag_min_s,
                             trigger_lag_max_s=self.trigger_lag_max_s, seed=self.seed,
                             motion_window_s=min(window, 1.0), gimbal_bandwidth_hz=self.gimbal_bandwidth_hz)

    def pixel_noise(self) -> PixelNoise:
        return PixelNoise(self.pixel_noise_px, self.blur_gain)

    def sensors(self) -> SensorConfig:
        v = 0.5 * self.nav_sigma_m if self.nav_vertical_sigma_m is None else self.nav_vertical_sigma_m
        return SensorConfig(nav_horizontal_sigma_m=self.nav_sigma_m, nav_vertical_sigma_m=v)

    def sim_config(self, start_ned: tuple[float, float, float]) -> SimConfig:
        return SimConfig(wind=self.wind(), sensors=self.sensors(), rate_hz=self.rate_hz,
                         start_position_ned_m=tuple(start_ned), seed=self.seed, plant=self.plant)

    def as_dict(self) -> dict:
        return asdict(self)


def survey_terrain(config: SurveyConfig, plan: SurveyPlan | None = None) -> Terrain:
    """The river basin for ``config.seed``, covering the area, its footprints and run-ins."""
    plan = plan or config.plan()
    a = plan.area
    reach = max(plan.footprint_across_m, plan.footprint_along_m) + TERRAIN_MARGIN_M
    tc = TerrainConfig(north_min_m=min(-500.0, a.north_min_m - reach),
                       north_max_m=max(500.0, a.north_max_m + reach),
                       east_min_m=min(-500.0, a.east_min_m - reach),
                       east_max_m=max(500.0, a.east_max_m + reach),
                       cell_m=2.0 if max(a.size_north_m, a.size_east_m) <= 1000 else 4.0,
                       seed=config.seed)
    return Terrain(tc)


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


def _build_vehicle(config: SurveyConfig, compensation: bool, start_ned) -> SimVehicle:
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
        vehicle = _build_vehicle(config, compensation, traj.start_ned)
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
        fields["dem_relative_vertical_rmse_m"] = _direct_relative_rmse(dem, checks)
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


def _direct_relative_rmse(dem, checks: np.ndarray) -> float | None:
    """Vertical RMSE of the triangulated check points after their best-fit similarity onto the truth."""
    if dem is None or int(np.sum(dem.valid)) < 4:
        return None
    est, true = dem.estimated_ned[dem.valid], np.asarray(checks)[dem.valid]
    fit = apply_similarity(similarity_fit(est, true), est)
    return _rms((fit - true)[:, 2])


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




def _init_worker(sfm: bool) -> None:
    """Pool workers leave Ctrl-C to the parent, which terminates them (SIGTERM) without a word from them.

    A worker is born with SIGINT and SIGTERM blocked (``_sigint_held``), and so is every thread its
    imports start (numpy's OpenBLAS threads keep both blocked for good). A Ctrl-C during its start-up
    stays pending instead of raising KeyboardInterrupt; SIG_IGN discards it (POSIX: setting a pending
    signal to SIG_IGN drops it), and only then is SIGINT unblocked. pycolmap's import installs glog's
    failure-signal handler, SIGTERM among its signals, which prints a native stack trace to the
    survey's stderr when the pool is terminated during the SfM: for an SfM run it is imported here,
    SIGTERM gets its default action back (a crash still gets glog's report), and only then does this
    thread take SIGTERM. A SIGTERM sent meanwhile waits; it could not land in an OpenBLAS thread and
    meet glog's handler there (CI saw that once with SIGTERM blocked in this thread alone)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if sfm:
        try:
            import pycolmap  # noqa: F401  (installs glog's handlers)
        except ImportError:
            pass
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})


@contextmanager
def _sigint_held():
    """While the pool's workers are spawned: they are born with SIGINT and SIGTERM blocked (until
    ``_init_worker``), and a Ctrl-C to this process is noted and raised on leaving, once the pool exists
    and the caller can terminate it. A SIGTERM to this process meanwhile waits the few milliseconds.

    Blocked, not ignored: the block is per thread and the kernel may hand a Ctrl-C to any thread of
    this process that does not block it (OpenBLAS's, the pool's own); were SIGINT ignored meanwhile,
    that Ctrl-C would be gone. The spawned workers inherit the calling thread's mask across fork and
    exec and keep it until ``_init_worker``. The handler that notes it is a Python one, as is the
    default, so the C-level handler stays in place throughout. The resource tracker is started first:
    on CPython 3.11, as here, its start unblocks SIGINT in the calling thread (cpython gh-110844, fixed by
    gh-127586), which would let the workers be born open to a Ctrl-C."""
    import signal
    import threading
    from multiprocessing import resource_tracker
    try:
        resource_tracker.ensure_running()
    except (OSError, RuntimeError, ImportError):
        pass                                # then the pool cannot start either (_start_pool)
    noted: list[int] = []
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        handler = None
        if threading.current_thread() is threading.main_thread() and callable(signal.getsignal(signal.SIGINT)):
            handler = signal.signal(signal.SIGINT, lambda signum, _frame: noted.append(signum))
        try:
            yield
        finally:
            if handler is not None:
                signal.signal(signal.SIGINT, handler)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    if noted:
        signal.raise_signal(signal.SIGINT)  # to the handler back in place (KeyboardInterrupt)


def _start_pool(processes: int, sfm: bool):
    """A pool of spawned worker processes, or None where this machine cannot start subprocesses."""
    import multiprocessing as mp
    try:
        return mp.get_context("spawn").Pool(processes, initializer=_init_worker, initargs=(sfm,))
    except (OSError, RuntimeError, ImportError):
        return None


def pool_map(processes: int, sfm: bool, fn, items: list, on_each=None) -> list | None:
    """``[fn(x) for x in items]`` on ``processes`` spawned workers (``_start_pool``), or None where no pool
    can start. ``on_each(i, result)``: called in this process as each item finishes (any order; the list
    returned is in order). A Ctrl-C (the workers ignore it) or a worker's error terminates the workers."""
    pool = None
    try:
        with _sigint_held():        # a Ctrl-C while the workers start is raised here, on leaving
            pool = _start_pool(processes, sfm=sfm)
        if pool is None:
            return None
        if on_each is None:
            out = pool.map(fn, items)
        else:
            out = [None] * len(items)
            for i, result in pool.imap_unordered(_indexed, [(fn, i, x) for i, x in enumerate(items)], chunksize=1):
                out[i] = result
                on_each(i, result)
        pool.close()
        return out
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    finally:
        if pool is not None:
            pool.join()


def _indexed(item):
    fn, i, x = item
    return i, fn(x)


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
