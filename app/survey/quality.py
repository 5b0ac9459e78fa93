"""Photo and survey quality numbers.

Per photo (from its TRUE pose - what really happened at the exposure):

* ``tilt_deg``: angle between the optical axis and straight down
  (``arccos(z_cam . down)``; ``arccos(cos(phi) cos(theta))`` for a fixed
  camera, 0 for a gimbal);
* ``footprint_shift_m``: horizontal distance between where the image centre
  hits the terrain for the actual pose and for a level camera at the same
  position and yaw (``H tan(tilt)`` on flat ground); NaN if either ray misses;
* ``blur_px``: rotational blur at the image centre,
  ``|camera angular rate perpendicular to the optical axis| * exposure_s * f_px``;
* ``blur_translational_px``: ``|velocity perpendicular to the optical axis| *
  exposure_s / GSD`` at the range to the ground (0 if the photo has no velocity).

Survey summary: tilt RMS, shift RMS, blur 95th percentile, and the DEM check
of ``triangulate.dem_check``.  ``survey_quality`` returns the run-dict fields
``dem_rmse_m, dem_vertical_rmse_m, dem_horizontal_rmse_m, photo_tilt_rms_deg,
footprint_shift_rms_m, blur_px_p95, gaps``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .camera import (Camera, Photo, Pose, footprint_centres, optical_axis,
                     rotational_blur_px, translational_blur_px)
from .triangulate import DemCheck, PixelNoise, dem_check

__all__ = ["Photo", "PhotoQuality", "SurveyQuality", "RUN_FIELDS", "tilt_deg",
           "footprint_shift_m", "photo_quality", "summarize_photos", "assess_survey",
           "survey_quality", "rotational_blur_px", "translational_blur_px"]

RUN_FIELDS = ("dem_rmse_m", "dem_vertical_rmse_m", "dem_horizontal_rmse_m",
              "photo_tilt_rms_deg", "footprint_shift_rms_m", "blur_px_p95", "gaps")


def tilt_deg(pose: Any, camera: Camera) -> float:
    """Angle (deg) between the optical axis and straight down (NED +d)."""
    z = optical_axis(pose, camera)
    return float(math.degrees(math.acos(max(-1.0, min(1.0, z[2])))))


def footprint_shift_m(pose: Any, camera: Camera, terrain: Any) -> float | None:
    """Horizontal shift (m) of the image-centre ground point caused by roll and
    pitch: actual pose vs a level camera at the same position and yaw.  None if
    either centre ray misses the terrain."""
    p = pose if isinstance(pose, Pose) else Pose(*pose)
    c = footprint_centres([p, p.level()], camera, terrain)
    if not np.all(np.isfinite(c)):
        return None
    return float(math.hypot(c[0, 0] - c[1, 0], c[0, 1] - c[1, 1]))


@dataclass(frozen=True)
class PhotoQuality:
    """Quality numbers of one photo (see the module docstring)."""

    tilt_deg: float
    footprint_shift_m: float            # NaN if a centre ray missed
    blur_px: float                      # rotational
    blur_translational_px: float
    range_m: float                      # camera to footprint centre, NaN on a miss
    footprint_centre_ned: tuple[float, float, float]   # NaNs on a miss


def photo_quality(photos: Sequence[Photo], camera: Camera, terrain: Any) -> list[PhotoQuality]:
    """Per-photo quality (vectorised ray casts)."""
    photos = list(photos)
    if not photos:
        return []
    true = [ph.true_pose for ph in photos]
    level = [p.level() for p in true]
    hits = footprint_centres(true + level, camera, terrain)
    act, lev = hits[:len(photos)], hits[len(photos):]
    out = []
    for ph, pose, a, b in zip(photos, true, act, lev):
        ok_a = bool(np.all(np.isfinite(a)))
        shift = float(math.hypot(a[0] - b[0], a[1] - b[1])) if ok_a and np.all(np.isfinite(b)) else math.nan
        rng_m = float(np.linalg.norm(a - np.asarray(pose.position_ned))) if ok_a else math.nan
        rot = rotational_blur_px(ph.body_rate_rad_s, pose, camera)
        trans = 0.0
        if ph.velocity_ned_m_s is not None and ok_a and rng_m > 0:
            trans = translational_blur_px(ph.velocity_ned_m_s, pose, camera, rng_m)
        out.append(PhotoQuality(tilt_deg(pose, camera), shift, rot, trans, rng_m,
                                tuple(float(x) for x in a)))
    return out


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def _p95(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, 95.0)) if x.size else None


def summarize_photos(per_photo: Sequence[PhotoQuality]) -> dict:
    """tilt RMS (deg), footprint-shift RMS (m, over photos whose rays hit),
    blur p95 (px, rotational), translational blur p95 (px), photo count."""
    t = np.array([q.tilt_deg for q in per_photo], dtype=float)
    s = np.array([q.footprint_shift_m for q in per_photo], dtype=float)
    b = np.array([q.blur_px for q in per_photo], dtype=float)
    bt = np.array([q.blur_translational_px for q in per_photo], dtype=float)
    return {
        "photo_tilt_rms_deg": _rms(t),
        "footprint_shift_rms_m": _rms(s),
        "blur_px_p95": _p95(b),
        "blur_translational_px_p95": _p95(bt),
        "photo_count": len(per_photo),
        "footprint_misses": int(np.sum(~np.isfinite(s))),
    }


@dataclass(frozen=True)
class SurveyQuality:
    """Everything ``assess_survey`` measured; ``run_fields()`` gives the run dict."""

    per_photo: tuple[PhotoQuality, ...]
    dem: DemCheck
    photo_tilt_rms_deg: float | None
    footprint_shift_rms_m: float | None
    blur_px_p95: float | None
    blur_translational_px_p95: float | None

    def run_fields(self) -> dict:
        return {
            "dem_rmse_m": self.dem.rmse_m,
            "dem_vertical_rmse_m": self.dem.vertical_rmse_m,
            "dem_horizontal_rmse_m": self.dem.horizontal_rmse_m,
            "photo_tilt_rms_deg": self.photo_tilt_rms_deg,
            "footprint_shift_rms_m": self.footprint_shift_rms_m,
            "blur_px_p95": self.blur_px_p95,
            "gaps": int(self.dem.gaps),
        }


def assess_survey(photos: Sequence[Photo], terrain: Any, camera: Camera, check_points: Any,
                  seed: int = 0, noise: PixelNoise | None = None, min_views: int = 2,
                  min_angle_deg: float = 1.0) -> SurveyQuality:
    """Per-photo quality + summary + DEM check at ``check_points`` ((N, 3) NED,
    e.g. from ``triangulate.check_points``)."""
    photos = list(photos)
    if not photos:
        raise ValueError("survey quality needs at least one photo")
    per = photo_quality(photos, camera, terrain)
    summ = summarize_photos(per)
    dem = dem_check(photos, camera, check_points, seed=seed, noise=noise, min_views=min_views,
                    min_angle_deg=min_angle_deg, terrain=terrain)
    return SurveyQuality(tuple(per), dem, summ["photo_tilt_rms_deg"], summ["footprint_shift_rms_m"],
                         summ["blur_px_p95"], summ["blur_translational_px_p95"])


def survey_quality(photos: Sequence[Photo], terrain: Any, camera: Camera, check_points: Any,
                   seed: int = 0, noise: PixelNoise | None = None) -> dict:
    """The run-dict fields (``RUN_FIELDS``).  RMSE fields are None when no
    check point could be triangulated."""
    return assess_survey(photos, terrain, camera, check_points, seed=seed, noise=noise).run_fields()
