"""Ray triangulation and the DEM check-point test (direct georeferencing).

The DEM check models what a survey delivers at independent check points when
the photos are georeferenced directly from the LOGGED poses (no bundle
adjustment re-estimating orientation):

1. every check point is projected into every photo from the photo's TRUE pose;
   the photo "sees" the point when it is in front of the camera and inside the
   image (no occlusion test - the basin is smooth and the views near nadir);
2. the observed pixel is the true projection plus Gaussian noise with, per
   image axis, ``sigma_px = base_px + blur_gain * blur_px`` where ``blur_px`` is
   the photo's rotational blur plus its translational blur (0 when the photo
   has no velocity) - see ``PixelNoise``;
3. the observation becomes a ray from the LOGGED position through that pixel
   with the LOGGED attitude;
4. the rays of each point are intersected in the least-squares sense.

Points seen by fewer than ``min_views`` (2) photos are gaps; points whose rays
are too close to parallel are "degenerate".  Neither enters the RMSEs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .camera import (Camera, Photo, footprint_centres, pixel_ray, project, rotational_blur_px,
                     translational_blur_px)

__all__ = ["Triangulation", "triangulate_rays", "check_points", "PixelNoise", "DemCheck",
           "dem_check", "photo_blur_px"]


@dataclass(frozen=True)
class Triangulation:
    """Least-squares intersection of rays.

    ``point_ned`` is None when ``ok`` is False (``reason`` says why).
    ``residual_rms_m``: RMS perpendicular distance from the point to the rays.
    ``max_angle_deg``: the largest angle between any two rays.
    ``condition``: condition number of the 3x3 normal matrix.
    """

    point_ned: np.ndarray | None
    ok: bool
    reason: str
    n_rays: int
    residual_rms_m: float
    max_angle_deg: float
    condition: float


def triangulate_rays(origins_ned: Any, directions_ned: Any,
                     min_angle_deg: float = 1.0) -> Triangulation:
    """Point minimising the sum of squared perpendicular distances to N rays.

    Solves ``sum_i (I - d_i d_i^T) X = sum_i (I - d_i d_i^T) c_i``.  Raises
    ValueError for fewer than 2 rays, bad shapes, non-finite input or a zero
    direction.  Returns ``ok=False`` (no point) when the largest angle between
    any two rays is below ``min_angle_deg`` (near-parallel: the depth is
    undetermined) or the system is numerically singular.  Rays are treated as
    infinite lines (the point may lie "behind" an origin).
    """
    C = np.asarray(origins_ned, dtype=float)
    D = np.asarray(directions_ned, dtype=float)
    if C.ndim != 2 or C.shape[1] != 3 or D.shape != C.shape:
        raise ValueError(f"origins and directions must both have shape (N, 3), got {C.shape} and {D.shape}")
    n = C.shape[0]
    if n < 2:
        raise ValueError(f"triangulation needs at least 2 rays, got {n}")
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(D))):
        raise ValueError("ray origins and directions must be finite")
    norm = np.linalg.norm(D, axis=1)
    if np.any(norm <= 0.0):
        raise ValueError("ray directions must be non-zero")
    D = D / norm[:, None]
    cosines = np.clip(D @ D.T, -1.0, 1.0)
    # lines, not half-lines: the angle between two lines is at most 90 degrees
    max_angle = float(np.degrees(np.arccos(np.min(np.abs(cosines)))))
    P = np.eye(3)[None, :, :] - D[:, :, None] * D[:, None, :]
    A = P.sum(axis=0)
    b = np.einsum("nij,nj->i", P, C)
    w = np.linalg.eigvalsh(A)
    cond = float(w[-1] / w[0]) if w[0] > 0 else math.inf
    if max_angle < min_angle_deg:
        return Triangulation(None, False,
                             f"near-parallel rays: max intersection angle {max_angle:.3g} deg "
                             f"< {min_angle_deg:g} deg", n, math.nan, max_angle, cond)
    if not w[0] > 1e-12 * w[-1]:
        return Triangulation(None, False, "singular ray geometry", n, math.nan, max_angle, cond)
    X = np.linalg.solve(A, b)
    r = X[None, :] - C
    perp = r - (r * D).sum(axis=1, keepdims=True) * D
    res = float(np.sqrt(np.mean(np.sum(perp * perp, axis=1))))
    return Triangulation(X, True, "", n, res, max_angle, cond)


def check_points(terrain: Any, area: Any, n: int = 224, seed: int = 0,
                 margin_m: float = 0.0) -> np.ndarray:
    """``n`` check points on the terrain, spread evenly over ``area``.

    Stratified sampling: the area's bounding box (shrunk by ``margin_m``) is cut
    into a grid of about ``n`` cells with the area's aspect ratio; one uniformly
    jittered point per cell; cells whose point falls outside the area (polygon)
    are dropped, and a random subset of ``n`` is kept.  Returns (n, 3) NED with
    ``d = -terrain.height_m(n, e)``.  Reproducible by ``seed``.
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    n = int(n)
    n0, n1 = area.north_min_m + margin_m, area.north_max_m - margin_m
    e0, e1 = area.east_min_m + margin_m, area.east_max_m - margin_m
    if not (n1 > n0 and e1 > e0):
        raise ValueError("margin_m leaves no area for check points")
    rng = np.random.default_rng(seed)
    Ln, Le = n1 - n0, e1 - e0
    target = n
    for _ in range(20):
        rows = max(1, int(round(math.sqrt(target * Ln / Le))))
        cols = max(1, int(math.ceil(target / rows)))
        I, J = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        pn = n0 + (I.ravel() + rng.uniform(0, 1, I.size)) * Ln / rows
        pe = e0 + (J.ravel() + rng.uniform(0, 1, J.size)) * Le / cols
        inside = np.asarray(area.contains(pn, pe), dtype=bool)
        if inside.sum() >= n:
            pn, pe = pn[inside], pe[inside]
            keep = np.sort(rng.choice(pn.size, size=n, replace=False))
            pn, pe = pn[keep], pe[keep]
            h = np.asarray(terrain.height_m(pn, pe), dtype=float)
            return np.stack([pn, pe, -h], axis=1)
        target = int(math.ceil(target * 1.5 * n / max(inside.sum(), 1)))
    raise ValueError("could not place check points inside the area (is the polygon degenerate?)")


