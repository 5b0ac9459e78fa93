"""The structure-from-motion survey pipeline, photos in, DEM numbers out.

``assess_sfm(photos, camera, terrain, area_bounds, checks, options)`` chains the parts, each
in its own module: the camera's TRUE motion per photo (``rolling_shutter``, with the gimbal's
pointing residual drawn per photo), tie points (``tie_points``), COLMAP's bundle adjustment
with GPS priors (``sfm``), the dense cloud, DEM and check-point errors (``dem``).  It returns
the run fields of ``gustguard survey --json`` and the objects behind them.

``camera_motion_fields`` gives the camera-motion numbers (rate during the readout, the
rolling-shutter distortion) for any pipeline.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .camera import Camera, Photo
from .dem import DemConfig, DemResult, sfm_dem_check
from .rolling_shutter import CameraMotion, GimbalModel, camera_rate_rad_s, photo_motion, rs_distortion_px
from .sfm import SfmConfig, SfmResult, adjust_block
from .tie_points import TiePointConfig, TiePoints, make_tie_points

__all__ = ["SfmOptions", "SfmAssessment", "assess_sfm", "photo_motions", "camera_motion_fields", "SFM_FIELDS"]

#: the run fields ``assess_sfm`` fills (None where not computable)
SFM_FIELDS = ("dem_rmse_m", "dem_vertical_rmse_m", "dem_horizontal_rmse_m", "dem_vertical_bias_m",
              "dem_relative_vertical_rmse_m", "reprojection_px", "focal_error_pct", "focal_error_px", "k1",
              "tie_points", "tie_observations", "sfm_seconds", "dem_seconds", "gaps", "dense_points")


@dataclass(frozen=True)
class SfmOptions:
    ties: TiePointConfig = TiePointConfig()
    sfm: SfmConfig = SfmConfig()
    dem: DemConfig = DemConfig()
    gimbal: GimbalModel = GimbalModel()
    seed: int = 0


@dataclass
class SfmAssessment:
    fields: dict
    motions: list
    ties: TiePoints
    sfm: SfmResult
    dem: DemResult


def photo_motions(photos: Sequence[Photo], camera: Camera, gimbal: GimbalModel, seed: int = 0) -> list[CameraMotion]:
    """The TRUE camera motion of every photo; a gimbal's pointing residual drawn per photo."""
    rng = np.random.default_rng([int(seed), 0x6B1])
    res = rng.normal(0.0, math.radians(gimbal.residual_deg), (len(photos), 2))
    return [photo_motion(p, camera, tuple(res[i])) for i, p in enumerate(photos)]


def _ranges(motions: Sequence[CameraMotion], terrain: Any) -> np.ndarray:
    C = np.array([m.centre_ned[0] for m in motions])
    return np.maximum(-C[:, 2] - np.asarray(terrain.height_m(C[:, 0], C[:, 1]), dtype=float), 1.0)


def camera_motion_fields(motions: Sequence[CameraMotion], camera: Camera, terrain: Any) -> dict:
    """``camera_rate_rms_deg_s`` (RMS over the photos of the camera's mean angular rate
    during readout + exposure) and ``rs_distortion_px_p95`` (95th percentile over the photos
    of ``rolling_shutter.rs_distortion_px``)."""
    if not motions:
        return {"camera_rate_rms_deg_s": None, "rs_distortion_px_p95": None}
    rates = np.array([camera_rate_rad_s(m, camera) for m in motions])
    rng_m = _ranges(motions, terrain)
    dist = np.array([rs_distortion_px(m, camera, r) for m, r in zip(motions, rng_m)])
    return {"camera_rate_rms_deg_s": float(np.degrees(np.sqrt(np.mean(rates ** 2)))),
            "rs_distortion_px_p95": float(np.percentile(dist, 95))}


def assess_sfm(photos: Sequence[Photo], camera: Camera, terrain: Any, area_bounds: tuple[float, float, float, float],
               checks: np.ndarray, options: SfmOptions | None = None) -> SfmAssessment:
    """Tie points → bundle adjustment → dense DEM → check points (module docstring)."""
    opt = options or SfmOptions()
    photos = list(photos)
    motions = photo_motions(photos, camera, opt.gimbal, opt.seed)
    t0 = time.perf_counter()
    ties = make_tie_points(motions, camera, terrain, opt.ties, seed=opt.seed)
    sfm = adjust_block(photos, camera, ties, opt.sfm)
    t1 = time.perf_counter()
    dem = sfm_dem_check(motions, camera, sfm, terrain, area_bounds, checks, opt.dem, seed=opt.seed)
    t2 = time.perf_counter()
    f: dict[str, Any] = {
        "dem_rmse_m": dem.rmse_m, "dem_vertical_rmse_m": dem.vertical_rmse_m,
        "dem_horizontal_rmse_m": dem.horizontal_rmse_m, "dem_vertical_bias_m": dem.vertical_bias_m,
        "dem_relative_vertical_rmse_m": dem.relative_vertical_rmse_m,
        "reprojection_px": None if not math.isfinite(sfm.reprojection_px) else sfm.reprojection_px,
        "focal_error_px": sfm.focal_px - camera.f_px,
        "focal_error_pct": 100.0 * (sfm.focal_px - camera.f_px) / camera.f_px, "k1": sfm.k1,
        "tie_points": int(len(ties.points_ned)), "tie_observations": ties.n_observations,
        "sfm_seconds": t1 - t0, "dem_seconds": t2 - t1, "gaps": dem.gaps, "dense_points": dem.dense_points}
    f.update(camera_motion_fields(motions, camera, terrain))
    return SfmAssessment(f, motions, ties, sfm, dem)
