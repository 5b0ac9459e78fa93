"""Structure from motion as OpenDroneMap does it: bundle adjustment with GPS priors.

The solver is COLMAP's bundle adjuster (Ceres) through ``pycolmap``; this module only
builds the problem and reads the answer:

* **Initial values** as ODM takes them from the EXIF: camera centres from the LOGGED
  positions, orientations from the LOGGED attitude (fixed mount) or nadir + logged yaw
  (gimbal), the nominal focal length and k1 = 0; 3-D points triangulated from those poses.
* **Camera model**: one global-shutter ``SIMPLE_RADIAL`` camera (f, cx, cy, k1) shared by
  all photos — COLMAP has no rolling-shutter model, and neither had ODM in 2020.  By default
  the focal length and k1 are self-calibrated (ODM's default); ``fixed_camera_params`` keeps
  them (ODM's ``--use-fixed-camera-params``).  The principal point is fixed.
* **GPS priors**: every photo's logged position with the GNSS accuracy as its σ
  (``pycolmap.create_pose_prior_bundle_adjuster``; ODM's ``bundle_use_gps``).
* **Robust loss** (Cauchy, 1 px) and, after a first adjustment, observations with a
  reprojection error above ``outlier_px`` are dropped and the block adjusted again (ODM's
  outlier filtering).
* ``rs_correction="translation"``: ODM ≥ 2.8.6's rolling-shutter correction, translation
  only: each photo's velocity from the adjusted centres of its neighbours on the line, every
  keypoint moved to where a camera at the frame-centre time would have seen it (the camera
  centre of row v is C + vel·τ·(v − H/2)/H), then the block is adjusted again.  Rotation
  during the readout is not corrected (as in ODM).

Coordinates stay in the world NED frame throughout (COLMAP needs no particular handedness);
``cam_from_world`` is ``[R_wc^T | −R_wc^T C]``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .camera import Camera, Photo, camera_rotation
from .tie_points import TiePoints

__all__ = ["SfmConfig", "SfmResult", "RS_CORRECTIONS", "adjust_block", "triangulate_linear", "undistort",
           "distort", "pycolmap_version"]

RS_CORRECTIONS = ("none", "translation")


def pycolmap_version() -> str:
    import pycolmap
    return str(pycolmap.__version__)


@dataclass(frozen=True)
class SfmConfig:
    fixed_camera_params: bool = False
    rs_correction: str = "none"
    gps_sigma_m: float = 1.0             # horizontal σ of the position priors (EXIF accuracy)
    gps_vertical_sigma_m: float = 0.5
    loss_scale_px: float = 1.0           # Cauchy loss scale
    outlier_px: float = 4.0              # observations above this after the first pass are dropped
    max_iterations: int = 50
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rs_correction not in RS_CORRECTIONS:
            raise ValueError(f"rs correction must be one of {', '.join(RS_CORRECTIONS)}, got {self.rs_correction!r}")
        for name in ("gps_sigma_m", "gps_vertical_sigma_m", "loss_scale_px", "outlier_px"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v!r}")
        if int(self.max_iterations) != self.max_iterations or self.max_iterations < 1:
            raise ValueError(f"max_iterations must be a positive integer, got {self.max_iterations!r}")


@dataclass
class SfmResult:
    """The adjusted block.  Per photo: ``centre_ned`` (N, 3), ``r_wc`` (N, 3, 3); the
    self-calibrated ``focal_px`` / ``k1``; per tie point ``points_ned`` (P, 3) with
    ``point_valid``; ``reprojection_px`` (mean, inlier observations); ``inlier`` per
    observation; timings."""

    centre_ned: np.ndarray
    r_wc: np.ndarray
    focal_px: float
    k1: float
    points_ned: np.ndarray
    point_valid: np.ndarray
    inlier: np.ndarray
    reprojection_px: float
    iterations: int
    wall_seconds: float
    passes: list = field(default_factory=list)
    #: per photo, the velocity the translation-only rolling-shutter correction used (None: no correction);
    #: row v of photo i was taken from ``centre_ned[i] + velocity·readout·(v − H/2)/H``
    rs_velocity_ned: np.ndarray | None = None

    def observation_origins(self, photo: np.ndarray, uv: np.ndarray, camera: Camera) -> np.ndarray:
        """Camera centres of observations (row-dependent with the translation correction)."""
        C = self.centre_ned[photo]
        if self.rs_velocity_ned is None or camera.readout_s <= 0:
            return C
        H = float(camera.image_height_px)
        return C + self.rs_velocity_ned[photo] * (camera.readout_s * (uv[:, 1] - 0.5 * H) / H)[:, None]


def distort(xn: np.ndarray, k1: float) -> np.ndarray:
    """SIMPLE_RADIAL: normalised (x, y) -> distorted normalised coordinates."""
    r2 = np.sum(xn * xn, axis=-1, keepdims=True)
    return xn * (1.0 + k1 * r2)


def undistort(xd: np.ndarray, k1: float, iterations: int = 8) -> np.ndarray:
    """Inverse of ``distort`` by fixed-point iteration."""
    x = np.array(xd, dtype=float)
    if k1 == 0.0:
        return x
    for _ in range(iterations):
        r2 = np.sum(x * x, axis=-1, keepdims=True)
        x = xd / (1.0 + k1 * r2)
    return x


def rays(uv: np.ndarray, r_wc: np.ndarray, camera: Camera, focal_px: float, k1: float) -> np.ndarray:
    """World ray directions (M, 3) of keypoints ``uv`` (M, 2) seen with rotations ``r_wc`` (M, 3, 3)."""
    xd = np.stack([(uv[:, 0] - camera.cx_px) / focal_px, (uv[:, 1] - camera.cy_px) / focal_px], axis=1)
    x = undistort(xd, k1)
    dc = np.concatenate([x, np.ones((len(x), 1))], axis=1)
    d = np.einsum("mij,mj->mi", r_wc, dc)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def triangulate_linear(point: np.ndarray, origins: np.ndarray, dirs: np.ndarray, n_points: int,
                       min_views: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares intersection of rays grouped by ``point`` (vectorised).  Returns
    (points (P, 3), valid (P,)): valid when ≥ ``min_views`` rays and well conditioned."""
    P = np.eye(3)[None] - dirs[:, :, None] * dirs[:, None, :]
    b = np.einsum("mij,mj->mi", P, origins)
    A = np.zeros((n_points, 3, 3))
    B = np.zeros((n_points, 3))
    for i in range(3):
        B[:, i] = np.bincount(point, weights=b[:, i], minlength=n_points)
        for j in range(3):
            A[:, i, j] = np.bincount(point, weights=P[:, i, j], minlength=n_points)
    cnt = np.bincount(point, minlength=n_points)
    valid = cnt >= min_views
    X = np.full((n_points, 3), np.nan)
    if valid.any():
        Av, Bv = A[valid], B[valid]
        w = np.linalg.eigvalsh(Av)
        ok = w[:, 0] > 1e-6 * w[:, 2]
        idx = np.flatnonzero(valid)
        sol = np.full((idx.size, 3), np.nan)
        if ok.any():
            sol[ok] = np.linalg.solve(Av[ok], Bv[ok][..., None])[..., 0]
        X[idx] = sol
        valid[idx[~ok]] = False
    return X, valid


