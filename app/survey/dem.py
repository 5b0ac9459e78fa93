"""The DEM from an adjusted block, and its check at the check points.

What OpenDroneMap does after the sparse adjustment is dense matching: every ground patch is
matched across the photos and triangulated with the ADJUSTED cameras, and the dense cloud is
gridded into a DEM.  Here:

1. **Dense cloud**: ground nodes on a regular grid of ``cell_m`` (at multiples of the cell)
   over the area; each node is observed in every photo that sees it through the rolling
   shutter from the photo's TRUE motion, with keypoint noise (base + blur), and triangulated
   from the ADJUSTED poses and the self-calibrated focal length / k1 (a global-shutter model:
   whatever the adjustment got wrong lands in the cloud).
2. **Gridding**: the triangulated nodes are binned into ``cell_m`` cells by their ESTIMATED
   north/east (mean height per cell; empty cells take their nearest filled neighbour's).
3. **Check**: at every check point the DEM is interpolated bilinearly at the TRUE
   north/east: vertical error = DEM − true height.  The horizontal error is that of the check
   point itself, triangulated as a marker with the adjusted cameras (as the paper's GNSS
   check points are located in the orthomosaic).
4. **Relative error**: the best-fit similarity (Umeyama) from the estimated to the true
   dense-cloud nodes is applied and the DEM re-gridded: the vertical RMSE left is what dense
   ground control could not remove (shape errors: doming, rolling-shutter warps).

Pure numpy, no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .camera import Camera
from .rolling_shutter import CameraMotion
from .sfm import SfmResult, rays, triangulate_linear
from .tie_points import observe_points

__all__ = ["DemConfig", "DemResult", "Raster", "dense_cloud", "grid_dem", "similarity_fit", "apply_similarity",
           "sfm_dem_check"]


@dataclass(frozen=True)
class DemConfig:
    cell_m: float = 2.0
    keypoint_sigma_px: float = 0.5
    blur_gain: float = 0.3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_m) and 0.1 <= self.cell_m <= 50):
            raise ValueError(f"DEM cell must be within 0.1..50 m, got {self.cell_m!r}")


@dataclass(frozen=True)
class Raster:
    """Heights (up positive) on cells centred at ``north0 + i·cell``, ``east0 + j·cell``."""

    north0_m: float
    east0_m: float
    cell_m: float
    heights_m: np.ndarray

    def sample(self, n: Any, e: Any) -> np.ndarray:
        n = np.asarray(n, dtype=float)
        e = np.asarray(e, dtype=float)
        rows, cols = self.heights_m.shape
        fi = np.clip((n - self.north0_m) / self.cell_m, 0.0, rows - 1.0)
        fj = np.clip((e - self.east0_m) / self.cell_m, 0.0, cols - 1.0)
        i0 = np.minimum(np.floor(fi).astype(int), rows - 2) if rows > 1 else np.zeros_like(fi, int)
        j0 = np.minimum(np.floor(fj).astype(int), cols - 2) if cols > 1 else np.zeros_like(fj, int)
        a, b = fi - i0, fj - j0
        h = self.heights_m
        i1, j1 = np.minimum(i0 + 1, rows - 1), np.minimum(j0 + 1, cols - 1)
        return ((1 - a) * (1 - b) * h[i0, j0] + (1 - a) * b * h[i0, j1]
                + a * (1 - b) * h[i1, j0] + a * b * h[i1, j1])


def grid_dem(points_ned: np.ndarray, bounds: tuple[float, float, float, float], cell_m: float) -> Raster:
    """Bin points (estimated NED) into cells; mean height per cell; holes filled from the
    nearest filled cell (repeated 4-neighbour dilation)."""
    n0, n1, e0, e1 = bounds
    gn0 = math.floor(n0 / cell_m) * cell_m
    ge0 = math.floor(e0 / cell_m) * cell_m
    rows = int(math.floor((n1 - gn0) / cell_m + 1e-9)) + 1
    cols = int(math.floor((e1 - ge0) / cell_m + 1e-9)) + 1
    P = points_ned[np.all(np.isfinite(points_ned), axis=1)]
    i = np.rint((P[:, 0] - gn0) / cell_m).astype(int)
    j = np.rint((P[:, 1] - ge0) / cell_m).astype(int)
    inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
    flat = i[inside] * cols + j[inside]
    s = np.bincount(flat, weights=-P[inside, 2], minlength=rows * cols)
    c = np.bincount(flat, minlength=rows * cols)
    h = np.full(rows * cols, np.nan)
    h[c > 0] = s[c > 0] / c[c > 0]
    h = h.reshape(rows, cols)
    if np.isnan(h).all():
        raise ValueError("no DEM points inside the area")
    for _ in range(rows + cols):
        holes = np.isnan(h)
        if not holes.any():
            break
        acc = np.zeros_like(h)
        cnt = np.zeros_like(h)
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            sh = np.roll(h, (di, dj), axis=(0, 1))
            # no wrap-around
            if di == 1:
                sh[0, :] = np.nan
            if di == -1:
                sh[-1, :] = np.nan
            if dj == 1:
                sh[:, 0] = np.nan
            if dj == -1:
                sh[:, -1] = np.nan
            m = np.isfinite(sh)
            acc[m] += sh[m]
            cnt[m] += 1
        fill = holes & (cnt > 0)
        h[fill] = acc[fill] / cnt[fill]
    return Raster(gn0, ge0, cell_m, h)


def similarity_fit(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama: (scale s, rotation R, translation t) minimising |s R src + t − dst|²."""
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1.0
    R = U @ D @ Vt
    var = np.mean(np.sum(a * a, axis=1))
    s = float(np.trace(np.diag(S) @ D) / var) if var > 0 else 1.0
    t = mu_d - s * R @ mu_s
    return s, R, t