@dataclass(frozen=True)
class PixelNoise:
    """Image-measurement noise model: per image axis,
    ``sigma_px = base_px + blur_gain * blur_px`` (a matcher locates a feature
    to ~0.5 px in a sharp image; blur smears it).  ``base_px = 0`` and
    ``blur_gain = 0`` give noise-free observations."""

    base_px: float = 0.5
    blur_gain: float = 0.3

    def __post_init__(self) -> None:
        for name in ("base_px", "blur_gain"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")

    def sigma_px(self, blur_px: Any) -> Any:
        return self.base_px + self.blur_gain * np.asarray(blur_px, dtype=float)


def photo_blur_px(photo: Photo, camera: Camera, range_m: float | None = None) -> tuple[float, float]:
    """(rotational, translational) blur in px at the image centre for the photo's
    TRUE pose.  The translational part needs ``range_m`` (distance to the ground
    along the optical axis) and the photo's velocity; otherwise it is 0."""
    rot = rotational_blur_px(photo.body_rate_rad_s, photo.true_pose, camera)
    if photo.velocity_ned_m_s is None or range_m is None or not range_m > 0:
        return rot, 0.0
    return rot, translational_blur_px(photo.velocity_ned_m_s, photo.true_pose, camera, range_m)


@dataclass(frozen=True)
class DemCheck:
    """Result of ``dem_check``.  Arrays are per check point (N rows).

    * ``estimated_ned``: triangulated points (NaN where not ``valid``);
    * ``error_ned`` = estimated - true; ``horizontal_error_m`` = |(dn, de)|;
      ``vertical_error_m`` = estimated height - true height (up positive);
    * ``n_views``: photos that see the point (from their TRUE poses);
    * ``valid``: triangulated (>= min_views and not degenerate);
    * ``gaps``: points seen by fewer than ``min_views`` photos;
      ``degenerate``: seen enough but the rays were near-parallel;
    * RMSEs over the valid points (None if there are none): ``rmse_m`` (3-D),
      ``vertical_rmse_m``, ``horizontal_rmse_m``; ``vertical_bias_m`` = mean
      vertical error.
    """

    check_points_ned: np.ndarray
    estimated_ned: np.ndarray
    error_ned: np.ndarray
    horizontal_error_m: np.ndarray
    vertical_error_m: np.ndarray
    n_views: np.ndarray
    valid: np.ndarray
    gaps: int
    degenerate: int
    rmse_m: float | None
    vertical_rmse_m: float | None
    horizontal_rmse_m: float | None
    vertical_bias_m: float | None


def dem_check(photos: Sequence[Photo], camera: Camera, check_points_ned: Any, seed: int = 0,
              noise: PixelNoise | None = None, min_views: int = 2,
              min_angle_deg: float = 1.0, terrain: Any = None) -> DemCheck:
    """Triangulate every check point from the photos (see the module docstring).

    ``terrain`` is optional and only used for the translational blur of photos
    that carry a velocity: the range is the distance to where the image centre
    hits the terrain; without a terrain, the camera's height above the mean
    check-point height.  Deterministic for a given ``seed`` (the noise is drawn
    photo by photo, in the order given).
    """
    noise = PixelNoise() if noise is None else noise
    if int(min_views) != min_views or min_views < 2:
        raise ValueError(f"min_views must be an integer >= 2, got {min_views!r}")
    P = np.asarray(check_points_ned, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] == 0:
        raise ValueError(f"check_points_ned must have shape (N, 3) with N >= 1, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError("check_points_ned must be finite")
    photos = list(photos)
    rng = np.random.default_rng(seed)
    npts = P.shape[0]
    mean_d = float(np.mean(P[:, 2]))
    obs_pt: list[np.ndarray] = []
    obs_c: list[np.ndarray] = []
    obs_d: list[np.ndarray] = []
    counts = np.zeros(npts, dtype=int)
    # ranges for translational blur: one batched terrain cast for all photos
    ranges: list[float | None] = [None] * len(photos)
    moving = [i for i, ph in enumerate(photos) if ph.velocity_ned_m_s is not None]
    if moving and terrain is not None:
        hits = footprint_centres([photos[i].true_pose for i in moving], camera, terrain)
        for i, hp in zip(moving, hits):
            if np.all(np.isfinite(hp)):
                ranges[i] = float(np.linalg.norm(hp - np.asarray(photos[i].true_position_ned)))
    elif moving:
        for i in moving:
            ranges[i] = mean_d - photos[i].true_position_ned[2]
    for ph, range_m in zip(photos, ranges):
        uv, vis = project(P, ph.true_pose, camera)
        k = np.flatnonzero(vis)
        if k.size == 0:
            continue
        rot, trans = photo_blur_px(ph, camera, range_m)
        sigma = float(noise.sigma_px(rot + trans))
        obs = uv[k]
        if sigma > 0.0:
            obs = obs + rng.normal(0.0, sigma, size=obs.shape)
        origin, dirs = pixel_ray(obs[:, 0], obs[:, 1], ph.logged_pose, camera)
        counts[k] += 1
        obs_pt.append(k)
        obs_c.append(np.broadcast_to(origin, dirs.shape))
        obs_d.append(dirs)

    est = np.full((npts, 3), np.nan)
    valid = np.zeros(npts, dtype=bool)
    degenerate = 0
    if obs_pt:
        pt = np.concatenate(obs_pt)
        C = np.concatenate(obs_c)
        Dd = np.concatenate(obs_d)
        order = np.argsort(pt, kind="stable")
        pt, C, Dd = pt[order], C[order], Dd[order]
        starts = np.searchsorted(pt, np.arange(npts), side="left")
        ends = np.searchsorted(pt, np.arange(npts), side="right")
        for i in range(npts):
            if ends[i] - starts[i] < min_views:
                continue
            tri = triangulate_rays(C[starts[i]:ends[i]], Dd[starts[i]:ends[i]], min_angle_deg)
            if tri.ok:
                est[i] = tri.point_ned
                valid[i] = True
            else:
                degenerate += 1
    gaps = int(np.sum(counts < min_views))
    err = est - P
    horiz = np.hypot(err[:, 0], err[:, 1])
    vert = -err[:, 2]
    if valid.any():
        e = err[valid]
        rmse = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
        vr = float(np.sqrt(np.mean(e[:, 2] ** 2)))
        hr = float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))
        bias = float(np.mean(vert[valid]))
    else:
        rmse = vr = hr = bias = None
    return DemCheck(P, est, err, horiz, vert, counts, valid, gaps, degenerate, rmse, vr, hr, bias)