def initial_rotation(photo: Photo, camera: Camera) -> np.ndarray:
    """The orientation an SfM pipeline starts from: the logged attitude (fixed camera) or
    nadir with the logged yaw (gimbal: the EXIF gimbal angles say nadir)."""
    return camera_rotation(photo.logged_pose, camera)


def _build(pycolmap, camera: Camera, focal_px: float, k1: float, centres, r_wcs, uv, photo, point,
           points_xyz, point_ok):
    cam = pycolmap.Camera.create_from_model_name(1, "SIMPLE_RADIAL", float(focal_px), camera.image_width_px,
                                                 camera.image_height_px)
    cam.params = np.array([focal_px, camera.cx_px, camera.cy_px, k1])
    rec = pycolmap.Reconstruction()
    rec.add_camera_with_trivial_rig(cam)
    n = len(centres)
    order = np.argsort(photo, kind="stable")
    starts = np.searchsorted(photo[order], np.arange(n + 1))
    idx2d = np.empty(photo.size, dtype=np.int64)
    for i in range(n):
        sel = order[starts[i]:starts[i + 1]]
        idx2d[sel] = np.arange(sel.size)
        img = pycolmap.Image(name=f"photo_{i:05d}", keypoints=uv[sel], camera_id=1, image_id=i + 1)
        Rcw = r_wcs[i].T
        rec.add_image_with_trivial_frame(img, pycolmap.Rigid3d(np.c_[Rcw, -Rcw @ centres[i]]))
    pid = np.full(len(points_xyz), -1, dtype=np.int64)
    order_p = np.argsort(point, kind="stable")
    pstarts = np.searchsorted(point[order_p], np.arange(len(points_xyz) + 1))
    for j in np.flatnonzero(point_ok):
        obs = order_p[pstarts[j]:pstarts[j + 1]]
        if obs.size < 2:
            continue
        tr = pycolmap.Track()
        for o in obs:
            tr.add_element(int(photo[o]) + 1, int(idx2d[o]))
        pid[j] = rec.add_point3D(points_xyz[j], tr)
    return rec, pid