def apply_similarity(sim: tuple[float, np.ndarray, np.ndarray], pts: np.ndarray) -> np.ndarray:
    s, R, t = sim
    return s * pts @ R.T + t


def _triangulate(obs: dict, sfm: SfmResult, camera: Camera, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    ph, pt = obs["photo"], obs["point"]
    d = rays(obs["uv"], sfm.r_wc[ph], camera, sfm.focal_px, sfm.k1)
    # with the translation-only rolling-shutter correction, each row from its own camera centre
    return triangulate_linear(pt, sfm.observation_origins(ph, obs["uv"], camera), d, n_points, min_views=2)


def dense_cloud(nodes_ned: np.ndarray, motions: Sequence[CameraMotion], camera: Camera, sfm: SfmResult,
                config: DemConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated dense nodes (estimated NED, valid mask) — step 1 of the module docstring."""
    obs = observe_points(nodes_ned, motions, camera, rng, config.keypoint_sigma_px, config.blur_gain, 0.0)
    return _triangulate(obs, sfm, camera, len(nodes_ned))


@dataclass(frozen=True)
class DemResult:
    """Per check point: ``vertical_error_m`` (DEM − truth), ``horizontal_error_m`` (NaN where
    the marker was not seen twice); RMSEs (None when nothing is valid); the rasters."""

    check_points_ned: np.ndarray
    vertical_error_m: np.ndarray
    horizontal_error_m: np.ndarray
    relative_vertical_error_m: np.ndarray
    vertical_rmse_m: float | None
    horizontal_rmse_m: float | None
    rmse_m: float | None
    relative_vertical_rmse_m: float | None
    vertical_bias_m: float | None
    gaps: int
    dense_points: int
    raster: Raster

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.vertical_error_m)


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def sfm_dem_check(motions: Sequence[CameraMotion], camera: Camera, sfm: SfmResult, terrain: Any,
                  area_bounds: tuple[float, float, float, float], check_points_ned: np.ndarray,
                  config: DemConfig | None = None, seed: int = 0) -> DemResult:
    """Dense cloud → DEM → errors at the check points (see the module docstring)."""
    cfg = config or DemConfig()
    rng = np.random.default_rng([int(seed), 0xDE3])
    n0, n1, e0, e1 = area_bounds
    c = cfg.cell_m
    gn = np.arange(math.ceil(n0 / c), math.floor(n1 / c) + 1) * c
    ge = np.arange(math.ceil(e0 / c), math.floor(e1 / c) + 1) * c
    N, E = np.meshgrid(gn, ge, indexing="ij")
    N, E = N.ravel(), E.ravel()
    nodes = np.stack([N, E, -np.asarray(terrain.height_m(N, E), dtype=float)], axis=1)
    est, ok = dense_cloud(nodes, motions, camera, sfm, cfg, rng)
    checks = np.asarray(check_points_ned, dtype=float)
    if not ok.any():
        nan = np.full(len(checks), np.nan)
        empty = Raster(n0, e0, c, np.zeros((1, 1)))
        return DemResult(checks, nan, nan, nan, None, None, None, None, None, len(checks), 0, empty)
    raster = grid_dem(est[ok], area_bounds, c)
    vert = raster.sample(checks[:, 0], checks[:, 1]) - (-checks[:, 2])
    # markers: the check points themselves, triangulated with the adjusted cameras
    mobs = observe_points(checks, motions, camera, rng, cfg.keypoint_sigma_px, cfg.blur_gain, 0.0)
    mk, mok = _triangulate(mobs, sfm, camera, len(checks))
    horiz = np.where(mok, np.hypot(mk[:, 0] - checks[:, 0], mk[:, 1] - checks[:, 1]), np.nan)
    gaps = int(np.sum(np.bincount(mobs["point"], minlength=len(checks)) < 2))
    # relative: after the best-fit similarity of the cloud onto the truth
    sim = similarity_fit(est[ok], nodes[ok])
    rel_raster = grid_dem(apply_similarity(sim, est[ok]), area_bounds, c)
    rel = rel_raster.sample(checks[:, 0], checks[:, 1]) - (-checks[:, 2])
    vr, hr = _rms(vert), _rms(horiz)
    both = np.isfinite(vert) & np.isfinite(horiz)
    rmse = float(np.sqrt(np.mean(vert[both] ** 2 + horiz[both] ** 2))) if both.any() else None
    bias = float(np.mean(vert[np.isfinite(vert)])) if np.isfinite(vert).any() else None
    return DemResult(checks, vert, horiz, rel, vr, hr, rmse, _rms(rel), bias, gaps, int(ok.sum()), raster)


def plane_removed_rmse(check_points_ned: np.ndarray, vertical_error_m: np.ndarray) -> float | None:
    """The RELATIVE vertical error of a DEM at its check points: the RMS of the vertical errors after their
    least-squares plane is removed.

    With z_i the vertical error (DEM − truth, m) at check point i (north n_i, east e_i, m) over the check
    points where it is finite, fit z ≈ a + b·n + c·e by least squares and return √(mean((z_i − a − b·n_i −
    c·e_i)²)). The plane takes out the DEM's mean offset and its tilt — what a datum shift, a few ground
    control points or a block-wide GNSS bias produce and what georeferencing to control removes — and leaves
    the DEM's shape error (doming, waves, noise). The ABSOLUTE vertical error is the RMS of z_i itself
    (``vertical_rmse_m``). None with fewer than 4 finite check points."""
    z = np.asarray(vertical_error_m, dtype=float)
    pts = np.asarray(check_points_ned, dtype=float)
    ok = np.isfinite(z)
    if int(ok.sum()) < 4:
        return None
    a = np.column_stack([np.ones(int(ok.sum())), pts[ok, 0], pts[ok, 1]])
    coef, *_ = np.linalg.lstsq(a, z[ok], rcond=None)
    r = z[ok] - a @ coef
    return float(np.sqrt(np.mean(r * r)))
