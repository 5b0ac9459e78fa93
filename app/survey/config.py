"""A survey's configuration (``SurveyConfig``: camera, plan, flight, pipeline) and the terrain it flies over.

Every field is checked when the config is made (``ValueError`` saying which and why); the parts a run
needs (camera, plan, mission, sensors, simulator, SfM options) are built from it on demand. The flight
and the controller run at ``rate_hz`` (1 kHz by default, the dashboard's rate; the simulator allows
500..10000).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from sim.plant_mismatch import PlantMismatch
from sim.sensors import SensorConfig
from sim.simulator import SimConfig
from sim.terrain import Terrain
from sim.terrain_config import TerrainConfig

from app.flight_options import FlightOptions, finite_number

from .camera import MOUNTS, Camera
from .dem import DemConfig
from .mission import MissionConfig
from .pipeline import SfmOptions
from .planner import SurveyArea, SurveyPlan, plan_survey, planned_photo_count
from .rolling_shutter import GimbalModel
from .sfm import RS_CORRECTIONS, SfmConfig
from .tie_points import TiePointConfig
from .triangulate import PixelNoise

__all__ = ["SurveyConfig", "survey_terrain", "PIPELINES", "MAX_PHOTOS"]

PIPELINES = ("sfm", "direct")
TERRAIN_MARGIN_M = 150.0
MAX_PHOTOS = 20000  # the largest plan a survey flies (and the dashboard previews)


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
    # the camera's defaults are Camera's own
    sensor_width_mm: float = Camera.sensor_width_mm
    sensor_height_mm: float = Camera.sensor_height_mm
    focal_mm: float = Camera.focal_mm
    image_width_px: int = Camera.image_width_px
    image_height_px: int = Camera.image_height_px
    exposure_s: float = Camera.exposure_s
    mount: str = Camera.mount
    front_overlap: float = 0.75
    side_overlap: float = 0.65
    speed_m_s: float = 5.0
    rate_hz: float = 1000.0             # physics/control rate
    trigger_lag_min_s: float = 0.010
    trigger_lag_max_s: float = 0.020
    check_points: int = 224
    pixel_noise_px: float = 0.5
    blur_gain: float = 0.3
    nav_sigma_m: float = 1.0            # σ of the navigation position error, horizontal (GNSS/EKF)
    nav_vertical_sigma_m: float | None = None   # None: half the horizontal σ (the simulator's ratio)
    parallel: bool = False              # "both": fly the two runs in two processes (spawned)
    plant: PlantMismatch = field(default_factory=PlantMismatch)  # the airframe as flown (--plant-*)
    # --- the DEM pipeline ------------------------------------------------------------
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
