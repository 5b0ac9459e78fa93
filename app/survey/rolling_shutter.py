"""Rolling-shutter image formation: each image row is exposed at its own time.

A rolling-shutter sensor reads its rows one after the other: row ``v`` (0 = top, ``H`` =
bottom) starts its exposure at ``t_row = t_first + readout_s * v / H`` and integrates light
for ``exposure_s``.  A ground point therefore appears where the camera's TRUE pose *at the
time of the row it lands on* projects it; that row depends on the pose, so the row is solved
for (a fixed-point iteration: the image moves by ≪ one frame height during the readout, so
three or four iterations converge to a small fraction of a pixel).  The observed position is
the projection at the middle of the row's exposure (the centroid of the motion blur); the
blur is the distance the point moves in the image during the exposure.

The camera's motion over the readout is a ``CameraMotion``: samples of the camera centre and
the camera->world rotation ``R_wc`` at known times (the flight records them every physics
tick, see ``app.survey.mission``), interpolated linearly in position and along the geodesic
in rotation.  ``constant_rate_motion`` makes one from a pose, a constant body rate and a
velocity (the tests' reference case, where the distortion is ``f·ω·τ`` exactly).

Mounts (``Camera.mount``): ``"fixed"`` (camera = body, ``R_wc = R_wb · R_BODY_CAM``) or
``"gimbal"``: a two-axis nadir gimbal following yaw whose roll/pitch stabilisation has a
finite bandwidth: the camera's residual tilt ``e`` obeys ``ė = ω_body − 2π·f_g·e`` (the body's
roll/pitch rates pass high-passed), plus a constant per-photo pointing residual (see
``GimbalModel``; the flight integrates ``e`` per tick).

Pure numpy, no I/O.  Pixel conventions are those of ``app.survey.camera``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .camera import R_BODY_CAM, Camera, Photo, euler_to_matrix

__all__ = ["GimbalModel", "CameraMotion", "MOTION_COLUMNS", "quat_to_matrix", "rodrigues", "log_rotation",
           "photo_motion", "constant_rate_motion", "project_rolling", "RollingProjection",
           "rs_distortion_px", "camera_rate_rad_s", "check_readout_s"]

#: Columns of ``Photo.motion`` (one row per physics tick from the exposure on): time, true
#: position NED, true body->world quaternion (w first), true body rates FRD, the gimbal's
#: residual roll / pitch tilt (rad).
MOTION_COLUMNS = ("t_s", "n_m", "e_m", "d_m", "qw", "qx", "qy", "qz", "p_rad_s", "q_rad_s", "r_rad_s",
                  "gimbal_roll_rad", "gimbal_pitch_rad")


def check_readout_s(readout_s: float) -> float:
    v = float(readout_s)
    if not math.isfinite(v) or v < 0.0 or v > 0.5:
        raise ValueError(f"readout must be within 0..500 ms, got {readout_s!r} s")
    return v


@dataclass(frozen=True)
class GimbalModel:
    """A two-axis nadir gimbal: roll/pitch stabilisation of bandwidth ``bandwidth_hz``
    (first order: the body's roll/pitch motion above it reaches the camera) and a constant
    pointing residual of σ ``residual_deg`` per axis and photo (DJI quotes ±0.01–0.02°).
    Yaw follows the body."""

    bandwidth_hz: float = 10.0
    residual_deg: float = 0.02

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0):
            raise ValueError(f"gimbal bandwidth must be positive, got {self.bandwidth_hz!r} Hz")
        if not (math.isfinite(self.residual_deg) and self.residual_deg >= 0):
            raise ValueError(f"gimbal residual must be >= 0, got {self.residual_deg!r} deg")

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * math.pi * self.bandwidth_hz


def quat_to_matrix(q: Any) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from w-first quaternions (..., 4)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def rodrigues(rotvec: Any) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from rotation vectors (..., 3)."""
    r = np.asarray(rotvec, dtype=float)
    th = np.linalg.norm(r, axis=-1)
    small = th < 1e-12
    ths = np.where(small, 1.0, th)
    k = r / ths[..., None]
    K = np.zeros(r.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    s = np.where(small, 0.0, np.sin(th))[..., None, None]
    c = np.where(small, 0.0, 1.0 - np.cos(th))[..., None, None]
    return np.eye(3) + s * K + c * (K @ K)


def log_rotation(R: Any) -> np.ndarray:
    """Rotation vectors (..., 3) of rotation matrices (..., 3, 3) (angles < π)."""
    R = np.asarray(R, dtype=float)
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    th = np.arccos(cos)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.sin(th)
    f = np.where(s > 1e-12, th / np.where(s > 1e-12, 2.0 * s, 1.0), 0.5)
    return v * f[..., None]


@dataclass(frozen=True)
class CameraMotion:
    """Camera centre (K, 3) NED and camera->world rotation (K, 3, 3) at times ``times_s`` (K,)."""

    times_s: np.ndarray
    centre_ned: np.ndarray
    r_wc: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float).reshape(-1)
        if t.size < 1 or np.any(np.diff(t) <= 0):
            raise ValueError("motion sample times must be increasing")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "centre_ned", np.asarray(self.centre_ned, dtype=float).reshape(-1, 3))
        object.__setattr__(self, "r_wc", np.asarray(self.r_wc, dtype=float).reshape(-1, 3, 3))
        # geodesic steps between samples
        if t.size > 1:
            rel = np.einsum("kji,kjl->kil", self.r_wc[:-1], self.r_wc[1:])   # R_k^T R_{k+1}
            object.__setattr__(self, "_steps", log_rotation(rel))
        else:
            object.__setattr__(self, "_steps", np.zeros((0, 3)))

    @property
    def t0_s(self) -> float:
        return float(self.times_s[0])

    def pose_at(self, t_s: Any) -> tuple[np.ndarray, np.ndarray]:
        """(centres (N, 3), R_wc (N, 3, 3)) at times (N,), clamped to the sampled span."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        K = self.times_s.size
        if K == 1:
            return (np.broadcast_to(self.centre_ned[0], (t.size, 3)).copy(),
                    np.broadcast_to(self.r_wc[0], (t.size, 3, 3)).copy())
        tc = np.clip(t, self.times_s[0], self.times_s[-1])
        i = np.clip(np.searchsorted(self.times_s, tc, side="right") - 1, 0, K - 2)
        a = (tc - self.times_s[i]) / (self.times_s[i + 1] - self.times_s[i])
        C = self.centre_ned[i] + a[:, None] * (self.centre_ned[i + 1] - self.centre_ned[i])
        R = self.r_wc[i] @ rodrigues(a[:, None] * self._steps[i])
        return C, R

    def camera_coords(self, points_ned: np.ndarray, t_s: Any) -> np.ndarray:
        """``R_wc(t)^T (X − C(t))`` for points (N, 3) at their own times (N,): the camera-frame
        coordinates, with the rotation step applied to vectors (no per-point matrices)."""
        X = np.asarray(points_ned, dtype=float)
        t = np.broadcast_to(np.asarray(t_s, dtype=float), (X.shape[0],))
        K = self.times_s.size
        if K == 1:
            return (X - self.centre_ned[0]) @ self.r_wc[0]
        tc = np.clip(t, self.times_s[0], self.times_s[-1])
        i = np.clip(np.searchsorted(self.times_s, tc, side="right") - 1, 0, K - 2)
        a = (tc - self.times_s[i]) / (self.times_s[i + 1] - self.times_s[i])
        C = self.centre_ned[i] + a[:, None] * (self.centre_ned[i + 1] - self.centre_ned[i])
        y = np.einsum("nji,nj->ni", self.r_wc[i], X - C)          # R_k^T (X − C)
        r = -a[:, None] * self._steps[i]                          # apply exp(a·r_k)^T = rotation by −a·r_k
        th = np.linalg.norm(r, axis=1)
        ths = np.where(th > 1e-15, th, 1.0)
        k = r / ths[:, None]
        cos, sin = np.cos(th)[:, None], np.sin(th)[:, None]
        kxy = np.cross(k, y)
        return y * cos + kxy * sin + k * np.sum(k * y, axis=1, keepdims=True) * (1.0 - cos)

    def mean_rate_rad_s(self, duration_s: float) -> np.ndarray:
        """Mean angular velocity of the camera in the camera frame over ``[t0, t0 + duration]``."""
        d = max(float(duration_s), 1e-6)
        _, R = self.pose_at([self.t0_s, self.t0_s + d])
        span = min(d, float(self.times_s[-1] - self.times_s[0])) or d
        return log_rotation(R[0].T @ R[1]) / span


def _mount_rotation(R_wb: np.ndarray, euler_yaw: np.ndarray, gimbal_tilt: np.ndarray | None,
                    mount: str, residual: np.ndarray) -> np.ndarray:
    if mount == "fixed":
        return R_wb @ R_BODY_CAM
    out = np.empty_like(R_wb)
    for k in range(R_wb.shape[0]):
        er, ep = (0.0, 0.0) if gimbal_tilt is None else gimbal_tilt[k]
        out[k] = euler_to_matrix((er + residual[0], ep + residual[1], euler_yaw[k])) @ R_BODY_CAM
    return out


def photo_motion(photo: Photo, camera: Camera, residual_rad: tuple[float, float] = (0.0, 0.0),
                 duration_s: float | None = None) -> CameraMotion:
    """The camera's TRUE motion from the exposure on: from the photo's recorded samples
    (``Photo.motion``), else a constant-rate extrapolation of its exposure state over
    ``duration_s`` (default: readout + exposure).  ``residual_rad`` is the gimbal's pointing
    residual for this photo (ignored for a fixed mount)."""
    res = np.asarray(residual_rad, dtype=float)
    m = getattr(photo, "motion", None)
    if m is None or len(m) < 2:
        dur = camera.readout_s + camera.exposure_s if duration_s is None else duration_s
        return constant_rate_motion(photo, camera, dur, residual_rad=res)
    m = np.asarray(m, dtype=float)
    col = MOTION_COLUMNS.index  # the samples' columns by name
    t, pos, quat, tilt = col("t_s"), col("n_m"), col("qw"), col("gimbal_roll_rad")
    R_wb = quat_to_matrix(m[:, quat:quat + 4])
    yaw = np.arctan2(R_wb[:, 1, 0], R_wb[:, 0, 0])
    return CameraMotion(m[:, t], m[:, pos:pos + 3], _mount_rotation(R_wb, yaw, m[:, tilt:tilt + 2], camera.mount, res))


def constant_rate_motion(photo: Photo, camera: Camera, duration_s: float, samples: int = 9,
                         residual_rad: Any = (0.0, 0.0)) -> CameraMotion:
    """Motion from the photo's TRUE exposure pose at a constant body rate and velocity.
    For a gimbal the camera turns at the yaw rate only (ideal stabilisation)."""
    dur = max(float(duration_s), 1e-6)
    t = photo.time_s + np.linspace(0.0, dur, max(2, int(samples)))
    dt = t - photo.time_s
    v = np.zeros(3) if photo.velocity_ned_m_s is None else np.asarray(photo.velocity_ned_m_s)
    C = np.asarray(photo.true_position_ned)[None, :] + dt[:, None] * v[None, :]
    R_wb = euler_to_matrix(photo.true_euler_rad) @ rodrigues(dt[:, None] * np.asarray(photo.body_rate_rad_s))
    yaw = np.arctan2(R_wb[:, 1, 0], R_wb[:, 0, 0])
    return CameraMotion(t, C, _mount_rotation(R_wb, yaw, None, camera.mount, np.asarray(residual_rad, float)))


def _project_at(X: np.ndarray, C: np.ndarray, R: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    pc = np.einsum("nji,nj->ni", R, X - C)     # R^T (X - C)
    return _pixels(pc, camera)


def _pixels(pc: np.ndarray, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    z = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = camera.cx_px + camera.fx_px * pc[:, 0] / z
        v = camera.cy_px + camera.fy_px * pc[:, 1] / z
    return np.stack([u, v], axis=1), z


def _project_motion(X: np.ndarray, motion: "CameraMotion", t: np.ndarray, camera: Camera):
    return _pixels(motion.camera_coords(X, t), camera)


@dataclass(frozen=True)
class RollingProjection:
    """Per point: observed pixel ``uv`` (centroid of the exposure), ``visible`` (in front
    and inside the image), ``row_time_s`` (start of the row's exposure), ``blur_px`` (image
    motion during the exposure) and ``rs_shift_px`` (|uv − the global-shutter projection
    from the pose of the first row|)."""

    uv: np.ndarray
    visible: np.ndarray
    row_time_s: np.ndarray
    blur_px: np.ndarray
    rs_shift_px: np.ndarray


def project_rolling(points_ned: Any, motion: CameraMotion, camera: Camera,
                    iterations: int = 4) -> RollingProjection:
    """Project ground points through a rolling shutter (see the module docstring)."""
    X = np.atleast_2d(np.asarray(points_ned, dtype=float))
    n = X.shape[0]
    t0 = motion.t0_s
    tau, ex = camera.readout_s, camera.exposure_s
    H = float(camera.image_height_px)
    uv_gs, z = _project_motion(X, motion, np.full(n, t0 + 0.5 * ex), camera)
    t_row = np.full(n, t0)
    uv = uv_gs
    if tau > 0.0:
        for _ in range(max(1, int(iterations))):
            frac = np.clip(np.nan_to_num(uv[:, 1] / H, nan=0.5), 0.0, 1.0)
            t_row = t0 + tau * frac
            uv, z = _project_motion(X, motion, t_row + 0.5 * ex, camera)
    uva, _ = _project_motion(X, motion, t_row, camera)
    uvb, _ = _project_motion(X, motion, t_row + ex, camera)
    blur = np.linalg.norm(uvb - uva, axis=1)
    visible = (z > 1e-6) & (uv[:, 0] >= 0) & (uv[:, 0] <= camera.image_width_px) & (uv[:, 1] >= 0) & (uv[:, 1] <= H)
    shift = np.linalg.norm(uv - uv_gs, axis=1)
    return RollingProjection(uv, visible, t_row, blur, shift)


def rs_distortion_px(motion: CameraMotion, camera: Camera, range_m: float) -> float:
    """How far the image of the frame-centre ground point moves between the poses of the
    first and the last row: the rolling-shutter distortion across one frame, px.  For a
    constant camera rate ω perpendicular to the optical axis and no translation it is
    ``f·ω·τ``; a translation v adds ``f·v·τ / range``.  0 for a global shutter."""
    tau = camera.readout_s
    if tau <= 0.0:
        return 0.0
    C, R = motion.pose_at([motion.t0_s, motion.t0_s + tau])
    X = C[0] + R[0][:, 2] * float(range_m)
    uv, _ = _project_at(np.stack([X, X]), C, R, camera)
    return float(np.linalg.norm(uv[1] - uv[0]))


def camera_rate_rad_s(motion: CameraMotion, camera: Camera) -> float:
    """|mean camera angular rate| over the readout and exposure, rad/s."""
    return float(np.linalg.norm(motion.mean_rate_rad_s(camera.readout_s + camera.exposure_s)))
