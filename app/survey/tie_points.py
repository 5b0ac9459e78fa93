"""Tie points: feature tracks of terrain points across the photos, as a matcher delivers them.

* Terrain points are drawn uniformly over the ground the photos cover (``density_per_m2``,
  heights from the terrain), reproducibly by seed.
* Every photo sees a point when its rolling-shutter projection from the photo's TRUE motion
  (``rolling_shutter.project_rolling``) lies inside the image (no occlusion test: the basin
  is smooth and the views near nadir).
* The keypoint is that projection plus Gaussian noise of σ = ``keypoint_sigma_px`` +
  ``blur_gain`` × the point's motion blur, per image axis.
* A fraction ``outlier_fraction`` of the observations are wrong matches: the keypoint is
  replaced by a uniformly random pixel of the image.
* Only tracks of at least ``min_track`` photos are kept (what an SfM pipeline keeps).

Pure numpy, no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .camera import Camera
from .rolling_shutter import CameraMotion, project_rolling

__all__ = ["TiePointConfig", "TiePoints", "sample_terrain_points", "observe_points", "make_tie_points",
           "ground_bounds"]


@dataclass(frozen=True)
class TiePointConfig:
    density_per_m2: float = 0.04
    min_track: int = 3
    outlier_fraction: float = 0.02
    keypoint_sigma_px: float = 0.5
    blur_gain: float = 0.3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.density_per_m2) and 0 < self.density_per_m2 <= 10):
            raise ValueError(f"tie-point density must be within (0, 10] per m², got {self.density_per_m2!r}")
        if isinstance(self.min_track, bool) or int(self.min_track) != self.min_track or self.min_track < 2:
            raise ValueError(f"min_track must be an integer >= 2, got {self.min_track!r}")
        if not (math.isfinite(self.outlier_fraction) and 0 <= self.outlier_fraction < 0.5):
            raise ValueError(f"outlier fraction must be within 0..0.5, got {self.outlier_fraction!r}")
        for name in ("keypoint_sigma_px", "blur_gain"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be >= 0, got {v!r}")


@dataclass(frozen=True)
class TiePoints:
    """``points_ned`` (P, 3): the TRUE terrain points; observations (M rows, sorted by
    photo): ``photo`` (index into the photo list), ``point`` (row of ``points_ned``),
    ``uv`` (keypoint, px), ``outlier`` (a wrong match), ``blur_px``, ``rs_shift_px``
    (rolling-shutter displacement from the first row's pose)."""

    points_ned: np.ndarray
    photo: np.ndarray
    point: np.ndarray
    uv: np.ndarray
    outlier: np.ndarray
    blur_px: np.ndarray
    rs_shift_px: np.ndarray

    @property
    def n_observations(self) -> int:
        return int(self.photo.size)

    def track_lengths(self) -> np.ndarray:
        return np.bincount(self.point, minlength=len(self.points_ned))


def ground_bounds(motions: Sequence[CameraMotion], camera: Camera, ground_d_m: float) -> tuple[float, float, float, float]:
    """(north_min, north_max, east_min, east_max) of the ground the photos can see:
    camera centres ± half the footprint diagonal at the height above ``ground_d_m``."""
    C = np.array([m.centre_ned[0] for m in motions])
    r = np.max(C[:, 2] * -1.0 + ground_d_m) if len(C) else 0.0
    fa, fb = camera.footprint_m(max(float(r), 1e-3))
    half = 0.5 * math.hypot(fa, fb)
    return (float(C[:, 0].min() - half), float(C[:, 0].max() + half),
            float(C[:, 1].min() - half), float(C[:, 1].max() + half))


def sample_terrain_points(terrain: Any, bounds: tuple[float, float, float, float], density_per_m2: float,
                          rng: np.random.Generator) -> np.ndarray:
    n0, n1, e0, e1 = bounds
    count = max(1, int(round((n1 - n0) * (e1 - e0) * density_per_m2)))
    pn = rng.uniform(n0, n1, count)
    pe = rng.uniform(e0, e1, count)
    return np.stack([pn, pe, -np.asarray(terrain.height_m(pn, pe), dtype=float)], axis=1)


def observe_points(points_ned: np.ndarray, motions: Sequence[CameraMotion], camera: Camera,
                   rng: np.random.Generator, sigma_px: float, blur_gain: float,
                   outlier_fraction: float = 0.0) -> dict[str, np.ndarray]:
    """Rolling-shutter observations of the points in every photo (see the module docstring).
    Returns arrays photo, point, uv, outlier, blur_px, rs_shift_px (sorted by photo)."""
    P = np.asarray(points_ned, dtype=float)
    out: dict[str, list] = {k: [] for k in ("photo", "point", "uv", "outlier", "blur_px", "rs_shift_px")}
    W, H = camera.image_width_px, camera.image_height_px
    for i, m in enumerate(motions):
        C = m.centre_ned[0]
        axis = m.r_wc[0][:, 2]
        # cull: points within the cone of the image's half diagonal (+ margin) around the axis
        rel = P - C
        depth = rel @ axis
        half_diag = 0.5 * math.hypot(W / camera.fx_px, H / camera.fy_px) * 1.15
        lateral = np.linalg.norm(rel - depth[:, None] * axis[None, :], axis=1)
        k = np.flatnonzero((depth > 1e-3) & (lateral <= half_diag * np.maximum(depth, 0.0)))
        if k.size == 0:
            continue
        pr = project_rolling(P[k], m, camera)
        vis = pr.visible
        k = k[vis]
        if k.size == 0:
            continue
        uv = pr.uv[vis]
        blur = pr.blur_px[vis]
        sig = sigma_px + blur_gain * blur
        uv = uv + rng.normal(0.0, 1.0, uv.shape) * sig[:, None]
        bad = rng.uniform(0.0, 1.0, k.size) < outlier_fraction
        if bad.any():
            uv[bad] = rng.uniform([0.0, 0.0], [W, H], (int(bad.sum()), 2))
        out["photo"].append(np.full(k.size, i, dtype=np.int64))
        out["point"].append(k.astype(np.int64))
        out["uv"].append(uv)
        out["outlier"].append(bad)
        out["blur_px"].append(blur)
        out["rs_shift_px"].append(pr.rs_shift_px[vis])
    if not out["photo"]:
        return {"photo": np.zeros(0, np.int64), "point": np.zeros(0, np.int64), "uv": np.zeros((0, 2)),
                "outlier": np.zeros(0, bool), "blur_px": np.zeros(0), "rs_shift_px": np.zeros(0)}
    return {k: np.concatenate(v) for k, v in out.items()}


def make_tie_points(motions: Sequence[CameraMotion], camera: Camera, terrain: Any, config: TiePointConfig,
                    seed: int = 0, bounds: tuple[float, float, float, float] | None = None) -> TiePoints:
    """Tie points for the photos whose TRUE motions are ``motions`` (see the module docstring)."""
    rng = np.random.default_rng([int(seed), 0x7131])
    if bounds is None:
        C = np.array([m.centre_ned[0] for m in motions])
        ground_d = -float(np.mean(terrain.height_m(C[:, 0], C[:, 1])))
        bounds = ground_bounds(motions, camera, ground_d)
    pts = sample_terrain_points(terrain, bounds, config.density_per_m2, rng)
    obs = observe_points(pts, motions, camera, rng, config.keypoint_sigma_px, config.blur_gain,
                         config.outlier_fraction)
    counts = np.bincount(obs["point"], minlength=len(pts))
    keep_pt = counts >= config.min_track
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[keep_pt] = np.arange(int(keep_pt.sum()))
    sel = keep_pt[obs["point"]]
    return TiePoints(pts[keep_pt], obs["photo"][sel], remap[obs["point"][sel]], obs["uv"][sel],
                     obs["outlier"][sel], obs["blur_px"][sel], obs["rs_shift_px"][sel])