def _read(rec, n_photos: int, pid: np.ndarray):
    C = np.empty((n_photos, 3))
    R = np.empty((n_photos, 3, 3))
    for i in range(n_photos):
        im = rec.image(i + 1)
        cw = im.cam_from_world()
        R[i] = cw.rotation.matrix().T
        C[i] = im.projection_center()
    X = np.full((len(pid), 3), np.nan)
    ok = pid >= 0
    for j in np.flatnonzero(ok):
        X[j] = rec.point3D(int(pid[j])).xyz
    params = rec.camera(1).params
    return C, R, float(params[0]), float(params[3]), X


def _reprojection(camera: Camera, focal_px: float, k1: float, C, R, X, photo, point, uv) -> np.ndarray:
    pc = np.einsum("mji,mj->mi", R[photo], X[point] - C[photo])
    with np.errstate(divide="ignore", invalid="ignore"):
        xn = pc[:, :2] / pc[:, 2:3]
    xd = distort(xn, k1)
    proj = np.stack([camera.cx_px + focal_px * xd[:, 0], camera.cy_px + focal_px * xd[:, 1]], axis=1)
    err = np.linalg.norm(proj - uv, axis=1)
    return np.where(np.isfinite(err), err, np.inf)


def _solve(pycolmap, rec, priors_xyz, cfg: SfmConfig) -> int:
    opts = pycolmap.BundleAdjustmentOptions()
    opts.print_summary = False
    opts.refine_focal_length = not cfg.fixed_camera_params
    opts.refine_extra_params = not cfg.fixed_camera_params
    opts.refine_principal_point = False
    opts.ceres.loss_function_type = pycolmap.LossFunctionType.CAUCHY
    opts.ceres.loss_function_scale = cfg.loss_scale_px
    opts.ceres.solver_options.max_num_iterations = int(cfg.max_iterations)
    opts.ceres.solver_options.num_threads = 1
    popts = pycolmap.PosePriorBundleAdjustmentOptions()
    popts.alignment_ransac.random_seed = int(cfg.seed)
    popts.prior_position_fallback_stddev = cfg.gps_sigma_m
    conf = pycolmap.BundleAdjustmentConfig()
    cov = np.diag([cfg.gps_sigma_m ** 2, cfg.gps_sigma_m ** 2, cfg.gps_vertical_sigma_m ** 2])
    priors = []
    for i in range(len(priors_xyz)):
        conf.add_image(i + 1)
        priors.append(pycolmap.PosePrior(corr_data_id=rec.image(i + 1).data_id,
                                         position=np.asarray(priors_xyz[i], dtype=float), position_covariance=cov,
                                         coordinate_system=pycolmap.PosePriorCoordinateSystem.CARTESIAN))
    summary = pycolmap.create_pose_prior_bundle_adjuster(opts, popts, conf, priors, rec).solve()
    try:
        return int(summary.ceres_summary.num_successful_steps + summary.ceres_summary.num_unsuccessful_steps)
    except AttributeError:
        return -1


def _line_velocities(photos: Sequence[Photo], C: np.ndarray) -> np.ndarray:
    """Each photo's velocity from the adjusted centres of its neighbours on the same line."""
    n = len(photos)
    v = np.zeros((n, 3))
    t = np.array([p.time_s for p in photos])
    line = np.array([p.line_index for p in photos])
    for i in range(n):
        nb = [j for j in (i - 1, i + 1) if 0 <= j < n and line[j] == line[i] and t[j] != t[i]]
        if len(nb) == 2:
            v[i] = (C[nb[1]] - C[nb[0]]) / (t[nb[1]] - t[nb[0]])
        elif len(nb) == 1:
            j = nb[0]
            v[i] = (C[j] - C[i]) / (t[j] - t[i])
    return v


def _rs_translation_correct(camera: Camera, focal_px: float, k1: float, C, R, X, vel, photo, point, uv):
    """Keypoints moved to where the camera at the frame-centre time would have seen them."""
    tau, H = camera.readout_s, float(camera.image_height_px)
    shift = vel[photo] * (tau * (uv[:, 1] - 0.5 * H) / H)[:, None]
    out = uv.copy()
    ok = np.all(np.isfinite(X[point]), axis=1)

    def proj(Cc):
        pc = np.einsum("mji,mj->mi", R[photo], X[point] - Cc)
        xd = distort(pc[:, :2] / pc[:, 2:3], k1)
        return np.stack([camera.cx_px + focal_px * xd[:, 0], camera.cy_px + focal_px * xd[:, 1]], axis=1)

    with np.errstate(divide="ignore", invalid="ignore"):
        delta = proj(C[photo]) - proj(C[photo] + shift)
    out[ok] = uv[ok] + delta[ok]
    return out


def adjust_block(photos: Sequence[Photo], camera: Camera, ties: TiePoints, config: SfmConfig | None = None) -> SfmResult:
    """Bundle-adjust the block (see the module docstring)."""
    import pycolmap

    cfg = config or SfmConfig()
    wall0 = time.perf_counter()
    n = len(photos)
    if n < 2:
        raise ValueError("structure from motion needs at least 2 photos")
    C0 = np.array([p.logged_position_ned for p in photos], dtype=float)
    R0 = np.array([initial_rotation(p, camera) for p in photos])
    f0, k10 = camera.f_px, 0.0
    photo, point, uv = ties.photo, ties.point, np.asarray(ties.uv, dtype=float)
    npts = len(ties.points_ned)
    d = rays(uv, R0[photo], camera, f0, k10)
    X0, ok0 = triangulate_linear(point, C0[photo], d, npts, min_views=2)
    inlier = np.ones(photo.size, dtype=bool)
    C, R, f, k1, X = C0, R0, f0, k10, X0
    ok = ok0
    uv_used = uv
    vel = None
    passes = []
    iters = 0
    n_pass = 3 if cfg.rs_correction == "translation" else 2
    for pno in range(n_pass):
        sel = inlier
        rec, pid = _build(pycolmap, camera, f, k1, C, R, uv_used[sel], photo[sel], point[sel], X, ok)
        iters += max(0, _solve(pycolmap, rec, C0, cfg))
        C, R, f, k1, X = _read(rec, n, pid)
        ok = np.all(np.isfinite(X), axis=1)
        err = _reprojection(camera, f, k1, C, R, np.nan_to_num(X), photo, point, uv_used)
        err[~ok[point]] = np.inf
        passes.append({"reprojection_px": float(np.mean(err[sel & np.isfinite(err)])) if np.any(sel & np.isfinite(err)) else None,
                       "observations": int(sel.sum())})
        if pno < n_pass - 1:
            inlier = err <= cfg.outlier_px
            if cfg.rs_correction == "translation" and pno == 0:
                vel = _line_velocities(photos, C)
                uv_used = _rs_translation_correct(camera, f, k1, C, R, X, vel, photo, point, uv)
    err = _reprojection(camera, f, k1, C, R, np.nan_to_num(X), photo, point, uv_used)
    err[~ok[point]] = np.inf
    final_in = inlier & np.isfinite(err) & (err <= cfg.outlier_px)
    rep = float(np.mean(err[final_in])) if final_in.any() else math.nan
    if vel is not None:
        vel = _line_velocities(photos, C)
    return SfmResult(C, R, f, k1, X, ok, final_in, rep, iters, time.perf_counter() - wall0, passes, vel)
